"""The comb's adoption rule on evaluate-online summaries (phri.experiments.contact_comb: adoption_verdict, rule)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import phri.experiments.contact_comb as cc
from phri.experiments.contact_comb import adoption_verdict, main, summary_row


def _summary(near, p95, *, missed=0, elsewhere=0.0, per_decision=0.975):
    return {"per_decision_accuracy": per_decision, "per_decision_accuracy_ci95": [0.97, 0.98],
            "accuracy_away_from_transitions": 0.987, "human_reaction_ms_p50": 2.7, "human_reaction_ms_p95": p95,
            "human_reaction_ms_p95_ci95": [4.3, 10.4], "joins": 20, "joins_missed": missed,
            "false_collaborative_per_min_near": near, "false_collaborative_per_min_elsewhere": elsewhere}


def _sets():
    """A new setting that halves the near false contact on every set and keeps the rest: adopted."""
    base = {"varied 3000": (50.0, 9.6), "varied 3100": (100.0, 13.0), "varied 3200": (70.0, 6.1),
            "weaker 3000": (160.0, 19.0), "stronger 3000": (30.0, 11.6)}
    return {k: (_summary(near, p95), _summary(near / 2, p95)) for k, (near, p95) in base.items()}


def test_a_setting_better_on_every_clause_is_adopted():
    v = adoption_verdict(_sets())
    assert v["adopted"] and v["reasons"] == [] and v["near_lower"] == 3
    assert v["near_sum"] == pytest.approx([220.0, 110.0])


def _set(sets, name, **new):
    out = copy.deepcopy(sets)
    out[name][1].update(new)
    return out


@pytest.mark.parametrize(("change", "clause"), [
    # near a push higher on two varied sets: lower on only one of three
    (lambda s: _set(_set(s, "varied 3000", false_collaborative_per_min_near=60.0), "varied 3100",
                    false_collaborative_per_min_near=110.0), "near lower on 1 of 3"),
    # lower on two of three, but the third's rise makes the sum higher
    (lambda s: _set(s, "varied 3200", false_collaborative_per_min_near=200.0), "sum 220.0 -> 275.0"),
    # the contact p95 worse by 1.5 ms on a varied set (1 ms allowed)
    (lambda s: _set(s, "varied 3100", human_reaction_ms_p95=14.5), "varied 3100: p95 13.00 -> 14.50"),
    # the weaker pushes' p95 past 20 ms (its base was 19 ms: the bound is absolute, not relative)
    (lambda s: _set(s, "weaker 3000", human_reaction_ms_p95=20.5), "weaker 3000: p95 20.50 > 20"),
    # one more join missed
    (lambda s: _set(s, "stronger 3000", joins_missed=1), "stronger 3000: joins missed 0 -> 1"),
    # false contact elsewhere over 1 /min
    (lambda s: _set(s, "varied 3000", false_collaborative_per_min_elsewhere=1.5), "varied 3000: elsewhere 1.5"),
    # per decision lower by 0.1 points (0.05 allowed)
    (lambda s: _set(s, "varied 3200", per_decision_accuracy=0.974), "varied 3200: per decision -0.10 points"),
])
def test_failing_any_one_clause_is_not_adopted_and_names_it(change, clause):
    v = adoption_verdict(change(_sets()))
    assert not v["adopted"]
    assert len(v["reasons"]) == 1 and clause in v["reasons"][0]


def test_within_the_tolerances_is_still_adopted():
    s = _set(_sets(), "varied 3100", human_reaction_ms_p95=13.9)       # +0.9 ms
    s = _set(s, "varied 3200", per_decision_accuracy=0.9746)            # -0.04 points
    s = _set(s, "weaker 3000", human_reaction_ms_p95=20.0, false_collaborative_per_min_elsewhere=1.0)
    assert adoption_verdict(s)["adopted"]


def test_the_rule_needs_the_three_varied_sets():
    s = _sets()
    del s["varied 3200"]
    with pytest.raises(ValueError, match="expected 3"):
        adoption_verdict(s)


def test_the_command_prints_the_rows_and_the_verdict(tmp_path, capsys):
    specs = []
    for name, (a, b) in _set(_sets(), "weaker 3000", human_reaction_ms_p95=23.2).items():
        paths = []
        for tag, d in (("base", a), ("new", b)):
            p = tmp_path / f"{tag}_{name.replace(' ', '_')}.json"
            p.write_text(json.dumps(d))
            paths.append(str(p))
        specs.append(f"{name}={paths[0]},{paths[1]}")
    v = main(["rule", *specs])
    out = capsys.readouterr().out
    assert not v["adopted"] and out.splitlines()[-1].startswith("NOT ADOPTED")
    assert "| new varied 3000 | 97.50 [97.0, 98.0] % | 98.7 % | 2.7 / 9.60 [4.3, 10.4] | 0 of 20 | 25.0 / 0.0 |" in out
    assert "near lower on 3 of 3 varied sets, sum 220.0 -> 110.0" in out
    assert summary_row(_summary(1.0, 2.0), "x").count("|") == 7


def test_a_variant_replaces_detector_settings_and_keeps_the_rest(tiny_context, tmp_path, capsys):
    """``variant`` writes the candidate a validation run scores: the detector's settings replaced, each checked by name,
    the network, the start-up model and the other settings as they were; an existing OUT is refused."""
    from phri.errors import PhriInputError
    from phri.models import load_state_model

    out = tmp_path / "variant.pt"
    cc.main(["variant", str(tiny_context["path"]), str(out), "prime_on_gate=false", "release_ms=2"])
    assert json.loads(capsys.readouterr().out) == {"prime_on_gate": False, "release_ms": 2.0}
    base, new = load_state_model(tiny_context["path"]), load_state_model(out)
    assert base.contact_detector_["config"]["prime_on_gate"] is True     # new files: on
    changed = {k for k, v in new.contact_detector_["config"].items() if base.contact_detector_["config"].get(k) != v}
    assert changed == {"prime_on_gate", "release_ms"}
    assert new.contact_detector_["calibration"] == base.contact_detector_["calibration"]
    for a, b in ((base, new), (base.start_up_model_, new.start_up_model_)):
        wa, wb = a.classifier_.network_.state_dict(), b.classifier_.network_.state_dict()
        assert all(np.array_equal(wa[k].numpy(), wb[k].numpy()) for k in wa)
    with pytest.raises(PhriInputError, match="prime_on_gate"):
        cc.detector_variant(tiny_context["path"], tmp_path / "bad.pt", {"prime_on_gate": 1.0})
    with pytest.raises(PhriInputError, match="release_ms"):
        cc.detector_variant(tiny_context["path"], tmp_path / "bad.pt", {"release_ms": 0.0})
    assert not (tmp_path / "bad.pt").exists()
    with pytest.raises(Exception):
        cc.detector_variant(tiny_context["path"], out, {"release_ms": 1.0})   # OUT exists
