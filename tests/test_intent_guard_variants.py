"""Guard variants measured and not taken, pinned by their mechanisms: the contact-band oscillation trigger
(``GuardConfig.band_oscillation_rms_n``; the fifteenth pass) catches a stiff grip's contact oscillation that the
20 Hz force trigger misses, and a heavy rigid limb's held loop trips it too; the safe mode damping relative to the
motion (``GuardConfig.safe_relative_hz``; the sixteenth pass) does not bring a heavy rigid limb to rest before the
retry, which then diverges again (why both are off)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from phri.intent.config import IntentConfig
from phri.intent.control.recommended import first_recommended_config, variant_config
from phri.intent.experiments.tuning import _episodes


def _episode(variant, family, seed):
    base = IntentConfig()
    base = dc.replace(base, population="realistic", collection=dc.replace(base.collection, test_s=20.0))
    return next(_episodes(variant_config(first_recommended_config(base), variant), family, seed, 1))[0]


def _trips(mode):
    return np.flatnonzero((mode[1:] >= 2) & (mode[:-1] < 2)) + 1


def test_the_band_trigger_catches_a_contact_oscillation_the_20_hz_trigger_misses_and_its_safe_mode_costs_the_peak():
    # screening seed 10208, beyond training, episode 0: a 12.4 kN/m grip on a 0.43 kg handle oscillates from 0.3 s;
    # tripped early, the 4 kg, 40 N*s/m safe mode and the restart load the moving hand more than the oscillation did
    today, band = _episode("passivity-controller", "beyond training", 10208), _episode("band-trigger", "beyond training", 10208)
    assert not np.any(today.guard_mode[:2000] >= 2)                 # the 20 Hz trigger never trips ...
    assert np.max(np.abs(today.f_n[:2000])) > 15.0                  # ... while the hand takes more than 15 N
    first = _trips(band.guard_mode)[0]
    assert first < 1000 and np.max(np.abs(band.f_n[:first])) < 10.0   # the band trips before 10 N, within 1 s
    assert np.max(np.abs(band.f_n[:2000])) > np.max(np.abs(today.f_n[:2000]))     # 33.0 N against 18.4 N


def test_a_heavy_rigid_limb_trips_the_band_again_after_its_mass_steps_up():
    # the heavy rigid person (safety.far_person's limb), screening seed 10201: one alternating trip today
    today, band = _episode("passivity-controller", "far person", 10201), _episode("band-trigger", "far person", 10201)
    assert len(_trips(today.guard_mode)) == 1 and np.mean(today.guard_mode >= 2) < 0.05
    assert len(_trips(band.guard_mode)) >= 3 and np.mean(band.guard_mode == 3) > 0.9    # re-tripped, latched


def test_a_safe_mode_damping_only_the_oscillation_leaves_a_heavy_rigid_limb_unsettled_for_its_retry():
    today, maxwell = _episode("passivity-controller", "far person", 10201), _episode("safe-maxwell", "far person", 10201)
    assert len(_trips(today.guard_mode)) == 1 and not np.any(today.guard_mode == 3)
    trips = _trips(maxwell.guard_mode)
    assert trips[0] == _trips(today.guard_mode)[0]           # the same first, alternating divergence ...
    assert len(trips) >= 3 and np.mean(maxwell.guard_mode == 3) > 0.9   # ... then its retries diverge: latched


def _second_episode(variant, family, seed):
    base = IntentConfig()
    base = dc.replace(base, population="realistic", collection=dc.replace(base.collection, test_s=20.0))
    episodes = _episodes(variant_config(first_recommended_config(base), variant), family, seed, 2)
    next(episodes)
    return next(episodes)[0]


def test_the_hand_force_trigger_trips_on_a_hard_deceleration_and_its_safe_mode_costs_more():
    """The eighteenth pass (``GuardConfig.hand_force_n``, off): screening seed 10204, fast operation, episode 1, a
    0.54 kg handle at an intended -29 m/s^2 puts 20 N on the hand while nothing oscillates; the trigger trips there
    and its safe mode, on a hand moving at 2 m/s, costs far more than the deceleration did; today's guard never trips."""
    today = _second_episode("passivity-controller", "fast operation", 10204)
    hand = _second_episode("hand-trigger", "fast operation", 10204)
    assert not np.any(today.guard_mode >= 2)
    first = _trips(hand.guard_mode)[0]
    assert abs(hand.v_m_per_s[first]) > 1.5 and np.max(np.abs(hand.f_n)) > 3 * np.max(np.abs(today.f_n))


def test_the_acceleration_trigger_trips_a_stiff_grips_oscillation_while_the_hand_moves_fast():
    """The nineteenth pass (``GuardConfig.acceleration_limit_m_per_s2``, off): screening seed 10108, fast operation,
    episode 0, a stiff grip's contact oscillation today's guard never trips passes 50 m/s^2 at about 0.67 s with the
    hand at 1.5 m/s; the heavy safe mode then loads the hand far more than the oscillation did."""
    today, accel = _episode("passivity-controller", "fast operation", 10108), _episode("accel-trigger", "fast operation", 10108)
    assert not np.any(today.guard_mode >= 2)
    first = _trips(accel.guard_mode)[0]
    assert first < 1000 and abs(accel.v_m_per_s[first]) > 1.0
    assert np.max(np.abs(accel.f_n)) > 2 * np.max(np.abs(today.f_n))
