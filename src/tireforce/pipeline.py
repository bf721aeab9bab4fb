"""The LM-MMSOFNN online estimator, end to end (paper Section 3.5, design note §1, §8).

:class:`OnlineEstimator` composes the stages of :mod:`tireforce.assembly`::

    sample ─► guard ─► conditioning (EKF + MA) ─► kinematics (slips, features)
           ─► friction (SOFNN mu + gate + hold + saturation) ─► road (classifier)
           ─► forces (per-road SOFNN Fx, Fy, Fz) ─► physics check ─► outputs ─► Estimate

``step(sample)`` runs the stages' per-sample kernels, chained into one compiled call where
each stage's ``step`` is one kernel call (:mod:`tireforce.chain`, built at the first sample
of a stream); ``predict(df)`` each stage's ``run`` over the whole recording (the same
compiled kernels), so both give the same numbers. The
estimator reads only :data:`tireforce.contract.ESTIMATOR_INPUTS`; truth is passed
separately, to ``fit`` and to ``step(sample, truth=...)`` for online learning. Training
lives in :mod:`tireforce.training`, the configuration in :mod:`tireforce.config`.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from tireforce.assembly import estimator_stages, n_front, run_recording, set_present
from tireforce.chain import compile_steps
from tireforce.conditioning.conditioner import INPUT_FIELDS, sample_time
from tireforce.config import LEARNER_DEFAULTS, EstimatorConfig
from tireforce.errors import DataContractError, TireforceError
from tireforce.forces.features import BASE_NAMES
from tireforce.learners import LEARNERS, get_learner
from tireforce.modelstore import load_model, save_model
from tireforce.outputs import PREDICT_COLUMNS
from tireforce.params import VehicleParams, load_vehicle, vehicle_from_mapping
from tireforce.sensors.guard import CHANNELS, sample_to_array
from tireforce.stage import allocate
from tireforce.training import (
    FittedModel,
    Trainer,
    check_stream,
    dataset_hash,
    learn_sample,
    sensor_columns,
)

if TYPE_CHECKING:  # pandas is for fit and predict: `step` and the stream do without it
    import pandas as pd

_NAN = float("nan")
_NANS = (_NAN,) * len(CHANNELS)  # the value of an absent channel, per channel


class OnlineEstimator:
    """LM-MMSOFNN: friction, road type and the 12 tire forces, one sample at a time.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Stored with the model; Table 4 by default.
    config : EstimatorConfig or mapping, optional

    Attributes
    ----------
    model_ : FittedModel
        The trained model (modules, road sets, ranges, confidence table, metadata).
    stages_ : list of Stage
        The stages, in ``step`` order.
    """

    def __init__(self, vehicle: VehicleParams | None = None, config=None) -> None:
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        if isinstance(config, Mapping):
            config = EstimatorConfig.from_dict(config)
        self.config = config if config is not None else EstimatorConfig()
        self.model_: FittedModel | None = None

    @classmethod
    def from_model(cls, model: FittedModel) -> OnlineEstimator:
        """An estimator running a fitted model."""
        est = cls(model.vehicle, model.config)
        est._use(model)
        return est

    def with_settings(self, **changes) -> OnlineEstimator:
        """The same fitted model with estimation settings changed (e.g. ``road_decision``)."""
        self._check_fitted()
        return OnlineEstimator.from_model(
            self.model_.replace(config=self.model_.config.replace(**changes))
        )

    def _use(self, model: FittedModel) -> None:
        self.model_ = model
        self.stages_ = estimator_stages(model.vehicle, model.config, model)
        self.reset()

    # ------------------------------------------------------------------ the model
    fitted_ = property(lambda self: self.model_ is not None, doc="Whether a model is loaded.")
    modules_ = property(lambda self: self._model().modules, doc="Modules by name.")
    sets_ = property(lambda self: list(self._model().sets), doc="Module sets.")
    training_ranges_ = property(lambda self: self._model().training_ranges, doc="Input ranges.")
    training_history_ = property(lambda self: self._model().history, doc="Learner histories.")
    metadata_ = property(lambda self: self._model().metadata, doc="Training metadata.")
    sigma_table_ = property(lambda self: self._model().sigma_table, doc="sigma per |a|/g bin.")
    has_torque_ = property(lambda self: self._model().has_torque, doc="Fx reads hub torques.")

    def _model(self) -> FittedModel:
        self._check_fitted()
        return self.model_

    @property
    def road_names(self) -> tuple[str, ...]:
        """Road type names, in configuration order."""
        cfg = self.model_.config if self.model_ is not None else self.config
        return tuple(n for n, _ in cfg.road_types)

    @property
    def road_mu(self) -> np.ndarray:
        """Prototype friction of each road type [-]."""
        cfg = self.model_.config if self.model_ is not None else self.config
        return np.array([m for _, m in cfg.road_types], float)

    def _needs_torque(self) -> bool:
        """Whether the model's networks read hub torques (a physics-mode model's observer
        runs without them: the torque-free path, flagged ``no_torque``)."""
        return bool(self.model_.has_torque and self.model_.config.estimator_mode == "networks")

    def _check_fitted(self) -> None:
        if self.model_ is None:
            raise TireforceError("the estimator is not trained: call fit() or load a model")

    # ------------------------------------------------------------------ training
    def fit(
        self,
        datasets: Sequence[pd.DataFrame],
        progress: Callable | None = None,
        workers: int = 1,
    ):
        """Train the mu module and the per-road force modules (:class:`Trainer`).

        Parameters
        ----------
        datasets : sequence of DataFrame
            Contract datasets with truth (``mu``, ``fx_*``, ``fy_*``, ``fz_*``), each one
            continuous recording.
        progress : callable, optional
            ``progress(done, total)``.
        workers : int, optional
            Processes for the independent module fits (the same model for any number).

        Returns
        -------
        self
        """
        import pandas as pd

        if isinstance(datasets, pd.DataFrame):
            datasets = [datasets]
        self._use(Trainer(self.vehicle, self.config, workers).fit(datasets, progress))
        return self

    def add_road_type(self, name: str, mu: float, datasets: Sequence[pd.DataFrame]):
        """Add a road type by training its Fx, Fy, Fz modules only (the others stay as they are).

        Parameters
        ----------
        name : str
            New road type name.
        mu : float
            Its prototype friction coefficient [-].
        datasets : sequence of DataFrame
            Recordings on that road, with force truth (``mu`` truth optional: it sets the
            clip range of the modules' friction input, default [mu, mu]).

        Returns
        -------
        self
        """
        self._check_fitted()
        import pandas as pd

        if isinstance(datasets, pd.DataFrame):
            datasets = [datasets]
        trainer = Trainer(self.model_.vehicle, self.model_.config)
        self._use(trainer.add_road(self.model_, name, float(mu), list(datasets)))
        return self

    # ------------------------------------------------------------------ streaming
    def reset(self) -> None:
        """Start a new stream (filters, gate, classifier, cross-check)."""
        if self.model_ is None:
            return
        for st in self.stages_:
            st.reset()
        self._s = allocate(self.stages_, None, INPUT_FIELDS)
        self._z, self._t_in = self._s["z"], self._s["t_in"]
        self._zview = memoryview(self._z)
        self._steps: list = []  # the compiled chain(s), built at the stream's first sample
        self._estimate = self.stages_[-1].estimate
        self._detected = False

    def step(self, sample: Mapping[str, float], truth: Mapping[str, float] | None = None):
        """Estimate one sample (causal); optionally learn from its truth.

        Parameters
        ----------
        sample : mapping
            Contract sensor columns -> SI values; missing keys or NaN mean "no
            measurement". Other keys (truth, ``true_*``) are ignored.
        truth : mapping, optional
            ``mu``, ``fx_*``, ``fy_*``, ``fz_*`` of this sample (a test rig with force
            hubs): the modules then keep learning on their sliding windows (test, then
            train). Without truth the modules are frozen.

        Returns
        -------
        Estimate
        """
        self._check_fitted()
        if not self._detected:
            check_stream(sample.keys(), self._needs_torque())
            set_present(self.stages_, sample.keys())
            self._steps = compile_steps(self.stages_, self._s)
            self._detected = True
        s = self._s
        try:  # the fast path (a buffer copy); non-numeric values go through the guard's reader
            self._zview[:] = array("d", map(sample.get, CHANNELS, _NANS))
        except (TypeError, ValueError):
            sample_to_array(sample, self._z)
        self._t_in[0] = sample_time(sample)
        for step in self._steps:
            step()
        est = self._estimate(s)
        if truth is not None and self.model_.config.online_learning:
            learn_sample(self.model_, self.stages_, s, truth)
            # an update may replace a module's arrays: the chain holds the old ones
            self._steps = compile_steps(self.stages_, self._s)
        return est

    # ------------------------------------------------------------------ batch
    def predict(self, df: pd.DataFrame) -> pd.DataFrame:
        """Estimate a whole recording (a fresh stream): identical to stepping every row.

        Parameters
        ----------
        df : DataFrame
            Only the whitelisted sensor columns are read.

        Returns
        -------
        DataFrame
            :data:`PREDICT_COLUMNS`.
        """
        self._check_fitted()
        check_stream(sensor_columns(df), self._needs_torque())
        S = run_recording(self.stages_, df)
        out = self.stages_[-1].frame(S, df.index)
        self.reset()
        return out

    def range_report(self, df: pd.DataFrame | Mapping[str, np.ndarray]) -> dict[str, float]:
        """Fraction of samples of ``df`` whose module inputs leave the training ranges.

        Parameters
        ----------
        df : DataFrame or mapping of column name -> 1-D array
            A recording (a fresh stream); only the sensor columns are read.

        Returns
        -------
        dict
            Feature name -> fraction outside (only features with a non-zero fraction).
        """
        self._check_fitted()
        S = run_recording(self.stages_[: n_front(self.model_.config)], df)
        out = self.stages_[-1]
        used, lo, hi = out.used, out.lo, out.hi
        report = {}
        for j, i in enumerate(used):
            col = S["base"][:, i]
            frac = float(np.mean((col < lo[j]) | (col > hi[j])))
            if frac > 0:
                report[BASE_NAMES[i]] = frac
        self.reset()
        return report

    # ------------------------------------------------------------------ persistence
    def save(self, model_dir, force: bool = False):
        """Write the model directory (JSON manifest + one JSON file per module; no pickle)."""
        return save_model(self._model(), model_dir, force=force)

    @classmethod
    def load(cls, model_dir) -> OnlineEstimator:
        """Load a model directory written by :meth:`save`."""
        return cls.from_model(load_model(model_dir))

    def __repr__(self) -> str:
        state = f"{len(self.model_.modules)} modules" if self.model_ is not None else "not fitted"
        return (
            f"OnlineEstimator(feature_set={self.config.feature_set!r}, "
            f"conditioning={self.config.conditioning!r}, roads={self.road_names}, {state})"
        )


__all__ = [
    "LEARNERS",
    "LEARNER_DEFAULTS",
    "PREDICT_COLUMNS",
    "DataContractError",
    "EstimatorConfig",
    "FittedModel",
    "OnlineEstimator",
    "dataset_hash",
    "get_learner",
    "vehicle_from_mapping",
]
