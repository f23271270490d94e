"""A Foxglove WebSocket client for the sink tests (the ``websockets`` package): subscribes to every advertised
channel and keeps every message it gets, in a thread of its own."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import websockets

from phri.online.sinks.topics import TOPICS


class FoxgloveClient(threading.Thread):
    """A Foxglove WebSocket client (``websockets``) that subscribes to every advertised channel."""

    def __init__(self, url: str, *, connect_within_s: float = 0.0):
        super().__init__(daemon=True)
        self.url = url
        self.connect_within_s = connect_within_s  # try again until then while nothing listens (a server to come)
        self.advertised: dict[int, dict] = {}
        self.messages: list[tuple[str, int, dict]] = []
        self.subprotocol = None
        self.subscribed = threading.Event()
        self.stop = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        deadline = time.monotonic() + self.connect_within_s
        while True:
            try:
                asyncio.run(self._run())
                return
            except OSError as exc:  # connection refused: the server is not up yet
                if time.monotonic() > deadline or self.stop.is_set():
                    self.error = exc
                    self.subscribed.set()
                    return
                time.sleep(0.02)
            except BaseException as exc:  # reported by the test
                self.error = exc
                self.subscribed.set()
                return

    async def _run(self) -> None:
        # foxglove-sdk 0.30 speaks foxglove.sdk.v1, the renamed foxglove.websocket.v1: offer both
        async with websockets.connect(self.url, subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"]) as ws:
            self.subprotocol = ws.subprotocol
            subscriptions = {}
            while len(self.advertised) < len(TOPICS):
                msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if msg["op"] == "advertise":
                    self.advertised.update({c["id"]: c for c in msg["channels"]})
            for sub_id, channel_id in enumerate(self.advertised):
                subscriptions[sub_id] = self.advertised[channel_id]["topic"]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": s, "channelId": c} for s, c in enumerate(self.advertised)]}))
            self.subscribed.set()
            while not self.stop.is_set():
                try:
                    data = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosedOK:  # the server stopped: the stream ended
                    return
                if isinstance(data, bytes) and data[0] == 1:  # messageData: op, subscription id, log time, payload
                    sub_id, log_time = int.from_bytes(data[1:5], "little"), int.from_bytes(data[5:13], "little")
                    self.messages.append((subscriptions[sub_id], log_time, json.loads(data[13:])))
