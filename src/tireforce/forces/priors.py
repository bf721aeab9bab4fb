"""Physics prior of the vertical-force modules: they learn the residual over Eq. (16).

Beyond the paper. The paper's Fz modules map sensor features straight to loads; with little
or unfamiliar training data (another vehicle, simulator or tire) such a map can be worse than
the quasi-static load transfer the paper itself writes down (Eq. 16 / S29). With the
``physics`` prior each Fz module predicts

    Fz = Fz_Eq16(a_x, a_y) + SOFNN(x),

trained on the residual Fz - Fz_Eq16 (suspension transients, roll-centre and pitch effects
Eq. 16 ignores), with Fz_Eq16 from :func:`tireforce.physics.load_transfer.vertical_loads_one`.
The network is a normalised fuzzy system: far from the training data its output is the
residual of the nearest rules (bounded by the training residuals), not zero. The prior
uses only module inputs (the filtered a_x, a_y), never truth.

Priors for Fy (steady-state axle forces split by load) and Fx (m a_x split by load) were
tried and are not used: the Fy prior made the road types look alike to the planar-equation
road check, which then picked worse modules, and the Fx prior adds the accelerometer's noise
and pitch tilt to the small longitudinal forces of steady driving.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import njit

from tireforce.errors import ModelFileError
from tireforce.physics.load_transfer import load_transfer_params, vertical_loads_one

PRIOR_KINDS = ("none", "physics")
_VEHICLE_KEYS = ("mass", "a", "b", "cg_height", "track_front", "track_rear")


@njit(cache=True)
def load_transfer_kernel(x, i_ax, i_ay, prm, out):  # pragma: no cover - numba
    """Eq. (16) vertical loads [N] of one module input ``x`` into ``out`` (4,)."""
    vertical_loads_one(x[i_ax], x[i_ay], prm, out)


@njit(cache=True)
def _load_transfer_rows(X, i_ax, i_ay, prm, out):  # pragma: no cover - numba
    for k in range(X.shape[0]):
        load_transfer_kernel(X[k], i_ax, i_ay, prm, out[k])


class LoadTransferPrior:
    """The Eq. (16) prior of a vertical-force module.

    Parameters
    ----------
    inputs : sequence of str
        Input names of the module; must contain ``ax`` and ``ay`` [m/s^2].
    vehicle : VehicleParams or mapping
        mass [kg], a, b, cg_height, track_front, track_rear [m].
    """

    kind = "physics"

    def __init__(self, inputs: Sequence[str], vehicle: Any) -> None:
        inputs = tuple(inputs)
        for name in ("ax", "ay"):
            if name not in inputs:
                raise ValueError(f"the load-transfer prior needs the module input {name!r}")
        if isinstance(vehicle, Mapping):
            self.vehicle = {k: float(vehicle[k]) for k in _VEHICLE_KEYS}
        else:
            self.vehicle = {k: float(getattr(vehicle, k)) for k in _VEHICLE_KEYS}
        self._i_ax = inputs.index("ax")
        self._i_ay = inputs.index("ay")
        self._prm = load_transfer_params(self.vehicle)
        self._out = np.empty(4)

    def one(self, x: np.ndarray) -> np.ndarray:
        """Prior of one sample, shape (4,) [N] (a reused buffer: copy to keep it)."""
        load_transfer_kernel(x, self._i_ax, self._i_ay, self._prm, self._out)
        return self._out

    def batch(self, X: np.ndarray) -> np.ndarray:
        """Prior of every row of ``X`` (n, d), shape (n, 4) [N] (the same kernel as one())."""
        X = np.ascontiguousarray(X, dtype=float)
        out = np.empty((len(X), 4))
        _load_transfer_rows(X, self._i_ax, self._i_ay, self._prm, out)
        return out

    def kernel_args(self) -> tuple[int, int, np.ndarray]:
        """What the compiled kernels of :meth:`one` take besides the sample: the module-input
        indices of a_x and a_y and the Eq. (16) parameter array (the force stage's compiled
        step calls the same kernel)."""
        return self._i_ax, self._i_ay, self._prm

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description (inverse of :func:`prior_from_dict`)."""
        return {"kind": self.kind, "direction": "fz", "vehicle": dict(self.vehicle)}


def make_prior(kind: str, direction: str, inputs: Sequence[str], vehicle: Any):
    """The prior of a force module: Eq. (16) for ``fz`` with ``kind="physics"``, else ``None``."""
    if kind not in PRIOR_KINDS:
        raise ValueError(f"force prior must be one of {PRIOR_KINDS}, got {kind!r}")
    if kind == "none" or direction != "fz":
        return None
    return LoadTransferPrior(inputs, vehicle)


def prior_from_dict(data: Mapping[str, Any] | None, inputs: Sequence[str]):
    """Restore a prior stored by :meth:`LoadTransferPrior.to_dict` (``None``: no prior)."""
    if data is None:
        return None
    try:
        if data["kind"] != "physics" or data.get("direction", "fz") != "fz":
            raise ModelFileError(f"unknown force prior {data!r}")
        return LoadTransferPrior(inputs, data["vehicle"])
    except (KeyError, ValueError) as exc:
        raise ModelFileError(f"invalid force prior description: {exc}") from None
