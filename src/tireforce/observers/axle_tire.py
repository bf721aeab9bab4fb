"""Axle lateral tire model (brush / Fiala) with a load-dependent stiffness, and its identification.

The sideslip observer (:mod:`tireforce.observers.sideslip`) needs, per axle, the lateral force
as a function of the axle slip angle, and the inverse. The model is the brush (Fiala) tire
with a parabolic pressure distribution, Pacejka (2012) sec. 3.2.3, Eq. (3.61) with the
slip written as t = tan(alpha):

    z = C |t| / (3 F_peak),   F_y = sign(t) F_peak (1 - (1 - z)^3)   for z < 1,
    F_y = sign(t) F_peak                                               for z >= 1,

which is the polynomial F_y = C t - C^2 t |t| / (3 F_peak) + C^3 t^3 / (27 F_peak^2)
(slope C at t = 0, saturation at t_sl = 3 F_peak / C). The inverse is closed-form,
t = 3 F_peak (1 - (1 - |F|/F_peak)^(1/3)) / C.

Axle quantities: F_peak = d mu F_z,axle (``peak_factor`` d, identified), and the axle
cornering stiffness C = 2 C_tire(F_z,axle / 2) with the quadratic load dependence of the
cornering stiffness per tire (Milliken & Milliken 1995, ch. 2; Dixon 1996),

    C_tire(F_z) = k1 F_z - k2 F_z^2,

so that a heavier axle has a smaller stiffness per unit load. k1 [1/rad] and k2
[1/(N rad)] are a property of the tire family, identified from training recordings by
:func:`identify_axle_tire`; they carry over to another vehicle through its axle loads.
Nothing is copied from the vehicle file's cornering stiffness.

The scalar kernels are numba-compiled (``cache=True``) so that the observer kernel calls
the same arithmetic that the identification fits.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
from numba import njit

from tireforce.errors import TireforceError
from tireforce.params.vehicle import GRAVITY
from tireforce.physics.kinematics import slip_angle, steer_per_wheel, wheel_centre_velocity
from tireforce.physics.load_transfer import vertical_loads

#: Columns :func:`identify_axle_tire` needs in every training recording (sensors and truth).
IDENTIFY_COLUMNS = ("t", "ay", "ax", "yaw_rate", "delta_fl", "delta_fr", "mu", "true_u",
                    "true_v", "true_yaw_rate", "true_roll", "true_pitch", "true_ax",
                    "true_ay")  # fmt: skip

#: Version of the JSON layout of :class:`AxleTireModel`.
MODEL_VERSION = 1

#: Range of the identified within-axle load exponents (:func:`identify_split_exponents`) [-].
SPLIT_EXPONENT_RANGE = (-1.0, 2.0)
#: Axle utilisation |F_y,axle| / (mu F_z,axle) below which a sample identifies the split
#: exponent (the linear range, where the stiffness and not the peak sets the split) [-].
SPLIT_MAX_UTILISATION = 0.5
#: Smallest axle force, as a fraction of the axle load, that identifies the split [-].
SPLIT_MIN_FORCE = 0.02

#: Lower bound of the stiffness per unit load, as a fraction of k1 (keeps C > 0 far outside
#: the identified load range).
_MIN_STIFFNESS_FRACTION = 0.2


@njit(cache=True)
def axle_cornering_stiffness(fz_axle, k1, k2):
    """Axle cornering stiffness 2 C_tire(F_z/2), C_tire = k1 F_z - k2 F_z^2 [N/rad].

    Parameters
    ----------
    fz_axle : float
        Vertical load of the axle [N].
    k1 : float
        Stiffness per unit load at zero load [1/rad].
    k2 : float
        Quadratic load coefficient [1/(N rad)].
    """
    fz = max(fz_axle, 0.0) * 0.5
    c = k1 * fz - k2 * fz * fz
    return 2.0 * max(c, _MIN_STIFFNESS_FRACTION * k1 * fz)


@njit(cache=True)
def brush_force(t, stiffness, peak):
    """Brush-model lateral force of slip t = tan(alpha) (Pacejka 2012, Eq. 3.61) [N].

    Parameters
    ----------
    t : float
        tan of the slip angle [-] (positive alpha gives a positive force, ISO 8855).
    stiffness : float
        Cornering stiffness C [N/rad].
    peak : float
        Peak force F_peak = d mu F_z > 0 [N].
    """
    z = stiffness * abs(t) / (3.0 * peak)
    if z >= 1.0:
        return math.copysign(peak, t)
    w = 1.0 - z
    return math.copysign(peak * (1.0 - w * w * w), t)


@njit(cache=True)
def brush_slope(t, stiffness, peak):
    """dF_y/dt of :func:`brush_force`: C (1 - z)^2 below saturation, 0 beyond [N]."""
    z = stiffness * abs(t) / (3.0 * peak)
    if z >= 1.0:
        return 0.0
    w = 1.0 - z
    return stiffness * w * w


@njit(cache=True)
def brush_inverse(force, stiffness, peak):
    """Slip t = tan(alpha) that gives ``force`` (inverse of :func:`brush_force`).

    Returns NaN when |force| >= peak (the tire is saturated: the slip is not determined).
    """
    q = abs(force) / peak
    if not q < 1.0:
        return math.nan
    z = 1.0 - (1.0 - q) ** (1.0 / 3.0)
    return math.copysign(3.0 * peak * z / stiffness, force)


@njit(cache=True)
def _mf_phi(bt, shape_e):
    return bt - shape_e * (bt - math.atan(bt))


@njit(cache=True)
def mf_force(t, stiffness, peak, shape_c, shape_e):
    """Magic-Formula-like axle force (Pacejka 2012, Eq. 4.49 without shifts) [N].

    F = D sin(C_s atan(B t - E (B t - atan(B t)))), D = ``peak``, C_s = ``shape_c``,
    E = ``shape_e``, B = stiffness / (C_s D) (slope ``stiffness`` at t = 0). Beyond the peak
    (C_s atan(.) >= pi/2) the force is held at D: the observer never uses the falling branch.
    """
    b = stiffness / (shape_c * peak)
    arg = shape_c * math.atan(_mf_phi(b * abs(t), shape_e))
    if arg >= 0.5 * math.pi:
        return math.copysign(peak, t)
    return math.copysign(peak * math.sin(arg), t)


@njit(cache=True)
def mf_slope(t, stiffness, peak, shape_c, shape_e):
    """dF/dt of :func:`mf_force` (0 at and beyond the peak) [N]."""
    b = stiffness / (shape_c * peak)
    bt = b * abs(t)
    phi = _mf_phi(bt, shape_e)
    arg = shape_c * math.atan(phi)
    if arg >= 0.5 * math.pi:
        return 0.0
    dphi = b * (1.0 - shape_e * (1.0 - 1.0 / (1.0 + bt * bt)))
    return peak * math.cos(arg) * shape_c / (1.0 + phi * phi) * dphi


@njit(cache=True)
def mf_inverse(force, stiffness, peak, shape_c, shape_e):
    """Slip t >= 0 branch inverse of :func:`mf_force` by bisection (NaN at/beyond the peak)."""
    q = abs(force) / peak
    if not q < 1.0:
        return math.nan
    b = stiffness / (shape_c * peak)
    # the peak: phi(B t) = tan(pi / (2 C_s)); phi is increasing for E <= 1
    phi_peak = math.tan(0.5 * math.pi / shape_c) if shape_c > 1.0 else 1e6
    lo, hi = 0.0, 1.0
    while _mf_phi(hi, shape_e) < phi_peak and hi < 1e6:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _mf_phi(mid, shape_e) < phi_peak:
            lo = mid
        else:
            hi = mid
    bt_hi = lo
    target = math.asin(q) / shape_c  # atan(phi) at the force
    phi_t = math.tan(target)
    lo, hi = 0.0, bt_hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _mf_phi(mid, shape_e) < phi_t:
            lo = mid
        else:
            hi = mid
    return math.copysign(0.5 * (lo + hi) / b, force)


#: Axle model forms: 0 brush (Fiala), 1 Magic-Formula-like.
FORMS = ("brush", "mf")


@njit(cache=True)
def axle_force(t, stiffness, peak, form, shape_c, shape_e):
    """Force of the axle model of ``form`` (0 brush, 1 MF-like) [N]."""
    if form == 0:
        return brush_force(t, stiffness, peak)
    return mf_force(t, stiffness, peak, shape_c, shape_e)


@njit(cache=True)
def axle_slope(t, stiffness, peak, form, shape_c, shape_e):
    """dF/dt of :func:`axle_force` [N]."""
    if form == 0:
        return brush_slope(t, stiffness, peak)
    return mf_slope(t, stiffness, peak, shape_c, shape_e)


@njit(cache=True)
def axle_inverse(force, stiffness, peak, form, shape_c, shape_e):
    """Slip t that gives ``force`` under :func:`axle_force` (NaN when saturated)."""
    if form == 0:
        return brush_inverse(force, stiffness, peak)
    return mf_inverse(force, stiffness, peak, shape_c, shape_e)


@njit(cache=True)
def relaxed_slip(alpha, u, dt, relaxation_length, out):
    """First-order relaxation of the slip, d alpha'/dt = (u / sigma)(alpha - alpha'), exact
    per step for piecewise-constant input (Pacejka 2012, Eq. 7.9); sigma = 0 copies."""
    out[0] = alpha[0]
    for i in range(1, alpha.shape[0]):
        if relaxation_length <= 0.0:
            out[i] = alpha[i]
        else:
            g = 1.0 - math.exp(-max(u[i], 0.0) * dt / relaxation_length)
            out[i] = out[i - 1] + g * (alpha[i] - out[i - 1])


@njit(cache=True)
def _axle_forces(t, fz, mu, k1, k2, peak_factor, form, shape_c, shape_e, out):
    for i in range(t.shape[0]):
        c = axle_cornering_stiffness(fz[i], k1, k2)
        out[i] = axle_force(t[i], c, peak_factor * mu[i] * fz[i], form, shape_c, shape_e)


def axle_forces(tan_alpha, fz_axle, mu, k1, k2, peak_factor, form=0, shape_c=1.3, shape_e=0.0):
    """Vectorised :func:`axle_force` of an axle with the load-dependent stiffness [N].

    Parameters
    ----------
    tan_alpha, fz_axle, mu : array_like
        Slip tan(alpha) [-], axle load [N] and road friction [-] (broadcast together).
    k1, k2, peak_factor : float
        Tire-family parameters (see the module docstring).
    form : int
        0 brush, 1 MF-like.
    shape_c, shape_e : float
        MF shape factors C_s, E (``form`` 1 only).
    """
    t, fz, m = (np.ascontiguousarray(a, dtype=float).ravel() for a in np.broadcast_arrays(
        tan_alpha, fz_axle, mu))  # fmt: skip
    out = np.empty_like(t)
    _axle_forces(t, fz, m, float(k1), float(k2), float(peak_factor), int(form), float(shape_c),
                 float(shape_e), out)  # fmt: skip
    return out.reshape(np.shape(np.broadcast(tan_alpha, fz_axle, mu)))


@dataclass(frozen=True, slots=True, kw_only=True)
class AxleTireModel:
    """Identified axle tire family and body gravity-compensation gains.

    Attributes
    ----------
    k1 : float
        Cornering stiffness per unit load at zero load [1/rad].
    k2 : float
        Quadratic load coefficient of the cornering stiffness [1/(N rad)].
    peak_factor : float
        d in F_peak = d mu F_z [-].
    roll_gradient : float
        Body roll per lateral acceleration, phi = k_phi a_y [rad/(m/s^2)].
    pitch_gradient : float
        Body pitch per longitudinal acceleration, theta = -k_theta a_x [rad/(m/s^2)].
    sigma_force_abs, sigma_force_rel : float
        Fit residual of the axle force, sigma = s_abs + s_rel |F| [N], [-].
    form : {"brush", "mf"}
        Axle model form.
    shape_c, shape_e : float
        MF shape factors C_s (1 < C_s < 2) and E (<= 1); unused by the brush form.
    relaxation_length : float
        Lateral relaxation length of the axle, lag tau = sigma / u (Pacejka 2012, sec. 7.2) [m].
    n_samples : int
        Samples the fit used.
    split_exponent_front, split_exponent_rear : float or None
        Local load exponent p of the cornering stiffness within the axle, C ~ Fz^p between
        its left and right wheels (:func:`identify_split_exponents`) [-]; None: not
        identified (the training runs had no per-wheel forces).
    """

    k1: float
    k2: float
    peak_factor: float
    roll_gradient: float
    pitch_gradient: float
    sigma_force_abs: float
    sigma_force_rel: float
    form: str = "brush"
    shape_c: float = 1.3
    shape_e: float = 0.0
    relaxation_length: float = 0.0
    n_samples: int = 0
    split_exponent_front: float | None = None
    split_exponent_rear: float | None = None
    version: int = MODEL_VERSION

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise TireforceError(f"axle tire model: form must be one of {FORMS}")
        if not (1.0 < self.shape_c < 2.0 and self.shape_e <= 1.0):
            raise TireforceError("axle tire model: need 1 < shape_c < 2 and shape_e <= 1")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "form" or (f.name.startswith("split_exponent") and v is None):
                continue
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise TireforceError(f"axle tire model: {f.name} must be a finite number")
        if self.k1 <= 0 or self.peak_factor <= 0:
            raise TireforceError("axle tire model: k1 and peak_factor must be positive")
        for v in (self.split_exponent_front, self.split_exponent_rear):
            if v is not None and not SPLIT_EXPONENT_RANGE[0] <= v <= SPLIT_EXPONENT_RANGE[1]:
                raise TireforceError(
                    f"axle tire model: split exponents must lie in {SPLIT_EXPONENT_RANGE}"
                )
        if self.sigma_force_abs < 0 or self.sigma_force_rel < 0:
            raise TireforceError("axle tire model: the force sigmas must be >= 0")
        if self.version != MODEL_VERSION:
            raise TireforceError(
                f"axle tire model version {self.version} (this tireforce reads {MODEL_VERSION})"
            )

    def to_dict(self) -> dict:
        """JSON-safe dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> AxleTireModel:
        """Validated model from :meth:`to_dict` output."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise TireforceError(f"axle tire model: unknown key(s) {sorted(unknown)}")
        return cls(**data)

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON (no pickle)."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> AxleTireModel:
        """Read and validate a JSON model file."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise TireforceError(f"cannot read axle tire model {path}: {exc}") from None
        if not isinstance(data, dict):
            raise TireforceError(f"axle tire model {path}: not a JSON object")
        return cls.from_dict(data)

    def stiffness(self, fz_axle: float) -> float:
        """Axle cornering stiffness at axle load ``fz_axle`` [N/rad]."""
        return float(axle_cornering_stiffness(float(fz_axle), self.k1, self.k2))


def _savgol(y: np.ndarray, dt: float, window: float, deriv: int = 0) -> np.ndarray:
    """Savitzky-Golay smoothing (quadratic) over ``window`` seconds (offline, non-causal)."""
    from scipy.signal import savgol_filter  # identification only: `estimate` never loads it

    n = max(5, int(round(window / dt)) | 1)
    return savgol_filter(y, n, 2, deriv=deriv, delta=dt, mode="interp")


def _gradient(y: np.ndarray, x: np.ndarray) -> float:
    """Least-squares slope of y = k x through the origin."""
    den = float(np.dot(x, x))
    return float(np.dot(x, y) / den) if den > 0 else 0.0


def identify_axle_tire(
    recordings, vehicle, *, form: str = "brush", min_speed: float = 5.0, smoothing: float = 0.1
) -> AxleTireModel:
    """Fit the axle tire family and the roll/pitch gradients from training recordings.

    For every sample with u >= ``min_speed``:

    * the **axle forces** come from the planar equations (paper Eqs. 1-3 / S17-S19 with the
      longitudinal forces neglected): F_yr = (m a_y a - I_z r_dot) / l and
      F_yf cos(delta) = (m a_y b + I_z r_dot) / l, with a_y the *sensor* lateral acceleration
      compensated for roll (a_y,m / (1 + g k_phi)) and r_dot the derivative of the *sensor*
      yaw rate (Savitzky-Golay, ``smoothing`` seconds, offline);
    * the **kinematic slip angle** of each axle is the mean of its two wheels' slip angles
      (S21/S22, :mod:`tireforce.physics.kinematics`) from the recorded velocity ``true_u``,
      ``true_v``, ``true_yaw_rate`` (a test car's optical sideslip sensor / INS);
    * the slip is lagged by the tire relaxation (:func:`relaxed_slip`); its length is chosen
      on a 0.05 m grid from 0 to 1.5 m by the force residual;
    * the axle loads are Eq. 16 / S29 (:func:`tireforce.physics.load_transfer.vertical_loads`)
      summed per axle; the friction is the recording's ``mu``.

    (k1, k2, d) minimise the squared force error of both axles (scipy ``least_squares``);
    the residual gives the force noise sigma = s_abs + s_rel |F|. The roll and pitch
    gradients are least-squares slopes of ``true_roll`` on ``true_ay`` and ``true_pitch``
    on ``-true_ax``.

    Parameters
    ----------
    recordings : sequence of DataFrame
        Training runs with the sensor columns and ``mu``, ``true_u``, ``true_v``,
        ``true_yaw_rate``, ``true_roll``, ``true_pitch``, ``true_ax``, ``true_ay``.
    vehicle : VehicleParams
        The vehicle the recordings were made with (mass, inertia, geometry).
    form : {"brush", "mf"}
        Axle model form; ``mf`` also fits the shape factors C_s and E.
    min_speed : float
        Samples slower than this are not used [m/s].
    smoothing : float
        Window of the offline smoothing and differentiation [s].

    Returns
    -------
    AxleTireModel
    """
    need = IDENTIFY_COLUMNS
    recordings = list(recordings)
    if not recordings:
        raise TireforceError("identify_axle_tire: no recordings")
    roll_x, roll_y, pitch_x, pitch_y = [], [], [], []
    for df in recordings:
        missing = [c for c in need if c not in df.columns]
        if missing:
            raise TireforceError(f"identify_axle_tire: recording lacks column(s) {missing}")
        roll_x.append(df["true_ay"].to_numpy(float))
        roll_y.append(df["true_roll"].to_numpy(float))
        pitch_x.append(-df["true_ax"].to_numpy(float))
        pitch_y.append(df["true_pitch"].to_numpy(float))
    k_phi = _gradient(np.concatenate(roll_y), np.concatenate(roll_x))
    k_theta = _gradient(np.concatenate(pitch_y), np.concatenate(pitch_x))
    m, iz, a, b, l = vehicle.mass, vehicle.yaw_inertia, vehicle.a, vehicle.b, vehicle.wheelbase
    runs = []  # per run: axle slip angles (n, 2), forces (n, 2), loads (n, 2), mu, u, dt, mask
    for df in recordings:
        t = df["t"].to_numpy(float)
        dt = float(np.median(np.diff(t)))
        fill = {c: df[c].interpolate(limit_direction="both").to_numpy(float)
                for c in ("ax", "ay", "yaw_rate", "delta_fl", "delta_fr")}  # fmt: skip
        ay = _savgol(fill["ay"], dt, smoothing) / (1.0 + GRAVITY * k_phi)
        ax = _savgol(fill["ax"], dt, smoothing) / (1.0 + GRAVITY * k_theta)
        r_dot = _savgol(fill["yaw_rate"], dt, smoothing, deriv=1)
        delta = 0.5 * (fill["delta_fl"] + fill["delta_fr"])
        steer = steer_per_wheel(fill["delta_fl"], fill["delta_fr"])
        u = df["true_u"].to_numpy(float)
        vx, vy = wheel_centre_velocity(
            u, df["true_v"].to_numpy(float), df["true_yaw_rate"].to_numpy(float), steer,
            vehicle.wheel_x, vehicle.wheel_y,
        )  # fmt: skip
        alpha = slip_angle(vx, vy)
        fz = vertical_loads(ax, ay, vehicle)
        mu = df["mu"].to_numpy(float)
        runs.append(
            (
                np.column_stack([alpha[:, :2].mean(axis=1), alpha[:, 2:].mean(axis=1)]),
                np.column_stack(
                    [(m * ay * b + iz * r_dot) / (l * np.cos(delta)), (m * ay * a - iz * r_dot) / l]
                ),
                np.column_stack([fz[:, :2].sum(axis=1), fz[:, 2:].sum(axis=1)]),
                mu,
                u,
                dt,
                (u >= min_speed) & np.isfinite(mu),
            )
        )
    n_used = 2 * sum(int(r[-1].sum()) for r in runs)
    if n_used < 50:
        raise TireforceError(
            f"identify_axle_tire: only {n_used} usable samples (u >= {min_speed} m/s)"
        )
    if form not in FORMS:
        raise TireforceError(f"identify_axle_tire: form must be one of {FORMS}")
    code = FORMS.index(form)

    def stack(relax):
        """Masked, stacked (tan alpha_lagged, F, Fz, mu) of both axles for a relaxation length."""
        cols = [[], [], [], []]
        for alpha, force, fz, mu, u, dt, ok in runs:
            for j in range(2):
                lagged = np.empty_like(u)
                relaxed_slip(alpha[:, j], u, dt, relax, lagged)
                cols[0].append(np.tan(lagged[ok]))
                cols[1].append(force[ok, j])
                cols[2].append(fz[ok, j])
                cols[3].append(mu[ok])
        return [np.concatenate(c) for c in cols]

    def fit(relax, x0):
        t_all, f_all, fz_all, mu_all = stack(relax)
        fz_ref = float(np.mean(fz_all)) / 2.0  # per tire, scales k2

        def residual(p):
            c, e = (p[3], p[4]) if code == 1 else (1.3, 0.0)
            return axle_forces(t_all, fz_all, mu_all, p[0], p[1] / fz_ref, p[2], code, c, e) - f_all

        from scipy.optimize import least_squares  # identification only

        lo, hi = [0.5, -20.0, 0.3], [100.0, 50.0, 2.0]
        if code == 1:
            lo, hi = lo + [1.05, -3.0], hi + [1.95, 0.95]
        sol = least_squares(residual, x0=x0, bounds=(lo, hi), loss="soft_l1", f_scale=200.0)
        return sol.x, residual(sol.x), f_all, fz_ref

    # (k1, k2, d[, C_s, E]) without lag, then the relaxation length on a grid with those
    # fixed, then the refit at the chosen length
    x0 = [15.0, 2.0, 1.0] + ([1.3, 0.0] if code == 1 else [])
    p0, _, _, _ = fit(0.0, x0)
    grid = np.arange(0.0, 1.51, 0.05)
    cost = []
    for relax in grid:
        t_all, f_all, fz_all, mu_all = stack(relax)
        fz_ref = float(np.mean(fz_all)) / 2.0
        c, e = (p0[3], p0[4]) if code == 1 else (1.3, 0.0)
        res = axle_forces(t_all, fz_all, mu_all, p0[0], p0[1] / fz_ref, p0[2], code, c, e) - f_all
        cost.append(float(np.mean(np.minimum(res**2, 1e6))))
    relax = float(grid[int(np.argmin(cost))])
    p, res, f_all, fz_ref = fit(relax, p0)
    k1, k2n, d = (float(v) for v in p[:3])
    shape_c, shape_e = (float(p[3]), float(p[4])) if code == 1 else (1.3, 0.0)
    design = np.column_stack([np.ones_like(f_all), np.abs(f_all)])
    coef, *_ = np.linalg.lstsq(design, np.abs(res) * math.sqrt(math.pi / 2.0), rcond=None)
    return AxleTireModel(
        k1=k1,
        k2=k2n / fz_ref,
        peak_factor=d,
        roll_gradient=k_phi,
        pitch_gradient=k_theta,
        sigma_force_abs=float(max(coef[0], 10.0)),
        sigma_force_rel=float(max(coef[1], 0.0)),
        form=form,
        shape_c=shape_c,
        shape_e=shape_e,
        relaxation_length=relax,
        n_samples=int(f_all.size),
        **split_exponents(recordings, min_speed=min_speed),
    )


#: Per-wheel truth columns :func:`identify_split_exponents` needs (force hubs).
SPLIT_COLUMNS = tuple(f"f{d}_{w}" for d in ("y", "z") for w in ("fl", "fr", "rl", "rr"))


def identify_split_exponents(recordings, *, min_speed: float = 5.0, min_samples: int = 200):
    """Within-axle load exponent of the cornering stiffness, per axle, from per-wheel forces.

    In the linear range a tire's lateral force is C(F_z) alpha, and the two wheels of an
    axle run at nearly the same slip angle, so the left wheel carries the share
    s = C(F_z,l) / (C(F_z,l) + C(F_z,r)) of the axle force. With the local power law
    C ~ F_z^p (Pacejka 2012, eq. 4.E25 is flat, p = 0, at F_z = p_Ky2 F_z0, and p = 1 far
    below it) the exponent p of each axle minimises sum (F_y,l - s(p) F_y,axle)^2 over the
    samples with u >= ``min_speed``, axle utilisation |F_y,axle| / (mu F_z,axle) below
    :data:`SPLIT_MAX_UTILISATION` and |F_y,axle| above :data:`SPLIT_MIN_FORCE` F_z,axle
    (a grid of 0.01 over :data:`SPLIT_EXPONENT_RANGE`). This is the load sensitivity the
    axle's own tires show about the axle's own load; the vehicle file's front/rear
    stiffness ratio (:func:`tireforce.observers.axle_lateral.implied_load_exponent`)
    mixes two tires at two loads.

    Parameters
    ----------
    recordings : sequence of DataFrame
        Training runs with ``fy_*``, ``fz_*`` (per-wheel truth), ``mu`` and ``true_u``.
    min_speed : float
        Samples slower than this are not used [m/s].
    min_samples : int
        Fewer usable samples on an axle: its exponent is None.

    Returns
    -------
    tuple of (float or None, float or None)
        p of the front and the rear axle [-].
    """
    grid = np.arange(SPLIT_EXPONENT_RANGE[0], SPLIT_EXPONENT_RANGE[1] + 1e-9, 0.01)
    out = []
    for axle in (("fl", "fr"), ("rl", "rr")):
        fy_l, fz, force = [], [], []
        for df in recordings:
            y = df[[f"fy_{w}" for w in axle]].to_numpy(float)
            z = df[[f"fz_{w}" for w in axle]].to_numpy(float)
            a, za = y.sum(axis=1), z.sum(axis=1)
            mu, u = df["mu"].to_numpy(float), df["true_u"].to_numpy(float)
            with np.errstate(invalid="ignore"):
                ok = (u >= min_speed) & (z > 0).all(axis=1) & np.isfinite(y).all(axis=1)
                ok &= np.abs(a) < SPLIT_MAX_UTILISATION * mu * za
                ok &= np.abs(a) > SPLIT_MIN_FORCE * za
            fy_l.append(y[ok, 0])
            fz.append(z[ok])
            force.append(a[ok])
        fy_l, fz, force = np.concatenate(fy_l), np.concatenate(fz), np.concatenate(force)
        if fy_l.size < min_samples:
            out.append(None)
            continue
        ratio = np.log(fz[:, 1] / fz[:, 0])  # s(p) = 1 / (1 + (Fz_r / Fz_l)^p)
        cost = [float(np.mean((fy_l - force / (1.0 + np.exp(p * ratio))) ** 2)) for p in grid]
        out.append(float(round(grid[int(np.argmin(cost))], 2)))
    return tuple(out)


def split_exponents(recordings, *, min_speed: float = 5.0) -> dict:
    """``split_exponent_front`` / ``_rear`` of :func:`identify_split_exponents`, None each
    when the recordings lack the per-wheel truth (:data:`SPLIT_COLUMNS`)."""
    recordings = list(recordings)
    if not recordings or any(c not in df.columns for df in recordings for c in SPLIT_COLUMNS):
        return {"split_exponent_front": None, "split_exponent_rear": None}
    front, rear = identify_split_exponents(recordings, min_speed=min_speed)
    return {"split_exponent_front": front, "split_exponent_rear": rear}


def axle_tire_from_vehicle(vehicle) -> AxleTireModel:
    """The axle tire model the vehicle file implies, for training data without velocity truth.

    * stiffness per unit load k1 = mean of C_f / Fz_f and C_r / Fz_r, the file's per-tire
      cornering stiffnesses over the static tire loads (k2 = 0: no load sensitivity);
    * peak factor d = 1 (the peak force is mu Fz);
    * roll gradient of the quasi-static roll balance, phi / a_y = m_s h_phi / (K_phi -
      m_s g h_phi), K_phi = (k_f T_f^2 + k_r T_r^2) / 2 + K_arb,f + K_arb,r (springs at the
      wheel, the ride model's sprung mass and roll-axis height,
      :func:`tireforce.observers.vertical_load.pack_params`); pitch gradient likewise with
      K_theta = 2 (k_f a^2 + k_r b^2) and the sprung CG height h_s;
    * no relaxation length, force noise 200 N + 10 % (a model not fitted to this car).

    Parameters
    ----------
    vehicle : VehicleParams

    Returns
    -------
    AxleTireModel
    """
    from tireforce.observers import vertical_load as vl

    p = vl.pack_params(vehicle)
    ms, h_phi, hs = p[vl.P_MS], p[vl.P_HPHI], p[vl.P_HS]
    k_roll = 0.5 * (p[vl.P_KF] * p[vl.P_TF] ** 2 + p[vl.P_KR] * p[vl.P_TR] ** 2)
    k_roll += p[vl.P_ARBF] + p[vl.P_ARBR]
    k_pitch = 2.0 * (p[vl.P_KF] * vehicle.a**2 + p[vl.P_KR] * vehicle.b**2)
    k_phi = ms * h_phi / max(k_roll - ms * GRAVITY * h_phi, 1e-6 * k_roll)
    k_theta = ms * hs / max(k_pitch - ms * GRAVITY * hs, 1e-6 * k_pitch)
    fz_f = vehicle.mass * GRAVITY * vehicle.b / (2.0 * vehicle.wheelbase)
    fz_r = vehicle.mass * GRAVITY * vehicle.a / (2.0 * vehicle.wheelbase)
    k1 = 0.5 * (vehicle.cornering_stiffness_front / fz_f + vehicle.cornering_stiffness_rear / fz_r)
    return AxleTireModel(
        k1=float(k1),
        k2=0.0,
        peak_factor=1.0,
        roll_gradient=float(k_phi),
        pitch_gradient=float(k_theta),
        sigma_force_abs=200.0,
        sigma_force_rel=0.1,
    )
