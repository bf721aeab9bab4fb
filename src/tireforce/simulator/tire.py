"""Pacejka Magic Formula tire with load sensitivity, combined slip and friction scaling.

The model is MF 5.2 in the form of Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012),
sec. 4.3.2 (pure slip) and 4.3.3 (combined slip by weighting functions G), without camber,
horizontal/vertical shifts or aligning moment:

* load increment ``dfz = (Fz - Fz0) / Fz0``
* longitudinal: ``Kx = Fz pKx1 exp(pKx3 dfz)``, ``Dx = mu (pDx1 + pDx2 dfz) Fz``,
  ``Fx0 = Dx sin(Cx atan(Bx k - Ex (Bx k - atan(Bx k))))``, ``Bx = Kx / (Cx Dx)``
* lateral: ``Ky = pKy1 Fz0 sin(2 atan(Fz / (pKy2 Fz0)))``, ``Dy = mu (pDy1 + pDy2 dfz) Fz``,
  same sine shape with ``By = Ky / (Cy Dy)``
* combined: ``Fx = Gxa Fx0`` with ``Gxa = cos(rCx1 atan(rBx1 cos(atan(rBx2 k)) a))`` and
  ``Fy = Gyk Fy0`` with ``Gyk = cos(rCy1 atan(rBy1 cos(atan(rBy2 a)) k))``.

The road adhesion coefficient ``mu`` enters as the MF friction scaling factor
``lambda_mu`` (peak force ``mu Fz`` at nominal load); the slip stiffnesses do not depend
on it, so on a slippery road the tire saturates at smaller slip, as measured tires do.

This is deliberately *not* the Dugoff model nor the paper's Eq. 16 load transfer that the
estimator uses (no inverse crime).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources

import numpy as np
from numba import njit

from tireforce.errors import TireforceError
from tireforce.params.vehicle import GRAVITY, VehicleParams
from tireforce.simulator.brush import brush_forces

#: Order of the coefficients in the array the compiled kernel reads.
TIRE_KEYS = (
    "fz_nominal",
    "p_cx1",
    "p_dx1",
    "p_dx2",
    "p_ex1",
    "p_ex2",
    "p_kx1",
    "p_kx3",
    "p_cy1",
    "p_dy1",
    "p_dy2",
    "p_ey1",
    "p_ey2",
    "p_ky1",
    "p_ky2",
    "r_bx1",
    "r_bx2",
    "r_cx1",
    "r_by1",
    "r_by2",
    "r_cy1",
    "model",
    "mu_slide_ratio",
    "slide_slip",
)

#: Structural tire models the compiled kernel dispatches on (the ``model`` key).
TIRE_MODELS = {"mf52": 0, "brush": 1}


@dataclass(frozen=True, slots=True, kw_only=True)
class TireParams:
    """Magic Formula coefficients of one tire (see ``simulator/data/tire_235_55r20.toml``).

    Attributes
    ----------
    fz_nominal : float
        Nominal load Fz0 [N].
    p_cx1 ... r_cy1 : float
        MF coefficients [-] named as in Pacejka (2012); see the module docstring.
    sigma_kappa, sigma_alpha : float
        Longitudinal and lateral relaxation lengths [m].
    model : {"mf52", "brush"}
        Structural model: the Magic Formula of this module, or the brush (Fiala-type) model
        of :mod:`tireforce.simulator.brush`, which reads the same stiffness (``p_kx1``,
        ``p_kx3``, ``p_ky1``, ``p_ky2``) and peak-friction (``p_dx1``, ``p_dx2``) keys.
    mu_slide_ratio : float
        Brush model: sliding over static friction [-] (1: no fall-off after the peak).
    slide_slip : float
        Brush model: theoretical-slip scale of that fall-off [-].
    lambda_ky_front, lambda_ky_rear : float
        Cornering-stiffness scaling per axle [-]; 1 unless the vehicle's front/rear
        stiffness ratio cannot be met by the load dependence alone.
    """

    name: str = "tire"
    fz_nominal: float
    p_cx1: float
    p_dx1: float
    p_dx2: float
    p_ex1: float
    p_ex2: float
    p_kx1: float
    p_kx3: float
    p_cy1: float
    p_dy1: float
    p_dy2: float
    p_ey1: float
    p_ey2: float
    p_ky1: float
    p_ky2: float
    r_bx1: float
    r_bx2: float
    r_cx1: float
    r_by1: float
    r_by2: float
    r_cy1: float
    sigma_kappa: float
    sigma_alpha: float
    lambda_ky_front: float = 1.0
    lambda_ky_rear: float = 1.0
    model: str = "mf52"
    mu_slide_ratio: float = 1.0
    slide_slip: float = 0.2

    def __post_init__(self) -> None:
        if self.model not in TIRE_MODELS:
            raise TireforceError(
                f"tire {self.name!r}: model must be one of {sorted(TIRE_MODELS)}, got {self.model!r}"
            )
        if not (0.0 < self.mu_slide_ratio <= 1.0 and self.slide_slip > 0.0):
            raise TireforceError(
                f"tire {self.name!r}: need 0 < mu_slide_ratio <= 1 and slide_slip > 0"
            )

    def to_array(self) -> np.ndarray:
        """Coefficients in :data:`TIRE_KEYS` order, for the compiled kernel."""
        vals = [
            float(TIRE_MODELS[self.model]) if k == "model" else getattr(self, k) for k in TIRE_KEYS
        ]
        return np.array(vals, dtype=np.float64)

    def to_dict(self) -> dict:
        """All fields as a plain dict (for the JSON sidecar)."""
        return asdict(self)


def load_tire(name: str = "tire_235_55r20") -> TireParams:
    """Load a shipped tire coefficient set from ``simulator/data/<name>.toml``.

    Parameters
    ----------
    name : str
        File stem of the coefficient set.

    Returns
    -------
    TireParams
    """
    try:
        text = resources.files("tireforce.simulator").joinpath("data", f"{name}.toml").read_text()
    except FileNotFoundError:
        raise TireforceError(f"unknown tire coefficient set {name!r}") from None
    table = tomllib.loads(text)["tire"]
    known = {f.name for f in fields(TireParams)}
    unknown = set(table) - known
    if unknown:
        raise TireforceError(f"tire set {name!r}: unknown key(s) {sorted(unknown)}")
    return TireParams(**table)


def _sin2atan(x: float) -> float:
    return 2.0 * x / (1.0 + x * x)  # sin(2 atan x)


def tune_to_vehicle(tire: TireParams, vehicle: VehicleParams) -> TireParams:
    """Solve the stiffness coefficients so the tire matches the vehicle file.

    With the static loads ``Fz_f = m g b / (2 l)`` and ``Fz_r = m g a / (2 l)`` per tire,
    ``Ky(Fz) = pKy1 Fz0 sin(2 atan(Fz / (pKy2 Fz0)))`` must give the vehicle's
    ``cornering_stiffness_front`` at ``Fz_f`` and ``cornering_stiffness_rear`` at ``Fz_r``.
    Writing ``x = Fz / (pKy2 Fz0)`` and ``L = Fz_f / Fz_r``, ``R = C_f / C_r``, the ratio
    condition is ``L (1 + x_r^2) / (1 + L^2 x_r^2) = R``, so
    ``x_r^2 = (L - R) / (R L^2 - L)``; then ``pKy1`` follows from ``C_f``. When no solution
    exists (``R`` outside ``(1, L)`` for a front-heavy ratio) ``pKy2`` is kept and per-axle
    scalings ``lambda_ky`` make both stiffnesses exact. ``pKx1`` is set so that
    ``Kx(Fz0) = longitudinal_stiffness``.

    Parameters
    ----------
    tire : TireParams
        Starting coefficient set.
    vehicle : VehicleParams
        Vehicle with the target stiffnesses [N/rad] and [N].

    Returns
    -------
    TireParams
        The tuned set.
    """
    l = vehicle.wheelbase
    fz_f = vehicle.mass * GRAVITY * vehicle.b / (2 * l)
    fz_r = vehicle.mass * GRAVITY * vehicle.a / (2 * l)
    c_f, c_r = vehicle.cornering_stiffness_front, vehicle.cornering_stiffness_rear
    fz0 = tire.fz_nominal
    big_l, big_r = fz_f / fz_r, c_f / c_r
    lam_f = lam_r = 1.0
    denom = big_r * big_l**2 - big_l
    y = (big_l - big_r) / denom if denom != 0 else -1.0
    if y > 0 and min(big_l, 1 / big_l) < big_r < max(big_l, 1 / big_l):
        x_r = math.sqrt(y)
        p_ky2 = fz_r / (x_r * fz0)
        p_ky1 = c_f / (fz0 * _sin2atan(fz_f / (p_ky2 * fz0)))
    else:
        p_ky2 = tire.p_ky2
        p_ky1 = tire.p_ky1
        lam_f = c_f / (p_ky1 * fz0 * _sin2atan(fz_f / (p_ky2 * fz0)))
        lam_r = c_r / (p_ky1 * fz0 * _sin2atan(fz_r / (p_ky2 * fz0)))
    p_kx1 = vehicle.longitudinal_stiffness / fz0
    return replace(
        tire, p_ky1=p_ky1, p_ky2=p_ky2, p_kx1=p_kx1, lambda_ky_front=lam_f, lambda_ky_rear=lam_r
    )


@njit(cache=True, error_model="numpy")
def mf_forces(kappa, alpha, fz, mu, tp, lam_ky):
    """Combined-slip Magic Formula forces of one tire (compiled scalar kernel).

    Parameters
    ----------
    kappa : float
        Longitudinal slip ratio [-], positive when driving.
    alpha : float
        Slip angle [rad], ISO sign: positive alpha gives positive (leftward) Fy.
    fz : float
        Vertical load [N]; no force for ``fz <= 0``.
    mu : float
        Road adhesion coefficient, used as friction scaling lambda_mu [-].
    tp : ndarray
        Coefficients in :data:`TIRE_KEYS` order.
    lam_ky : float
        Cornering-stiffness scaling of this axle [-].

    Returns
    -------
    fx, fy : float
        Longitudinal and lateral force in the wheel frame [N].
    """
    if fz <= 0.0:
        return 0.0, 0.0
    fz0 = tp[0]
    dfz = (fz - fz0) / fz0
    # --- pure longitudinal slip
    cx = tp[1]
    dx = mu * (tp[2] + tp[3] * dfz) * fz
    ex = min(tp[4] + tp[5] * dfz, 1.0)
    kx = fz * tp[6] * math.exp(tp[7] * dfz)
    bx = kx / (cx * dx + 1e-9)
    bk = bx * kappa
    fx0 = dx * math.sin(cx * math.atan(bk - ex * (bk - math.atan(bk))))
    # --- pure lateral slip
    cy = tp[8]
    dy = mu * (tp[9] + tp[10] * dfz) * fz
    ey = min(tp[11] + tp[12] * dfz, 1.0)
    xk = fz / (tp[14] * fz0)
    ky = lam_ky * tp[13] * fz0 * 2.0 * xk / (1.0 + xk * xk)  # sin(2 atan x) = 2x / (1 + x^2)
    by = ky / (cy * dy + 1e-9)
    ba = by * alpha
    fy0 = dy * math.sin(cy * math.atan(ba - ey * (ba - math.atan(ba))))
    # --- combined slip weighting (MF 5.2, Pacejka 2012 eq. 4.E50-4.E67, no shifts)
    # cos(atan y) = 1 / sqrt(1 + y^2)
    bxa = tp[15] / math.sqrt(1.0 + (tp[16] * kappa) ** 2)
    gxa = math.cos(tp[17] * math.atan(bxa * alpha))
    byk = tp[18] / math.sqrt(1.0 + (tp[19] * alpha) ** 2)
    gyk = math.cos(tp[20] * math.atan(byk * kappa))
    return gxa * fx0, gyk * fy0


@njit(cache=True, error_model="numpy")
def tire_forces(kappa, alpha, fz, mu, tp, lam_ky):
    """Forces of one tire by its structural model (``tp[21]``: 0 Magic Formula, 1 brush).

    Same arguments and returns as :func:`mf_forces`.
    """
    if tp[21] > 0.5:
        return brush_forces(kappa, alpha, fz, mu, tp, lam_ky)
    return mf_forces(kappa, alpha, fz, mu, tp, lam_ky)


def magic_formula(kappa, alpha, fz, mu, tire: TireParams, *, axle: str = "front"):
    """Vectorised tire forces of the tire's structural model (for tests and plots).

    Parameters
    ----------
    kappa : array_like
        Slip ratio [-].
    alpha : array_like
        Slip angle [rad].
    fz : array_like
        Vertical load [N].
    mu : array_like
        Road adhesion coefficient [-].
    tire : TireParams
        Coefficients.
    axle : {"front", "rear"}
        Which axle's stiffness scaling to use.

    Returns
    -------
    fx, fy : ndarray
        Forces in the wheel frame [N].
    """
    k, a, z, m = np.broadcast_arrays(
        np.asarray(kappa, float),
        np.asarray(alpha, float),
        np.asarray(fz, float),
        np.asarray(mu, float),
    )
    tp = tire.to_array()
    lam = tire.lambda_ky_front if axle == "front" else tire.lambda_ky_rear
    fx = np.empty(k.shape)
    fy = np.empty(k.shape)
    for i in np.ndindex(k.shape):
        fx[i], fy[i] = tire_forces(float(k[i]), float(a[i]), float(z[i]), float(m[i]), tp, lam)
    return fx, fy


def cornering_stiffness(tire: TireParams, fz: float, *, axle: str = "front") -> float:
    """Cornering stiffness dFy/dalpha at zero slip [N/rad] by a central difference."""
    h = 1e-5
    _, fp = magic_formula(0.0, h, fz, 1.0, tire, axle=axle)
    _, fm = magic_formula(0.0, -h, fz, 1.0, tire, axle=axle)
    return float((fp - fm) / (2 * h))
