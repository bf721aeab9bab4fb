"""The learned slip stiffness (``FusionSettings.stiffness_rel_sigma`` > 0): it approaches a
foreign tire's own slope (the simulator's curve), a fault or a time jump does not move it
nor mu, and on the CommonRoad plant, whose tires stay linear, it claims no friction.

The faults are injected as in tests/robustness/test_fault_matrix.py and carried through the
estimator's own front stages and force observers (a sideslip tire model identified from
training runs), the fusion stage fed as the estimator feeds it."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from _sims import sim  # noqa: F401  (puts the repository root on sys.path)
from benchmarks.fault_matrix import TRAIN  # the fault matrix's training drives

from tireforce.friction.fusion import FusionSettings, stiffness_priors
from tireforce.friction.sources import stiffness_update
from tireforce.params import load_vehicle
from tireforce.params.vehicle import GRAVITY
from tireforce.simulator.plants import plant_mix
from tireforce.simulator.tire import cornering_stiffness, magic_formula

#: The errors-in-variables update alone (the window off).
LEARNED = FusionSettings(stiffness_rel_sigma=0.15, slope_window_lateral=0.0)
#: The shipped design (issue 14): the file's stiffness, lowered where an axle's slip-slope
#: window shows its tires significantly softer (FusionSettings.slope_lateral_lower_only).
SHIPPED = FusionSettings()


def _front_tire_of(family, index=0):
    """A validation plant's front tire, its static load per tire and its own normalised
    cornering stiffness C / F_z (the simulator's curve at zero slip)."""
    run = plant_mix(family, "validation", 4, seed=0)[index]
    v, tire = run.plant.vehicle, run.plant.tire
    fz = v.mass * GRAVITY * v.b / v.wheelbase / 2.0
    return tire, fz, cornering_stiffness(tire, fz, axle="front") / fz


def _learn(tire, fz, c0, n, rng, settings=LEARNED, dt=0.01, sig_s=0.003, sig_y=0.008):
    """n samples at 100 Hz of the tire's lateral curve at small slip (0.008-0.016 rad)
    with white noise on slip and force, into stiffness_update as the fusion calls it
    (decorrelated over stiffness_corr_time, within stiffness_band)."""
    dec = math.sqrt(max(settings.stiffness_corr_time / dt, 1.0))
    band = settings.stiffness_band
    c, var = c0, (settings.stiffness_rel_sigma * c0) ** 2
    for _ in range(n):
        a = rng.uniform(0.008, 0.016)
        _, fy = magic_formula(0.0, a, fz, 0.85, tire, axle="front")
        y = float(fy) / fz + rng.normal(0.0, sig_y)
        s = a + rng.normal(0.0, sig_s)
        c, var = stiffness_update(c, var, y, s, 0.85, 0.6, settings.theta_linear, sig_y * dec,
                                  sig_s * dec, 3.0 * sig_s, (1.0 - band) * c0,
                                  (1.0 + band) * c0)  # fmt: skip
    return c, var


def test_the_learned_stiffness_approaches_a_foreign_tires_own_slope():
    """A foreign-MF validation plant's front tire, 22 % softer than the vehicle file's (its
    own curve): a minute of points in the linear region takes the stiffness from the file's
    to within 8 % of the tire's (the slip noise's attenuation and the Magic Formula's
    curvature against the brush correction leave a few per cent), its sigma below 4 %."""
    tire, fz, c_true = _front_tire_of("sedan-foreign-mf", 0)
    c0 = stiffness_priors(load_vehicle())[4]
    assert c_true / c0 < 0.85  # a softer tire than the file: the case to learn
    c, var = _learn(tire, fz, c0, 6000, np.random.default_rng(0))
    assert abs(c / c_true - 1.0) <= 0.08, (c / c0, c_true / c0)
    assert abs(c / c_true - 1.0) < 0.5 * abs(c0 / c_true - 1.0)
    assert math.sqrt(var) / c0 < 0.04


def test_one_point_does_not_set_the_stiffness():
    """The slip's error is in every update: one point at half the file's slope (an observer's
    transient) moves the stiffness by under 2 % (the former update, slip taken as exact, by
    about 27 % on a foreign-MF validation run's warm-up)."""
    c0 = stiffness_priors(load_vehicle())[4]
    s = LEARNED
    dec = math.sqrt(s.stiffness_corr_time / 0.01)
    c, _ = stiffness_update(c0, (0.15 * c0) ** 2, 0.5 * c0 * 0.012, 0.012, 0.85, 0.6,
                            s.theta_linear, 0.008 * dec, 0.003 * dec, 0.009, 0.6 * c0,
                            1.4 * c0)  # fmt: skip
    assert abs(c / c0 - 1.0) < 0.02


def test_a_much_stiffer_channel_is_held_at_the_band():
    """Points of a tire twice as stiff as the file's (or a slip estimate at half the truth)
    leave the stiffness at the band's edge, 1 + stiffness_band times the file's."""
    veh = load_vehicle()
    tire, fz, _ = _front_tire_of("sedan-mf", 0)
    c0 = stiffness_priors(veh)[4]
    rng = np.random.default_rng(1)
    c, var = c0, (0.15 * c0) ** 2
    band = LEARNED.stiffness_band
    for _ in range(3000):
        a = rng.uniform(0.005, 0.008)
        _, fy = magic_formula(0.0, a, fz, 0.85, tire, axle="front")
        c, var = stiffness_update(c, var, float(fy) / fz, 0.5 * a, 0.85, 0.6, 0.3, 0.001,
                                  0.001, 0.002, (1.0 - band) * c0,
                                  (1.0 + band) * c0)  # fmt: skip
    assert c == pytest.approx((1.0 + band) * c0)


# -- the estimator's own inputs to the fusion stage ---------------------------------------------


def _stage_record(df, vehicle, trainer, tire_model):
    """The fusion stage's input fields of a recording, as the estimator computes them."""
    from tireforce.assembly import front_stages, run_recording

    S = run_recording(front_stages(vehicle, trainer.config, tire_model), df)
    front = {k: S[k] for k in ("z", "ok", "t", "flags", "sideslip", "slips", "mass")}
    rec = {k: S[k] for k in ("slips", "sideslip", "flags", "t")}
    rec["observed"] = trainer._observe(front, None, df, tire_model)
    return rec


def _mu(rec, vehicle, settings):
    from benchmarks.bench_friction import _pipeline_estimate

    from tireforce.friction.fusion_stage import INPUT_SIGMAS, SIGMA_SCALE

    return _pipeline_estimate(rec, vehicle, INPUT_SIGMAS, SIGMA_SCALE, settings)["friction"]


@lru_cache(maxsize=1)
def _paper_chain():
    from tireforce.pipeline import EstimatorConfig
    from tireforce.simulator import simulate
    from tireforce.training import Trainer

    veh = load_vehicle()
    trainer = Trainer(veh, EstimatorConfig())
    train = [simulate(n, seed=s, duration=d).data for n, s, d in TRAIN]
    tire_model = trainer.tire_model(train)[0]
    clean = simulate("paper-mu-jump", seed=12, duration=20.0).data
    return veh, trainer, tire_model, clean, _stage_record(clean, veh, trainer, tire_model)


def _dmu_after(clean_t, mu_clean, inj, mu, time_shift):
    """Largest |mu - mu clean| from 1 s after the fault's end, rows matched on the drive's
    time, the least over a shift of one sample either way (as the fault matrix's test)."""
    t = inj.data["t"].to_numpy()
    base_t = np.where(t >= inj.onset, t - time_shift, t) if time_shift else t
    end = inj.end if math.isfinite(inj.end) else inj.onset
    rows = base_t >= end + 1.0
    idx = np.clip(np.searchsorted(clean_t, base_t[rows] - 1e-7), 0, len(clean_t) - 1)
    ref = np.where(np.abs(clean_t[idx] - base_t[rows]) < 1e-6, mu_clean[idx], np.nan)
    a = mu[rows]
    d = np.abs(a - ref)
    d[1:] = np.fmin(d[1:], np.abs(a[1:] - ref[:-1]))
    d[:-1] = np.fmin(d[:-1], np.abs(a[:-1] - ref[1:]))
    return float(np.nanmax(d))


_TIME_JUMP_XFAIL = pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-20: with the errors-in-variables learned stiffness (not the "
    "default) and the inputs' sigmas re-calibrated after the mass observer (sigma scale 1.0), "
    "a 5 s time jump moves mu by 0.175 after it (0.05 allowed); at scale 0.90 it moved < 0.05; "
    "it still fails at the scale 0.95 shipped since (issue 14, 15). The shipped design (the "
    "window's stiffness, lower only) holds it",
)
_FAULT_CASES = [
    *(pytest.param(n, SHIPPED, id=f"shipped-{n}")
      for n in ("nan_burst", "time_jump", "spikes", "wheel_zero", "stuck")),
    *(pytest.param(n, LEARNED, id=f"learned-{n}") for n in ("nan_burst", "spikes", "wheel_zero",
                                                             "stuck")),
    pytest.param("time_jump", LEARNED, id="learned-time_jump", marks=_TIME_JUMP_XFAIL),
]  # fmt: skip


@pytest.mark.parametrize(("name", "settings"), _FAULT_CASES)
def test_faults_do_not_move_mu_with_the_learned_stiffness(name, settings):
    """With the stiffness learned (the errors-in-variables update, or the shipped window
    slope that may only lower the file's), a fault moves mu by at most 0.05 after it (the
    fault matrix's limit; before the errors-in-variables update and the hold, a NaN burst
    moved it by 0.16 and a time jump by 0.26 on this run), and the stiffness ends where the
    clean run's ends."""
    from benchmarks.bench_friction import _fusion_outputs

    from tireforce.faults import FAULTS
    from tireforce.friction.fusion import O_CX, O_CY
    from tireforce.friction.fusion_stage import INPUT_SIGMAS

    veh, trainer, tire_model, clean, rec_clean = _paper_chain()
    inj = FAULTS[name].inject(clean, np.random.default_rng(12))
    rec = _stage_record(inj.data, veh, trainer, tire_model)
    mu_clean = _mu(rec_clean, veh, settings)[:, 0]
    mu = _mu(rec, veh, settings)[:, 0]
    shift = 5.0 if name == "time_jump" else 0.0
    assert _dmu_after(clean["t"].to_numpy(), mu_clean, inj, mu, shift) <= 0.05
    c_clean = _fusion_outputs(rec_clean, veh, INPUT_SIGMAS, settings)[-1, O_CX : O_CY + 2]
    c = _fusion_outputs(rec, veh, INPUT_SIGMAS, settings)[-1, O_CX : O_CY + 2]
    np.testing.assert_allclose(c, c_clean, rtol=0.01)


@lru_cache(maxsize=1)
def _commonroad_chain():
    """The CommonRoad brake-in-a-turn run (seed 0) and its stage record, the estimator's
    front stages and observers trained on the randomised family about its data sheet."""
    from tireforce.pipeline import EstimatorConfig
    from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file
    from tireforce.simulator.plants import randomised_training_mix
    from tireforce.training import Trainer

    veh = vehicle_file()
    train, _ = randomised_training_mix(veh, runs=8, seed=0)
    trainer = Trainer(veh, EstimatorConfig())
    tire_model = trainer.tire_model(train)[0]
    (run,) = [r for r in FOREIGN_RUNS if r.name == "cr-mb-brake-turn-70"]
    df = simulate_foreign(run, seed=0)
    return veh, df, _stage_record(df, veh, trainer, tire_model)


@pytest.mark.parametrize("settings", [LEARNED, SHIPPED], ids=["learned", "shipped"])
def test_commonroad_stiffness_stays_in_its_band_and_claims_no_false_friction(settings):
    """The CommonRoad multi-body plant (a model from its data sheet alone): its tires stay
    linear on the brake in a turn, so mu is rightly unobservable. With the stiffness learned,
    every channel's stiffness stays within 15 % of the data sheet's (the former update took
    the front axle's to 1.43-1.94 x) and no sample claims a mu more than 0.1 off the plant's
    (the former: 19 % of the samples observable, mu MAE 0.42 on them). The shipped window
    slope, one-sided, claims none either (read as identified, with its own values, it made
    43 % of this run observable with mu 0.45 off)."""
    pytest.importorskip("vehiclemodels")
    from benchmarks.bench_friction import _fusion_outputs

    from tireforce.friction.fusion import O_CX, O_CY
    from tireforce.friction.fusion_stage import INPUT_SIGMAS

    veh, df, rec = _commonroad_chain()
    c = _fusion_outputs(rec, veh, INPUT_SIGMAS, settings)[:, O_CX : O_CY + 2]
    ratio = c / stiffness_priors(veh)
    assert np.all(np.abs(ratio - 1.0) <= 0.15), (ratio.min(axis=0), ratio.max(axis=0))
    fr = _mu(rec, veh, settings)
    obs = fr[:, 2] > 0.5
    err = np.abs(fr[:, 0] - df["mu"].to_numpy())
    assert not np.any(obs & (err > 0.1)), (obs.mean(), err[obs].mean() if obs.any() else 0.0)


def test_the_fusion_settings_of_a_config_reach_the_stage_and_survive_a_round_trip():
    """``EstimatorConfig.fusion_settings`` (the cross-plant decision ``friction_stiffness``):
    validated, kept through to_dict / from_dict, and given to the estimator's fusion stage."""
    import json

    from tireforce.assembly import physics_model_stages
    from tireforce.friction.fusion_stage import FusionStage
    from tireforce.pipeline import EstimatorConfig

    cfg = EstimatorConfig(fusion_settings={"stiffness_rel_sigma": 0.15})
    assert EstimatorConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError, match="unknown fusion setting"):
        EstimatorConfig(fusion_settings={"stiffness": 0.15})
    with pytest.raises(TypeError, match="must be a number"):
        EstimatorConfig(fusion_settings={"stiffness_rel_sigma": "0.15"})
    assert EstimatorConfig().fusion_settings == {}

    class _Model:  # what physics_model_stages reads of a fitted physics-mode model
        training_ranges: dict = {}  # noqa: RUF012
        tire_model = None
        residuals: dict = {}  # noqa: RUF012
        sets = ({"road": "dry_asphalt", "mu_range": (0.05, 1.3), "modules": (None,) * 3},)
        has_torque = True
        vehicle = load_vehicle()

    stages = physics_model_stages(load_vehicle(), cfg.replace(road_modules="single"), _Model())
    (stage,) = [s for s in stages if isinstance(s, FusionStage)]
    assert stage.settings.stiffness_rel_sigma == 0.15
