"""Regression guard for transfer: train on one plant family, test on another (issue 11).

Four short `sedan-mf` training runs, three `sedan-foreign-mf` test runs (other tires, loading,
production sensors, IMU off the CG), with the configuration the committed cross-plant results
report (``config_changes`` of results/cross-plant.json: the choices made on validation runs).
tireforce must stay below the physics floor's mean per-run NRMS in every channel where it was
below it when this test was written (:data:`BEATS_FLOOR`, measured on the code of that commit,
see docs/evaluation.md); a change that breaks transfer fails here. When tireforce starts to beat
the floor in more channels, add them.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from tireforce.evaluation import build_baselines, evaluate
from tireforce.params import load_vehicle
from tireforce.pipeline import OnlineEstimator
from tireforce.report.crossplant import _config, _per_run_nrms
from tireforce.simulator import simulate
from tireforce.simulator.plants import plant_mix

#: Channels where tireforce beats the floor on this case (mean per-run NRMS, tireforce / floor),
#: measured with the reported configuration of results/cross-plant.json (observers alone, no
#: residual; Fy split by the identified load exponents; the wheel-spin brake deficit):
#: Fx 7.61/8.63, 9.91/17.69, 5.84/9.82, 4.33/10.22 %; Fyfl 8.58/11.15, Fyfr 9.53/11.15, Fyrr
#: 10.25/10.42 %; Fzfl 9.53/9.72, Fzrl 7.17/7.53, Fzrr 7.47/8.26 %. Lost on this short case:
#: Fyrl 8.37/7.29 and Fzfr 9.90/9.67 % (they won with the per-road residual the protocol chose
#: before; without it they already lost on the session's starting commit, 7.91/7.29 and
#: 9.90/9.67 %). The full protocol beats the floor in both (results/cross-plant.json).
BEATS_FLOOR = (
    "Fxfl", "Fxfr", "Fxrl", "Fxrr", "Fyfl", "Fyfr", "Fyrr", "Fzfl", "Fzrl", "Fzrr",
)  # fmt: skip
RESULTS = Path(__file__).resolve().parents[2] / "results" / "cross-plant.json"
SEED = 11


def _runs(family, split, n):
    out = []
    for r in plant_mix(family, split, n, seed=SEED):
        sc = dataclasses.replace(r.scenario, duration=min(r.scenario.duration, 12.0))
        out.append((r.name, simulate(sc, plant=r.plant, seed=r.seed).data))
    return out


@pytest.fixture(scope="module")
def scores():
    veh = load_vehicle()
    train = [df for _, df in _runs("sedan-mf", "train", 4)]
    test = _runs("sedan-foreign-mf", "test", 3)
    changes = json.loads(RESULTS.read_text())["config_changes"]
    model = OnlineEstimator(veh, _config(changes, 0)).fit(train)
    res = evaluate({"tireforce": model, **build_baselines(["floor"], vehicle=veh)}, test)
    out = {}
    for m in res.methods:
        per_channel: dict[str, list[float]] = {}
        for name, _ in test:
            for _d, tab in res.tables[m][name].items():
                for c in tab.columns:
                    v = _per_run_nrms(tab.loc["NRMS (%)", c], tab.loc["RMSE (N)", c])
                    if v is not None:
                        per_channel.setdefault(c, []).append(v)
        out[m] = {c: float(np.mean(v)) for c, v in per_channel.items()}
    return out


def test_floor_scores_are_sane(scores):
    assert set(scores["floor"]) >= {"Fyfl", "Fzfl", "Fzrr"}
    assert all(np.isfinite(v) and v > 0 for v in scores["floor"].values())


@pytest.mark.parametrize("channel", BEATS_FLOOR)
def test_tireforce_still_beats_the_floor_across_plants(scores, channel):
    assert scores["tireforce"][channel] < scores["floor"][channel], (
        f"{channel}: tireforce {scores['tireforce'][channel]:.2f} % vs floor "
        f"{scores['floor'][channel]:.2f} % (per-run NRMS)"
    )
