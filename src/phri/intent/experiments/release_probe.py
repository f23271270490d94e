"""Could the robot tell a released handle from a held one by probing it? (issue 19, (c), a measured bound)

A held handle has the hand's contact and limb behind it; a released one only its own mass, which the
commissioning identified (:mod:`~phri.intent.control.handle`). So the robot could add a small dither to its
motion and read the force's response at the dither's frequency (lock-in): a held handle answers with the contact
in series with the limb, a released one with nothing but the sensor's noise. :func:`probe` measures how well that
separates on the realistic population, without changing any controller: each drawn person (at rest, the
same compiled :func:`~phri.intent.plant.person.realistic_force` as the loop) is driven by the dither as a position
source, and each drawn sensor's noise (white, coloured, drift) is read alone, both through the same lock-in over a
window. A release without a grip switch must be decided within about 28 ms to stop within 10 mm from 0.25 m/s at
10 m/s^2 (``docs/intent.md``).

``python -m phri.intent.experiments.release_probe`` prints, per window and dither, the held people's response
amplitudes and the fraction of them above the released sensors' 99th percentile (a 1 % false "held").

Examples
--------
>>> r = probe(n_people=4, windows_ms=(25.0,), amplitudes_um=(20.0,))
>>> row = r["rows"][0]
>>> row["window_ms"], 0.0 <= row["detected_fraction"] <= 1.0
(25.0, True)
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.plant.person import draw_realistic, realistic_force
from phri.intent.plant.sensor import draw_sensor

__all__ = ["lock_in_n", "probe"]


def lock_in_n(signal_n: np.ndarray, frequency_hz: float, dt_s: float) -> float:
    """Amplitude (N) of ``signal_n``'s component at ``frequency_hz`` (the mean removed), as a lock-in reads it."""
    s = np.asarray(signal_n, dtype=float)
    t = np.arange(s.size) * dt_s
    return float(2.0 / s.size * abs(np.sum((s - s.mean()) * np.exp(-2j * np.pi * frequency_hz * t))))


def _held_response(trace, amplitude_m: float, frequency_hz: float, dt: float, settle_s: float, window_s: float) -> float:
    n0, n = int(round(settle_s / dt)), int(round((settle_s + window_s) / dt))
    st, hist = np.array([float(trace.x_hd[0]), 0.0]), np.zeros(max(int(trace.delay), 1))
    w = 2.0 * np.pi * frequency_hz
    f = np.empty(n)
    for k in range(n):
        x, v = amplitude_m * np.sin(w * k * dt), amplitude_m * w * np.cos(w * k * dt)
        f[k] = realistic_force(k, x, v, trace, st, hist)
    return lock_in_n(f[n0:], frequency_hz, dt)


def probe(*, n_people: int = 64, frequency_hz: float = 40.0, windows_ms=(25.0, 50.0, 100.0), amplitudes_um=(10.0, 20.0, 50.0),
          seed: int = 10300) -> dict:
    """Held responses and released noise through one lock-in, per window and dither amplitude (see the module)."""
    cfg = IntentConfig()
    dt = 1.0 / cfg.control_rate_hz
    settle_s = 0.2
    n = max(int(round((settle_s + max(windows_ms) / 1e3) / dt)) + 1, 3000)   # the free-space check needs 3 s
    rng = np.random.default_rng(seed)
    z = np.zeros(n)
    people = [draw_realistic(cfg.realistic, z, z, z, dt, rng)[0] for _ in range(n_people)]
    sensors = [draw_sensor(cfg.realistic_sensor, 4000, dt, rng) for _ in range(n_people)]
    rows = []
    for window_ms in windows_ms:
        m = int(round(window_ms / 1e3 / dt))
        # the released handle: the sensor alone, over many windows of each drawn sensor
        noise = [lock_in_n(s.noise_n[i:i + m], frequency_hz, dt) for s in sensors for i in range(0, 4000 - m, m)]
        threshold = float(np.percentile(noise, 99.0))
        for amp in amplitudes_um:
            held = np.array([_held_response(p, amp * 1e-6, frequency_hz, dt, settle_s, window_ms / 1e3) for p in people])
            rows.append({"window_ms": float(window_ms), "amplitude_um": float(amp), "frequency_hz": frequency_hz,
                         "held_response_n_median": float(np.median(held)), "held_response_n_min": float(held.min()),
                         "released_noise_n_p99": threshold, "detected_fraction": float(np.mean(held > threshold))})
    return {"n_people": n_people, "rows": rows}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--people", type=int, default=64)
    p.add_argument("--frequency-hz", type=float, default=40.0)
    a = p.parse_args(argv)
    print(json.dumps(probe(n_people=a.people, frequency_hz=a.frequency_hz), indent=1))


if __name__ == "__main__":
    main()
