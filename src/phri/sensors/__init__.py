"""Sensors: the sample-block stream, its sources and the registry of URL schemes.

:mod:`phri.sensors.base` defines the interface (:class:`SampleBlock`, the
:class:`SampleSource` protocol, :class:`SourceStats`, :func:`open_source` and
:func:`register_scheme`); the implementations register their schemes when they are
imported, and this package imports them, so the built-in schemes are always there:

* ``netft://HOST[:PORT]`` — :mod:`phri.sensors.netft`, an ATI Net F/T over RDT
  (protocol in :mod:`phri.sensors.netft_protocol`, a simulated device in
  :mod:`phri.sensors.netft_sim`);
* ``replay:FILE`` — :mod:`phri.sensors.replay`, a recording replayed as a stream.

See ``docs/netft.md`` and ``docs/architecture.md`` ("How to add a sensor").
"""

from __future__ import annotations

from phri.sensors.base import (SampleBlock, SampleSource, SourceStats, iter_blocks, open_source, record_blocks,
                               register_scheme, registered_schemes, sensor_range_of, unregister_scheme)
from phri.sensors.netft import NetFTClient, NetFTStats, open_netft
from phri.sensors.netft_protocol import Calibration, calibration_from
from phri.sensors.netft_sim import FaultInjection, NetFTSimulator
from phri.sensors.replay import RecordingReplay, open_replay
from phri.sensors.bag import open_bag  # noqa: F401  (registers bag:FILE?topic=/wrench; rosbags loaded on open)

__all__ = [
    "SampleBlock", "SampleSource", "SourceStats", "iter_blocks", "record_blocks", "sensor_range_of",
    "register_scheme", "unregister_scheme", "registered_schemes", "open_source",
    "NetFTClient", "NetFTStats", "open_netft", "Calibration", "calibration_from", "NetFTSimulator", "FaultInjection",
    "RecordingReplay", "open_replay",
]
