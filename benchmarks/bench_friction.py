"""Friction stage (issue 14): mu where the tires show it, on runs with truth.

Runs are built here with the **same demands on every road** (speeds, steer amplitudes,
brake and drive requests do not depend on mu, unlike the mix generator which sizes the
excitation by the run's friction), on four roads (dry asphalt 0.85, gravel 0.6, snow 0.35,
ice 0.25), plus two mu steps (the paper's 0.85 -> 0.35 serpentine and a brake across the
same step).

* **validation** runs: the paper's Table 4 car on the shipped tire; they calibrate the
  input sigmas of the honest estimates and the sigma scale (cross-fitted: the test runs are
  never seen by the calibration);
* **test** runs: two other cars (a heavy SUV and a light compact) with another tire
  (Magic Formula shape, load sensitivity and relaxation changed) and with the shipped one.

Every figure is given for (a) truth inputs (the simulator's forces and slips + white noise
of ``TRUTH_NOISE``) and (b) honest inputs (PhysObs forces, EKF slips, guard flags).

``python -m benchmarks.bench_friction`` writes ``results/friction.json`` and prints the
tables; ``make bench`` runs it through :func:`run`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from benchmarks.friction_inputs import (  # noqa: E402
    estimated_inputs,
    input_error_sigmas,
    truth_inputs,
    with_sigmas,
)
from tireforce.friction.fusion import FrictionFusion  # noqa: E402
from tireforce.metrics import mu_jump_response  # noqa: E402
from tireforce.params import load_vehicle  # noqa: E402
from tireforce.road.classifier import DEFAULT_ROAD_TYPES, nearest_road  # noqa: E402
from tireforce.road.posterior import RoadPosterior  # noqa: E402
from tireforce.simulator import simulate  # noqa: E402
from tireforce.simulator.run import SimulationError  # noqa: E402
from tireforce.simulator.scenarios import Scenario, get_scenario  # noqa: E402
from tireforce.simulator.tire import load_tire  # noqa: E402

ROADS = ("dry_asphalt", "gravel", "snow", "ice")
CONSTANT_MU = 0.85
SKIP = 1.0  # seconds left out at the start of each run (filters warming up) [s]


def manoeuvres(road: str) -> list[Scenario]:
    """Six manoeuvres with demands that do not depend on the road."""
    straight = {"mode": "path", "course": [{"kind": "straight", "length": 500.0}]}
    rd = [{"start": 0.0, "left": road}]
    return [
        Scenario(
            name=f"slalom-{road}", duration=15.0, speed_kmh=70.0, road=rd,
            steering={"mode": "path", "course": [
                {"kind": "straight", "length": 20.0},
                {"kind": "serpentine", "cone_spacing": 35.0, "amplitude": 1.0, "cones": 10},
            ]},
        ),
        Scenario(
            name=f"sine-{road}", duration=14.0, speed_kmh=80.0, road=rd,
            steering={"mode": "open_loop", "inputs": [
                {"kind": "sine", "t0": 2.0, "amplitude": 0.04, "frequency": 0.5, "cycles": 5},
            ]},
        ),
        Scenario(
            name=f"step-{road}", duration=10.0, speed_kmh=70.0, road=rd,
            steering={"mode": "open_loop", "inputs": [
                {"kind": "step", "t0": 2.0, "amplitude": 0.05, "rise_time": 0.15},
            ]},
        ),
        Scenario(
            name=f"brake-{road}", duration=8.0, speed_kmh=90.0, road=rd, steering=straight,
            speed=[{"kind": "hold", "duration": 2.0},
                   {"kind": "brake", "decel": 7.0, "duration": 4.0}, {"kind": "hold"}],
        ),
        Scenario(
            name=f"accel-{road}", duration=8.0, speed_kmh=30.0, road=rd, steering=straight,
            speed=[{"kind": "hold", "duration": 2.0},
                   {"kind": "accel", "accel": 4.0, "duration": 4.0}, {"kind": "hold"}],
        ),
        Scenario(
            name=f"brake-turn-{road}", duration=10.0, speed_kmh=70.0, road=rd,
            steering={"mode": "path", "course": [
                {"kind": "straight", "length": 10.0},
                {"kind": "arc", "radius": 80.0, "angle": 3.0},
            ]},
            speed=[{"kind": "hold", "duration": 3.0},
                   {"kind": "brake", "decel": 5.0, "duration": 3.0}, {"kind": "hold"}],
        ),
    ]  # fmt: skip


def mu_steps() -> list[Scenario]:
    """The 0.85 -> 0.35 step under lateral (the paper's) and longitudinal excitation."""
    brake_jump = Scenario(
        name="brake-mu-jump", duration=8.0, speed_kmh=90.0,
        steering={"mode": "path", "course": [{"kind": "straight", "length": 500.0}]},
        speed=[{"kind": "hold", "duration": 2.0},
               {"kind": "brake", "decel": 5.0, "duration": 4.0}, {"kind": "hold"}],
        road=[{"start": 0.0, "left": "dry_asphalt"}, {"start": 85.0, "left": "snow"}],
    )  # fmt: skip
    return [get_scenario("paper-mu-jump"), brake_jump]


def plants():
    """(role, label, vehicle, tire): validation on Table 4, test on two other cars."""
    table4 = load_vehicle()
    tire0 = load_tire()
    tire1 = replace(
        tire0, name="test tire", p_cx1=1.5, p_ex1=0.0, p_dx2=-0.1, p_cy1=1.3, p_ey1=-0.5,
        p_dy2=-0.1, sigma_kappa=0.25, sigma_alpha=0.5,
    )  # fmt: skip
    suv = table4.replace(
        name="suv", mass=1950.0, yaw_inertia=3300.0, a=1.35, b=1.55, cg_height=0.68,
        track_front=1.62, track_rear=1.62, wheel_radius=0.36,
        cornering_stiffness_front=52000.0, cornering_stiffness_rear=55000.0,
        longitudinal_stiffness=100000.0,
    )  # fmt: skip
    compact = table4.replace(
        name="compact", mass=1150.0, yaw_inertia=1500.0, a=1.0, b=1.5, cg_height=0.5,
        track_front=1.48, track_rear=1.46, wheel_radius=0.30,
        cornering_stiffness_front=30000.0, cornering_stiffness_rear=32000.0,
        longitudinal_stiffness=60000.0,
    )  # fmt: skip
    return [
        ("validation", "table4/shipped tire", table4, tire0),
        ("test", "suv/test tire", suv, tire1),
        ("test", "compact/shipped tire", compact, tire0),
    ]


def _simulate_set(vehicle, tire, seed0: int):
    runs, failed = [], []
    scenarios = [s for r in ROADS for s in manoeuvres(r)] + mu_steps()
    for i, sc in enumerate(scenarios):
        try:
            df = simulate(sc, vehicle=vehicle, tire=tire, seed=seed0 + i).data
        except SimulationError:
            failed.append(sc.name)
            continue
        runs.append((sc.name, df))
    return runs, failed


def _inputs(runs, vehicle, kind, sigmas=None):
    out = []
    for i, (_, df) in enumerate(runs):
        if kind == "truth":
            out.append(truth_inputs(df, seed=1000 + i))
        else:
            out.append(with_sigmas(estimated_inputs(df, vehicle), sigmas or {}))
    return out


def _estimate(runs, inputs, vehicle, sigma_scale=1.0):
    fusion = FrictionFusion(vehicle, sigma_scale=sigma_scale)
    posterior = RoadPosterior()
    res = []
    for (_, df), inp in zip(runs, inputs, strict=True):
        out = fusion.run(inp)
        road = posterior.run(df["t"], out["mu"], out["mu_sigma"])
        res.append((out, road))
    return res


def _sigma_scale(runs, results) -> float:
    """The sigma factor fitted on validation samples: the 1-sigma band covers 68 % of them
    and the 2-sigma band at least 92 % (errors have heavier tails than a Gaussian, so the
    larger of the two factors)."""
    z = []
    for (_, df), (out, _) in zip(runs, results, strict=True):
        m = (df["t"] >= SKIP).to_numpy()
        z.append((np.abs(out["mu"] - df["mu"]) / out["mu_sigma"]).to_numpy()[m])
    z = np.concatenate(z)
    return float(max(np.quantile(z, 0.68), np.quantile(z, 0.92) / 2.0))


def _scores(runs, results) -> dict:
    names = np.array([n for n, _ in DEFAULT_ROAD_TYPES])
    protos = [m for _, m in DEFAULT_ROAD_TYPES]
    e_all, e_const, e_obs, cover1, cover2, road_ok, obs_share = [], [], [], [], [], [], []
    e_wheel_obs, e_axle = [], []
    jumps = []
    for (name, df), (out, road) in zip(runs, results, strict=True):
        m = (df["t"] >= SKIP).to_numpy()
        mu = df["mu"].to_numpy()
        err = np.abs(out["mu"].to_numpy() - mu)
        sig = out["mu_sigma"].to_numpy()
        obs = out["mu_observable"].to_numpy() & m
        e_all.append(err[m])
        e_const.append(np.abs(CONSTANT_MU - mu)[m])
        e_obs.append(err[obs])
        cover1.append((err <= sig)[m])
        cover2.append((err <= 2 * sig)[m])
        obs_share.append(obs[m].mean())
        truth_road = names[nearest_road(mu, protos)]
        road_ok.append((road["road_type"].to_numpy() == truth_road)[obs])
        for w in ("fl", "fr", "rl", "rr"):
            ow = out[f"mu_observable_{w}"].to_numpy() & m
            e_wheel_obs.append(np.abs(out[f"mu_{w}"] - df[f"true_mu_{w}"]).to_numpy()[ow])
        for a, (l, r) in (("front", ("fl", "fr")), ("rear", ("rl", "rr"))):
            ta = 0.5 * (df[f"true_mu_{l}"] + df[f"true_mu_{r}"])
            e_axle.append(np.abs(out[f"mu_{a}"] - ta).to_numpy()[m])
        if "jump" in name:
            resp = mu_jump_response(df["t"], mu, out["mu"], tolerance=0.1)
            t = df["t"].to_numpy()
            after = t >= resp["jump_time"]
            near = after & (np.abs(out["mu"].to_numpy() - resp["mu_after"]) <= 0.1)
            first = float(t[np.argmax(near)] - resp["jump_time"]) if near.any() else None
            jumps.append(
                {
                    "run": name,
                    "first_within_0.1_s": first,
                    "settled_within_0.1_s": resp["settling_time"],
                    "mae": float(err[m].mean()),
                }
            )
    cat = np.concatenate
    e_obs_all = cat(e_obs)
    mae_all, mae_const = float(cat(e_all).mean()), float(cat(e_const).mean())
    return {
        "runs": len(runs),
        "mae_observable": float(e_obs_all.mean()) if e_obs_all.size else None,
        "observable_share": float(np.mean(obs_share)),
        "observable_share_pooled": float(cat([o for o in e_obs]).size / cat(e_all).size),
        "mae_all": mae_all,
        "mae_constant_0.85": mae_const,
        "improvement_vs_constant": mae_const / mae_all,
        "coverage_1sigma": float(cat(cover1).mean()),
        "coverage_2sigma": float(cat(cover2).mean()),
        "road_right_observable": float(cat(road_ok).mean()) if cat(road_ok).size else None,
        "mae_wheel_observable": float(cat(e_wheel_obs).mean()) if cat(e_wheel_obs).size else None,
        "mae_axle_all": float(cat(e_axle).mean()),
        "jumps": jumps,
    }


def measure() -> dict:
    """Simulate, calibrate on validation, score the test runs once per table."""
    t0 = time.perf_counter()
    sets = {}
    for role, label, veh, tire in plants():
        runs, failed = _simulate_set(veh, tire, seed0=100 if role == "validation" else 500)
        sets[label] = (role, veh, runs, failed)
    report = {"plants": {}, "calibration": {}, "tables": {}}
    (val_label,) = [k for k, v in sets.items() if v[0] == "validation"]
    _, vveh, vruns, vfailed = sets[val_label]
    # honest input sigmas: the honest inputs' RMS error on validation runs
    noiseless = [truth_inputs(df, noise={k: 0.0 for k in ("fx", "fz", "fy", "kappa", "alpha")})
                 for _, df in vruns]  # fmt: skip
    vest_raw = _inputs(vruns, vveh, "estimated")
    sigmas = input_error_sigmas(vest_raw, noiseless)
    report["calibration"]["honest_input_sigmas"] = sigmas
    for kind in ("truth", "estimated"):
        vin = _inputs(vruns, vveh, kind, sigmas)
        scale = _sigma_scale(vruns, _estimate(vruns, vin, vveh))
        report["calibration"][f"sigma_scale_{kind}"] = scale
        tables = {}
        for label, (role, veh, runs, _failed) in sets.items():
            inp = _inputs(runs, veh, kind, sigmas)
            tables[f"{role}: {label}"] = _scores(runs, _estimate(runs, inp, veh, scale))
        report["tables"][kind] = tables
    for label, (role, _veh, runs, failed) in sets.items():
        report["plants"][label] = {"role": role, "runs": len(runs), "failed": failed}
    report["seconds"] = time.perf_counter() - t0
    return report


def _print(report: dict) -> None:
    print(f"calibration (validation runs only): {json.dumps(report['calibration'])}")
    for kind, tables in report["tables"].items():
        print(f"\n== inputs: {kind}")
        print(
            "set | runs | MAE obs | obs share | MAE all | const 0.85 | x better | 1s cov | 2s cov | road ok obs"
        )
        for label, s in tables.items():
            mo = s["mae_observable"]
            ro = s["road_right_observable"]
            print(
                f"{label} | {s['runs']} | {mo if mo is None else round(mo, 3)} | "
                f"{s['observable_share']:.2f} | {s['mae_all']:.3f} | {s['mae_constant_0.85']:.3f} | "
                f"{s['improvement_vs_constant']:.2f} | {s['coverage_1sigma']:.2f} | "
                f"{s['coverage_2sigma']:.2f} | {ro if ro is None else round(ro, 3)}"
            )
            for j in s["jumps"]:
                print(f"    {j}")


def run() -> list[dict]:
    """Rows for ``make bench`` (and ``results/friction.json``)."""
    report = measure()
    out = Path("results")
    out.mkdir(exist_ok=True)
    (out / "friction.json").write_text(json.dumps(report, indent=2) + "\n")
    rows = []
    for kind, tables in report["tables"].items():
        for label, s in tables.items():
            if s["mae_observable"] is not None:
                rows.append(
                    {
                        "name": f"{kind} {label} mu MAE observable",
                        "value": s["mae_observable"],
                        "unit": "-",
                    }
                )
            rows.append({"name": f"{kind} {label} mu MAE all", "value": s["mae_all"], "unit": "-"})
    return rows


if __name__ == "__main__":
    rep = measure()
    Path("results").mkdir(exist_ok=True)
    Path("results/friction.json").write_text(json.dumps(rep, indent=2) + "\n")
    _print(rep)
    sys.exit(0)
