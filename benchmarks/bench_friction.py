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

**Pipeline calibration** (:func:`pipeline_calibration`, ``"pipeline_calibration"`` in the
file): the constants of :mod:`tireforce.friction.fusion_stage` are chosen on the inputs the
estimator itself feeds the fusion (the physics mode's guard, conditioning, sideslip and
kinematics, the force observers without friction feedback) on the cross-plant validation
runs (``sedan-mf``, validation split, seeds 0-2; never a test split):

* the input sigmas: RMS error of those inputs against the simulator's truth (above 3 m/s);
* the sigma scale: the least on a grid whose 1-sigma band covers >= 68 % and 2-sigma band
  >= 90 % of the validation samples (the issue's lower bounds);
* the prior time constant (``FusionSettings.prior_time``): the least mu MAE over all samples
  on one continuous drive made of the validation runs (three times, shuffled: a soak);
* the soak (:func:`soak_blocks`): the 1-h soak log through the friction stage, mu MAE per
  10-minute block (the return to the prior against mu held for ever);
* the slip-slope regression on/off (``slope_window``), with its own error and coverage
  against the wheels' true mu: on when it lowers the mu MAE without losing the fusion's
  coverage and its own sigma is honest (1-sigma band >= 60 %, 2-sigma >= 90 %).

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
from tireforce.training import Trainer  # noqa: E402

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


# -- the pipeline's own inputs on the cross-plant validation runs ------------------------------
VALIDATION_SEEDS = (0, 1, 2)
SCALE_GRID = tuple(round(0.8 + 0.05 * k, 2) for k in range(25))  # 0.80 ... 2.00
PRIOR_TIMES = (30.0, 60.0, 120.0, 300.0, 600.0, float("inf"))
SLOPE_WINDOWS = (0.0, 1.0, 2.0, 4.0)


def pipeline_runs(seeds=VALIDATION_SEEDS) -> list[dict]:
    """The fusion stage's input fields on the cross-plant validation runs, with the truth."""
    from tireforce.assembly import front_stages, run_recording
    from tireforce.report.crossplant import RUNS, TRAIN_FAMILY, _config, _datasets

    veh = load_vehicle()
    out = []
    for seed in seeds:
        cfg = _config({}, seed)
        trainer = Trainer(veh, cfg)
        train = [df for _, df in _datasets(TRAIN_FAMILY, "train", RUNS["train"], seed)]
        tire_model = trainer.tire_model(train)[0]
        for name, df in _datasets(TRAIN_FAMILY, "validation", RUNS["validation"], seed):
            S = run_recording(front_stages(veh, cfg, tire_model), df)
            front = {k: S[k] for k in ("z", "ok", "t", "flags", "sideslip", "slips", "mass")}
            rec = {k: S[k] for k in ("slips", "sideslip", "flags", "t")}
            rec["observed"] = trainer._observe(front, None, df, tire_model)
            rec["name"] = name
            rec["truth"] = df
            out.append(rec)
    return out


def _pipeline_input_rms(runs) -> dict[str, float]:
    from tireforce.observers.stage import B_FX, B_FY

    W = ("fl", "fr", "rl", "rr")
    err = {"fx": [], "fy": [], "slip_ratio": [], "slip_angle": []}
    for r in runs:
        df = r["truth"]
        m = (df["true_u"] > 3.0).to_numpy()

        def truth(prefix, df=df):
            return df[[f"{prefix}{w}" for w in W]].to_numpy(float)

        def axles(a):
            return np.column_stack([a[:, 0] + a[:, 1], a[:, 2] + a[:, 3]])

        obs = r["observed"]
        err["fx"].append((obs[:, B_FX : B_FX + 4] - truth("fx_"))[m])
        err["fy"].append((axles(obs[:, B_FY : B_FY + 4]) - axles(truth("fy_")))[m])
        err["slip_ratio"].append((r["slips"][:, :4] - truth("true_slip_ratio_"))[m])
        err["slip_angle"].append(
            (axles(r["slips"][:, 4:8]) - axles(truth("true_slip_angle_"))) / 2.0
        )  # axle means
        err["slip_angle"][-1] = err["slip_angle"][-1][m]
    out = {}
    for k, v in err.items():
        e = np.concatenate([x.ravel() for x in v])
        e = e[np.isfinite(e)]
        out[k] = float(np.sqrt(np.mean(e**2)))
    return out


def _pipeline_estimate(r, vehicle, sigmas, scale, settings):
    from tireforce.friction.fusion_stage import FusionStage, PosteriorRoadStage
    from tireforce.road.classifier import DEFAULT_ROAD_TYPES as RT

    n = len(r["t"])
    stage = FusionStage(vehicle, settings, input_sigmas=sigmas, sigma_scale=scale)
    S = {k: r[k] for k in ("observed", "slips", "sideslip", "flags", "t")}
    S["friction"] = np.zeros((n, 4))
    S["friction_wheels"] = np.zeros((n, 4))
    S["road"] = np.zeros((n, 3))
    S["road_decided"] = np.zeros((n, 1))
    stage.run(S)
    PosteriorRoadStage(np.array([m for _, m in RT])).run(S)
    return S


def _pipeline_scores(runs, results) -> dict:
    names = np.array([n for n, _ in DEFAULT_ROAD_TYPES] + ["unknown"])
    protos = [m for _, m in DEFAULT_ROAD_TYPES]
    e_all, e_obs, c1, c2, ok, share = [], [], [], [], [], []
    for r, S in zip(runs, results, strict=True):
        t = r["t"][:, 0]
        mu = np.asarray(r["truth"]["mu"], dtype=float)
        keep = (t >= t[0] + SKIP) & np.isfinite(mu)
        est, sig = S["friction"][:, 0], S["friction"][:, 1]
        obs = (S["friction"][:, 2] > 0.5) & keep
        err = np.abs(est - mu)
        e_all.append(err[keep])
        e_obs.append(err[obs])
        share.append(obs[keep].mean())
        c1.append((err <= sig)[keep])
        c2.append((err <= 2.0 * sig)[keep])
        truth_road = names[nearest_road(mu, protos)]
        ok.append((names[S["road_decided"][:, 0].astype(int)] == truth_road)[obs])
    cat = np.concatenate
    return {
        "mae_all": float(np.mean([e.mean() for e in e_all])),
        "mae_observable": float(cat(e_obs).mean()) if cat(e_obs).size else None,
        "observable_share": float(np.mean(share)),
        "road_right_observable": float(cat(ok).mean()) if cat(ok).size else None,
        "coverage_1sigma": float(cat(c1).mean()),
        "coverage_2sigma": float(cat(c2).mean()),
    }


def _drive(runs, seed: int = 0, repeats: int = 3) -> dict:
    """The validation runs one after another (``repeats`` times, shuffled): one long drive."""
    rng = np.random.default_rng(seed)
    parts, t0 = [], 0.0
    for _ in range(repeats):
        for k in rng.permutation(len(runs)):
            r = runs[k]
            t = r["t"] - r["t"][0, 0] + t0
            t0 = float(t[-1, 0]) + 0.01
            parts.append((r, t))
    d = {k: np.concatenate([p[0][k] for p in parts]) for k in ("observed", "slips", "sideslip",
                                                             "flags")}  # fmt: skip
    d["t"] = np.concatenate([p[1] for p in parts])
    d["mu"] = np.concatenate([p[0]["truth"]["mu"].to_numpy(float) for p in parts])
    d["truth"] = {"mu": d["mu"]}
    return d


def _slope_source_scores(runs, results_outputs) -> dict:
    """The slip-slope source's own values against the wheels' true mu."""
    W = ("fl", "fr", "rl", "rr")
    e, z = [], []
    from tireforce.friction.fusion import O_SZS, O_ZS

    for r, out in zip(runs, results_outputs, strict=True):
        mu_w = np.column_stack([r["truth"][f"true_mu_{w}"].to_numpy(float) for w in W])
        val, sig = out[:, O_ZS : O_ZS + 4], out[:, O_SZS : O_SZS + 4]
        m = np.isfinite(val)
        e.append((val - mu_w)[m])
        z.append(np.abs(val - mu_w)[m] / sig[m])
    e, z = np.concatenate(e), np.concatenate(z)
    if not e.size:
        return {"samples": 0}
    return {
        "samples": int(e.size),
        "mean_error": float(e.mean()),
        "mae": float(np.abs(e).mean()),
        "coverage_1sigma": float(np.mean(z <= 1.0)),
        "coverage_2sigma": float(np.mean(z <= 2.0)),
    }


def _fusion_outputs(r, vehicle, sigmas, settings):
    """Every fusion output (sources included) of a run, through the stage's input row."""
    from tireforce.friction.fusion import N_INPUTS, N_OUTPUTS, FrictionFusion
    from tireforce.friction.fusion_stage import fusion_inputs
    from tireforce.types import FLAG_BITS

    sig = np.array([sigmas["fx"], sigmas["fy"], sigmas["slip_ratio"], sigmas["slip_angle"]])
    n = len(r["t"])
    Z = np.empty((n, N_INPUTS))
    for i in range(n):
        fusion_inputs(r["observed"][i], r["slips"][i], r["sideslip"][i], int(r["flags"][i, 0]),
                      sig, Z[i])  # fmt: skip
    fusion = FrictionFusion(vehicle, settings)
    fusion._mask |= FLAG_BITS["reinitialise"]
    out = fusion.run_arrays(r["t"][:, 0], Z)
    assert out.shape[1] == N_OUTPUTS
    return out


def pipeline_calibration(log=print) -> dict:
    """The fusion stage's constants on the pipeline's own validation inputs (module doc)."""
    from tireforce.friction.fusion import FusionSettings

    veh = load_vehicle()
    runs = pipeline_runs()
    sigmas = _pipeline_input_rms(runs)
    log(f"pipeline input RMS errors (validation): {sigmas}")
    base = FusionSettings()
    grid = {}
    for sc in SCALE_GRID:
        grid[sc] = _pipeline_scores(runs, [_pipeline_estimate(r, veh, sigmas, sc, base)
                                           for r in runs])  # fmt: skip
    ok = [
        sc for sc, g in grid.items() if g["coverage_1sigma"] >= 0.68 and g["coverage_2sigma"] >= 0.9
    ]
    scale = min(ok) if ok else max(SCALE_GRID)
    log(f"sigma scale: {scale} ({grid[scale]})")
    drive = _drive(runs)
    prior = {}
    for pt in PRIOR_TIMES:
        s = replace(base, prior_time=pt)
        prior[pt] = _pipeline_scores([drive], [_pipeline_estimate(drive, veh, sigmas, scale, s)])
    prior_time = min(prior, key=lambda k: prior[k]["mae_all"])
    log(f"prior time: {prior_time} s ({prior[prior_time]})")
    slope = {}
    for win in SLOPE_WINDOWS:
        s = replace(base, prior_time=prior_time, slope_window=win)
        slope[win] = {
            "fusion": _pipeline_scores(
                runs, [_pipeline_estimate(r, veh, sigmas, scale, s) for r in runs]
            ),  # fmt: skip
            "source": _slope_source_scores(
                runs, [_fusion_outputs(r, veh, sigmas, s) for r in runs]
            ),  # fmt: skip
        }
        log(f"slope window {win} s: {slope[win]}")
    off = slope[0.0]["fusion"]
    better = [w for w in SLOPE_WINDOWS if w > 0.0
              and slope[w]["fusion"]["mae_all"] < off["mae_all"]
              and slope[w]["fusion"]["coverage_2sigma"] >= off["coverage_2sigma"]
              and slope[w]["source"].get("coverage_1sigma", 0.0) >= 0.6
              and slope[w]["source"].get("coverage_2sigma", 0.0) >= 0.9]  # fmt: skip
    window = min(better, key=lambda w: slope[w]["fusion"]["mae_all"]) if better else 0.0
    log(f"slope window chosen: {window} s")
    return {
        "runs": [r["name"] for r in runs],
        "input_sigmas": sigmas,
        "sigma_scale": scale,
        "sigma_scale_grid": {str(k): v for k, v in grid.items()},
        "prior_time": prior_time,
        "prior_time_grid": {str(k): v for k, v in prior.items()},
        "drive_seconds": float(drive["t"][-1, 0] - drive["t"][0, 0]),
        "slope_window": window,
        "slope_window_grid": {str(k): v for k, v in slope.items()},
    }


#: The fusion stage's constants before issue 14's second pass (other inputs' RMS errors, mu
#: held for ever), for the soak's comparison.
FORMER_STAGE = {
    "input_sigmas": {"fx": 256.0, "fy": 157.0, "slip_ratio": 0.045, "slip_angle": 0.019},
    "sigma_scale": 1.75,
    "prior_time": float("inf"),
}


def soak_blocks(minutes: float = 60.0) -> dict:
    """The soak's log (:func:`benchmarks.bench_soak.build_log`, the same seeds) through the
    estimator's front stages, observers and friction stage: mu MAE per 10-minute block with
    the stage's constants, with mu held for ever (``prior_time`` inf), and with the former
    constants; the constant 0.85 beside. The sideslip observer's tire model is identified
    from the soak benchmark's training runs (its seeds), as ``tireforce train`` would."""
    from benchmarks.bench_soak import SCENARIOS, build_log
    from tireforce.assembly import front_stages, run_recording
    from tireforce.config import EstimatorConfig
    from tireforce.friction.fusion import FusionSettings
    from tireforce.friction.fusion_stage import FusionStage

    veh = load_vehicle()
    cfg = EstimatorConfig()
    trainer = Trainer(veh, cfg)
    train = [simulate(s, seed=k, duration=20.0).data for k, s in enumerate(SCENARIOS)]
    tire_model = trainer.tire_model(train)[0]
    log = build_log(minutes)
    S = run_recording(front_stages(veh, cfg, tire_model), log)
    front = {k: S[k] for k in ("z", "ok", "t", "flags", "sideslip", "slips", "mass")}
    observed = trainer._observe(front, None, log, tire_model)
    mu = log["mu"].to_numpy(float)
    t = S["t"][:, 0]
    starts = np.arange(0.0, t[-1] - 1.0, 600.0)

    def blocks(err):
        return [float(err[(t >= b) & (t < b + 600.0)].mean()) for b in starts]

    variants = {
        "stage": {},
        "held for ever": {"settings": FusionSettings(prior_time=float("inf"))},
        "former constants": {
            "settings": FusionSettings(prior_time=FORMER_STAGE["prior_time"]),
            "input_sigmas": FORMER_STAGE["input_sigmas"],
            "sigma_scale": FORMER_STAGE["sigma_scale"],
        },
    }
    out = {"minutes": minutes, "block_s": 600.0, "mae_constant_0.85": blocks(np.abs(0.85 - mu))}
    n = len(t)
    for name, kw in variants.items():
        R = {k: front[k] for k in ("slips", "sideslip", "flags", "t")}
        R["observed"] = observed
        R["friction"] = np.zeros((n, 4))
        R["friction_wheels"] = np.zeros((n, 4))
        FusionStage(veh, **kw).run(R)
        err = np.abs(R["friction"][:, 0] - mu)
        obs = R["friction"][:, 2] > 0.5
        out[name] = {
            "mae_blocks": blocks(err),
            "mae_all": float(err.mean()),
            "mae_observable": float(err[obs].mean()) if obs.any() else None,
            "observable_share": float(obs.mean()),
        }
    return out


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
    report["pipeline_calibration"] = pipeline_calibration()
    report["soak"] = soak_blocks(float(os.environ.get("TIREFORCE_SOAK_MINUTES", 60)))
    report["seconds"] = time.perf_counter() - t0
    return report


def _print(report: dict) -> None:
    print(f"calibration (validation runs only): {json.dumps(report['calibration'])}")
    soak = report.get("soak") or {}
    for name in ("stage", "held for ever", "former constants"):
        if name in soak:
            blocks = ", ".join(f"{v:.3f}" for v in soak[name]["mae_blocks"])
            print(f"soak mu MAE per 10 min, {name}: {blocks}")
    if soak:
        print(f"soak mu MAE per 10 min, constant 0.85: {soak['mae_constant_0.85'][0]:.3f}")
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
