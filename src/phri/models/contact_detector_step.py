"""The contact detector's compiled per-sample step (:func:`run_block`): the regressions of the person-sensitive
components on ``fz``, the whitened residual, the CUSUM, the force gate, the release rules, the snapshot, the growth GLR
and the held learning, on a block of samples, in place on the state arrays of
:class:`~phri.models.contact_detector.ContactDetector` (which holds the settings, the state and the buffers).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from phri._linalg import invert_into, quadratic_form, weighted_trace
from phri.models.contact_detector_config import _N, _R
from phri.models.contact_fz_comb import calm as comb_calm
from phri.models.contact_fz_comb import (background, carried, carry_over, entered, fresh, mark, new_pass, reading,
                                         released, scale, write)
from phri.models.contact_growth import clear, statistic
from phri.models.contact_hold import hold as learning_held
from phri.models.contact_snapshot import age, line, restore, step

__all__ = ["ROUTE_NAMES", "run_block"]

_REFRESH = 7  # samples between inversions of C
#: An entry's route (the diagnosis' last column, on the entry sample; 0 elsewhere): the comb's gate on a fresh push, the
#: map over the scale carried across a release, the map's raw gate on a fresh push (the comb could not read, or is off),
#: the map's raw gate on a push that is not fresh (released since the wrench was last robot-only, nothing carried).
ROUTE_NAMES = ("comb", "carried", "map, fresh", "map, not fresh")
_ROUTE_COMB, _ROUTE_CARRY, _ROUTE_MAP_FRESH, _ROUTE_MAP_STALE = 1.0, 2.0, 3.0, 4.0


@njit(cache=True, nogil=True, inline="always")
def _accumulate(reg, o, a, u, y, yo):  # pragma: no cover - compiled
    """One sample ``u``, ``y[yo:yo + 5]`` into the exponentially weighted sums ``reg[o:o + _R]`` (weight ``a``)."""
    reg[o] += a * (1.0 - reg[o])
    reg[o + 1] += a * (u - reg[o + 1])
    reg[o + 2] += a * (u * u - reg[o + 2])
    for j in range(_N):
        reg[o + 3 + j] += a * (y[yo + j] - reg[o + 3 + j])
        reg[o + 3 + _N + j] += a * (u * y[yo + j] - reg[o + 3 + _N + j])


@njit(cache=True, nogil=True)
def run_block(x, fast, const, reg, z, m, C, Ci, scal, d, R, lp, snap, ring, shape, gs, comb,  # pragma: no cover
              out_contact, out_d2, out_sq):
    """x (n, 6) in DETECTOR_CHANNELS order; fast (n,) bool; state arrays updated in place.

    ``const``: the detector's constants in :data:`_CONSTANTS` order (one array: a call with few arguments
    is one the dispatcher boxes little for). ``reg``: the weighted sums of the regression of ``y`` on
    ``fz``: weight, ``fz``, ``fz^2``, ``y`` (5), ``fz y`` (5). ``d`` (5,) and ``R`` (5, 5): scratch.
    ``out_sq`` (rows, 6 or 11), where it has a row: each ``d_j^2``, the push's scale (NaN where not measured), with 11
    columns the CUSUM, its threshold, the force estimate and its release reading (N^2), the hold-off, with 12 also the
    comb's reading of ``fz``'s shift (N; NaN where not read: read in contact and wherever ``S > 0``), with 13 also the
    entry's route (1-4: :data:`ROUTE_NAMES`, on the sample contact is entered; 0 elsewhere).
    """
    a_slow, a_fast, a_z, a_n, a_b = const[0], const[1], const[2], const[3], const[4]
    drift, threshold, release_level, release_n, holdoff_n = const[5], const[6], const[7], const[8], const[9]
    tail_drift, release_ratio = const[10] > 0.5, const[11]
    a_lp, a_ratio, settle_n, min_var, reset_n = const[12], const[13], const[14], const[15], const[16]
    onset_f2, release_f2, noise_ref, threshold_min, lift_n = const[17], const[18], const[24], const[25], const[26]
    fz_share, fz_min, lift_leak, snapshot_n, growth_h = const[27], const[28], const[29], const[30], const[31]
    floor_on, hold_share, hold_n = const[32] > 0.5, const[33], const[34]
    comb_share, comb_f2, comb_lo, comb_hi, comb_span = const[35], const[36], const[37], const[38], const[39]
    comb_on = comb_share > 0.0
    comb_every = const[40]              # samples between the background's measures of the wheel's period
    carry = comb_on and const[41] > 0.5     # the push's scale carried across a release (contact_fz_comb)
    prime = const[42] > 0.5     # no contact claimed before the ratios have been measured on a plunge (prime_on_gate)
    prime_n = const[43]         # or before prime_s since the reset
    comb_diag = out_sq.shape[1] > _N + 6
    route_diag = out_sq.shape[1] > _N + 7   # the diagnosis of each entry's route (_ROUTE_* at the entry sample)
    n_sq = out_sq.shape[0]
    n = x.shape[0]
    S, contact, quiet, since, warm, hold = scal[0], scal[1] > 0.5, scal[2], scal[3], scal[4], scal[5]
    tail, tail_left, level, settle, gated = scal[6] > 0.5, scal[7], scal[8], scal[9], scal[10]
    lf1, lf2, base_f, base_z, lift, held, primed = scal[11], scal[12], scal[13], scal[14], scal[15], scal[16], scal[17]
    age_n = scal[18]            # samples since the reset while not primed
    for k in range(n):
        u = x[k, 0]
        if comb_on or comb_diag:
            write(comb, u)
        fzr = np.nan            # the comb's reading of fz's shift since the CUSUM's change point (N), where read
        route = 0.0             # the entry's route on the sample contact is entered (diagnosis only)
        if prime and warm == 0.0 and k == 0 and S == 0.0:   # a fresh detector's first sample: its low-passed copy
            for j in range(6):                              # starts there, not at 0 (a rise from 0 to the stream's
                lp[j] = lp[6 + j] = x[k, j]                 # level is no plunge: it would prime it)
        if a_lp > 0.0:          # the regression's copy of the channels, below the unbalance's band
            for j in range(6):
                lp[j] += a_lp * (x[k, j] - lp[j])
                lp[6 + j] += a_lp * (lp[j] - lp[6 + j])
        o = 0                   # the ripple band's regression, or the slow band's once its fz has spread enough
        if a_lp > 0.0 and reg[_R] > 0.0 and reg[_R + 2] - reg[_R + 1] * reg[_R + 1] / reg[_R] >= min_var * reg[_R]:
            o = _R
        for j in range(_N):
            b, c, ok = line(reg, o, j)
            if not ok:
                b, c = 0.0, x[k, 1 + j]
            z[j] += a_z * (x[k, 1 + j] - b * u - c - z[j])
            d[j] = z[j] - m[j]
        d2 = quadratic_form(Ci, d)
        f2 = 0.0                # the person's force, N^2: the residual's shift through the calibrated map
        for j in range(_N):
            f2 += const[19 + j] * d[j] * d[j]
        if warm < 0.5:          # the noise statistics rest on under 0.7 noise_s of data yet: no alarms
            d2 = 0.0
            f2 = 0.0
        if a_lp > 0.0:          # the force estimate through the same two stages as the ratios' copy of fz
            lf1 += a_lp * (np.sqrt(f2) - lf1)
            lf2 += a_lp * (lf1 - lf2)
        ratio = np.nan          # this push's estimate per newton of its share of fz (its scale), once it is measurable
        if contact and a_lp > 0.0 and abs(lp[6] - base_z) >= fz_min and lf2 > base_f:
            ratio = (lf2 - base_f) / abs(lp[6] - base_z)
        gated = gated + 1.0 if fast[k] else 0.0
        if primed < 0.5:        # prime_on_gate: the pass's ratios measured on a plunge's spread of fz (without the
            age_n += 1.0        # slow band: a pass's start gated for ratio_reset_s), or prime_s since the reset (a
            if o == _R or (a_lp <= 0.0 and gated >= reset_n) or age_n >= prime_n:  # stream begun mid-pass)
                primed = 1.0
        if fast[k]:             # the held contact's lift-off count: each gated sample adds one, each other takes
            lift += 1.0         # lift_leak (0: the gate's total time in the contact; inf: its unbroken spell)
        else:
            lift = 0.0 if lift_leak == np.inf else max(0.0, lift - lift_leak)
        if fast[k] and (not contact or lift >= lift_n):    # a held contact: only a lasting gate (the tool off the
            hold = holdoff_n                               # part), not a flicker of the state model's idle
        elif hold > 0.0:
            hold -= 1.0
        quick = hold > 0.0
        if growth_h > 0.0 and (quick or contact or tail):
            clear(ring)
        calm = snapshot_n > 0.0 and step(snap, quick, warm >= 0.5 and not contact, reg, o, z, m, C, Ci, u, x[k], a_z,
                                         release_level, release_n)     # robot-only by the statistics of before a spell
        pending = False         # the CUSUM has fired but the force gate is still shut: the person's first fraction
        h, fc2 = threshold, np.nan     # the threshold in force and the release's reading (diagnosis)
        if quick or (prime and primed < 0.5):   # idle, cutting in, or just after: the pass's ratios are being learnt;
            S = 0.0                             # or never measured yet (nothing robot-only to compare with)
            contact = False
            tail = False
        elif not contact:
            if tail:
                tail_left -= 1.0
                if d2 < drift or tail_left <= 0.0:
                    tail = False    # the statistic is back at robot-only grinding (or hold-off over): the hand has let go
            S = max(0.0, S + d2 - (max(drift, level) if tail else drift))
            if noise_ref > 0.0:     # noisier than training: the same push's statistic is smaller by the noise's ratio
                nu = weighted_trace(const, 19, C)
                if nu > noise_ref:
                    h = max(threshold_min, threshold * noise_ref / nu)
            glr = 0.0           # the growth-matched GLR beside the CUSUM (contact_growth), not on a letting-go tail
            if growth_h > 0.0 and not tail and warm >= 0.5:
                glr = statistic(ring, shape, d, Ci, gs)
            pending = S > h or (growth_h > 0.0 and glr > growth_h * h / threshold)   # of a newton, not robot-only
            if (comb_on and pending) or (comb_diag and S > 0.0):
                fzr = reading(comb, a_z)
            gate_ok = f2 >= onset_f2        # the force map's gate, or the comb's where it reads (contact_fz_comb)
            by_comb = comb_on and fresh(comb) and not np.isnan(fzr)
            by_carry = carry and not fresh(comb) and carried(comb) > 0.0     # a re-press of the released push
            if by_comb:
                gate_ok = (fzr / comb_share) ** 2 >= comb_f2
            elif by_carry:                  # the map over the push's scale from its first entry: the same newtons
                gate_ok = f2 >= comb_f2 * carried(comb) ** 2
            if pending and gate_ok:  # a lasting change, and (with a force gate) the labels' onset force
                contact = True
                quiet = 0.0
                lift = 0.0
                base_f, base_z = lf2, lp[6]
                level = max(release_level, release_ratio * d2)   # relative to this push's own statistic at onset
                # the push's scale (0 where the map's gate entered): the release reads it in the comb's newtons
                entered(comb, np.sqrt(f2), abs(fzr) / comb_share if by_comb else 0.0)     # until fz_share's is measured
                if by_carry:
                    carry_over(comb)
                if route_diag:
                    route = (_ROUTE_COMB if by_comb else _ROUTE_CARRY if by_carry else
                             _ROUTE_MAP_STALE if comb_on and not fresh(comb) else _ROUTE_MAP_FRESH)
        else:
            fc2 = f2
            if comb_diag:       # the diagnosis reads on from the change point of before the entry
                fzr = reading(comb, a_z)
            if fz_share > 0.0 and not np.isnan(ratio):      # in this push's newtons: its scale was measured on the
                if floor_on:                                # estimate's shift since the onset, free of the floor
                    fc2 = max(f2 - weighted_trace(const, 19, C), 0.0)
                fc2 *= (fz_share / ratio) ** 2
            elif comb_on and scale(comb) > 0.0:
                fc2 = f2 / scale(comb) ** 2
            quiet = quiet + 1.0 if (d2 < level or fc2 < release_f2) else 0.0
            if quiet >= release_n:
                contact = False
                S = 0.0
                released(comb, carry)
                tail = tail_drift
                tail_left = holdoff_n
        if calm and (contact or pending):   # robot-only by the statistics of before the spell: what the spell
            restore(snap, reg, z, m, C, Ci)     # learnt was the person's wrench; no contact
            contact = pending = tail = False
            S = 0.0
        if comb_on or comb_diag:
            mark(comb, S)           # the CUSUM's change point: its statistic's last zero
            if quick or (not contact and d2 < drift):
                comb_calm(comb)     # robot-only again: the next change point is a fresh push's
            if gated == reset_n:
                new_pass(comb)      # a new pass: its wheel speed is measured afresh
            elif not quick and not contact and not pending and S <= 0.0:    # no alarm waits on this sample: the
                background(comb, comb_lo, comb_hi, comb_span, comb_every)   # pass's period, now and then
        if a_lp > 0.0 and gated == reset_n:     # idle or cutting in for ratio_reset_s (a new pass, not a flicker of
            for j in range(_R, 2 * _R):         # the state model's): the slow band's ratios are learnt afresh
                reg[j] = 0.0
        if contact or tail or pending:
            settle = settle_n
        elif settle > 0.0:
            settle -= 1.0
        paused = False          # the CUSUM holds evidence of a push: not learnt as grinding (contact_hold)
        if not quick and not contact and not tail:
            paused, held = learning_held(S, h, held, hold_share, hold_n)
        else:
            held = 0.0
        if not contact and not tail and not pending and not paused:    # robot-only: the letting-go tail is the person's
            _accumulate(reg, 0, a_fast if quick else a_slow, u, x[k], 1)
            if a_lp > 0.0 and settle <= 0.0:    # (until the low-passed copy is free of the person's force)
                _accumulate(reg, _R, a_ratio, lp[6], lp, 7)
            an = a_fast if quick else a_n
            warm += an * (1.0 - warm)      # the weight seen so far: a step of an / warm is the bias-corrected mean
            g = an / warm
            gb = max(g, a_fast if quick else a_b)   # the baseline follows slow drifts of the residual
            for i in range(_N):
                m[i] += gb * d[i]
            for i in range(_N):
                for j in range(_N):
                    C[i, j] += g * (d[i] * d[j] - C[i, j])
            since += 1.0
            if not quick:
                age(snap, snapshot_n)           # ungated robot-only learning: the snapshot expires
            if since >= _REFRESH:
                since = 0.0
                R[:, :] = C
                tr = 0.0
                for i in range(_N):
                    tr += R[i, i]
                for i in range(_N):
                    R[i, i] += 1e-6 * tr / _N + 1e-18
                invert_into(R, Ci)
        out_contact[k] = contact
        out_d2[k] = d2
        if k < n_sq:
            for j in range(_N):
                out_sq[k, j] = d[j] * d[j]
            out_sq[k, _N] = ratio
            if out_sq.shape[1] > _N + 1:
                out_sq[k, _N + 1], out_sq[k, _N + 2], out_sq[k, _N + 3], out_sq[k, _N + 4] = S, h, f2, fc2
                out_sq[k, _N + 5] = 1.0 if quick else 0.0
            if comb_diag:
                out_sq[k, _N + 6] = fzr
            if route_diag:
                out_sq[k, _N + 7] = route
    scal[0], scal[1], scal[2], scal[3], scal[4], scal[5] = S, 1.0 if contact else 0.0, quiet, since, warm, hold
    scal[6], scal[7], scal[8], scal[9], scal[10] = 1.0 if tail else 0.0, tail_left, level, settle, gated
    scal[11], scal[12], scal[13], scal[14], scal[15], scal[16], scal[17] = lf1, lf2, base_f, base_z, lift, held, primed
    scal[18] = age_n
