"""A test plant that is not ours: the CommonRoad multi-body vehicle model (PyPI, BSD-3).

``commonroad-vehicle-models`` (TUM, Althoff & Würsching, "CommonRoad: Vehicle Models", 2020)
ships a 29-state multi-body model (``vehicle_dynamics_mb``: sprung mass with roll, pitch and
heave, front and rear unsprung masses with their own roll, lateral and vertical motion,
compliant joints, a vertically compliant tire, four wheel spins) with a PAC2002-style Magic
Formula tire including camber, and parameter sets of real cars (vehicle 2: a BMW 320i). It is
used here **only as test data**, never to tune anything.

How it differs from tireforce's own simulator (:mod:`tireforce.simulator.vehicle`):

* SAE axes (x forward, y right, z down, yaw clockwise); this wrapper converts to ISO 8855;
* vertical loads from tire deflection of separate unsprung masses (ours: rigid tires,
  static + suspension + roll-centre load), suspension camber, no anti-roll bars but torsion
  roll stiffness and compliant pin joints; no tire relaxation (ours: relaxation lengths);
* its own tire: lateral stiffness linear in load, no load sensitivity of the peak, camber
  terms, its combined-slip weighting; road friction enters as a scaling of its peak factors
  ``p_dx1``, ``p_dy1`` (``mu / mu_dry``, the MF lambda_mu), the truth ``mu`` reported is the
  tire's peak lateral coefficient on that road;
* its own powertrain: one acceleration command turned into engine or brake torque split
  front/rear (reported as the wheel torques ``torque_*``), steering by steering velocity with
  a 0.4 rad/s limit (a slow steering robot) and no Ackermann geometry.

The wrapper drives it open loop (a steer profile followed through the steering-velocity input,
a speed profile through the acceleration input), integrates it by fixed-step RK4, records the
truth forces by wrapping the package's tire functions while its right-hand side runs (the model
keeps them local), and samples the sensors with tireforce's sensor model
(:func:`tireforce.simulator.sensors.measure`).
"""

from __future__ import annotations

import contextlib
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from tireforce.contract import WHEELS
from tireforce.errors import TireforceError
from tireforce.params import VehicleParams
from tireforce.simulator.sensors import measure, sensor_spec

#: Integration step [s] and output rate [Hz].
STEP = 0.002
OUTPUT_RATE = 100.0
G = 9.81  # the package's gravity [m/s^2]


def _package():
    try:
        import vehiclemodels.vehicle_dynamics_mb as mb
        from vehiclemodels.init_mb import init_mb
        from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    except ImportError as exc:  # pragma: no cover - the dev extra installs it
        raise TireforceError(
            "the foreign test plant needs `commonroad-vehicle-models` (pip install "
            "commonroad-vehicle-models)"
        ) from exc
    return mb, init_mb, parameters_vehicle2


class _Recorder:
    """Stands in for the package's tire module during one right-hand-side call: records Fz
    (the load argument of ``formula_lateral``), Fx and Fy (the combined-slip results), in the
    model's call order LF, RF, LR, RR."""

    def __init__(self, module) -> None:
        self._m = module
        self.fx: list[float] = []
        self.fy: list[float] = []
        self.fz: list[float] = []

    def formula_longitudinal(self, *args):
        return self._m.formula_longitudinal(*args)

    def formula_lateral(self, alpha, gamma, fz, p):
        self.fz.append(fz)
        return self._m.formula_lateral(alpha, gamma, fz, p)

    def formula_longitudinal_comb(self, *args):
        out = self._m.formula_longitudinal_comb(*args)
        self.fx.append(out)
        return out

    def formula_lateral_comb(self, *args):
        out = self._m.formula_lateral_comb(*args)
        self.fy.append(out)
        return out


@contextlib.contextmanager
def _recording(mb):
    original = mb.tireModel
    rec = _Recorder(original)
    mb.tireModel = rec
    try:
        yield rec
    finally:
        mb.tireModel = original


@dataclass(frozen=True)
class ForeignRun:
    """An open-loop manoeuvre of the foreign plant (ISO signs).

    Attributes
    ----------
    name : str
    duration : float
        [s]
    speed_kmh : float
        Start speed [km/h].
    steer : list of dict
        ``{"kind": "sine"|"step"|"sweep", "t0", "amplitude" [rad], ...}`` road-wheel angle.
    accel : list of tuple
        ``(t_start, t_end, a [m/s^2])`` acceleration commands (speed held otherwise).
    mu : float
        Road friction relative to dry (scales the tire's peak factors) [-].
    sensors : str
        Sensor grade.
    """

    name: str
    duration: float
    speed_kmh: float
    steer: list = field(default_factory=list)
    accel: list = field(default_factory=list)
    mu: float = 1.0
    sensors: str = "automotive"


#: The foreign test runs (fixed a priori: manoeuvres, speeds and amplitudes of the ISO tests).
FOREIGN_RUNS: tuple[ForeignRun, ...] = (
    ForeignRun(
        "cr-mb-sine-80",
        10.0,
        80.0,
        [{"kind": "sine", "t0": 1.0, "amplitude": 0.03, "frequency": 0.5, "cycles": 4}],
    ),
    ForeignRun(
        "cr-mb-brake-turn-70",
        10.0,
        70.0,
        [{"kind": "step", "t0": 0.5, "amplitude": 0.03}],
        [(4.0, 7.0, -4.0)],
    ),
    ForeignRun(
        "cr-mb-accel-sweep-50",
        10.0,
        50.0,
        [{"kind": "sweep", "t0": 1.0, "amplitude": 0.04, "f0": 0.2, "f1": 1.0, "duration": 9.0}],
        [(2.0, 6.0, 1.5)],
    ),
    ForeignRun(
        "cr-mb-sine-snow-60",
        10.0,
        60.0,
        [{"kind": "sine", "t0": 1.0, "amplitude": 0.04, "frequency": 0.4, "cycles": 3}],
        mu=0.4,
    ),
)


def steer_profile(t: np.ndarray, inputs: list[dict[str, Any]]) -> np.ndarray:
    """Road-wheel angle command [rad] (ISO sign) on the time grid ``t``."""
    out = np.zeros_like(t)
    for inp in inputs:
        t0, amp = float(inp["t0"]), float(inp["amplitude"])
        if inp["kind"] == "step":
            out += amp * (t >= t0)
        elif inp["kind"] == "sine":
            f = float(inp["frequency"])
            on = (t >= t0) & (t < t0 + inp["cycles"] / f)
            out += np.where(on, amp * np.sin(2 * np.pi * f * (t - t0)), 0.0)
        elif inp["kind"] == "sweep":
            f0, f1, dur = float(inp["f0"]), float(inp["f1"]), float(inp["duration"])
            tau = np.clip(t - t0, 0.0, dur)
            phase = 2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / dur * tau**2)
            out += np.where((t >= t0) & (t < t0 + dur), amp * np.sin(phase), 0.0)
        else:
            raise TireforceError(f"unknown steer input {inp['kind']!r}")
    return out


def vehicle_file(params=None) -> VehicleParams:
    """The contract's data sheet of the foreign car, read off the package's parameters.

    The cornering stiffness per tire is the package tire's ``|p_ky1| Fz`` at the static axle
    load (its lateral stiffness is linear in load), the longitudinal stiffness ``p_kx1 Fz`` at
    the mean static load; the CG height is the package's total-mass ``h_cg``.
    """
    _, _, parameters_vehicle2 = _package()
    p = params if params is not None else parameters_vehicle2()
    l = p.a + p.b
    fz_f = p.m * G * p.b / (2 * l)
    fz_r = p.m * G * p.a / (2 * l)
    return VehicleParams(
        name="commonroad vehicle 2 (BMW 320i)",
        mass=p.m,
        yaw_inertia=p.I_z,
        a=p.a,
        b=p.b,
        cg_height=p.h_cg,
        track_front=p.T_f,
        track_rear=p.T_r,
        wheel_radius=p.R_w,
        cornering_stiffness_front=abs(p.tire.p_ky1) * fz_f,
        cornering_stiffness_rear=abs(p.tire.p_ky1) * fz_r,
        longitudinal_stiffness=abs(p.tire.p_kx1) * 0.5 * (fz_f + fz_r),
        wheel_inertia=p.I_y_w,
    )


def simulate_foreign(run: ForeignRun, seed: int = 0, output_rate: float = OUTPUT_RATE
                     ) -> pd.DataFrame:  # fmt: skip
    """Simulate one run of the CommonRoad multi-body model as a contract dataset (ISO axes).

    Parameters
    ----------
    run : ForeignRun
    seed : int
        Seed of the sensor noise.
    output_rate : float
        Output (CAN cycle) rate [Hz]; the sensors are sampled from the 2 ms integration
        grid at this rate, the truth columns taken at (or, off the grid, interpolated to)
        the output stamps.

    Returns
    -------
    DataFrame
        Sensor columns (with the sensor grade's noise), ``torque_*``, truth ``fx_* fy_* fz_*``,
        ``mu`` and ``true_*`` columns (``true_u``, ``true_v``, ``true_yaw_rate``, ``true_ay``).
    """
    t, states, forces, derivs, controls, p, mu_dry = integrate_foreign(run)
    return _contract_frame(run, t, states, forces, derivs, controls, p, mu_dry, seed,
                           output_rate)  # fmt: skip


_INTEGRATED: dict[str, tuple] = {}


def integrate_foreign(run: ForeignRun):
    """Integrate one run (deterministic, cached by name): time, states, forces, derivatives,
    inputs, parameters and the dry peak friction."""
    if run.name not in _INTEGRATED:
        _INTEGRATED[run.name] = _integrate(run)
    return _INTEGRATED[run.name]


def _integrate(run: ForeignRun):
    mb, init_mb, parameters_vehicle2 = _package()
    p = parameters_vehicle2()
    mu_dry = abs(p.tire.p_dy1)
    p.tire.p_dx1 *= run.mu
    p.tire.p_dy1 *= run.mu
    u0 = run.speed_kmh / 3.6
    x = np.array(init_mb([0.0, 0.0, 0.0, u0, 0.0, 0.0, 0.0], p), dtype=float)
    ratio = int(round(1.0 / (OUTPUT_RATE * STEP)))
    n_out = int(round(run.duration * OUTPUT_RATE))
    n = n_out * ratio
    t = np.arange(n) * STEP
    delta_cmd = -steer_profile(t, run.steer)  # SAE: steering positive to the right
    accel = np.zeros(n)
    for t_a, t_b, a in run.accel:
        accel[(t >= t_a) & (t < t_b)] = a
    v_ref = u0 + np.cumsum(accel) * STEP
    states = np.empty((n, x.size))
    forces = np.empty((n, 12))  # fx LF RF LR RR, fy ..., fz ...
    derivs = np.empty((n, x.size))
    controls = np.empty((n, 2))

    def rhs(xs, u):
        return np.asarray(mb.vehicle_dynamics_mb(list(xs), u, p), dtype=float)

    for k in range(n):
        u = [
            float(np.clip((delta_cmd[k] - x[2]) / 0.05, -0.4, 0.4)),
            float(accel[k] + 1.0 * (v_ref[k] - x[3])),
        ]
        states[k] = x
        with _recording(mb) as rec:
            k1 = rhs(x, u)
        forces[k] = [*rec.fx, *rec.fy, *rec.fz]
        derivs[k] = k1
        controls[k] = u
        k2 = rhs(x + 0.5 * STEP * k1, u)
        k3 = rhs(x + 0.5 * STEP * k2, u)
        k4 = rhs(x + STEP * k3, u)
        x = x + STEP / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[23:27] = np.maximum(x[23:27], 0.0)
        if not np.all(np.isfinite(x)):
            raise TireforceError(f"foreign plant run {run.name!r} diverged at t = {t[k]:.3f} s")
    return t, states, forces, derivs, controls, p, mu_dry


def _contract_frame(run, t, st, forces, dx, ctrl, p, mu_dry, seed, rate=OUTPUT_RATE
                    ) -> pd.DataFrame:  # fmt: skip
    """Convert the SAE log to ISO contract columns and sample the sensors."""
    delta = -st[:, 2]
    yaw_rate = -st[:, 5]
    fx, fy, fz = forces[:, 0:4], -forces[:, 4:8], forces[:, 8:12]
    # planar accelerations from the tire forces in the body frame (ISO)
    c, s = np.cos(delta), np.sin(delta)
    sum_x = fx[:, 2] + fx[:, 3] + (fx[:, 0] + fx[:, 1]) * c - (fy[:, 0] + fy[:, 1]) * s
    sum_y = fy[:, 2] + fy[:, 3] + (fy[:, 0] + fy[:, 1]) * c + (fx[:, 0] + fx[:, 1]) * s
    ax, ay = sum_x / p.m, sum_y / p.m
    phi = st[:, 6]  # SAE roll positive right side down = ISO roll positive left side up
    theta = -st[:, 8]  # SAE pitch positive nose up; ISO positive nose down
    accel_cmd = ctrl[:, 1]
    t_e = np.where(accel_cmd > 0, p.m * p.R_w * accel_cmd, 0.0)
    t_b = np.where(accel_cmd <= 0, p.m * p.R_w * accel_cmd, 0.0)
    t_front = 0.5 * p.T_sb * t_b + 0.5 * p.T_se * t_e
    t_rear = 0.5 * (1 - p.T_sb) * t_b + 0.5 * (1 - p.T_se) * t_e
    truth = {
        "ax": np.cos(theta) * ax - np.sin(theta) * G,
        "ay": np.cos(phi) * ay + np.sin(phi) * np.cos(theta) * G,
        "yaw_rate": yaw_rate,
        "delta_fl": delta,
        "delta_fr": delta,
        "u": st[:, 3],
    }
    for i, w in enumerate(WHEELS):
        truth[f"omega_{w}"] = st[:, 23 + i]
        truth[f"torque_{w}"] = t_front if i < 2 else t_rear
    spec = sensor_spec(run.sensors)
    rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(run.name.encode())]))
    n_out = int(round(run.duration * rate))
    t_out = np.arange(n_out) / rate
    ratio = 1.0 / (rate * STEP)
    if abs(ratio - round(ratio)) < 1e-9:  # the output stamps lie on the integration grid
        k = np.arange(n_out) * int(round(ratio))

        def at_out(x):
            return x[k]
    else:

        def at_out(x):
            return np.interp(t_out, t, x)

    cols: dict[str, Any] = {"t": t_out}
    cols.update(measure(t, truth, t_out, spec, rng))
    for d, vals in (("fx", fx), ("fy", fy), ("fz", fz)):
        for i, w in enumerate(WHEELS):
            cols[f"{d}_{w}"] = at_out(vals[:, i])
    cols["mu"] = np.full(n_out, mu_dry * run.mu)
    cols.update(
        {
            "true_u": at_out(st[:, 3]),
            "true_v": at_out(-st[:, 10]),
            "true_yaw_rate": at_out(yaw_rate),
            "true_ax": at_out(ax),
            "true_ay": at_out(ay),
            "true_roll": at_out(phi),
            "true_pitch": at_out(theta),
        }
    )
    return pd.DataFrame(cols)


__all__ = ["FOREIGN_RUNS", "ForeignRun", "simulate_foreign", "steer_profile", "vehicle_file"]
