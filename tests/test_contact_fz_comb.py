"""The onset's force from fz's per-revolution comb (phri.models.contact_fz_comb), its gate in the detector, and its
measurement at the labels' onsets (phri.experiments.contact_comb)."""

import dataclasses
import json

import numpy as np
import pytest

from phri.errors import PhriInputError
from phri.experiments.contact_comb import contact_latencies_ms, main, onset_readings, plot_onset_readings
from phri.models.contact_detector import ContactDetector, ContactDetectorConfig
from phri.models.contact_detector_step import ROUTE_NAMES
from phri.models.contact_fz_comb import (_PASS, MULT, background, calm, carried, carry_over, comb_lags, entered, fresh,
                                         mark, new_comb, new_pass, period, reading, released, scale, write)

RATE = 7000.0
REV_HZ = 34.7           # 2,082 rpm: a revolution of 201.7 samples, not a whole number
BLADES = 9


def _grinding_fz(n, rng, level=20.0):
    """fz of robot-only grinding: the unbalance once per revolution, the blades' ripple (b, 2b, 3b) with their
    irregularity once and twice per revolution, and white noise (N)."""
    t = np.arange(n) / RATE
    fz = np.full(n, level)
    for order, amp in ((1, 0.6), (2, 0.1), (BLADES, 1.5), (2 * BLADES, 0.75), (3 * BLADES, 0.5)):
        fz += amp * np.sin(2 * np.pi * order * REV_HZ * t + order)
    return fz + rng.normal(0, 0.05, n)


def _push(n, start, rise_n, peak_n):
    """A minimum-jerk rise from ``start`` over ``rise_n`` samples to ``peak_n`` (N), then held."""
    s = np.clip((np.arange(n) - start) / rise_n, 0.0, 1.0)
    return peak_n * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)


def test_the_period_is_the_revolution_to_hundredths_of_a_sample():
    rng = np.random.default_rng(0)
    fz = _grinding_fz(9000, rng)
    comb = new_comb()
    for u in fz:
        write(comb, u)
    lo, hi, span, _ = comb_lags(RATE)
    assert period(comb, 9000, lo, hi, span) == pytest.approx(RATE / REV_HZ, abs=0.05)
    # too little of the stream for the window: no period
    short = new_comb()
    for u in fz[:3000]:
        write(short, u)
    assert period(short, 3000, lo, hi, span) == -1.0


def test_a_step_under_the_ripple_is_read_as_the_step_within_two_ms():
    """The periodic part cancels against the revolution before the change point; a plain 1 ms low-pass of fz's shift
    would read the 1.5 N blade ripple instead."""
    rng = np.random.default_rng(1)
    n, at = 12000, 11000
    fz = _grinding_fz(n, rng)
    fz[at:] += 0.8                          # a push's share of fz, as a step
    comb = new_comb()
    lo, hi, span, every = comb_lags(RATE)
    a_z = 1.0 - np.exp(-1.0 / 7.0)          # the detector's 1 ms smoothing
    got = np.full(n, np.nan)
    for k in range(n):
        write(comb, fz[k])
        if k >= at:
            got[k] = reading(comb, a_z)
        mark(comb, 0.0 if k < at else 1.0)  # the CUSUM at zero until the step, summing after it
        if k < at:
            background(comb, lo, hi, span, every)   # the period, measured while robot-only
    after = got[at + 14: at + 400]          # from 2 ms on, for the next 55 ms (q = 1 and 2 revolutions back)
    assert np.all(np.abs(after - 0.8) < 0.12)
    assert abs(np.median(after) - 0.8) < 0.03
    raw = fz[at + 14: at + 400] - fz[at - 200: at].mean()
    assert np.abs(raw - 0.8).max() > 1.0      # what the comb removed


def test_the_change_point_moves_with_the_statistics_zero():
    rng = np.random.default_rng(2)
    fz = _grinding_fz(9000, rng)
    comb = new_comb()
    lo, hi, span, every = comb_lags(RATE)
    for u in fz:
        write(comb, u)
        mark(comb, 0.0)
        background(comb, lo, hi, span, every)
    # S at zero on the newest sample: the reading starts there and reads nothing of a push
    r = reading(comb, 0.13)
    assert abs(r) < 0.5
    assert np.isnan(reading(new_comb(), 0.13))     # no change point yet


def test_the_background_measures_the_period_a_lag_per_ms_and_a_new_pass_afresh():
    """The alarm's sample pays nothing for the period: it is measured while robot-only, one lag per ms (the same steps
    as period(), the same result), so the first reading waits for the window (0.84 s) and a measure's 311 lags; a
    new pass (its wheel speed may differ) has no period until its own is measured."""
    rng = np.random.default_rng(9)
    fz = _grinding_fz(12000, rng)
    lo, hi, span, every = comb_lags(RATE)
    assert every == 7.0
    comb, first = new_comb(), None
    for k, u in enumerate(fz):
        write(comb, u)
        mark(comb, 0.0)
        if first is None and np.isfinite(reading(comb, 0.13)):
            first, at_first = k, comb[_PASS]
        background(comb, lo, hi, span, every)
    window = span + MULT * hi + MULT + 2            # 5,846 samples
    assert window + 300 * every < first < window + 320 * every
    begun = int(np.ceil(window / every) * every)    # the first step with the window in the ring
    whole = new_comb()
    for u in fz[:begun]:
        write(whole, u)
    assert at_first == period(whole, begun, lo, hi, span)     # the same steps, spread out
    assert comb[_PASS] == pytest.approx(RATE / REV_HZ, abs=0.05)
    assert abs(reading(comb, 0.13)) < 0.5
    new_pass(comb)
    mark(comb, 0.0)
    assert np.isnan(reading(comb, 0.13))


def _stream(rng, n=21000, start=16000, rise_n=700, peak_n=3.0):
    """Robot-only grinding, then a push that loads fz with 0.8 of its force and tx with its 5 cm lever arm."""
    fz = _grinding_fz(n, rng)
    f = _push(n, start, rise_n, peak_n)
    y = np.stack([0.4 * fz, 0.05 * fz, -0.006 * fz, 0.05 * fz, 0 * fz], 1)
    y += rng.normal(0, [0.05, 0.05, 1e-3, 1e-3, 1e-3], y.shape)
    fz = fz + 0.8 * f
    y[:, 2] += 0.05 * f
    return np.column_stack([fz, y]), f


def _cfg(**kw):
    # the map reads the push at half its force (q_tx = 100: 100 (0.05 F)^2 = (0.5 F)^2), a pass whose geometry it misreads
    return ContactDetectorConfig(threshold=60.0, force_weights=(0.0, 0.0, 100.0, 0.0, 0.0), onset_force_n=0.7,
                                 release_force_n=0.3, ratio_lowpass_hz=0.0, **kw)


def test_the_combs_gate_enters_a_push_the_map_reads_low_at_its_own_force():
    x, f = _stream(np.random.default_rng(3))
    off = ContactDetector(_cfg()).run(x)
    on = ContactDetector(_cfg(comb_share=0.8, comb_onset_n=0.9)).run(x)
    assert not off[:16000].any() and not on[:16000].any()
    k_off, k_on = int(np.argmax(off)), int(np.argmax(on))
    assert f[k_off] > 1.3                   # the map's 0.7 N is a true 1.4 N
    assert 0.75 < f[k_on] < 1.15            # the comb's 0.9 N is the push's own newtons
    assert k_on < k_off


def test_off_decides_as_before_and_a_file_without_it_loads_off():
    x, _ = _stream(np.random.default_rng(4))
    base = _cfg()
    assert base.comb_share == 0.0
    a = ContactDetector(base).run(x)
    d = dataclasses.asdict(base)
    for k in ("comb_share", "comb_onset_n"):
        d.pop(k)
    b = ContactDetector.from_dict(d).run(x)
    np.testing.assert_array_equal(a, b)
    # the diagnosis (which runs the comb without using it) decides the same too
    det = ContactDetector(base)
    out_c, out_d, sq = np.zeros(len(x), np.bool_), np.zeros(len(x)), np.zeros((len(x), 12))
    det._step(np.ascontiguousarray(x), np.zeros(len(x), np.bool_), out_c, out_d, sq)
    np.testing.assert_array_equal(out_c, a)
    assert np.isfinite(sq[:, 11]).any()


def test_bad_values_are_refused_by_name():
    with pytest.raises(PhriInputError, match="comb_onset_n"):
        _cfg(comb_share=0.8).check()
    with pytest.raises(PhriInputError, match="comb_share"):
        _cfg(comb_share=-1.0, comb_onset_n=0.9).check()


class _Recording:
    """The two selections ``onset_readings`` makes of a simulated recording, on a synthetic one."""

    def __init__(self, x, force, labels):
        self.samples, self.force, self.labels = x, force, labels
        self.label_names = ("idle", "cutting_in", "deformation_release", "stable_cutting", "collaborative")
        self.sample_rate_hz = 7000.0

    def select(self, channels):
        class _S:
            pass
        s = _S()
        s.samples = self.force[:, None] if channels == ["f_human_n"] else self.samples
        return s


def test_a_push_under_the_ripple_is_read_by_the_comb_at_its_share_and_the_figure_is_drawn(tmp_path):
    x, f = _stream(np.random.default_rng(5))
    labels = np.full(len(f), 3)
    on = False
    for k in range(len(f)):
        on = f[k] > 1.0 or (on and f[k] >= 0.5)
        labels[k] = 4 if on else 3
    cfg = ContactDetectorConfig(threshold=60.0, force_weights=(0.0, 0.0, 100.0, 0.0, 0.0), onset_force_n=0.7,
                                release_force_n=0.3, ratio_lowpass_hz=0.0)
    r = onset_readings(cfg, _Recording(x, f, labels))
    assert len(r["force_n"]) == len(r["comb_n"]) == len(r["map_n"]) == 1
    assert abs(r["comb_n"][0] / r["force_n"][0] - 0.8) < 0.12     # the push's 0.8 share of fz
    assert abs(r["map_n"][0] / r["force_n"][0] - 0.5) < 0.15      # the map reads this push at half
    assert "trace" in r
    path = tmp_path / "run.json"
    path.write_text(json.dumps({"comb_share": 0.8, "sets": {"synthetic": r}}))
    png = tmp_path / "fig.png"
    main(["figure", str(png), str(path)])
    assert png.stat().st_size > 10_000
    plot_onset_readings({"synthetic": r}, tmp_path / "fig2.png", 0.8)


def test_a_push_the_map_reads_low_is_held_in_the_combs_newtons():
    """A push held at 1.5 N that the map reads at 0.75 N, under a release at 0.8 N: by the map alone each contact is
    let go within ms while the person pushes on; entered on the comb, the release reads the map over this push's
    scale from the entry (the map's newtons per comb newton) and holds it."""
    x, f = _stream(np.random.default_rng(6), peak_n=1.5)
    cfg = dataclasses.replace(_cfg(), release_force_n=0.8)
    off = ContactDetector(cfg).run(x)
    on = ContactDetector(dataclasses.replace(cfg, comb_share=0.8, comb_onset_n=0.9)).run(x)
    entries = lambda c: int((c[1:] & ~c[:-1]).sum())
    held = f > 1.2
    releases = lambda c: int((c[:-1] & ~c[1:]).sum())
    assert entries(off) >= 3 and releases(off) >= 2       # entered at 1.3 N, let go within 3 ms, again and again
    assert entries(on) == 1 and releases(on) == 0 and on[held].all()
    assert f[int(np.argmax(on))] < 1.0                    # entered near the labels' 1 N


def test_a_release_spends_the_push_and_robot_only_grinding_makes_the_next_one_fresh():
    comb = new_comb()
    assert fresh(comb) and scale(comb) == 0.0
    entered(comb, 0.5, 1.0)
    assert scale(comb) == 0.5
    released(comb, False)
    assert not fresh(comb) and scale(comb) == 0.0 and carried(comb) == 0.0
    calm(comb)
    assert fresh(comb)


def test_with_the_carry_a_release_keeps_the_scale_until_robot_only_grinding():
    comb = new_comb()
    entered(comb, 0.5, 1.0)
    released(comb, True)
    assert not fresh(comb) and scale(comb) == 0.0 and carried(comb) == 0.5
    carry_over(comb)                    # re-entered on it: the held push's scale again, and kept on its release
    assert scale(comb) == 0.5
    released(comb, True)
    assert carried(comb) == 0.5
    calm(comb)                          # robot-only (or a new pass): a fresh push, nothing carried
    assert fresh(comb) and carried(comb) == 0.0


def _repress(n=24000, start=16000):
    """A push (true force, N) to 1.3 N, eased to 0.2 N while the hand stays on (100 ms), pressed again to 1.2 N."""
    f = _push(n, start, 700, 1.3)
    ease = start + 1700
    f -= _push(n, ease, 300, 1.1)
    return f + _push(n, ease + 1000, 700, 1.0)


def _repress_stream(seed):
    """``(force, samples, config)``: :func:`_repress` in robot-only grinding, ``fz`` loaded with 0.8 of it, ``ty`` 0.05,
    and a detector whose comb reads ``fz`` at a share of 0.8 with its gate at 0.9 N."""
    f = _repress()
    x, _ = _stream(np.random.default_rng(seed), n=f.size, peak_n=0.0)
    x[:, 0] += 0.8 * f
    x[:, 3] += 0.05 * f
    return f, x, dataclasses.replace(_cfg(), comb_share=0.8, comb_onset_n=0.9)


def test_a_re_press_after_a_release_is_entered_by_the_carried_scale_where_the_maps_gate_stays_shut():
    """The map reads this push at half its force (0.65 N at 1.3 N, 0.6 N at 1.2 N: never its 0.7 N). The comb enters
    it near the labels' 1 N; eased to 0.2 N it is released while the wrench stays off robot-only grinding, so the re-press
    is not fresh. Without the carry its entry is the map's raw gate, shut; with it, the map over the first entry's
    scale opens near 1 N of the person's force, and the re-press is held in those newtons."""
    f, x, cfg = _repress_stream(7)
    off = ContactDetector(cfg).run(x)
    on = ContactDetector(dataclasses.replace(cfg, comb_carry_scale=True)).run(x)
    first = slice(0, 17700 + 300)                         # up to the end of the easing
    np.testing.assert_array_equal(off[first], on[first])  # the first push: both decide alike
    assert off[16000:17700].any() and not off[17700 + 300:18700].any()     # entered, then released while eased
    again = 18700                                         # the re-press starts here
    assert not off[again:].any()                          # the map's raw gate never opens on it
    k = again + int(np.argmax(on[again:]))
    assert on[again:].any() and 0.75 < f[k] < 1.15        # the carried scale: near the labels' 1 N
    assert (k - again) / RATE < 0.1                       # within 100 ms of the re-press's start (700 samples' rise)
    assert on[k:].all()                                   # and held on, in the same newtons


def test_the_diagnosis_names_each_entrys_route_and_decides_as_the_run():
    """The re-press stream: the first push entered by the comb's gate, the re-press by the carried scale (with the
    carry) or never (without it); the comb off and a map reading the push at its force, both by the map's gate ("map,
    fresh": without the comb nothing tracks a release). The diagnosis decides as the run."""
    rng = np.random.default_rng(7)
    f = _repress()
    x, _ = _stream(rng, n=f.size, peak_n=0.0)
    x[:, 0] += 0.8 * f
    x[:, 3] += 0.05 * f
    cfg = dataclasses.replace(_cfg(), comb_share=0.8, comb_onset_n=0.9, comb_carry_scale=True)
    for c, want in ((cfg, ["comb", "carried"]),
                    (dataclasses.replace(cfg, comb_carry_scale=False), ["comb"]),
                    (dataclasses.replace(cfg, comb_share=0.0, comb_carry_scale=False, force_weights=(
                        0.0, 0.0, 1 / 0.05 ** 2, 0.0, 0.0), onset_force_n=0.7), ["map, fresh", "map, fresh"])):
        det = ContactDetector(c)
        contact, _, sq = det.diagnose(x, comb=True)
        np.testing.assert_array_equal(contact, ContactDetector(c).run(x))
        starts = np.flatnonzero(np.diff(np.r_[False, contact].astype(np.int8)) == 1)
        assert [ROUTE_NAMES[int(sq[k, 12]) - 1] for k in starts] == want
        assert np.count_nonzero(sq[:, 12]) == len(starts)    # 0 wherever contact is not entered


def test_the_carry_off_decides_as_before_and_without_the_comb_is_refused():
    f, x, cfg = _repress_stream(8)
    d = dataclasses.asdict(cfg)
    d.pop("comb_carry_scale")           # a file saved before the setting
    np.testing.assert_array_equal(ContactDetector(cfg).run(x), ContactDetector.from_dict(d).run(x))
    with pytest.raises(PhriInputError, match="comb_carry_scale"):
        _cfg(comb_carry_scale=True).check()
    with pytest.raises(PhriInputError, match="comb_carry_scale"):
        ContactDetectorConfig.from_dict({**d, "comb_carry_scale": 1})


def test_the_latency_figure_reads_every_join_into_contact(tmp_path):
    res = {"reaction_time": {"stable_cutting->collaborative": {"times_ms": [3.0, 40.0]},
                             "deformation_release->collaborative": {"times_ms": [1.0]},
                             "collaborative->stable_cutting": {"times_ms": [500.0]}}}
    np.testing.assert_array_equal(contact_latencies_ms(res), [1.0, 3.0, 40.0])     # the release is not a join
    path = tmp_path / "results.json"
    path.write_text(json.dumps(res))
    png = tmp_path / "lat.png"
    main(["latencies", str(png), f"a={path}", f"b={path}"])
    assert png.stat().st_size > 10_000
