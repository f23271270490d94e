"""The receivers the sink benchmarks run in processes of their own, on another core than the measured loop: a UDP
reader that counts the feed's datagrams, checks their order and times their age; a Foxglove WebSocket client
subscribed to every topic, counting messages per topic; and a bare ``send`` timed against such a reader (the floor
of a UDP sink). Used by ``bench_sinks.py``, ``bench_sink_parts.py`` and ``bench_view_process.py``."""

from __future__ import annotations

import json
import os
import socket
import struct
import time

import numpy as np


def _other_core(busy: int | None) -> None:
    """Pin this (receiver) process to a core other than ``busy``, the measured loop's."""
    try:
        free = [c for c in range(os.cpu_count() or 1) if c != busy]
        if free:
            os.sched_setaffinity(0, {free[-1]})
    except (AttributeError, OSError):
        pass


def udp_receiver(port: int, conn, busy: int | None) -> None:
    _other_core(busy)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    rx.bind(("127.0.0.1", port))
    rx.settimeout(0.1)
    conn.send("ready")
    n, last = 0, -1
    in_order = True
    stopping = False
    ages = []  # arrival here minus the decision's time in the datagram (both CLOCK_MONOTONIC): the feed's delay
    while True:
        stopping = stopping or conn.poll()
        try:
            data = rx.recv(4096)
        except socket.timeout:
            if stopping:  # asked to stop and nothing more came for 0.1 s
                break
            continue
        ages.append(time.perf_counter() - struct.unpack_from("<d", data, 40)[0])
        seq = int.from_bytes(data[8:16], "little")
        in_order &= seq > last
        n, last = n + 1, seq
    age = np.array(ages) * 1e6 if ages else np.full(1, np.nan)
    conn.send({"datagrams": n, "in_order": bool(in_order), "last_sequence": last,
               "age_p50_us": round(float(np.percentile(age, 50)), 1), "age_p99_us": round(float(np.percentile(age, 99)), 1)})


def foxglove_client(url: str, conn, busy: int | None) -> None:
    import asyncio

    import websockets

    _other_core(busy)

    async def run() -> dict:
        counts: dict[str, int] = {}
        async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"]) as ws:
            channels = {}
            while len(channels) < 4:
                msg = json.loads(await ws.recv())
                if msg["op"] == "advertise":
                    channels.update({c["id"]: c["topic"] for c in msg["channels"]})
            topics = list(channels.values())
            await ws.send(json.dumps({"op": "subscribe",
                                      "subscriptions": [{"id": i, "channelId": c} for i, c in enumerate(channels)]}))
            conn.send("ready")
            while not conn.poll():
                try:
                    data = await asyncio.wait_for(ws.recv(), 0.1)
                except asyncio.TimeoutError:
                    continue
                if isinstance(data, bytes) and data[0] == 1:
                    topic = topics[int.from_bytes(data[1:5], "little")]
                    counts[topic] = counts.get(topic, 0) + 1
        return counts

    conn.send(asyncio.run(run()))


def start_udp_reader(ctx, busy_core) -> tuple[int, object, object]:
    """A UDP reader in another process on a free port, ready: (port, its pipe, the process)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=udp_receiver, args=(port, child, busy_core), daemon=True)
    proc.start()
    parent.poll(60) and parent.recv()
    return port, parent, proc


def raw_send_latency(ctx, busy_core, n: int, size: int) -> np.ndarray:
    """Seconds per bare ``send`` of a ``size``-byte datagram to a reader in another process (the floor of a UDP sink)."""
    port, parent, proc = start_udp_reader(ctx, busy_core)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setblocking(False)
    tx.connect(("127.0.0.1", port))
    data, out = bytes(size), np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        try:
            tx.send(data)
        except OSError:
            pass
        out[k] = time.perf_counter() - t0
        time.sleep(1e-4)  # a datagram now and then, as decisions come, not a burst
    tx.close()
    parent.send("stop")
    parent.poll(30) and parent.recv()
    proc.join(5)
    return out * 1e6
