"""The IMU's lever arm (issues 12, 13): what identifying it gives, on validation runs only.

``python -m benchmarks.lever_arm`` writes ``results/lever_arm.json``:

* ``identification``: per run, the true mounting (the plant's ``mounting.offset``) and the
  offsets :mod:`tireforce.observers.lever_arm` identifies at the end of the run, y as the
  estimator does (``imu_lever_arm="identified"``) and x when it is identified too (prior
  sigma 0.4 m, ``x_if_identified``), with the sideslip observer's u and v and with the
  simulator's true u and v (``*_true_uv``: what the references' errors cost). Runs: three
  30 s manoeuvres of a ``sedan-foreign-mf`` validation plant with its IMU at (-0.40, 0.12) m,
  and the validation runs of ``sedan-foreign-mf``, ``randomised`` and ``sedan-brush``.
* ``accelerometer``: on the three manoeuvres, the RMS of the accelerometer axes the force
  observers read against the same plant's sensor at the CG (same seed: the same noise) for
  ``none``, ``file`` (the true position in the vehicle file) and ``identified``.
* ``forces``: Fx and Fy NRMS [%] per validation run of those families with a model trained as
  the cross-plant protocol trains (``sedan-mf`` training runs, seed 0), for ``none``,
  ``identified`` and ``file`` given each run's true position (an oracle: what compensating
  the lever arm could give at best).
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

FAMILIES = ("sedan-foreign-mf", "randomised", "sedan-brush")
SCENARIOS = ("paper-sim", "paper-real-serpentine", "sine-sweep")
OFFSET = (-0.40, 0.12, 0.0)
SEED = 0
OUT = Path("results/lever_arm.json")


def _front(veh, tm, df, mode):
    from tireforce.assembly import front_stages, run_recording
    from tireforce.config import EstimatorConfig
    from tireforce.contract import ESTIMATOR_INPUTS

    inp = df[[c for c in df.columns if c in ESTIMATOR_INPUTS]]
    return run_recording(front_stages(veh, EstimatorConfig(imu_lever_arm=mode), tm), inp)


def _identify(veh, S, ss, sigma_x):
    from tireforce.observers import lever_arm as la

    st = la.LeverArmStage(veh, "identified").st
    prm = la.parameter_array(veh, "identified", prior_sigma_x=sigma_x)
    la.initialise(st, prm)
    out = np.empty((len(ss), la.N_FIELDS))
    la.lever_arm_run_kernel(S["z"].copy(), S["ok"], S["t"], S["flags"], ss, prm, st, out)
    return {"x": round(float(out[-1, 0]), 3), "x_sigma": round(float(out[-1, 2]), 3),
            "y": round(float(out[-1, 1]), 3), "y_sigma": round(float(out[-1, 3]), 3)}  # fmt: skip


def _id_record(name, offset, veh, tm, df):
    S = _front(veh, tm, df, "none")  # z as the guard passes it
    ss = np.ascontiguousarray(S["sideslip"])
    true_uv = ss.copy()
    true_uv[:, 0], true_uv[:, 1] = df["true_u"].to_numpy(), df["true_v"].to_numpy()
    return {
        "run": name,
        "true": [round(float(v), 3) for v in offset],
        "y_only": _identify(veh, S, ss, 0.0),
        "x_if_identified": _identify(veh, S, ss, 0.4),
        "x_if_identified_true_uv": _identify(veh, S, true_uv, 0.4),
    }


def main() -> int:
    from tireforce.evaluation import evaluate
    from tireforce.observers.sideslip import identify
    from tireforce.params import load_vehicle
    from tireforce.pipeline import OnlineEstimator
    from tireforce.report.crossplant import RUNS, TRAIN_FAMILY, _config, _datasets
    from tireforce.sensors.guard import AX, AY
    from tireforce.simulator import get_scenario, simulate
    from tireforce.simulator.mounting import Mounting
    from tireforce.simulator.plants import plant_mix

    veh = load_vehicle()
    train = [df for _, df in _datasets(TRAIN_FAMILY, "train", RUNS["train"], SEED)]
    tm = identify(train, veh)
    doc: dict = {"identification": [], "accelerometer": [], "forces": {}}
    base = plant_mix("sedan-foreign-mf", "validation", 1, seed=SEED)[0].plant
    for sc in SCENARIOS:
        df = simulate(get_scenario(sc), plant=replace(base, mounting=Mounting(offset=OFFSET)),
                      seed=5).data  # fmt: skip
        at_cg = simulate(get_scenario(sc), plant=replace(base, mounting=Mounting()), seed=5).data
        doc["identification"].append(_id_record(sc, OFFSET, veh, tm, df))
        rec = {"run": sc}
        for mode, v in (("none", veh), ("file", veh.replace(imu_x=OFFSET[0], imu_y=OFFSET[1])),
                        ("identified", veh)):  # fmt: skip
            z = _front(v, tm, df, mode)["z"]
            err = np.sqrt(np.mean((z[:, [AX, AY]] - at_cg[["ax", "ay"]].to_numpy()) ** 2, axis=0))
            rec[mode] = {"ax_rms": round(float(err[0]), 4), "ay_rms": round(float(err[1]), 4)}
        doc["accelerometer"].append(rec)
        print(sc, doc["identification"][-1], rec, flush=True)
    models = {m: OnlineEstimator(veh, _config({"imu_lever_arm": m}, SEED)).fit(train)
              for m in ("none", "identified")}  # fmt: skip
    for fam in FAMILIES:
        rows = []
        for r in plant_mix(fam, "validation", RUNS["validation"], seed=SEED):
            df = r.simulate().data
            off = r.plant.mounting.offset
            doc["identification"].append(_id_record(r.name, off, veh, tm, df))
            oracle = OnlineEstimator(
                veh.replace(imu_x=off[0], imu_y=off[1]), _config({"imu_lever_arm": "file"}, SEED)
            ).fit(train)
            res = evaluate({**models, "file (true position)": oracle}, [(r.name, df)])
            rows.append({
                "run": r.name,
                "true": [round(float(v), 3) for v in off],
                **{m: {d: {c: round(float(v), 3) for c, v in
                           res.tables[m][r.name][d].loc["NRMS (%)"].items()}
                       for d in ("fx", "fy")} for m in res.tables},
            })  # fmt: skip
            print(rows[-1], flush=True)
        doc["forces"][fam] = rows
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
