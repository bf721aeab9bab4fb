"""Training of the estimator: a :class:`Trainer` returns a frozen :class:`FittedModel`.

Training features come from the sensor columns through the same causal stages as
estimation (guard, conditioning, kinematics, the friction gate); truth (``mu``, ``fx_*``,
``fy_*``, ``fz_*``) gives the targets and, snapped to the nearest road prototype, the road
of each sample.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import TYPE_CHECKING, Any

import numpy as np

from tireforce.assembly import (
    Layout,
    friction_stage,
    front_stages,
    road_sets,
    run_recording,
)
from tireforce.conditioning.conditioner import O_FLAGS
from tireforce.config import LEARNER_DEFAULTS, EstimatorConfig
from tireforce.contract import ESTIMATOR_INPUTS, FORCE_COLUMNS, WHEELS
from tireforce.errors import DataContractError, TireforceError
from tireforce.forces.features import B_ACCEL_G, B_ALPHA, B_AY, B_RDOT, B_U, BASE_NAMES
from tireforce.forces.modules import Module
from tireforce.forces.priors import make_prior
from tireforce.forces.stage import DIRECTIONS
from tireforce.friction.gate import SIGMA_EDGES, sigma_table
from tireforce.friction.physics import axle_lateral_forces, linear_axle_stiffness
from tireforce.learners import get_learner
from tireforce.observers.stage import B_FX as OB_FX
from tireforce.observers.stage import B_FY as OB_FY
from tireforce.observers.stage import B_FZ as OB_FZ
from tireforce.observers.stage import N_OBSERVED, S_U, ObserverStage, observed_features
from tireforce.physics import static_loads
from tireforce.road.classifier import nearest_road
from tireforce.road.stage import RoadStage
from tireforce.sensors.guard import CHANNELS
from tireforce.types import FLAG_BITS

if TYPE_CHECKING:
    import pandas as pd

_WARMING = FLAG_BITS["warming_up"]
TRUTH_COLUMNS = ("mu", *FORCE_COLUMNS["fx"], *FORCE_COLUMNS["fy"], *FORCE_COLUMNS["fz"])


@dataclass(frozen=True)
class FittedModel:
    """Everything a trained estimator consists of (what a model directory stores).

    Attributes
    ----------
    vehicle : VehicleParams
    config : EstimatorConfig
        The configuration it was trained with (road types included).
    modules : dict of str -> Module
        ``"mu"`` and ``"<road>/fx"``, ``"<road>/fy"``, ``"<road>/fz"``.
    sets : tuple of dict
        Module sets: name, road, mu_range, modules, n_samples.
    training_ranges : dict of str -> [lo, hi]
        Per module input, the range seen in training.
    sigma_table : ndarray
        Learned sigma of mu per |a|/g bin.
    has_torque : bool
        The Fx modules read hub torques.
    metadata : dict
        Training-data hash, sample counts per road, road fallbacks, front-axle stiffness,
        where the sideslip observer's tire model came from (``sideslip_model``) and the
        training ``warnings``.
    history : dict
        Per module, the learner's ``history_``.
    tire_model : AxleTireModel or None
        The sideslip observer's axle tire model (``physics`` mode).
    residuals : dict of str -> BoundedResidual
        ``physics`` mode: the residual modules, ``"<set>/fx"`` ...; ``sets`` name them.
    """

    vehicle: Any
    config: EstimatorConfig
    modules: Mapping[str, Module]
    sets: tuple
    training_ranges: Mapping[str, list]
    sigma_table: np.ndarray
    has_torque: bool
    metadata: Mapping[str, Any] = field(default_factory=dict)
    history: Mapping[str, Any] = field(default_factory=dict)
    tire_model: Any = None
    residuals: Mapping[str, Any] = field(default_factory=dict)

    @property
    def layout(self) -> Layout:
        """Module inputs of the model (physics mode: no force networks read torques)."""
        networks = self.config.estimator_mode == "networks"
        return Layout.of(self.config.feature_set, self.has_torque and networks)

    def replace(self, **changes) -> FittedModel:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def check_stream(names, has_torque: bool) -> None:
    """Refuse a stream that lacks a required channel (or the torques a model's networks read;
    ``has_torque`` False for a physics-mode model: its observer runs without them)."""
    names = set(names)
    missing = [c for c in ESTIMATOR_INPUTS[:10] if c not in names]
    if missing:
        raise DataContractError(f"input lacks required sensor column(s) {', '.join(missing)}")
    if has_torque and not all(f"torque_{w}" in names for w in WHEELS):
        raise DataContractError(
            "the model was trained with hub torques (torque_fl..rr) in its Fx inputs; "
            "the input lacks them (train with use_torque=False for such data)"
        )


def sensor_columns(df: pd.DataFrame):
    """The contract sensor columns ``df`` carries."""
    return df.columns[df.columns.isin(ESTIMATOR_INPUTS)]


class Trainer:
    """Trains the mu module, the confidence table and the per-road force modules.

    Parameters
    ----------
    vehicle : VehicleParams
    config : EstimatorConfig
    workers : int, optional
        Processes for the force modules' fits (independent of each other, each with its
        own seed): 1 (default) fits them one after another in this process; more gives the
        same modules (:func:`fit_modules`).
    """

    def __init__(self, vehicle, config: EstimatorConfig, workers: int = 1) -> None:
        self.vehicle = vehicle
        self.config = config
        self.workers = int(workers)

    # ------------------------------------------------------------------ helpers
    def _make_learner(self, k: int, *, mu: bool = False):
        cfg = self.config
        cls = get_learner(cfg.learner)
        params = dict(LEARNER_DEFAULTS.get(cfg.learner, {}))
        params.update(cfg.learner_params)
        if mu and cfg.mu_learner_params is not None:
            params.update(cfg.mu_learner_params)
        params.setdefault("seed", int(cfg.seed) + k)
        return cls(**params)

    def _front(self, df, tire_model=None):
        S = run_recording(front_stages(self.vehicle, self.config, tire_model), df)
        self._last_front = S
        return S["conditioned"], S["base"]

    def tire_model(self, datasets):
        """The sideslip observer's axle tire model: identified from the training runs'
        velocity truth (:func:`tireforce.observers.sideslip.identify`) or, when they lack
        it (real data with force hubs has no ``true_v``), the vehicle file's
        (:func:`tireforce.observers.axle_tire.axle_tire_from_vehicle`).

        Returns
        -------
        (AxleTireModel, str, str or None)
            The model, its source and a one-line warning (None when identified).
        """
        from tireforce.observers.axle_tire import IDENTIFY_COLUMNS, axle_tire_from_vehicle
        from tireforce.observers.sideslip import identify

        lacking = sorted({c for df in datasets for c in IDENTIFY_COLUMNS if c not in df.columns})
        if not lacking:
            try:
                return identify(datasets, self.vehicle), "identified from the training runs", None
            except TireforceError as exc:
                reason = str(exc)
        else:
            reason = f"the training runs lack {', '.join(lacking)}"
        source = "vehicle file (cornering stiffness, roll/pitch stiffness)"
        warning = (
            f"sideslip tire model not identified ({reason}): using the vehicle file's "
            "cornering stiffness; slip angles and Fy splits are less accurate"
        )
        return axle_tire_from_vehicle(self.vehicle), source, warning

    def _mu_stream(self, friction, OUT, BASE, decide_road=False):
        """Friction (and, optionally, the mu-decided road) over a recording."""
        S = {
            "conditioned": OUT,
            "base": BASE,
            "mu_raw": np.zeros((len(BASE), 1)),
            "friction": np.zeros((len(BASE), 4)),
            "road": np.zeros((len(BASE), 3)),
            # training recordings are continuous (the data contract): no guard restarts
            "flags": np.zeros((len(BASE), 1), np.int64),
        }
        friction.reset()
        friction.run(S)
        if decide_road:
            protos = np.array([m for _, m in self.config.road_types], float)
            RoadStage(protos, self.config.road.to_array(), False).run(S)
        return S

    def _front_stiffness(self, prepared) -> float:
        """Front-axle cornering stiffness learned in the linear region of the training data
        (S18/S19 axle force against tan of the mean front slip angle) [N/rad]."""
        fy, alpha, acc = [], [], []
        for _OUT, BASE, _truth, keep in prepared:
            ok = keep & (BASE[:, B_U] > self.config.saturation.speed_min)
            fy.append(axle_lateral_forces(BASE[ok, B_AY], BASE[ok, B_RDOT], self.vehicle)[0])
            alpha.append(BASE[ok, B_ALPHA : B_ALPHA + 2].mean(axis=1))
            acc.append(BASE[ok, B_ACCEL_G])
        try:
            return linear_axle_stiffness(
                np.concatenate(fy), np.concatenate(alpha), np.concatenate(acc)
            )
        except ValueError:
            return 2.0 * self.vehicle.cornering_stiffness_front

    def _force_module(self, name, d, layout, k_seed, road):
        cfg = self.config
        return Module(
            name,
            layout.inputs[d],
            FORCE_COLUMNS[d],
            self._make_learner(k_seed),
            cfg.learner,
            road=road,
            prior=make_prior(cfg.force_prior_kind, d, layout.inputs[d], self.vehicle),
        )

    # ------------------------------------------------------------------ fit
    def fit(
        self, datasets: Sequence[pd.DataFrame], progress: Callable | None = None
    ) -> FittedModel:
        """Train on contract datasets with truth, each one continuous recording.

        Parameters
        ----------
        datasets : sequence of DataFrame
        progress : callable, optional
            ``progress(done, total)``.

        Returns
        -------
        FittedModel
        """
        datasets = list(datasets)
        if not datasets:
            raise DataContractError("fit needs at least one dataset")
        cfg = self.config
        for k, df in enumerate(datasets):
            check_stream(sensor_columns(df), False)
            missing = [c for c in TRUTH_COLUMNS if c not in df.columns]
            if missing:
                raise DataContractError(f"training dataset {k} lacks truth column(s) {missing}")
        all_torque = all(all(f"torque_{w}" in df.columns for w in WHEELS) for df in datasets)
        torque = all_torque if cfg.use_torque is None else bool(cfg.use_torque)
        if torque and not all_torque:
            raise DataContractError("use_torque=True but not every dataset has torque_fl..rr")
        physics = cfg.estimator_mode == "physics"
        tire_model, tire_source, warning = (
            self.tire_model(datasets) if physics else (None, None, None)
        )
        layout = Layout.of(cfg.feature_set, torque and not physics)
        idx = layout.indices
        names = [n for n, _ in cfg.road_types]
        protos = np.array([m for _, m in cfg.road_types], float)
        n_sets = 1 if cfg.road_modules == "single" else len(names)
        total = 2 + 3 * n_sets
        done = 0

        def tick():
            nonlocal done
            done += 1
            if progress is not None:
                progress(done, total)

        prepared, fronts = [], []
        for df in datasets:
            OUT, BASE = self._front(df, tire_model)
            fronts.append(self._last_front)
            truth = {c: df[c].to_numpy(dtype=float) for c in TRUTH_COLUMNS}
            keep = (OUT[:, O_FLAGS].astype(np.int64) & _WARMING) == 0
            keep &= np.isfinite(truth["mu"])
            prepared.append((OUT, BASE, truth, keep))
        tick()
        stiffness = self._front_stiffness(prepared)
        stride = int(cfg.train_stride)
        # --- mu module (all roads) ------------------------------------------------
        X, Y = [], []
        for _OUT, BASE, truth, keep in prepared:
            rows = np.flatnonzero(keep & (BASE[:, B_ACCEL_G] >= cfg.mu_train_min_accel))[::stride]
            X.append(BASE[rows][:, idx["mu"]])
            Y.append(truth["mu"][rows, None])
        X, Y = np.concatenate(X), np.concatenate(Y)
        if len(X) < 20:
            raise DataContractError("too few excited training samples for the mu module")
        mu_mod = Module(
            "mu", layout.inputs["mu"], ("mu",), self._make_learner(0, mu=True), cfg.learner
        )
        mu_mod.fit(X, Y)
        tick()
        # --- mu stream, confidence table and road labels ------------------------------
        friction = friction_stage(
            self.vehicle,
            cfg,
            layout,
            mu_mod,
            np.full(len(SIGMA_EDGES) - 1, cfg.friction.sigma_max),
            {"front_axle_stiffness": stiffness},
        )
        paper_single = cfg.feature_set == "paper" and cfg.road_modules == "single"
        streams = [
            self._mu_stream(friction, OUT, BASE, paper_single) for OUT, BASE, _, _ in prepared
        ]
        acc, err = [], []
        for (_OUT, BASE, truth, keep), S in zip(prepared, streams, strict=True):
            obs = keep & (S["friction"][:, 2] > 0.5)
            acc.append(BASE[obs, B_ACCEL_G])
            err.append(S["friction"][obs, 0] - truth["mu"][obs])
        table = sigma_table(
            np.concatenate(acc), np.concatenate(err), sigma_max=cfg.friction.sigma_max
        )
        # --- force modules --------------------------------------------------------
        labels = [nearest_road(t["mu"], protos) for _, _, t, _ in prepared]
        if physics:
            return self._fit_physics(
                datasets, prepared, fronts, streams, labels, mu_mod, table, torque, layout,
                {"front_axle_stiffness": stiffness, "sideslip_model": tire_source,
                 "warnings": [warning] if warning else []},
                tire_model, tick,
            )  # fmt: skip
        modules = {"mu": mu_mod}
        sets, counts = [], {}
        groups = (
            [("all", None)]
            if cfg.road_modules == "single"
            else [(n, r) for r, n in enumerate(names)]
        )
        k_seed = 1
        jobs = []  # (module, X, Y): independent fits, run after the loop (in parallel or not)
        for set_name, r in groups:
            rows_l = []
            for (_OUT, _BASE, _truth, keep), lab in zip(prepared, labels, strict=True):
                rows = keep if r is None else keep & (lab == r)
                rows_l.append(np.flatnonzero(rows)[::stride])
            n_rows = int(sum(len(x) for x in rows_l))
            counts[set_name] = n_rows
            if n_rows < cfg.min_road_samples:
                for _ in DIRECTIONS:
                    tick()
                continue
            mu_true = np.concatenate(
                [p[2]["mu"][rw] for p, rw in zip(prepared, rows_l, strict=True)]
            )
            mu_range = [float(mu_true.min()), float(mu_true.max())]
            mu_hat = np.concatenate(
                [S["friction"][rw, 0] for S, rw in zip(streams, rows_l, strict=True)]
            )
            if cfg.feature_set == "paper":
                if r is None:  # single set: the classified road's prototype
                    road_hat = np.concatenate(
                        [
                            S["road"][rw, 0].astype(int)
                            for S, rw in zip(streams, rows_l, strict=True)
                        ]
                    )
                    mu_in = protos[road_hat]
                else:
                    mu_in = np.full(n_rows, protos[r])
            else:
                mu_in = np.clip(mu_hat, *mu_range)
            set_modules = []
            for d in DIRECTIONS:
                Xd = np.concatenate(
                    [p[1][rw][:, idx[d]] for p, rw in zip(prepared, rows_l, strict=True)]
                )
                Xd = np.column_stack([Xd, mu_in])
                Yd = np.concatenate(
                    [
                        np.column_stack([p[2][c][rw] for c in FORCE_COLUMNS[d]])
                        for p, rw in zip(prepared, rows_l, strict=True)
                    ]
                )
                ok = np.all(np.isfinite(Yd), axis=1)
                mod = self._force_module(f"{set_name}/{d}", d, layout, k_seed, set_name)
                k_seed += 1
                jobs.append((mod, Xd[ok], Yd[ok]))
                set_modules.append(mod.name)
            sets.append(
                {
                    "name": set_name,
                    "road": set_name,
                    "mu_range": mu_range,
                    "modules": set_modules,
                    "n_samples": n_rows,
                }
            )
        for mod in fit_modules(jobs, self.workers, tick):
            modules[mod.name] = mod
        # --- training ranges, history, metadata ----------------------------------------
        ranges, metadata = _ranges_and_metadata(cfg, sets, counts, prepared, layout, datasets)
        metadata = {
            **metadata,
            "has_torque": torque,
            "lateral_velocity": "EKF (rear-axle pseudo-measurement)",
            "front_axle_stiffness": stiffness,
            "road_fallback": road_sets(cfg, sets)[3],
        }
        return FittedModel(
            self.vehicle,
            cfg,
            modules,
            tuple(sets),
            ranges,
            table,
            torque,
            metadata,
            {name: jsonable(getattr(m.learner, "history_", {})) for name, m in modules.items()},
        )

    # ------------------------------------------------------------------ physics first
    def _fusion_stream(self, front, observed) -> dict:
        """mu from the tires over a recording (the estimator's fusion stage)."""
        from tireforce.friction.fusion import FusionSettings
        from tireforce.friction.fusion_stage import FusionStage

        n = len(observed)
        S = {k: front[k] for k in ("slips", "sideslip", "flags", "t")}
        S["observed"] = observed
        S["friction"] = np.zeros((n, 4))
        S["friction_wheels"] = np.zeros((n, 4))
        FusionStage(self.vehicle, FusionSettings(**self.config.fusion_settings)).run(S)
        return S

    def _observe(self, front, friction, df, tire_model=None) -> np.ndarray:
        """The force observers over a recording, as the estimator runs them: the friction
        estimate one sample late (``friction`` None: no feedback, the fusion), hub torques
        when the recording has all four; ``tire_model`` the identified axle tire."""
        S = {k: front[k] for k in ("z", "ok", "t", "flags", "sideslip", "slips", "mass")}
        S["friction"] = np.zeros((len(df), 4)) if friction is None else friction
        S["observed"] = np.zeros((len(df), N_OBSERVED))
        stage = ObserverStage(self.vehicle, friction is not None, self.config.observer_settings,
                              tire_model, mass_input=True)  # fmt: skip
        stage.has_u = "u" in df.columns
        stage.has_torque = all(f"torque_{w}" in df.columns for w in WHEELS)
        stage.run(S)
        return S["observed"]

    def _residual_set(self, name, X, Y, k_seed) -> tuple[dict, list]:
        """Fit the three residual modules of one set; returns (residuals, names)."""
        from tireforce.config import RESIDUAL_LEARNER_DEFAULTS
        from tireforce.forces.residual import BoundedResidual
        from tireforce.sofnn import SOFNNRegressor

        cfg = self.config
        out, names = {}, []
        for j, d in enumerate(DIRECTIONS):
            if not cfg.residual:
                names.append(None)
                continue
            params = {**RESIDUAL_LEARNER_DEFAULTS, **cfg.residual_learner_params}
            params.setdefault("seed", int(cfg.seed) + k_seed + j)
            ok = np.all(np.isfinite(Y[d]), axis=1) & np.all(np.isfinite(X), axis=1)
            res = BoundedResidual(SOFNNRegressor(**params), clip=float(cfg.residual_clip))
            res.fit(X[ok], Y[d][ok])
            out[f"{name}/{d}"] = res
            names.append(f"{name}/{d}")
        return out, names

    def _residual_rows(self, front, observed, friction, truth, rows, mu_range):
        """Normalised inputs and residual targets (truth - observer) / Fz0 of some rows."""
        fz0 = static_loads(self.vehicle)
        X = np.column_stack(
            [
                observed_features(observed[rows], self.vehicle),
                np.clip(friction[rows, 0], *mu_range),
            ]
        )
        Y = {}
        for d in DIRECTIONS:
            k = {"fx": OB_FX, "fy": OB_FY, "fz": OB_FZ}[d]
            T = np.column_stack([truth[c][rows] for c in FORCE_COLUMNS[d]])
            Y[d] = (T - observed[rows, k : k + 4]) / fz0
        return X, Y

    def _fit_physics(self, datasets, prepared, fronts, streams, labels, mu_mod, table, torque,
                     layout, extra, tire_model, tick) -> FittedModel:  # fmt: skip
        """Physics mode: the residual sets over the observers (per road or single)."""
        cfg = self.config
        names = [n for n, _ in cfg.road_types]
        if cfg.friction_kind == "fusion":
            # the force observers (no friction feedback), then mu from the tires over them
            observed = [
                self._observe(F, None, df, tire_model)
                for F, df in zip(fronts, datasets, strict=True)
            ]
            streams = [self._fusion_stream(F, O) for F, O in zip(fronts, observed, strict=True)]
        else:
            observed = [
                self._observe(F, S["friction"], df, tire_model)
                for F, S, df in zip(fronts, streams, datasets, strict=True)
            ]
        groups = (
            [("all", None)]
            if cfg.road_modules == "single"
            else [(n, r) for r, n in enumerate(names)]
        )
        stride = int(cfg.residual_stride)
        residuals, sets, counts = {}, [], {}
        k_seed = 1
        for set_name, r in groups:
            rows_l = []
            for (_OUT, _BASE, _truth, keep), lab, F in zip(prepared, labels, fronts, strict=True):
                rows = keep & (F["sideslip"][:, S_U] >= cfg.low_speed)
                rows = rows if r is None else rows & (lab == r)
                rows_l.append(np.flatnonzero(rows)[::stride])
            n_rows = int(sum(len(x) for x in rows_l))
            counts[set_name] = n_rows
            # without residuals a set only records the road's friction range
            if n_rows < (cfg.min_road_samples if cfg.residual else 1):
                for _ in DIRECTIONS:
                    tick()
                continue
            mu_true = np.concatenate(
                [p[2]["mu"][rw] for p, rw in zip(prepared, rows_l, strict=True)]
            )
            mu_range = [float(mu_true.min()), float(mu_true.max())]
            parts = [
                self._residual_rows(F, O, S["friction"], p[2], rw, mu_range)
                for F, O, S, p, rw in zip(fronts, observed, streams, prepared, rows_l, strict=True)
            ]
            X = np.concatenate([x for x, _ in parts])
            Y = {d: np.concatenate([y[d] for _, y in parts]) for d in DIRECTIONS}
            res, res_names = self._residual_set(set_name, X, Y, k_seed)
            k_seed += len(DIRECTIONS)
            residuals.update(res)
            for _ in DIRECTIONS:
                tick()
            sets.append(
                {
                    "name": set_name,
                    "road": set_name,
                    "mu_range": mu_range,
                    "modules": res_names,
                    "n_samples": n_rows,
                }
            )
        ranges, metadata = _ranges_and_metadata(cfg, sets, counts, prepared, layout, datasets)
        metadata = {
            **metadata,
            "has_torque": torque,
            "lateral_velocity": "sideslip observer (brush axle model)",
            "forces": "observers + bounded residual" if cfg.residual else "observers",
            "road_fallback": road_sets(cfg, sets)[3],
            **extra,
        }
        modules = {"mu": mu_mod}
        history = {"mu": jsonable(getattr(mu_mod.learner, "history_", {}))}
        for name, res in residuals.items():
            history[name] = jsonable(getattr(res.learner_, "history_", {}))
        return FittedModel(
            self.vehicle, cfg, modules, tuple(sets), ranges, table, torque, metadata, history,
            tire_model, residuals,
        )  # fmt: skip

    # ------------------------------------------------------------------ new road
    def add_road(self, model: FittedModel, name: str, mu: float, datasets) -> FittedModel:
        """A copy of ``model`` with one more road type, trained on its Fx, Fy, Fz only."""
        cfg = model.config
        if cfg.road_modules != "per-road":
            raise TireforceError("add_road_type needs road_modules='per-road'")
        if name in [n for n, _ in cfg.road_types]:
            raise TireforceError(f"road type {name!r} exists already")
        layout = model.layout
        friction = friction_stage(
            self.vehicle, cfg, layout, model.modules["mu"], model.sigma_table, model.metadata
        )
        rows_X = {d: [] for d in DIRECTIONS}
        rows_Y = {d: [] for d in DIRECTIONS}
        mu_true, prepared = [], []
        physics = cfg.estimator_mode == "physics"
        fronts = []
        for df in datasets:
            check_stream(sensor_columns(df), model.has_torque and not physics)
            OUT, BASE = self._front(df, model.tire_model)
            fronts.append(self._last_front)
            S = self._mu_stream(friction, OUT, BASE)
            keep = (OUT[:, O_FLAGS].astype(np.int64) & _WARMING) == 0
            prepared.append((BASE, S["friction"], keep, df))
            if "mu" in df.columns:
                mu_true.append(df["mu"].to_numpy(float)[keep])
        if mu_true and np.isfinite(np.concatenate(mu_true)).any():
            mt = np.concatenate(mu_true)
            mu_range = [float(np.nanmin(mt)), float(np.nanmax(mt))]
        else:
            mu_range = [float(mu), float(mu)]
        if physics:
            return self._add_road_physics(model, name, mu, prepared, fronts, mu_range)
        for BASE, FR, keep, df in prepared:
            mu_in = (
                np.full(int(keep.sum()), float(mu))
                if cfg.feature_set == "paper"
                else np.clip(FR[keep, 0], *mu_range)
            )
            for d in DIRECTIONS:
                rows_X[d].append(np.column_stack([BASE[keep][:, layout.indices[d]], mu_in]))
                rows_Y[d].append(df[list(FORCE_COLUMNS[d])].to_numpy(float)[keep])
        k_seed = len(model.modules)
        modules, history = dict(model.modules), dict(model.history)
        names = []
        for d in DIRECTIONS:
            X, Y = np.concatenate(rows_X[d]), np.concatenate(rows_Y[d])
            ok = np.all(np.isfinite(Y), axis=1)
            mod = self._force_module(f"{name}/{d}", d, layout, k_seed, name)
            k_seed += 1
            mod.fit(X[ok], Y[ok])
            modules[mod.name] = mod
            history[mod.name] = jsonable(getattr(mod.learner, "history_", {}))
            names.append(mod.name)
        sets = (
            *model.sets,
            {
                "name": name,
                "road": name,
                "mu_range": mu_range,
                "modules": names,
                "n_samples": int(sum(len(x) for x in rows_X["fx"])),
            },
        )
        config = cfg.replace(road_types=(*cfg.road_types, (name, float(mu))))
        metadata = {**model.metadata, "road_fallback": road_sets(config, sets)[3]}
        return model.replace(
            config=config, modules=modules, sets=sets, history=history, metadata=metadata
        )

    def _add_road_physics(self, model, name, mu, prepared, fronts, mu_range) -> FittedModel:
        """Physics mode: one more residual set, trained on the new road's recordings."""
        cfg = model.config
        parts = []
        for (_BASE, FR, keep, df), F in zip(prepared, fronts, strict=True):
            missing = [c for c in TRUTH_COLUMNS[1:] if c not in df.columns]
            if missing:
                raise DataContractError(f"add_road_type: a dataset lacks {missing}")
            if cfg.friction_kind == "fusion":
                observed = self._observe(F, None, df, model.tire_model)
                FR = self._fusion_stream(F, observed)["friction"]
            else:
                observed = self._observe(F, FR, df, model.tire_model)
            truth = {c: df[c].to_numpy(float) for c in TRUTH_COLUMNS[1:]}
            rows = np.flatnonzero(keep & (F["sideslip"][:, S_U] >= cfg.low_speed))
            parts.append(self._residual_rows(F, observed, FR, truth,
                                             rows[:: int(cfg.residual_stride)], mu_range))  # fmt: skip
        X = np.concatenate([x for x, _ in parts])
        Y = {d: np.concatenate([y[d] for _, y in parts]) for d in DIRECTIONS}
        if len(X) < cfg.min_road_samples:
            raise DataContractError(
                f"add_road_type: {len(X)} usable samples, need {cfg.min_road_samples}"
            )
        res, names = self._residual_set(name, X, Y, len(model.residuals) + 1)
        sets = (
            *model.sets,
            {"name": name, "road": name, "mu_range": mu_range, "modules": names,
             "n_samples": int(len(X))},
        )  # fmt: skip
        config = cfg.replace(road_types=(*cfg.road_types, (name, float(mu))))
        metadata = {**model.metadata, "road_fallback": road_sets(config, sets)[3]}
        return model.replace(
            config=config, sets=sets, residuals={**model.residuals, **res}, metadata=metadata
        )


def _fit_job(job):
    mod, X, Y = job
    return mod.fit(X, Y)


def fit_modules(jobs, workers: int = 1, done: Callable | None = None) -> list[Module]:
    """Fit independent modules, here or over ``workers`` processes; the same models either way.

    Each fit depends only on its own module (learner seed included), inputs and targets, and
    the learners train with one BLAS thread, so the result does not depend on where or in
    which order the modules are fitted. Processes are forked on Linux (nothing to import or
    compile again), spawned elsewhere; the largest fits are submitted first.

    Parameters
    ----------
    jobs : sequence of (Module, ndarray, ndarray)
        Module, inputs (n, d) and targets (n, m).
    workers : int
        Processes; 1 fits in this process, in order.
    done : callable, optional
        Called once after each fit.

    Returns
    -------
    list of Module
        The fitted modules, in the order of ``jobs`` (with ``workers`` > 1 copies fitted in
        the other processes; the modules of ``jobs`` stay unfitted).
    """
    jobs = list(jobs)
    if int(workers) <= 1 or len(jobs) <= 1:
        out = []
        for job in jobs:
            out.append(_fit_job(job))
            if done is not None:
                done()
        return out
    ctx = get_context("fork" if sys.platform.startswith("linux") else "spawn")
    order = sorted(range(len(jobs)), key=lambda i: -jobs[i][1].shape[0] * jobs[i][1].shape[1] ** 2)
    with ProcessPoolExecutor(max_workers=min(int(workers), len(jobs)), mp_context=ctx) as ex:
        futures = {i: ex.submit(_fit_job, jobs[i]) for i in order}
        for fut in as_completed(futures.values()):
            fut.result()
            if done is not None:
                done()
        return [futures[i].result() for i in range(len(jobs))]


def _ranges_and_metadata(cfg, sets, counts, prepared, layout, datasets) -> tuple[dict, dict]:
    """Per used feature the range seen in training, and the metadata every fit records.

    Raises
    ------
    DataContractError
        When no road type had enough samples for a module set.
    """
    if not sets:
        raise DataContractError(
            f"no road type has {cfg.min_road_samples} training samples: {counts}"
        )
    allB = np.concatenate([p[1][p[3]] for p in prepared])
    ranges = {
        BASE_NAMES[i]: [float(allB[:, i].min()), float(allB[:, i].max())] for i in layout.used
    }
    metadata = {
        "training_data_hash": dataset_hash(datasets),
        "n_datasets": len(datasets),
        "n_samples": int(sum(len(df) for df in datasets)),
        "samples_per_road": counts,
    }
    return ranges, metadata


def learn_sample(model: FittedModel, stages, s, truth: Mapping[str, float]) -> None:
    """One online learning step of the modules from this sample's truth (a force-hub rig).

    The mu module learns on excited samples; the force modules of the true road (the
    classified one without mu truth) learn Fx, Fy, Fz, never another road's forces.
    """
    cfg = model.config
    if cfg.friction_kind == "fusion":
        return  # mu from the tires (nothing learned) and frozen bounded residuals
    base = s["base"]
    friction = next(st for st in stages if st.name == "friction")
    bank = getattr(next(st for st in stages if st.name == "forces"), "bank", None)
    mu_t = truth.get("mu")
    mu_t = float(mu_t) if mu_t is not None else math.nan
    mu_mod = model.modules["mu"]
    if math.isfinite(mu_t) and mu_mod.can_learn and base[B_ACCEL_G] >= cfg.mu_train_min_accel:
        mu_mod.learn_one(base[friction.indices], np.array([mu_t]))
    if cfg.estimator_mode == "physics":
        return  # the bounded residuals are batch-trained and frozen (their domain gate too)
    protos = np.array([m for _, m in cfg.road_types], float)
    r = int(nearest_road(mu_t, protos)) if math.isfinite(mu_t) else int(s["road"][0])
    k = bank.set_of[r]
    if cfg.road_modules == "per-road" and model.sets[k]["road"] != cfg.road_types[r][0]:
        return  # never teach one road's modules another road's forces
    mu_in = bank.mu_input(r, float(s["friction"][0]))
    for d, mod in zip(DIRECTIONS, bank.modules[k], strict=True):
        try:
            y = np.array([float(truth[c]) for c in FORCE_COLUMNS[d]])
        except (KeyError, TypeError, ValueError):
            continue
        if not np.all(np.isfinite(y)) or not mod.can_learn:
            continue
        x = np.empty(len(bank.indices[d]) + 1)
        x[:-1] = base[bank.indices[d]]
        x[-1] = mu_in
        mod.learn_one(x, y)


def jsonable(obj):
    """Convert numpy scalars/arrays inside histories to plain JSON types."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def dataset_hash(datasets: Sequence[pd.DataFrame]) -> str:
    """SHA-256 of the sensor and truth columns of the training datasets (in order)."""
    h = hashlib.sha256()
    for df in datasets:
        for c in (*CHANNELS, "t", *TRUTH_COLUMNS):
            if c in df.columns:
                h.update(c.encode())
                h.update(np.ascontiguousarray(df[c].to_numpy(dtype=float)).tobytes())
    return h.hexdigest()


__all__ = [
    "FittedModel",
    "Trainer",
    "check_stream",
    "dataset_hash",
    "fit_modules",
    "learn_sample",
]
