"""Fx without hub torques: the wheel-spin observer's torque-free splits against the truth.

Most production cars report no hub torques, so the torque-free Fx path is the one most users
get. Every run is simulated with its ``torque_*`` columns dropped before the observer sees it;
Fx NRMS per wheel (S40, per run, then the mean over the runs of a group) of the standalone
force observer (:class:`tireforce.observers.ForceObserver`) for each torque-free split of
:mod:`tireforce.observers.wheel_spin`, beside the same observer with the torques and the physics
floor without them. ``with-torque`` is the default observer with the torques (the friction
brakes the hub torques lack from the body balance, the rolling resistance identified),
``with-hub-torque-only`` the same without those two. ``ratio`` is the torque-free default's
mean NRMS over the with-torque one (issue 15's recovery goal: 1.5x).
``torque-share-plain-filter`` is the default with the body force filter's plain covariance
matching (no significance margin: ``TORQUE_FREE_NOISE_MARGIN`` 0 in
:mod:`tireforce.observers.wheel_spin`). Designs are chosen on the validation groups; the test
groups and the CommonRoad foreign plant are reported only.

    python -m benchmarks.torque_free_fx --out results/torque_free_fx.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from benchmarks.run import _git

#: (family, split, runs) of tireforce's plant mixes.
GROUPS = (
    ("sedan-mf", "validation", 6),
    ("randomised", "validation", 6),
    ("sedan-mf", "test", 4),
    ("sedan-foreign-mf", "test", 4),
    ("sedan-brush", "test", 4),
)
#: The designs: WheelSpinObserver keywords of the torque-free split.
DESIGNS = {
    "load-slip": {"torque_free_split": "load-slip"},
    "load-only": {"torque_free_split": "load-slip", "split_slip_ratio": 0.0},
    "torque-share-prior": {"torque_free_split": "torque-share", "share_prior": 1e9},
    "torque-share-plain-filter": {
        "torque_free_split": "torque-share",
        "torque_free_noise_margin": 0.0,
    },
    "torque-share": {"torque_free_split": "torque-share"},
}


def _runs(seed):
    from tireforce.simulator import foreign as fo
    from tireforce.simulator.plants import plant_mix

    for fam, split, n in GROUPS:
        for r in plant_mix(fam, split, n, seed=seed):
            yield f"{fam}/{split}", r.name, r.simulate().data, r.plant.vehicle_file
    veh = fo.vehicle_file()
    for run in fo.FOREIGN_RUNS:
        yield "commonroad/test", run.name, fo.simulate_foreign(run), veh


def _fx(df, vehicle, kw, torque):
    from tireforce.contract import ESTIMATOR_INPUTS, WHEELS
    from tireforce.observers import ForceObserver
    from tireforce.observers.wheel_spin import WheelSpinObserver

    skip = () if torque else tuple(f"torque_{w}" for w in WHEELS)
    obs = ForceObserver(vehicle)
    obs.reset()
    obs.longitudinal_ = WheelSpinObserver(vehicle, **kw)
    obs.longitudinal_.reset()
    cols = {c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df and c not in skip}
    return obs.run_arrays(cols)["fx"], obs.longitudinal_.front_shares


def run(out="results/torque_free_fx.json", seed=0):
    from tireforce.baselines.floor import PhysicsFloor
    from tireforce.contract import WHEELS
    from tireforce.metrics import nrms

    t0 = time.time()
    torques = [f"torque_{w}" for w in WHEELS]
    per_run = {}
    for group, name, df, veh in _runs(seed):
        truth = df[[f"fx_{w}" for w in WHEELS]].to_numpy()

        def score(est, truth=truth):
            return [round(nrms(truth[:, i], est[:, i]), 3) for i in range(4)]

        row = {
            "with-torque": score(_fx(df, veh, {}, True)[0]),
            "with-hub-torque-only": score(
                _fx(df, veh, {"brake_deficit": False, "crr_prior": 1e9}, True)[0]
            ),
        }
        floor = PhysicsFloor(veh).predict(df.drop(columns=torques))
        row["floor"] = score(floor[[f"fx_{w}" for w in WHEELS]].to_numpy())
        for design, kw in DESIGNS.items():
            est, shares = _fx(df, veh, kw, False)
            row[design] = score(est)
        row["learned_front_shares"] = [round(float(x), 3) for x in shares]
        per_run.setdefault(group, {})[name] = row
    summary = {}
    for group, rows in per_run.items():
        summary[group] = {}
        for m in ("with-torque", "with-hub-torque-only", "floor", *DESIGNS):
            a = np.array([r[m] for r in rows.values()])
            summary[group][m] = {
                "mean_per_wheel": a.mean(0).round(2).tolist(),
                "mean": round(float(a.mean()), 2),
                "worst": round(float(a.max()), 2),
            }
        summary[group]["ratio"] = round(
            summary[group]["torque-share"]["mean"] / summary[group]["with-torque"]["mean"], 2
        )
        print(f"== {group} ({len(rows)} runs): Fx NRMS % without hub torques; "
              f"torque-free / with-torque {summary[group]['ratio']}")  # fmt: skip
        for m, v in summary[group].items():
            if m == "ratio":
                continue
            print(f"  {m:20s} mean {v['mean']:7.2f}  worst {v['worst']:7.2f}  "
                  f"per wheel {v['mean_per_wheel']}")  # fmt: skip
    with open(out, "w") as f:
        json.dump({"command": "python -m benchmarks.torque_free_fx", "git": _git(),
                   "seed": seed, "summary": summary, "runs": per_run}, f, indent=1)  # fmt: skip
    print(f"wrote {out} ({time.time() - t0:.0f} s)")
    return summary


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/torque_free_fx.json")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    run(a.out, a.seed)


if __name__ == "__main__":
    main()
