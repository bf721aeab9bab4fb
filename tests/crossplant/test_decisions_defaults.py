"""Every design choice the cross-plant protocol re-decides has exactly one candidate equal to
the default configuration: the protocol reports which candidate the default is, and a default
that matches none (a module default left out of ``OBSERVER_DEFAULTS``) stops ``make reproduce``
after the validation runs."""

from __future__ import annotations

import pytest

from tireforce.report.crossplant import DECISIONS, _config


@pytest.mark.parametrize("name", sorted(DECISIONS))
def test_one_candidate_is_the_default(name):
    default = _config({}, 0)
    matches = [c for c, ch in DECISIONS[name]["candidates"].items() if _config(ch, 0) == default]
    assert len(matches) == 1, (name, matches)


def test_a_candidate_must_beat_the_default_by_the_margin():
    from tireforce.report.crossplant import DECISION_MARGIN, choose

    assert DECISION_MARGIN == pytest.approx(0.02)
    # the residual decision of the c83547d run: 0.7 % better is not enough
    scores = {"off": 4.164, "per-road": 4.853, "single": 4.135}
    assert choose(scores, "off") == "off"
    # 5 % better is
    assert choose({"off": 4.164, "single": 3.95}, "off") == "single"
    # higher is better: 0.90 against 0.85 (5.9 %) wins, 0.86 (1.2 %) does not
    assert choose({"a": 0.85, "b": 0.90}, "a", lower_is_better=False) == "b"
    assert choose({"a": 0.85, "b": 0.86}, "a", lower_is_better=False) == "a"
    # a default that did not score (NaN) loses to any finite candidate
    assert choose({"a": float("nan"), "b": 5.0}, "a") == "b"
    assert choose({"a": 5.0, "b": float("nan")}, "a") == "a"


def test_a_candidate_may_not_buy_its_criterion_with_the_forces():
    from tireforce.report.crossplant import choose

    # the friction_source decision of 2026-12-20 (mu MAE, seeds 0-2): the gate is 23 %
    # better on its criterion; with the forces' validation mean NRMS 6 % worse it is not
    # admissible, 1 % worse it is
    scores = {"fusion": 0.190, "gate": 0.146}
    assert choose(scores, "fusion") == "gate"
    assert choose(scores, "fusion", headline={"fusion": 3.43, "gate": 3.65}) == "fusion"
    assert choose(scores, "fusion", headline={"fusion": 3.43, "gate": 3.46}) == "gate"
    # a candidate whose forces did not score is not admissible either
    assert choose(scores, "fusion", headline={"fusion": 3.43, "gate": float("nan")}) == "fusion"
