"""The issue-12 measurements: CAN quantisation (results/quantisation.json) and training on the
target plant's own data (results/own-plant.json); the helpers, a smoke run, the committed files."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from tireforce.contract import WHEELS
from tireforce.report import own_plant, quantisation
from tireforce.report.crossplant import CHANNELS
from tireforce.report.results_tables import BLOCK, RESULTS, ROOT, render, stale_blocks

GOAL_LEVEL = {"wheel_kmh": 0.03, "accel": 0.035, "yaw_rate_deg": 0.1, "steer_deg": 0.1}


def test_column_steps_are_the_goals_units():
    steps = quantisation.column_steps(GOAL_LEVEL, wheel_radius=0.353)
    # 0.03 km/h of rolling speed at 0.353 m: 0.03 / 3.6 / 0.353 rad/s
    assert steps["omega_fl"] == pytest.approx(0.0236072, rel=1e-5)
    assert steps["yaw_rate"] == pytest.approx(0.00174533, rel=1e-5)  # 0.1 deg/s
    assert steps["delta_fr"] == pytest.approx(0.00174533, rel=1e-5)  # 0.1 deg
    assert steps["ax"] == steps["ay"] == 0.035
    assert set(steps) == {c for cols in quantisation.GROUPS.values() for c in cols}


def _frame(n=400, seed=3):
    rng = np.random.default_rng(seed)
    cols = ["t", "ax", "ay", "yaw_rate", "delta_fl", "delta_fr", "u"]
    cols += [f"omega_{w}" for w in WHEELS] + [f"torque_{w}" for w in WHEELS]
    cols += [f"fx_{w}" for w in WHEELS]
    df = pd.DataFrame(rng.normal(size=(n, len(cols))), columns=cols)
    df["t"] = np.arange(n) * 0.01
    df.loc[5, "ay"] = np.nan
    return df


def test_quantise_rounds_the_sensor_columns_only():
    df = _frame()
    steps = quantisation.column_steps(GOAL_LEVEL, wheel_radius=0.353)
    q = quantisation.quantise(df, steps)
    for c, lsb in steps.items():
        x, y = df[c].to_numpy(), q[c].to_numpy()
        ok = np.isfinite(x)
        assert np.all(np.abs(y[ok] - x[ok]) <= 0.5 * lsb + 1e-12), c
        k = y[ok] / lsb
        assert np.allclose(k, np.round(k), atol=1e-9), c
        assert np.array_equal(np.isnan(x), np.isnan(y)), c
    untouched = [c for c in df.columns if c not in steps]
    assert "u" in untouched and "torque_fl" in untouched and "fx_fl" in untouched
    pd.testing.assert_frame_equal(q[untouched], df[untouched])
    assert not df.equals(q)
    with pytest.raises(ValueError, match="torque_fl"):
        quantisation.quantise(df, {"torque_fl": 1.0})


def test_moved_pct_is_rms_over_the_static_load():
    fz0 = np.array([4000.0, 4000.0, 2000.0, 2000.0])
    cols = [f"f{c[1]}_{c[2:]}" for c in CHANNELS]
    clean = pd.DataFrame(np.zeros((100, 12)), columns=cols)
    moved = clean.copy()
    moved["fx_fl"] = 40.0  # 1 % of 4000 N throughout
    moved["fy_rr"] = np.where(np.arange(100) % 2, 10.0, -10.0)  # RMS 10 N = 0.5 % of 2000 N
    moved.loc[3, "fz_fr"] = np.nan  # left out of the RMS
    out = quantisation.moved_pct(moved, clean, fz0)
    assert out["Fxfl"] == pytest.approx(1.0)
    assert out["Fyrr"] == pytest.approx(0.5)
    assert out["Fzfr"] == 0.0 and out["Fyfl"] == 0.0
    assert quantisation.nonfinite_rows(moved) == 1


def test_smoke_one_run_and_the_floors_attribution():
    """One short training run, one test run: the floor's Fz reads a_x and a_y only and its Fy
    a_y and the yaw rate (Eq. 16 and the planar equations), so a group it does not read moves
    nothing, and the coarser wheel-speed step never moves its Fx less."""
    out = quantisation.job(0, {"train": 1, "test": 1}, ("sedan-brush",))
    (rec,) = out["sedan-brush"]
    floor = rec["floor"]
    for g in ("wheel speeds", "yaw rate", "steering"):
        assert max(floor["alone"][g][f"Fz{w}"] for w in WHEELS) == 0.0, g
    for g in ("wheel speeds", "steering"):
        assert max(floor["alone"][g][f"Fy{w}"] for w in WHEELS) == 0.0, g
    assert max(floor["alone"]["wheel speeds"][f"Fx{w}"] for w in WHEELS) > 0.0
    assert set(rec["tireforce"]["levels"]) == set(quantisation.LEVELS)
    table = quantisation.summarise(out["sedan-brush"])
    worst = table["tireforce"]["worst_pct"]
    assert worst == max(max(v.values()) for v in rec["tireforce"]["levels"].values())
    assert table["tireforce"]["goal_met"] == (worst < quantisation.GOAL_PCT)


def _doc(name):
    return json.loads((RESULTS / name).read_text())


def test_quantisation_file_is_consistent():
    doc = _doc("quantisation.json")
    assert doc["git"]["commit"] and doc["created_utc"] and doc["seeds"] and not doc["quick"]
    assert set(doc["tables"]) == {*doc["test_families"], quantisation.FOREIGN_SPLIT}
    for split, recs in doc["records"].items():
        tab = doc["tables"][split]["tireforce"]
        assert tab["worst"] == {
            c: max(max(r["tireforce"]["levels"][lv][c] for lv in doc["levels"]) for r in recs)
            for c in CHANNELS
        }
        assert tab["goal_met"] == (max(tab["worst"].values()) < doc["goal_pct"])
    assert doc["goal_met"] == all(t["tireforce"]["goal_met"] for t in doc["tables"].values())
    assert doc["worst"]["pct"] == max(t["tireforce"]["worst_pct"] for t in doc["tables"].values())


def test_own_plant_file_is_consistent():
    doc = _doc("own-plant.json")
    assert doc["git"]["commit"] and doc["created_utc"] and doc["seeds"] and not doc["quick"]
    assert doc["config_changes"] == {} and set(doc["variants"]) == set(own_plant.VARIANTS)
    for fam, per_method in doc["goals"].items():
        tab = doc["tables"][f"test:{fam}"]
        fl = tab["floor"]["nrms"]
        for m, g in per_method.items():
            tf = tab[m]["nrms"]
            below = [c for c in CHANNELS if tf[c]["mean"] < fl[c]["mean"]]
            assert g["beats_floor_every_channel"] == (len(below) == 12)
            bounded = [c for c in CHANNELS if c[:2] in ("Fx", "Fz")]
            ok = all(tf[c]["mean"] <= own_plant.GOAL_NRMS_PCT for c in bounded)
            assert g["met"] == (len(below) == 12 and ok)
            assert tab[m]["runs"] == len(doc["seeds"]) * doc["runs_per_seed"]["test"]


def test_own_plant_scores_like_the_cross_plant_file():
    """Same runs, seeds and scoring rules: the floor's per-run NRMS equals cross-plant's."""
    doc, cross = _doc("own-plant.json"), _doc("cross-plant.json")
    if (
        doc["seeds"] != cross["seeds"]
        or doc["runs_per_seed"]["test"] != cross["runs_per_seed"]["test"]
    ):
        pytest.skip("the two files were written with different seeds or runs")
    for fam in doc["goals"]:
        a = doc["tables"][f"test:{fam}"]["floor"]["nrms"]
        b = cross["tables"][f"test:{fam}"]["floor"]["nrms"]
        for c in CHANNELS:
            assert a[c]["mean"] == pytest.approx(b[c]["mean"], rel=1e-9), (fam, c)


VIEWS = {
    ("quantisation.json", "quantisation"),
    ("quantisation.json", "quantisation:alone"),
    ("quantisation.json", "quantisation:runs"),
    ("own-plant.json", "owngoal"),
}


def test_evaluation_doc_carries_the_issue12_tables():
    text = (ROOT / "docs/evaluation.md").read_text()
    blocks = {(m.group(1), m.group(2)) for m in BLOCK.finditer(text)}
    assert VIEWS <= blocks
    assert any(f == "own-plant.json" and v.startswith("nrms:") for f, v in blocks)
    assert stale_blocks(ROOT / "docs/evaluation.md") == []


def test_a_changed_quantisation_file_is_caught(tmp_path):
    for name in ("quantisation.json", "own-plant.json", "cross-plant.json", "bench.json"):
        (tmp_path / name).write_text((RESULTS / name).read_text())
    doc = _doc("quantisation.json")
    split = next(iter(doc["tables"]))
    doc["tables"][split]["tireforce"]["worst"]["Fyfl"] += 0.5
    (tmp_path / "quantisation.json").write_text(json.dumps(doc))
    stale = stale_blocks(ROOT / "docs/evaluation.md", results_dir=tmp_path)
    assert any("quantisation.json quantisation" in s for s in stale)
    with pytest.raises(KeyError, match="quantisation view"):
        render("quantisation.json", "quantisation:nope")


def _table(values, floor=5.0):
    def summ(v):
        return {
            "nrms": {c: {"mean": v[c], "sd": 0.0, "n": 1} for c in CHANNELS},
            "pooled_nrms": dict(v),
        }

    tab = {"tireforce": summ(values), "floor": summ({c: floor for c in CHANNELS})}
    tab["beats_floor"] = {"tireforce": {c: values[c] < floor for c in CHANNELS}}
    return tab


def test_own_plant_goal_verdict():
    values = {c: (0.9 if c[:2] in ("Fx", "Fz") else 3.0) for c in CHANNELS}
    recs = [{"run": "a", "nrms": dict(values)}]
    assert own_plant.goal(_table(values), recs, "tireforce")["met"]
    over = {**values, "Fzrl": 1.1}
    g = own_plant.goal(_table(over), [{"run": "a", "nrms": over}], "tireforce")
    assert not g["met"] and not g["fx_fz_within_bound"]["Fzrl"] and g["beats_floor_every_channel"]
    above = {**values, "Fyfr": 6.0}
    g = own_plant.goal(_table(above), [{"run": "a", "nrms": above}], "tireforce")
    assert not g["met"] and g["channels_not_beating_floor"] == ["Fyfr"]
    assert g["worst_run"]["Fyfr"] == {"run": "a", "nrms": 6.0}
