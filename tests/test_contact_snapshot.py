"""The statistics of before a gate spell: a push the state model decided idle at its onset is not learnt as grinding."""

from __future__ import annotations

import numpy as np
import pytest

from phri.models.contact_detector import ContactDetector, ContactDetectorConfig

FS = 7000.0


def _push_decided_idle_at_its_onset(gate_s: float, push_n: float = -30.0) -> tuple[np.ndarray, np.ndarray]:
    """A pass (plunge, stable cutting at 9 N with blade ripple and the wheel's unbalance) with a push of ``push_n``
    (negative: it unloads the sensor, as a push on the tool side does) from 2.5 to 3.6 s, ramping over 0.1 s at
    either end, whose first ``gate_s`` the state model decided idle (the gate on); the person holds the tool back (the
    wheel's force down to 3 N over 0.2 s) and the wheel lands again over 0.3 s after they let go; stable cutting to 7 s.
    Returns the times (s) and the contact estimate of the default detector."""
    rng = np.random.default_rng(5)
    n = int(7 * FS)
    t = np.arange(n) / FS
    f_n = np.clip(t - 0.1, 0.0, 0.3) / 0.3 * 9.0
    f_n = f_n - 6.0 * np.clip(np.minimum((t - 2.5) / 0.2, (3.9 - t) / 0.3), 0.0, 1.0)   # held back, then landing
    f_n = f_n * (1 + 0.05 * np.sin(2 * np.pi * 376 * t))
    e_x, e_z = 0.3 * np.cos(2 * np.pi * 33 * t), 0.3 * np.sin(2 * np.pi * 33 * t)
    push = push_n * np.clip(np.minimum((t - 2.5) / 0.1, (3.6 - t) / 0.1), 0.0, 1.0)
    ratios = np.array([0.4, 0.07, -0.013, 0.05, 0.002])
    x = np.zeros((n, 6))
    x[:, 0] = f_n + e_z + push
    x[:, 1:] = f_n[:, None] * ratios
    x[:, 1] += e_x - 0.3 * push                 # the push's lateral share
    x[:, 3] += 0.1 * e_x
    x[:, 4] += 0.12 * push                      # the torque of its lever arm
    x += rng.normal(0, [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3], (n, 6))
    fast = (t < 0.4) | ((t >= 2.5) & (t < 2.5 + gate_s))
    return t, ContactDetector(ContactDetectorConfig(threshold=600.0)).run(x, fast)


@pytest.mark.parametrize("gate_s", [0.05, 0.3])
def test_a_push_learnt_under_the_gate_is_not_held_as_a_contact_after_it_ends(gate_s):
    """Under the gate (and its hold-off) the robot-only statistics learn at the fast rate: they learn the push's
    wrench as grinding, and when the push ends the grinding alone is a lasting shift from them. Before the fix the
    contact entered there was held to the end of the pass (3.4 s with no one touching)."""
    t, got = _push_decided_idle_at_its_onset(gate_s)
    after = t >= 3.6 + 0.02
    assert not got[after].any()                  # nothing claimed 20 ms after the push is over
    assert not got[(t > 0.5) & (t < 2.5)].any()  # nor on the grinding before it


def test_a_push_with_no_gate_spell_is_found_and_let_go_as_before():
    t, got = _push_decided_idle_at_its_onset(0.0)
    assert got[(t > 2.53) & (t < 3.5)].all()     # found within 30 ms of its start, held through it
    assert not got[t >= 3.62].any()


def test_the_rule_before_is_kept_for_a_measured_comparison_and_round_trips():
    det = ContactDetector.from_dict({**ContactDetector().to_dict(), "gate_snapshot": False})
    assert det.config.gate_snapshot is False and ContactDetector.from_dict(det.to_dict()).config.gate_snapshot is False
    saved_before = {k: v for k, v in ContactDetector().to_dict().items() if k != "gate_snapshot"}
    assert ContactDetector.from_dict(saved_before).config.gate_snapshot is True   # an older file gets the fix
