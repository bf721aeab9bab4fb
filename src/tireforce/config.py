"""Configuration of the online estimator (:class:`EstimatorConfig`), stored with a model."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tireforce.conditioning.conditioner import MODES
from tireforce.forces.features import FEATURE_SETS
from tireforce.forces.priors import PRIOR_KINDS
from tireforce.friction.gate import FrictionSettings
from tireforce.friction.physics import SaturationSettings
from tireforce.observers.lever_arm import LEVER_ARM_MODES
from tireforce.road.classifier import DEFAULT_ROAD_TYPES, RoadSettings

#: Learner keyword defaults of the estimator (``EstimatorConfig.learner_params`` overrides
#: them). For the SOFNN: at most 10 rules, an LM step every 40 samples in the sequential
#: pass and 20 batch LM epochs after it: the sequential pass alone leaves the network tuned
#: to its last window; the batch epochs fit it to all the data.
LEARNER_DEFAULTS: dict[str, dict[str, Any]] = {
    "sofnn": {"max_rules": 10, "lm_every": 40, "batch_epochs": 20},
}


#: Estimator modes (:attr:`EstimatorConfig.mode`).
MODES_OF_ESTIMATOR = ("physics", "networks")
#: SOFNN keywords of the residual modules (as validated in benchmarks/bench_observers.py).
RESIDUAL_LEARNER_DEFAULTS: dict[str, Any] = {"max_rules": 8, "batch_epochs": 3}


#: Keys of ``EstimatorConfig.observer_settings``: the lateral split's load exponent and the
#: yaw-acceleration filter (:func:`tireforce.observers.axle_lateral.pack_params`), the tire's
#: longitudinal relaxation length, the torque-free split, the friction-brake deficit, the
#: rolling resistance's prior weight, the deficit's accelerometer-noise band, the
#: torque-free body force's noise filter and the slip evidence's low-pass of the wheel-spin
#: observer
#: (:func:`tireforce.observers.wheel_spin.pack_params`); the sideslip observer's axle
#: measurement form and its force/slip blend (``sideslip_peak_gate``, ``sideslip_peak_band``:
#: :class:`tireforce.observers.sideslip.SideslipSettings` ``peak_gate``, ``peak_band``;
#: absent, its defaults) and its accelerometer biases (``sideslip_bias_hold``,
#: ``sideslip_q_bias``: ``bias_hold`` and ``q_bias_ax`` = ``q_bias_ay``; absent, its
#: defaults); ``mass_observer`` (bool): the loaded mass identified online
#: (:mod:`tireforce.observers.mass`) or the vehicle file's; ``spin_offset`` (bool): the
#: wheel-spin observer's brake deficit subtracts the mass observer's identified offset of
#: the x balance where it is identified (:data:`tireforce.observers.wheel_spin.SPIN_OFFSET`)
#: or the file's resistive model alone (absent: the module's default).
OBSERVER_SETTING_KEYS = (
    "load_exponent",
    "relaxation_length",
    "torque_free_split",
    "brake_deficit",
    "crr_prior",
    "yaw_filter",
    "sideslip_measurement",
    "sideslip_peak_gate",
    "sideslip_peak_band",
    "sideslip_bias_hold",
    "sideslip_q_bias",
    "brake_noise_band",
    "torque_free_noise_time",
    "brake_evidence_time",
    "mass_observer",
    "spin_offset",
)
#: The default observer settings, as decided on validation runs by the cross-plant protocol
#: (``results/cross-plant.json``, decisions ``lateral_split``, ``spin_relaxation``,
#: ``spin_brake``, ``spin_brake_noise`` and ``spin_rolling``): the
#: lateral split by each axle's load exponent identified from the training runs' per-wheel
#: forces (``"identified"``, blended to 1 by the axle's utilisation from its slip) and the
#: wheel-spin module's relaxation length (0.15 m), its brake deficit on and the rolling
#: resistance identified online with the file's value a 5 s prior, the deficit's dead band
#: covering 2 standard deviations of the accelerometer's noise; the yaw acceleration from
#: the two-model (IMM) filter (decision ``yaw_acceleration``). ``load_exponent`` None: the
#: exponent implied by the vehicle file's stiffnesses; a number: that p for both axles. The
#: torque-free split takes the wheel-spin module's default (decided on validation runs by
#: ``benchmarks/torque_free_fx.py``), as does its noise filter (``torque_free_noise_time``,
#: decided on validation runs without hub torques: the protocol's runs carry them).
OBSERVER_DEFAULTS = {
    "load_exponent": "identified",
    # the wheel-spin observer's longitudinal relaxation length [m] (decision
    # ``spin_relaxation``): 0, the torque through the wheel-tire mode alone (2026-12-20, the
    # validation runs of seeds 0-2: Fx NRMS 4.904 against 5.040 % with 0.15 m; seed 0 alone
    # had kept 0.15 m, 5.677 against 5.825 %)
    "relaxation_length": 0.0,
    "brake_deficit": True,
    "crr_prior": 5.0,
    "yaw_filter": "imm",
    # the sideslip observer's axle pseudo-measurement (decision ``sideslip_measurement``):
    # the tire model's force with the friction a state ("force"), or the slip the force
    # implies at the assumed friction ("slip"), :class:`tireforce.observers.sideslip.SideslipSettings`
    "sideslip_measurement": "force",
    # its accelerometer biases estimated by every update with a random walk of 1e-4, or held
    # by the tire-model and steady-state updates outside the linear range with a MEMS drift
    # of 1e-6 (decision ``sideslip_bias``)
    "sideslip_bias_hold": False,
    "sideslip_q_bias": 1e-4,
    "brake_noise_band": 2.0,
    # the loaded mass identified online from the hub torques in traction, read by the
    # sideslip and force observers (:mod:`tireforce.observers.mass`; decision ``mass``);
    # False: the vehicle file's mass
    "mass_observer": True,
    # the brake deficit's resistive offset: the mass observer's identified c_0 where it is
    # identified (True) or the file's resistive model alone (False; decision ``spin_offset``)
    "spin_offset": False,
}


@dataclass(frozen=True)
class EstimatorConfig:
    """Configuration of :class:`OnlineEstimator` (JSON-serialisable, stored with a model).

    Attributes
    ----------
    feature_set : {"extended", "paper"}
        Module inputs (see :mod:`tireforce.forces.features`). ``extended`` is the default:
        with ``paper`` the torque split is not an input, so Fx is not determined.
    conditioning : {"default", "paper"}
        Moving-average window 0.1 s or 1 s (10 or 100 samples at 10 ms).
    road_types : tuple of (str, float)
        Road names and prototype friction coefficients.
    road_modules : {"per-road", "single"}
        One module set per road type, or one for all roads (an ablation).
    learner : str
        Name in the learner registry (:mod:`tireforce.learners`).
    learner_params : dict
        Keyword arguments of the learner (e.g. ``{"structure": "fixed"}``).
    mu_learner_params : dict, optional
        Overrides ``learner_params`` for the mu module.
    seed : int
        Seed of every learner (module k gets ``seed + k``).
    friction : FrictionSettings
        Excitation gate, filter and hold of mu.
    saturation : SaturationSettings
        Front-axle saturation observation of mu (physics: S18/S19 forces, S22 slip
        angles, S29 loads, the stiffness learned in the linear region) and its fusion with
        the network estimate (:func:`tireforce.friction.physics.saturation_kernel`).
    road : RoadSettings
        Hysteresis, dwell and cross-fade of the classifier.
    physics_check : bool
        Run the planar-equation cross-check of the road type (every ``check_every``
        samples, smoothed with ``check_time_constant`` [s]).
    road_decision : {"mu", "physics"}
        What the classifier (hysteresis, dwell, hold) decides on: the friction estimate
        (the paper's nearest prototype, I1) or the prototype of the road whose force
        modules best satisfy the planar equations (I3, needs ``physics_check``). ``physics``
        is the default.
    mu_output : {"road", "network"}
        ``road``: the reported mu is the network's estimate when it lies inside the decision
        interval of the classified road (between the midpoints to its neighbours), else
        the road's prototype, so mu and road type never contradict each other;
        ``network``: the filtered network estimate as it is.
    use_torque : bool, optional
        Use hub torques in the extended Fx inputs; ``None``: when all training data has them.
    train_stride : int
        Train on every k-th sample (speed; 2 by default: at 100 Hz neighbouring samples
        carry little new information).
    mu_train_min_accel : float
        The mu module is trained on samples with |a|/g at least this [-].
    min_road_samples : int
        A road type needs this many training samples for its own modules.
    low_speed : float
        Below this speed the ``low_speed`` flag is raised [m/s].
    range_margin : float
        Inputs more than this fraction of the training span outside the training range
        raise ``out_of_training_range`` [-].
    online_learning : bool
        Learn from truth passed to ``step(sample, truth)``.
    force_prior : {"physics", "none"} or None
        Physics prior of the vertical-force modules (:mod:`tireforce.forces.priors`, beyond
        the paper): the Fz modules learn the residual over the Eq. (16) load transfer.
        ``None`` (default) means ``"physics"`` with the extended features and ``"none"``
        with the paper's. (``mode="networks"`` only.)
    mode : {"physics", "networks"} or None
        ``physics`` (physics first): the sideslip observer gives v, beta and the slip
        angles, the force observers give Fx, Fy, Fz and SOFNN modules learn only a bounded,
        domain-gated residual over them on car-independent features
        (:mod:`tireforce.forces.physics_stage`); the road classifier decides on mu (no
        per-road force networks to check). ``networks``: the force networks on the
        module features with the EKF's v (the paper's structure; with
        ``feature_set="paper"`` the reproduction). ``None`` (default): ``physics`` with
        the extended features, ``networks`` with the paper's.
    residual : bool
        ``physics`` mode: learn the bounded residuals over the observers. Off by default:
        on the validation plants of ``benchmarks/bench_integrate.py`` the observers alone
        scored the lowest mean NRMS over the 12 forces, per-road residuals next, a single
        set last (both workflows: ``results/integrate.json``, ``validation_mean12``);
        per-road sets are the choice when it is on.
    residual_clip : float
        Largest residual correction [static wheel loads] (0.05: chosen on validation
        runs of drawn plants, ``results/observers.json``).
    residual_stride : int
        Train the residuals on every k-th sample.
    friction_source : {"fusion", "gate"} or None
        ``fusion``: mu and its sigma from the tires (:mod:`tireforce.friction.fusion`, fed
        by the force observers and the sideslip slip angles) and the road type as a
        posterior over the road classes (:mod:`tireforce.road.posterior`, "unknown" while
        nothing is observable); ``gate``: the SOFNN mu module with the excitation gate
        and the hysteresis classifier. ``None`` (default): ``fusion`` in ``physics``
        mode, ``gate`` in ``networks`` mode (which has only the gate).
    residual_learner_params : dict
        SOFNN keywords of the residual modules (defaults: 8 rules, 3 batch epochs, as
        validated in ``benchmarks/bench_observers.py``).
    observer_settings : dict
        ``physics`` mode: settings of the force observers
        (:class:`tireforce.observers.stage.ObserverStage`, keys
        :data:`OBSERVER_SETTING_KEYS`); default :data:`OBSERVER_DEFAULTS` (decided on
        validation); a key left out takes the observer module's own default.
    fusion_settings : dict
        ``physics`` mode with the ``fusion`` friction source: fields of
        :class:`tireforce.friction.fusion.FusionSettings` that differ from its defaults
        (numbers; e.g. ``{"stiffness_rel_sigma": 0.15}``, the learned slip stiffness); empty
        (default): its defaults.
    imu_lever_arm : {"none", "file", "identified"}
        ``physics`` mode: the accelerometer's lever arm from the CG
        (:mod:`tireforce.observers.lever_arm`): not compensated (``"none"``, the default
        kept by the cross-plant decision ``imu_lever_arm`` on validation runs), compensated
        with the vehicle file's ``imu_x``, ``imu_y`` (``"file"``), or with ``imu_y``
        identified online, the file's value its prior, and the file's ``imu_x``
        (``"identified"``).
    """

    feature_set: str = "extended"
    conditioning: str = "default"
    road_types: tuple[tuple[str, float], ...] = DEFAULT_ROAD_TYPES
    road_modules: str = "per-road"
    learner: str = "sofnn"
    learner_params: Mapping[str, Any] = field(default_factory=dict)
    mu_learner_params: Mapping[str, Any] | None = None
    seed: int = 0
    friction: FrictionSettings = field(default_factory=FrictionSettings)
    saturation: SaturationSettings = field(default_factory=SaturationSettings)
    road: RoadSettings = field(default_factory=RoadSettings)
    physics_check: bool = True
    road_decision: str = "physics"
    mu_output: str = "road"
    check_every: int = 10
    check_time_constant: float = 0.5
    use_torque: bool | None = None
    train_stride: int = 2
    mu_train_min_accel: float = 0.05
    min_road_samples: int = 200
    low_speed: float = 2.0
    range_margin: float = 0.1
    online_learning: bool = True
    force_prior: str | None = None
    mode: str | None = None
    residual: bool = False
    residual_clip: float = 0.05
    residual_stride: int = 4
    residual_learner_params: Mapping[str, Any] = field(default_factory=dict)
    friction_source: str | None = None
    observer_settings: Mapping[str, Any] = field(default_factory=lambda: dict(OBSERVER_DEFAULTS))
    fusion_settings: Mapping[str, Any] = field(default_factory=dict)
    imu_lever_arm: str = "none"

    def __post_init__(self) -> None:
        if self.feature_set not in FEATURE_SETS:
            raise ValueError(f"feature_set must be one of {sorted(FEATURE_SETS)}")
        if self.conditioning not in MODES:
            raise ValueError(f"conditioning must be one of {sorted(MODES)}")
        if self.road_modules not in ("per-road", "single"):
            raise ValueError("road_modules must be 'per-road' or 'single'")
        roads = tuple((str(n), float(m)) for n, m in self.road_types)
        if not roads:
            raise ValueError("road_types must not be empty")
        if len({n for n, _ in roads}) != len(roads):
            raise ValueError(f"road type names must be unique: {roads}")
        for n, m in roads:
            if not (0.0 < m < 2.0):
                raise ValueError(f"road type {n!r}: mu {m} outside (0, 2)")
        object.__setattr__(self, "road_types", roads)
        object.__setattr__(self, "learner_params", dict(self.learner_params))
        if self.mu_learner_params is not None:
            object.__setattr__(self, "mu_learner_params", dict(self.mu_learner_params))
        for name, kind in (
            ("friction", FrictionSettings),
            ("saturation", SaturationSettings),
            ("road", RoadSettings),
        ):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                value = kind(**value)
                object.__setattr__(self, name, value)
            if not isinstance(value, kind):
                raise TypeError(f"{name} must be a {kind.__name__} or a mapping")
            for f in dataclasses.fields(value):
                v = getattr(value, f.name)
                if not isinstance(v, bool | int | float):
                    raise TypeError(f"{name}.{f.name} must be a number, got {v!r:.40}")
        if self.road_decision not in ("mu", "physics"):
            raise ValueError("road_decision must be 'mu' or 'physics'")
        if self.mu_output not in ("road", "network"):
            raise ValueError("mu_output must be 'road' or 'network'")
        if self.road_decision == "physics" and not self.physics_check:
            raise ValueError("road_decision='physics' needs physics_check=True")
        if int(self.check_every) < 1 or int(self.train_stride) < 1:
            raise ValueError("check_every and train_stride must be >= 1")
        if self.mode not in (None, *MODES_OF_ESTIMATOR):
            raise ValueError(f"mode must be one of {MODES_OF_ESTIMATOR} or None")
        if self.estimator_mode == "physics" and self.feature_set == "paper":
            raise ValueError("mode='physics' needs feature_set='extended' (paper: the networks)")
        if not (isinstance(self.residual_clip, int | float) and self.residual_clip > 0):
            raise ValueError("residual_clip must be a positive number [static wheel loads]")
        if self.friction_source not in (None, "fusion", "gate"):
            raise ValueError("friction_source must be 'fusion', 'gate' or None")
        if self.friction_source == "fusion" and self.estimator_mode != "physics":
            raise ValueError("friction_source='fusion' needs mode='physics'")
        if self.imu_lever_arm not in LEVER_ARM_MODES:
            raise ValueError(f"imu_lever_arm must be one of {LEVER_ARM_MODES}")
        if int(self.residual_stride) < 1:
            raise ValueError("residual_stride must be >= 1")
        object.__setattr__(self, "residual_learner_params", dict(self.residual_learner_params))
        unknown = sorted(set(self.observer_settings) - set(OBSERVER_SETTING_KEYS))
        if unknown:
            raise ValueError(f"unknown observer setting(s) {unknown}: {OBSERVER_SETTING_KEYS}")
        object.__setattr__(self, "observer_settings", dict(self.observer_settings))
        from tireforce.friction.fusion import FusionSettings

        known = {f.name for f in dataclasses.fields(FusionSettings)}
        unknown = sorted(set(self.fusion_settings) - known)
        if unknown:
            raise ValueError(f"unknown fusion setting(s) {unknown}: {sorted(known)}")
        for k, v in self.fusion_settings.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise TypeError(f"fusion_settings.{k} must be a number, got {v!r:.40}")
        object.__setattr__(self, "fusion_settings", dict(self.fusion_settings))
        if self.force_prior not in (None, *PRIOR_KINDS):
            raise ValueError(f"force_prior must be one of {PRIOR_KINDS} or None")

    @property
    def estimator_mode(self) -> str:
        """The mode in effect (``None`` resolved by the feature set)."""
        if self.mode is not None:
            return self.mode
        return "networks" if self.feature_set == "paper" else "physics"

    @property
    def friction_kind(self) -> str:
        """The friction source in effect (``None`` resolved by the mode)."""
        if self.friction_source is not None:
            return self.friction_source
        return "fusion" if self.estimator_mode == "physics" else "gate"

    @property
    def force_prior_kind(self) -> str:
        """The force prior in effect (``None`` resolved by the feature set)."""
        if self.force_prior is not None:
            return self.force_prior
        return "none" if self.feature_set == "paper" else "physics"

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (inverse of :meth:`from_dict`)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["road_types"] = [[n, m] for n, m in self.road_types]
        d["friction"] = self.friction.to_dict()
        d["saturation"] = self.saturation.to_dict()
        d["road"] = self.road.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EstimatorConfig:
        """Build a config from :meth:`to_dict` output (unknown keys are an error)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown estimator config key(s): {unknown}")
        d = dict(data)
        if "road_types" in d:
            d["road_types"] = tuple(tuple(x) for x in d["road_types"])
        return cls(**d)

    def replace(self, **changes: Any) -> EstimatorConfig:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)


__all__ = ["LEARNER_DEFAULTS", "MODES_OF_ESTIMATOR", "RESIDUAL_LEARNER_DEFAULTS", "EstimatorConfig"]
