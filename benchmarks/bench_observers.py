"""The force observers of issue 12 against the physics floor, across drawn vehicles and tires.

``python -m benchmarks.bench_observers`` (about 3 minutes on one core) writes
``results/observers.json``:

1. **Plants.** Vehicles drawn around the Table 4 car (mass +-20 %, yaw inertia with it, a/b
   split, CG height, tracks, wheel inertia, anti-roll bars, roll-centre heights, cornering and
   slip stiffness) and tires drawn around the shipped 235/55R20 set (peak-friction load
   sensitivity, shape factors, relaxation lengths); each plant is one (vehicle, tire) pair.
   Plants are split into training, validation and test plants, so a test run is never of a
   vehicle the residual learners or the design choices saw.
2. **Validation choices** (validation plants only): the lateral split's load exponent
   (implied by the vehicle file, 0.5 or 1) and its friction-ellipse weight, the time constants of the yaw-acceleration,
   spin-acceleration and accelerometer filters, and the residual clip; one at a time around the
   defaults, scored by the mean per-run NRMS of the channel they act on.
3. **Test** (test plants, scored once): per-run NRMS per wheel of the floor, the observers, and
   the observers + bounded residual (SOFNN, trained on the training plants' runs), at 100 Hz
   and 50 Hz, with hub torques; the observers and the floor without hub torques as well.
4. **Quantisation** (test runs): the inputs quantised like production CAN signals (wheel speeds
   0.03 km/h, accelerations 0.035 m/s^2, yaw rate 0.1 deg/s, steering 0.1 deg); how far each
   estimate moves, RMS per wheel in percent of that wheel's static load (goal < 1 %).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

WHEELS = ("fl", "fr", "rl", "rr")
DIRS = ("fx", "fy", "fz")
SEED = 12
N_PLANTS = {"train": 4, "val": 3, "test": 4}
RUNS_PER_PLANT = 2
TEST_SCENARIOS = ("iso3888-2", "brake-in-turn", "sine-sweep")
QUANT = {"wheel_kmh": 0.03, "accel": 0.035, "yaw_rate_deg": 0.1, "steer_deg": 0.1}


def draw_plant(rng):
    """One (vehicle, tire) pair drawn around the Table 4 car and the shipped tire."""
    from tireforce.params import load_vehicle
    from tireforce.simulator import load_tire

    base = load_vehicle()
    k_m = rng.uniform(0.8, 1.2)
    l = base.wheelbase * rng.uniform(0.93, 1.07)
    a = l * rng.uniform(0.36, 0.52)
    veh = base.replace(
        name="drawn",
        mass=base.mass * k_m,
        yaw_inertia=base.yaw_inertia * k_m * rng.uniform(0.9, 1.1),
        roll_inertia=base.roll_inertia * k_m * rng.uniform(0.85, 1.15),
        pitch_inertia=base.pitch_inertia * k_m * rng.uniform(0.85, 1.15),
        a=a,
        b=l - a,
        cg_height=rng.uniform(0.45, 0.65),
        track_front=base.track_front * rng.uniform(0.92, 1.08),
        track_rear=base.track_rear * rng.uniform(0.92, 1.08),
        wheel_inertia=rng.uniform(0.8, 2.2),
        anti_roll_front=base.anti_roll_front * rng.uniform(0.5, 1.6),
        anti_roll_rear=base.anti_roll_rear * rng.uniform(0.3, 2.0),
        roll_centre_height_front=rng.uniform(0.0, 0.12),
        roll_centre_height_rear=rng.uniform(0.03, 0.18),
        spring_rate_front=base.spring_rate_front * k_m * rng.uniform(0.8, 1.25),
        spring_rate_rear=base.spring_rate_rear * k_m * rng.uniform(0.8, 1.25),
        cornering_stiffness_front=base.cornering_stiffness_front * rng.uniform(0.8, 1.25),
        cornering_stiffness_rear=base.cornering_stiffness_rear * rng.uniform(0.8, 1.25),
        longitudinal_stiffness=base.longitudinal_stiffness * rng.uniform(0.8, 1.25),
    )
    t0 = load_tire()
    tire = replace(
        t0,
        p_dy2=rng.uniform(-0.14, -0.02),
        p_dx2=rng.uniform(-0.14, -0.02),
        p_cy1=rng.uniform(1.25, 1.6),
        p_ey1=rng.uniform(-1.5, -0.3),
        sigma_alpha=t0.sigma_alpha * rng.uniform(0.7, 1.4),
        sigma_kappa=t0.sigma_kappa * rng.uniform(0.7, 1.4),
    )
    return veh, tire


def plants():
    """Plant lists per split (deterministic in :data:`SEED`)."""
    out = {}
    for k, (split, n) in enumerate(N_PLANTS.items()):
        # own stream per split; the test stream (2) was never looked at while designing
        rng = np.random.default_rng(np.random.SeedSequence([SEED, k, 2 if split == "test" else 0]))
        out[split] = [draw_plant(rng) for _ in range(n)]
    return out


def simulate_runs(split, plant_list, rate=100.0):
    """Runs of every plant of a split: mix draws (train/val) or test mix + named scenarios."""
    from tireforce.simulator import draw_mix, get_scenario, simulate

    runs = []
    for p, (veh, tire) in enumerate(plant_list):
        if split == "test":
            scs = [replace(get_scenario(s), output_rate=rate) for s in TEST_SCENARIOS]
            scs += [replace(draw_mix("test-mix", 3 * p + k, seed=SEED, vehicle=veh),
                            output_rate=rate) for k in range(2)]  # fmt: skip
        else:
            off = 0 if split == "train" else 500
            scs = [
                replace(draw_mix("train-mix", off + RUNS_PER_PLANT * p + k, seed=SEED,
                                 vehicle=veh), output_rate=rate)
                for k in range(RUNS_PER_PLANT)
            ]  # fmt: skip
        for k, sc in enumerate(scs):
            seed = 1000 * p + k + {"train": 0, "val": 100_000, "test": 200_000}[split]
            df = simulate(sc, vehicle=veh, tire=tire, seed=seed).data
            runs.append({"plant": p, "scenario": sc.name, "vehicle": veh, "df": df})
    return runs


def nrms_table(est, df):
    """Per-wheel NRMS [%] (RMSE of the run / max |truth| of the run) per direction."""
    out = {}
    for d in DIRS:
        vals = []
        for i, w in enumerate(WHEELS):
            truth = df[f"{d}_{w}"].to_numpy()
            e = est[d][:, i]
            vals.append(float(100 * np.sqrt(np.mean((e - truth) ** 2)) / np.max(np.abs(truth))))
        out[d] = vals
    return out


def observer_out(df, veh, torque=True, **kw):
    from tireforce.contract import ESTIMATOR_INPUTS
    from tireforce.observers import ForceObserver

    kw = {**SETTINGS, **kw}
    cols = {c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df.columns}
    if not torque:
        cols = {c: v for c, v in cols.items() if not c.startswith("torque_")}
    obs = ForceObserver(veh, **kw)
    obs.reset()
    return obs.run_arrays(cols)


def floor_out(df, veh, torque=True):
    from tireforce.baselines.floor import PhysicsFloor

    d = df if torque else df.drop(columns=[f"torque_{w}" for w in WHEELS])
    p = PhysicsFloor(veh).predict(d)
    return {k: p[[f"{k}_{w}" for w in WHEELS]].to_numpy() for k in DIRS}


def mean_channel(tables, d):
    return float(np.mean([np.mean(t[d]) for t in tables]))


def choose_on_validation(val_runs):
    """One-at-a-time choices around the defaults, scored on validation runs only."""
    from tireforce.observers.axle_lateral import implied_load_exponent

    grid = {
        "load_exponent": ("fy", [None, 0.5, 1.0]),
        # the yaw-acceleration filter: two models (IMM) or one of 15 ms (the single filter's
        # time constant was chosen here before, 0.008 / 0.015 / 0.03 s)
        "yaw_filter": ("fy", ["imm", "kf"]),
        "spin_time_constant": ("fx", [0.02, 0.05, 0.1]),
        "relaxation_length": ("fx", [0.0, 0.15, 0.3]),
        "accel_time_constant": (("fy", "fz"), [0.005, 0.01, 0.02]),
        "split_slip_ratio": ("fx", [0.0, 0.002, 0.005, 0.02]),  # scored without hub torques
        "combined_slip": ("fy", [False, True]),
    }
    chosen, scores, moved_val = {}, {}, {}
    for name, (d, values) in grid.items():
        scores[name], moved_val[name] = {}, {}
        for v in values:
            tabs, mv = [], 0.0
            torque = name != "split_slip_ratio"
            for r in val_runs:
                o = observer_out(r["df"], r["vehicle"], torque, **{name: v})
                tabs.append(nrms_table(o, r["df"]))
                q = quantised(r["df"], r["vehicle"])
                oq = observer_out(q, r["vehicle"], torque, **{name: v})
                mv = max(mv, max(max(x) for x in moved(oq, o, r["vehicle"]).values()))
            chans = (d,) if isinstance(d, str) else d
            scores[name][str(v)] = float(np.mean([mean_channel(tabs, c) for c in chans]))
            moved_val[name][str(v)] = mv
        # admissible: moves by less than half the 1 % under CAN quantisation
        ok = [k for k in scores[name] if moved_val[name][k] < 0.5] or list(scores[name])
        best = min(ok, key=scores[name].get)
        chosen[name] = {"None": None, "True": True, "False": False}.get(best, best)
        if best not in ("None", "True", "False") and name != "yaw_filter":
            chosen[name] = float(best)
    implied = [implied_load_exponent(r["vehicle"]) for r in val_runs]
    return (
        chosen,
        scores,
        {
            "implied_load_exponent_val_range": [min(implied), max(implied)],
            "quantisation_moved_max_pct": moved_val,
        },
    )


SETTINGS: dict = {}  # the validation choices, used by every later call


def residual_data(runs, stride=8):
    from tireforce.forces.residual import normalised_features
    from tireforce.physics import static_loads

    X, Y = [], {d: [] for d in DIRS}
    for r in runs:
        o = observer_out(r["df"], r["vehicle"])
        fz0 = static_loads(r["vehicle"])
        X.append(normalised_features(o, r["vehicle"])[::stride])
        for d in DIRS:
            truth = r["df"][[f"{d}_{w}" for w in WHEELS]].to_numpy()
            Y[d].append(((truth - o[d]) / fz0)[::stride])
    return np.vstack(X), {d: np.vstack(v) for d, v in Y.items()}


def fit_residuals(train_runs, clip=0.1):
    from tireforce.forces.residual import BoundedResidual
    from tireforce.sofnn import SOFNNRegressor

    X, Y = residual_data(train_runs)
    models = {}
    for d in DIRS:
        learner = SOFNNRegressor(seed=SEED, max_rules=8, batch_epochs=3)
        models[d] = BoundedResidual(learner, clip=clip).fit(X, Y[d])
    return models


def corrected(o, veh, models):
    from tireforce.forces.residual import normalised_features
    from tireforce.physics import static_loads

    X = normalised_features(o, veh)
    fz0 = static_loads(veh)
    return {d: o[d] + fz0 * models[d].predict(X) for d in DIRS}


def quantised(df, veh):
    q = df.copy()
    lsb_w = QUANT["wheel_kmh"] / 3.6 / veh.wheel_radius
    for w in WHEELS:
        q[f"omega_{w}"] = np.round(q[f"omega_{w}"] / lsb_w) * lsb_w
    for c in ("ax", "ay"):
        q[c] = np.round(q[c] / QUANT["accel"]) * QUANT["accel"]
    lsb_r = np.deg2rad(QUANT["yaw_rate_deg"])
    q["yaw_rate"] = np.round(q["yaw_rate"] / lsb_r) * lsb_r
    lsb_s = np.deg2rad(QUANT["steer_deg"])
    for c in ("delta_fl", "delta_fr"):
        q[c] = np.round(q[c] / lsb_s) * lsb_s
    return q


def moved(a, b, veh):
    """RMS change per direction and wheel [% of the static wheel load]."""
    from tireforce.physics import static_loads

    fz0 = static_loads(veh)
    return {d: (100 * np.sqrt(np.mean((a[d] - b[d]) ** 2, axis=0)) / fz0).tolist() for d in DIRS}


def summarise(tables):
    """mean and sd over runs, per direction and wheel."""
    out = {}
    for d in DIRS:
        arr = np.array([t[d] for t in tables])
        out[d] = {
            "mean": arr.mean(axis=0).round(3).tolist(),
            "sd": arr.std(axis=0).round(3).tolist(),
        }
    return out


def defaults_match(chosen) -> bool:
    """Whether the observers' shipped defaults are the validation choices."""
    from tireforce.observers import vertical_load, wheel_spin

    shipped = {
        "load_exponent": None,
        "relaxation_length": wheel_spin.RELAXATION_LENGTH,
        "split_slip_ratio": wheel_spin.SPLIT_SLIP_RATIO,
        "combined_slip": True,
        "yaw_filter": "imm",
        "spin_time_constant": wheel_spin.SPIN_TIME_CONSTANT,
        "accel_time_constant": vertical_load.ACCEL_TIME_CONSTANT,
    }
    return all(shipped[k] == v for k, v in chosen.items())


def main(out_path="results/observers.json"):
    t_start = time.time()
    pl = plants()
    train = simulate_runs("train", pl["train"])
    val = simulate_runs("val", pl["val"])
    chosen, scores, info = choose_on_validation(val)
    SETTINGS.update(chosen)
    clip_scores = {}
    models = fit_residuals(train)
    for clip in (0.02, 0.05, 0.1, 0.2):
        for m in models.values():
            m.clip = clip
        tabs = [nrms_table(corrected(observer_out(r["df"], r["vehicle"]), r["vehicle"], models),
                           r["df"]) for r in val]  # fmt: skip
        clip_scores[str(clip)] = float(np.mean([mean_channel(tabs, d) for d in DIRS]))
    best_clip = float(min(clip_scores, key=clip_scores.get))
    # ablation on validation: the observers alone (no residual) beside every clip
    tabs = [nrms_table(observer_out(r["df"], r["vehicle"]), r["df"]) for r in val]
    clip_scores["none"] = float(np.mean([mean_channel(tabs, d) for d in DIRS]))
    residual_helps = clip_scores[str(best_clip)] < clip_scores["none"]
    for m in models.values():
        m.clip = best_clip
    result = {"per_run": [], "quantisation": []}
    for rate in (100.0, 50.0):
        test = simulate_runs("test", pl["test"], rate=rate)
        for r in test:
            df, veh = r["df"], r["vehicle"]
            o = observer_out(df, veh)
            row = {
                "rate_hz": rate,
                "plant": r["plant"],
                "scenario": r["scenario"],
                "floor": nrms_table(floor_out(df, veh), df),
                "observer": nrms_table(o, df),
                "observer+residual": nrms_table(corrected(o, veh, models), df),
                "floor_no_torque": nrms_table(floor_out(df, veh, torque=False), df),
                "observer_no_torque": nrms_table(observer_out(df, veh, torque=False), df),
            }
            result["per_run"].append(row)
            if rate == 100.0:
                q = quantised(df, veh)
                oq = observer_out(q, veh)
                result["quantisation"].append({
                    "plant": r["plant"], "scenario": r["scenario"],
                    "observer": moved(oq, o, veh),
                    "observer+residual": moved(corrected(oq, veh, models),
                                               corrected(o, veh, models), veh),
                    "floor": moved(floor_out(q, veh), floor_out(df, veh), veh),
                })  # fmt: skip
    summary = {}
    for rate in (100.0, 50.0):
        rows = [r for r in result["per_run"] if r["rate_hz"] == rate]
        summary[f"{int(rate)}hz"] = {
            m: summarise([r[m] for r in rows])
            for m in ("floor", "observer", "observer+residual", "floor_no_torque",
                      "observer_no_torque")
        }  # fmt: skip
        summary[f"{int(rate)}hz"]["beats_floor_share"] = {
            m: {d: float(np.mean([np.array(r[m][d]) < np.array(r["floor"][d]) for r in rows]))
                for d in DIRS}
            for m in ("observer", "observer+residual")
        }  # fmt: skip
        summary[f"{int(rate)}hz"]["beats_floor_share"]["observer_no_torque"] = {
            d: float(np.mean([np.array(r["observer_no_torque"][d])
                              < np.array(r["floor_no_torque"][d]) for r in rows]))
            for d in DIRS
        }  # fmt: skip
    summary["quantisation_max_moved_pct"] = {
        m: {d: float(max(max(q[m][d]) for q in result["quantisation"])) for d in DIRS}
        for m in ("observer", "observer+residual", "floor")
    }
    try:
        git = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             check=False).stdout.strip()  # fmt: skip
    except OSError:  # pragma: no cover
        git = ""
    doc = {
        "benchmark": "bench_observers",
        "git": git,
        "seed": SEED,
        "plants": {k: len(v) for k, v in pl.items()},
        "runs": {"train": len(train), "val": len(val), "test_per_rate": len(test)},
        "quantisation_lsb": QUANT,
        "validation": {"chosen": chosen, "defaults_match_chosen": defaults_match(chosen), "scores_mean_nrms_pct": scores, **info,
                       "residual_clip_scores": clip_scores, "residual_clip": best_clip,
                       "residual_helps_on_validation": bool(residual_helps)},
        "summary": summary,
        "per_run": result["per_run"],
        "quantisation": result["quantisation"],
        "seconds": round(time.time() - t_start, 1),
    }  # fmt: skip
    path = Path(out_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return doc


def run():
    """`make bench` rows: mean per-run NRMS per direction (100 Hz test runs)."""
    doc = main()
    rows = []
    for m, s in doc["summary"]["100hz"].items():
        if m == "beats_floor_share":
            continue
        for d in DIRS:
            rows.append({"benchmark": "observers", "name": f"{m} {d} NRMS mean",
                         "value": float(np.mean(s[d]["mean"])), "unit": "%"})  # fmt: skip
    return rows


if __name__ == "__main__":
    doc = main(sys.argv[1] if len(sys.argv) > 1 else "results/observers.json")
    print(json.dumps({"validation": doc["validation"], "summary": doc["summary"]}, indent=1))
    print("seconds", doc["seconds"])
