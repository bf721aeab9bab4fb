"""The stage list of the estimator: which stages, in which order, with which parameters.

::

    z, t_in ─► guard ─► conditioning ─► kinematics ─► friction ─► road ─► forces ─► check ─► outputs
                                                                   ▲                  │
                                                                   └── road_physics ──┘ (sample i-1)

:func:`front_stages` are the stages that need no trained model (used by training too);
:func:`model_stages` the ones built from a :class:`tireforce.training.FittedModel`. To add
or replace a stage, change the list here: each stage reads the named fields it needs
(:mod:`tireforce.stage`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tireforce.conditioning.conditioner import (
    INPUT_FIELDS,
    MODES,
    Conditioner,
    ConditioningStage,
)
from tireforce.forces.features import BASE_NAMES, feature_indices, module_inputs
from tireforce.forces.physics_stage import PhysicsForceStage, ResidualBank
from tireforce.forces.stage import DIRECTIONS, ForceBank, ForceStage
from tireforce.friction.fusion import FusionSettings
from tireforce.friction.fusion_stage import FusionStage, PosteriorRoadStage
from tireforce.friction.stage import FrictionStage
from tireforce.kinematics.stage import KinematicsStage
from tireforce.observers.lever_arm import LeverArmStage
from tireforce.observers.mass import MassStage
from tireforce.observers.sideslip import SideslipSettings
from tireforce.observers.stage import ObserverStage, SideslipStage
from tireforce.outputs import OutputStage
from tireforce.road.classifier import decision_intervals
from tireforce.road.stage import PhysicsCheckStage, RoadStage
from tireforce.sensors.guard import TORQUE, U_GPS
from tireforce.sensors.stage import InputGuardStage
from tireforce.stage import allocate, check_order, run_order

#: Nominal sample time of the filters [s] (a missing or non-increasing time stamp).
NOMINAL_DT = 0.01


@dataclass(frozen=True)
class Layout:
    """Module inputs of a configuration: names, base-vector indices, the used features."""

    inputs: dict
    indices: dict
    used: np.ndarray

    @classmethod
    def of(cls, feature_set: str, torque: bool) -> Layout:
        """The layout of a feature set (``torque``: extended Fx reads hub torques)."""
        inputs = {d: module_inputs(feature_set, d, torque=torque) for d in ("mu", *DIRECTIONS)}
        indices = {d: feature_indices(inputs[d]) for d in inputs}
        used = np.array(sorted({int(i) for d in indices for i in indices[d]}), dtype=np.int64)
        return cls(inputs, indices, used)

    def range_limits(self, training_ranges, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Allowed range of each used feature: the training range widened by ``margin``."""
        lo = np.full(len(self.used), -np.inf)
        hi = np.full(len(self.used), np.inf)
        for j, i in enumerate(self.used):
            rng = training_ranges.get(BASE_NAMES[i])
            if rng is not None:
                span = max(rng[1] - rng[0], 1e-6)
                lo[j], hi[j] = rng[0] - margin * span, rng[1] + margin * span
        return lo, hi


def front_stages(vehicle, config, tire_model=None) -> list:
    """Input guard, conditioning, (physics mode: the IMU lever arm and the mass and sideslip
    observers) and kinematics.

    Parameters
    ----------
    vehicle : VehicleParams
    config : EstimatorConfig
    tire_model : AxleTireModel, optional
        The sideslip observer's axle tire model (needed in ``physics`` mode).
    """
    physics = config.estimator_mode == "physics"
    stages = [
        InputGuardStage(dt=NOMINAL_DT, vehicle=vehicle),
        ConditioningStage(vehicle, MODES[config.conditioning], NOMINAL_DT),
    ]
    if physics:
        if tire_model is None:
            raise ValueError("physics mode needs the sideslip observer's axle tire model")
        measurement = config.observer_settings.get("sideslip_measurement", "force")
        blend = {  # the force/slip blend of the axle measurement, when the config sets it
            k: float(config.observer_settings[f"sideslip_{k}"])
            for k in ("peak_gate", "peak_band")
            if f"sideslip_{k}" in config.observer_settings
        }
        if "sideslip_bias_hold" in config.observer_settings:  # decision ``sideslip_bias``
            blend["bias_hold"] = bool(config.observer_settings["sideslip_bias_hold"])
        if "sideslip_q_bias" in config.observer_settings:
            blend["q_bias_ax"] = blend["q_bias_ay"] = float(
                config.observer_settings["sideslip_q_bias"]
            )
        settings = SideslipSettings(measurement=measurement, **blend)
        # the accelerometer moved to the CG for every later stage (z rewritten in place):
        # with the file's position before the mass and sideslip observers, identified after
        # the sideslip observer (the identification reads its u and v)
        lever = LeverArmStage(vehicle, config.imu_lever_arm)
        if config.imu_lever_arm != "identified":
            stages.append(lever)
        # the loaded mass (observer setting ``mass_observer``; off: the file's mass)
        stages.append(MassStage(vehicle, bool(config.observer_settings.get("mass_observer", True))))
        stages.append(SideslipStage(vehicle, tire_model, settings, dt=NOMINAL_DT, mass_input=True))
        if config.imu_lever_arm == "identified":
            stages.append(lever)
    stages.append(KinematicsStage(vehicle, sideslip=physics))
    return stages


def n_front(config) -> int:
    """Number of :func:`front_stages` of a configuration."""
    return 6 if config.estimator_mode == "physics" else 3


def set_present(stages, names) -> None:
    """Tell the guard and the conditioning which optional channels the stream carries."""
    guard = next(s for s in stages if isinstance(s, InputGuardStage))
    guard.set_present(names)
    torque = bool(guard.present[TORQUE : TORQUE + 4].all())
    for s in stages:
        if isinstance(s, ConditioningStage | SideslipStage | ObserverStage | MassStage):
            s.has_u = bool(guard.present[U_GPS])
        if isinstance(s, ObserverStage | MassStage):
            s.has_torque = torque


def has_torque(stages) -> bool:
    """Whether the stream carries all four hub torques."""
    guard = next(s for s in stages if isinstance(s, InputGuardStage))
    return bool(guard.present[TORQUE : TORQUE + 4].all())


def run_recording(stages, df) -> dict[str, np.ndarray]:
    """Reset the stages and run them over a recording (a DataFrame or a mapping of column
    name -> 1-D array); returns every field (n, width)."""
    for s in stages:
        s.reset()
    Z, T, present = Conditioner.sensor_arrays(df)
    set_present(stages, present)
    S = allocate(stages, len(T), INPUT_FIELDS)
    S["z"] = Z
    S["t_in"] = T.reshape(-1, 1)
    for s in run_order(stages):
        s.run(S)
    return S


def step_recording(stages, df, fields) -> dict[str, np.ndarray]:
    """:func:`run_recording` sample by sample: reset the stages and ``step`` them over the
    rows; returns the named ``fields`` of every row, (n, width) (the online path, for the
    batch == step checks)."""
    for s in stages:
        s.reset()
    Z, T, present = Conditioner.sensor_arrays(df)
    set_present(stages, present)
    s1 = allocate(stages, None, INPUT_FIELDS)
    out = {f: np.empty((len(T), *s1[f].shape)) for f in fields}
    for k in range(len(T)):
        s1["z"][:] = Z[k]
        s1["t_in"][0] = T[k]
        for s in stages:
            s.step(s1)
        for f in fields:
            out[f][k] = s1[f]
    return out


def saturation_array(vehicle, config, metadata) -> np.ndarray:
    """Parameters of the saturation fusion (front stiffness: learned, else 2x Table 4's)."""
    cf = metadata.get("front_axle_stiffness")
    if cf is None:
        cf = 2.0 * vehicle.cornering_stiffness_front
    return config.saturation.to_array(vehicle, float(cf))


def friction_stage(vehicle, config, layout, module, sigma_table, metadata) -> FrictionStage:
    """The friction stage of a configuration and a mu module."""
    return FrictionStage(
        module,
        layout.indices["mu"],
        config.friction.to_array(),
        sigma_table,
        saturation_array(vehicle, config, metadata),
    )


def road_sets(config, sets) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Module set of each road type, its friction-input range and fixed (paper) mu.

    Returns
    -------
    set_of : ndarray of int
    mu_range : ndarray, shape (n_roads, 2)
    paper_mu : ndarray
        The friction input with the paper's features (the set's road prototype).
    fallback : dict
        Road -> road whose modules it borrows (no modules of its own).
    """
    names = [n for n, _ in config.road_types]
    protos = np.array([m for _, m in config.road_types], float)
    road_lo, road_hi = decision_intervals(protos)
    n = len(names)
    set_of = np.zeros(n, dtype=np.int64)
    mu_range = np.zeros((n, 2))
    paper_mu = protos.copy()
    fallback: dict[str, str] = {}
    own = {s["road"]: k for k, s in enumerate(sets)}
    single = config.road_modules == "single"
    for r, name in enumerate(names):
        if single:
            k = 0
        elif name in own:
            k = own[name]
        else:  # nearest road that has modules
            k = min((abs(protos[r] - protos[names.index(q)]), own[q]) for q in own)[1]
            fallback[name] = sets[k]["road"]
        set_of[r] = k
        lo, hi = sets[k]["mu_range"]
        if single:
            # one set for all roads: road r feeds it mu within r's decision interval,
            # so the roads differ (and the physics check can tell them apart)
            lo2, hi2 = max(lo, road_lo[r]), min(hi, road_hi[r])
            if lo2 > hi2:
                lo2 = hi2 = min(max(protos[r], lo), hi)
            lo, hi = lo2, hi2
        else:
            paper_mu[r] = protos[names.index(sets[k]["road"])]
        mu_range[r] = lo, hi
    return set_of, mu_range, paper_mu, fallback


def force_bank(config, layout, model) -> ForceBank:
    """The force modules of every road type of a fitted model."""
    set_of, mu_range, paper_mu, _ = road_sets(config, model.sets)
    modules = [tuple(model.modules[n] for n in s["modules"]) for s in model.sets]
    fixed = paper_mu if config.feature_set == "paper" else None
    return ForceBank(modules, set_of, layout.indices, mu_range, fixed)


def residual_bank(config, model) -> ResidualBank:
    """The residual sets of every road type of a physics-mode model."""
    set_of = road_sets(config, model.sets)[0]
    # the friction input is clipped to the set's training range, as in training
    mu_range = np.array([model.sets[k]["mu_range"] for k in set_of], float)
    residuals = [
        {d: model.residuals[n] for d, n in zip(DIRECTIONS, s["modules"], strict=True)
         if n is not None}
        for s in model.sets
    ]  # fmt: skip
    return ResidualBank(residuals, set_of, mu_range, model.vehicle)


def physics_model_stages(vehicle, config, model) -> list:
    """Observers, friction, road, physics-first forces and outputs of a physics-mode model."""
    layout = Layout.of(config.feature_set, False)
    protos = np.array([m for _, m in config.road_types], float)
    road_lo, road_hi = decision_intervals(protos)
    lo, hi = layout.range_limits(model.training_ranges, config.range_margin)
    fr = config.friction
    fusion = config.friction_kind == "fusion"
    if fusion:  # mu from the tires, the road as a posterior
        friction = [
            ObserverStage(vehicle, False, config.observer_settings, model.tire_model, True),
            FusionStage(vehicle, FusionSettings(**config.fusion_settings)),
            PosteriorRoadStage(protos),
        ]
    else:  # the SOFNN mu module, its gate and the hysteresis classifier
        friction = [
            ObserverStage(vehicle, True, config.observer_settings, model.tire_model, True),
            friction_stage(
                vehicle, config, layout, model.modules["mu"], model.sigma_table, model.metadata
            ),
            RoadStage(protos, config.road.to_array(), False),
        ]
    return [
        *friction,
        PhysicsForceStage(residual_bank(config, model), config.low_speed, model.has_torque),
        OutputStage(
            [n for n, _ in config.road_types],
            protos,
            road_lo,
            road_hi,
            layout.used,
            lo,
            hi,
            mu_from_road=config.mu_output == "road" and not fusion,
            bound_margin=float(fr.bound_margin) if fr.utilisation_bound else math.inf,
            low_speed=float(config.low_speed),
            sigma_max=float(fr.sigma_max),
            checked=False,
            sideslip=True,
            road_decided=fusion,
        ),
    ]


def model_stages(vehicle, config, model) -> list:
    """Friction, road, forces, physics check and outputs of a fitted model."""
    if config.estimator_mode == "physics":
        return physics_model_stages(vehicle, config, model)
    layout = Layout.of(config.feature_set, model.has_torque)
    protos = np.array([m for _, m in config.road_types], float)
    road_lo, road_hi = decision_intervals(protos)
    bank = force_bank(config, layout, model)
    lo, hi = layout.range_limits(model.training_ranges, config.range_margin)
    fr = config.friction
    stages = [
        friction_stage(
            vehicle, config, layout, model.modules["mu"], model.sigma_table, model.metadata
        ),
        RoadStage(protos, config.road.to_array(), config.road_decision == "physics"),
        ForceStage(bank),
    ]
    if config.physics_check:
        stages.append(
            PhysicsCheckStage(
                bank, vehicle, config.check_every, config.check_time_constant, NOMINAL_DT
            )
        )
    stages.append(
        OutputStage(
            [n for n, _ in config.road_types],
            protos,
            road_lo,
            road_hi,
            layout.used,
            lo,
            hi,
            mu_from_road=config.mu_output == "road",
            bound_margin=float(fr.bound_margin) if fr.utilisation_bound else math.inf,
            low_speed=float(config.low_speed),
            sigma_max=float(fr.sigma_max),
            checked=bool(config.physics_check),
        )
    )
    return stages


def estimator_stages(vehicle, config, model) -> list:
    """The whole stage list, checked for its order."""
    stages = front_stages(vehicle, config, model.tire_model) + model_stages(vehicle, config, model)
    check_order(stages, INPUT_FIELDS)
    return stages


__all__ = [
    "Layout",
    "NOMINAL_DT",
    "estimator_stages",
    "force_bank",
    "front_stages",
    "n_front",
    "physics_model_stages",
    "residual_bank",
    "model_stages",
    "road_sets",
    "run_recording",
    "step_recording",
    "set_present",
]
