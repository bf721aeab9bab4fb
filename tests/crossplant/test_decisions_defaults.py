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
