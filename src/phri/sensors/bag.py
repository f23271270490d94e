"""Replay of a ROS bag's wrench topic as a sample source (scheme ``bag:FILE?topic=/wrench``).

``open_source("bag:run.bag?topic=/wrench")`` reads the ``geometry_msgs/msg/WrenchStamped``
messages of the topic (:func:`phri.io.rosbag.read_wrench_bag`: header stamps, rate
estimated from the mean step between gaps) and replays them as a
:class:`~phri.sensors.replay.RecordingReplay`, at the stamps' pace or as fast as asked.
``FILE`` is a ROS 1 ``.bag``, a ROS 2 bag folder or an ``.mcap`` file; the query may
also give ``episode_gap_s``. Needs the optional extra ``ros`` (``pip install 'phri[ros]'``).
"""

from __future__ import annotations

from urllib.parse import parse_qs

from phri.errors import PhriInputError
from phri.sensors.base import register_scheme
from phri.sensors.replay import RecordingReplay

__all__ = ["open_bag", "parse_bag_url"]

_QUERY = ("topic", "episode_gap_s")


def parse_bag_url(url: str) -> tuple[str, dict[str, str]]:
    """``"bag:FILE?topic=/wrench"`` -> ``("FILE", {"topic": "/wrench"})`` (default topic ``/wrench``).

    >>> parse_bag_url("bag:runs/day1.bag?topic=/ft/wrench")
    ('runs/day1.bag', {'topic': '/ft/wrench'})
    >>> parse_bag_url("bag:run.mcap")
    ('run.mcap', {'topic': '/wrench'})
    """
    rest = url.split(":", 1)[1]
    path, _, query = rest.partition("?")
    if not path:
        raise PhriInputError("source", url, "bag:FILE?topic=/wrench (a ROS bag file or folder)")
    fields = {"topic": "/wrench"}
    for key, values in parse_qs(query, keep_blank_values=True).items():
        if key not in _QUERY:
            raise PhriInputError("source", url, f"query fields among {list(_QUERY)} (got {key!r})")
        fields[key] = values[-1]
    return path, fields


def open_bag(url: str, *, realtime: bool = True, block_size: int | None = None, loop: bool = False,
             wrench_convention: str | None = None) -> RecordingReplay:
    """``bag:FILE?topic=/wrench`` as a :class:`RecordingReplay`; the scheme ``bag``.

    ``block_size`` default: the samples of about 1 ms at the bag's rate (at least 1). ``wrench_convention``: the
    sign convention of the bag's wrench (:mod:`phri.contract`; a bag declares none).
    """
    from phri.io.rosbag import read_wrench_bag

    path, fields = parse_bag_url(url)
    gap = fields.get("episode_gap_s")
    try:
        gap_s = None if gap is None else float(gap)
    except ValueError:
        raise PhriInputError("episode_gap_s", gap, "a number of seconds in the bag URL's query") from None
    rec = read_wrench_bag(path, fields["topic"], episode_gap_s=gap_s)
    size = max(1, round(rec.sample_rate_hz / 1000.0)) if block_size is None else block_size
    return RecordingReplay(rec, realtime=realtime, block_size=size, loop=loop, wrench_convention=wrench_convention)


register_scheme("bag", open_bag, form="bag:FILE?topic=/wrench")
