"""``python -m tireforce.report.crossplant --quick`` (the smoke test of ``make reproduce``) runs
end to end and writes a results file with every decision and every split's tables, although its
two validation runs may leave a channel without any excited run."""

from __future__ import annotations

import json

from tireforce.report.crossplant import DECISIONS, main


def test_quick_reproduce_writes_every_decision_and_split(tmp_path):
    out = tmp_path / "cross-plant.json"
    assert main(["--quick", "--workers", "1", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["quick"] is True
    assert set(doc["decisions"]) == set(DECISIONS)
    assert {"validation", "test:commonroad-mb"} <= set(doc["tables"])
    for split in doc["tables"].values():
        assert set(split) >= {"tireforce", "floor", "beats_floor"}
