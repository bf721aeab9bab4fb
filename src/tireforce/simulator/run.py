"""Run a scenario: build the inputs, integrate, sample the truth and the sensors.

``simulate()`` returns a :class:`SimResult` whose ``data`` follows the data contract
(``shared/docs/data-contract.md``): sensor columns, ``u`` and ``torque_*``, the truth forces
``fx_* fy_* fz_*`` in each wheel's frame, ``mu`` (mean friction under the four wheels) and the
``true_*`` columns. ``generate_mix()`` makes many runs in parallel.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from tireforce import __version__
from tireforce.contract import WHEELS
from tireforce.errors import OutputExistsError, TireforceError
from tireforce.io.tabular import write_dataset
from tireforce.params import VehicleParams, load_vehicle, vehicle_from_mapping
from tireforce.params.vehicle import GRAVITY
from tireforce.physics.kinematics import slip_angle, slip_ratio
from tireforce.simulator import vehicle as vm
from tireforce.simulator.courses import (
    build_path,
    build_road,
    majority_road_type,
    path_length,
    road_type_codes,
    speed_profile,
    steer_table,
)
from tireforce.simulator.driver import pack_driver
from tireforce.simulator.integrator import LOG_AUX, LOG_CTRL, LOG_DX, integrate
from tireforce.simulator.mounting import Mounting, mount_imu
from tireforce.simulator.scenarios import MIX_KINDS, Scenario, draw_mix, get_scenario, mix_spec
from tireforce.simulator.sensors import measure, sensor_spec
from tireforce.simulator.tire import TireParams, load_tire, tune_to_vehicle

if TYPE_CHECKING:
    from tireforce.simulator.plants import Plant

Progress = Callable[[int, int], None] | None


class SimulationError(TireforceError, RuntimeError):
    """The integration diverged or produced non-finite values."""


@dataclass
class SimResult:
    """Result of one simulated run.

    Attributes
    ----------
    data : DataFrame
        Contract dataset at the output rate (sensors, truth and ``true_*`` columns).
    metadata : dict
        The JSON sidecar: scenario, seed, vehicle, tire, sensors, integrator, version.
    trace : dict or None
        With ``keep_trace=True``: the integrator-rate log (``t``, ``state``, ``aux``,
        ``ctrl``, ``dx``) for diagnostics and the validation tests.
    """

    data: pd.DataFrame
    metadata: dict[str, Any]
    trace: dict[str, np.ndarray] | None = field(default=None, repr=False)

    def write(self, path: str | Path, force: bool = False) -> Path:
        """Write ``path`` (Parquet or CSV) and the sidecar ``path + ".json"``.

        Parameters
        ----------
        path : str or Path
            ``.parquet`` or ``.csv`` file.
        force : bool
            Overwrite existing files.

        Returns
        -------
        Path
            The dataset path.
        """
        path = Path(path)
        sidecar = path.with_name(path.name + ".json")
        if sidecar.exists() and not force:
            raise OutputExistsError(f"{sidecar} exists; use --force (force=True) to overwrite it")
        out = write_dataset(self.data, path, force=force, metadata={"simulator": self.metadata})
        sidecar.write_text(json.dumps(self.metadata, indent=2, sort_keys=True) + "\n")
        return out


def _resolve(scenario: str | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return get_scenario(scenario)


def _truth_signals(
    log: np.ndarray, veh: VehicleParams, mounting: Mounting | None = None
) -> dict[str, np.ndarray]:
    """Sensor truth on the integrator grid: accelerometer specific force, body yaw rate.

    With a :class:`Mounting` the IMU channels are those of a sensor off the CG and slightly
    misaligned (:func:`tireforce.simulator.mounting.mount_imu`).
    """
    st = log[:, : vm.N_STATE]
    aux = log[:, LOG_AUX : LOG_AUX + vm.N_AUX]
    ctrl = log[:, LOG_CTRL : LOG_CTRL + vm.N_CTRL]
    phi, theta = st[:, vm.PHI], st[:, vm.THETA]
    ax, ay = aux[:, vm.AUX_AX], aux[:, vm.AUX_AY]
    fz_h = GRAVITY + aux[:, vm.AUX_ZDD]
    # specific force (a - g) resolved in the rolled and pitched sensor frame (ZYX angles)
    sig = {
        "ax": np.cos(theta) * ax - np.sin(theta) * fz_h,
        "ay": np.sin(phi) * np.sin(theta) * ax
        + np.cos(phi) * ay
        + np.sin(phi) * np.cos(theta) * fz_h,
        "yaw_rate": st[:, vm.R] * np.cos(theta) * np.cos(phi) - st[:, vm.THETA_D] * np.sin(phi),
        "delta_fl": aux[:, vm.AUX_DELTA_FL],
        "delta_fr": aux[:, vm.AUX_DELTA_FR],
        "u": st[:, vm.U],
    }
    for i, w in enumerate(WHEELS):
        sig[f"omega_{w}"] = st[:, vm.OMEGA + i]
        sig[f"torque_{w}"] = ctrl[:, vm.C_TM + i]
    if mounting is not None and not mounting.is_ideal:
        dx = log[:, LOG_DX : LOG_DX + vm.N_STATE]
        az = (
            np.cos(phi) * np.sin(theta) * ax - np.sin(phi) * ay + np.cos(phi) * np.cos(theta) * fz_h
        )
        force = np.column_stack([sig["ax"], sig["ay"], az])
        rates = np.column_stack([st[:, vm.PHI_D], st[:, vm.THETA_D], sig["yaw_rate"]])
        rate_dots = np.column_stack([dx[:, vm.PHI_D], dx[:, vm.THETA_D], dx[:, vm.R]])
        f_s, w_s = mount_imu(force, rates, rate_dots, mounting)
        sig["ax"], sig["ay"], sig["yaw_rate"] = f_s[:, 0], f_s[:, 1], w_s[:, 2]
    return sig


def simulate(
    scenario: str | Scenario,
    *,
    vehicle: VehicleParams | None = None,
    seed: int = 0,
    duration: float | None = None,
    progress: Progress = None,
    keep_trace: bool = False,
    tire: TireParams | None = None,
    plant: Plant | None = None,
) -> SimResult:
    """Simulate a scenario and return the contract dataset.

    Parameters
    ----------
    scenario : str or Scenario
        A shipped scenario name (see :func:`list_scenarios`) or a :class:`Scenario`.
    vehicle : VehicleParams, optional
        Vehicle; the paper's Table 4 car by default.
    seed : int
        Seed of every random draw (sensor noise, biases, CAN drops).
    duration : float, optional
        Override the scenario's duration [s].
    progress : callable, optional
        ``progress(done, total)`` callback.
    keep_trace : bool
        Keep the integrator-rate log in ``SimResult.trace``.
    tire : TireParams, optional
        Tire coefficients; the shipped 235/55R20 set by default. Either way the cornering
        and slip stiffness are tuned to the vehicle (:func:`tune_to_vehicle`).
    plant : Plant, optional
        A drawn plant (:func:`tireforce.simulator.plants.draw_plant`): its true vehicle, its
        tire (used as drawn, already tuned), its sensor grade (replacing the scenario's) and
        IMU mounting. Excludes ``vehicle`` and ``tire``.

    Returns
    -------
    SimResult
    """
    sc = _resolve(scenario)
    mounting = None
    if plant is not None:
        if vehicle is not None or tire is not None:
            raise TireforceError("give either a plant or a vehicle/tire, not both")
        veh, tp, mounting = plant.vehicle, plant.tire, plant.mounting
    else:
        veh = vehicle if vehicle is not None else load_vehicle()
        tp = tune_to_vehicle(tire if tire is not None else load_tire(), veh)
    dur = float(duration if duration is not None else sc.duration)
    if not dur > 0:
        raise TireforceError("duration must be positive")
    if progress:
        progress(0, 3)
    dt = sc.step
    ratio = int(round(1.0 / (sc.output_rate * dt)))
    n_out = int(round(dur * sc.output_rate))
    n_steps = n_out * ratio
    t_fine = np.arange(n_steps) * dt
    u0 = sc.speed_kmh / 3.6
    lanes: list = []
    if sc.steering["mode"] == "path":
        px, py, lanes = build_path(sc.steering["course"])
        table = np.zeros(1)
        mode = 0
    else:
        px, py = np.array([0.0, 1.0]), np.array([0.0, 0.0])
        table = steer_table(sc.steering.get("inputs", []), t_fine)
        mode = 1
    ps = path_length(px, py)
    v_ref, a_ref = speed_profile(u0, sc.speed, t_fine)
    road = build_road(sc.road)
    p = vm.pack_params(veh, tp)
    drv = pack_driver(veh, esc=sc.esc)
    x0 = vm.initial_state(veh, u0)
    log = integrate(
        x0, p, tp.to_array(), road.starts, road.mu_left, road.mu_right, dt, n_steps, mode,
        table, px, py, ps, v_ref, a_ref, drv,
    )  # fmt: skip
    if progress:
        progress(1, 3)
    if not np.all(np.isfinite(log)):
        bad = int(np.argmax(~np.all(np.isfinite(log), axis=1)))
        raise SimulationError(f"scenario {sc.name!r}: integration diverged at t = {bad * dt:.3f} s")
    spec = sensor_spec(plant.sensors if plant is not None else sc.sensors, **sc.sensor_overrides)
    rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(sc.name.encode())]))
    t_out = np.arange(n_out) / sc.output_rate
    sig = _truth_signals(log, veh, mounting)
    meas = measure(t_fine, sig, t_out, spec, rng)
    k = np.arange(n_out) * ratio
    st = log[k, : vm.N_STATE]
    aux = log[k, LOG_AUX : LOG_AUX + vm.N_AUX]
    ctrl = log[k, LOG_CTRL : LOG_CTRL + vm.N_CTRL]
    cols: dict[str, Any] = {"t": t_out}
    cols.update(meas)
    for d, off in (("fx", vm.AUX_FX), ("fy", vm.AUX_FY), ("fz", vm.AUX_FZ)):
        for i, w in enumerate(WHEELS):
            cols[f"{d}_{w}"] = aux[:, off + i]
    mu_w = aux[:, vm.AUX_MU : vm.AUX_MU + 4]
    cols["mu"] = mu_w.mean(axis=1)
    vx_w = aux[:, vm.AUX_VX : vm.AUX_VX + 4]
    vy_w = aux[:, vm.AUX_VY : vm.AUX_VY + 4]
    omega = st[:, vm.OMEGA : vm.OMEGA + 4]
    kappa = slip_ratio(omega, vx_w, veh.wheel_radius)
    alpha = slip_angle(vx_w, vy_w)
    for i, w in enumerate(WHEELS):
        cols[f"true_slip_ratio_{w}"] = kappa[:, i]
    for i, w in enumerate(WHEELS):
        cols[f"true_slip_angle_{w}"] = alpha[:, i]
    for i, w in enumerate(WHEELS):
        cols[f"true_mu_{w}"] = mu_w[:, i]
    u, v = st[:, vm.U], st[:, vm.V]
    cols.update(
        {
            "true_u": u,
            "true_v": v,
            "true_sideslip": np.arctan2(v, np.maximum(np.abs(u), 0.1)),
            "true_roll": st[:, vm.PHI],
            "true_pitch": st[:, vm.THETA],
            "true_yaw_rate": st[:, vm.R],
            "true_ax": aux[:, vm.AUX_AX],
            "true_ay": aux[:, vm.AUX_AY],
            "true_x": st[:, vm.X],
            "true_y": st[:, vm.Y],
            "true_yaw": st[:, vm.PSI],
        }
    )
    for i, w in enumerate(WHEELS):
        cols[f"true_brake_torque_{w}"] = ctrl[:, vm.C_TB + i]
    s_wheels = st[:, vm.DIST][:, None] + np.array(veh.wheel_x)[None, :]
    cols["true_road_type"] = majority_road_type(road_type_codes(road, s_wheels)).astype(str)
    df = pd.DataFrame(cols)
    meta = {
        "generator": "tireforce.simulator",
        "tireforce_version": __version__,
        "scenario": sc.to_dict(),
        "seed": int(seed),
        "duration": dur,
        "vehicle": veh.to_dict(),
        "tire": tp.to_dict(),
        "sensors": spec.to_dict(),
        "integrator": {"method": "rk4", "step": dt},
        "output_rate": sc.output_rate,
        "lanes": [lane.__dict__ for lane in lanes],
    }
    if plant is not None:
        meta["plant"] = plant.to_dict()
    meta = json.loads(json.dumps(meta))
    trace = None
    if keep_trace:
        trace = {
            "t": t_fine,
            "state": log[:, : vm.N_STATE],
            "aux": log[:, LOG_AUX : LOG_AUX + vm.N_AUX],
            "ctrl": log[:, LOG_CTRL : LOG_CTRL + vm.N_CTRL],
            "dx": log[:, LOG_DX : LOG_DX + vm.N_STATE],
        }
    if progress:
        progress(3, 3)
    return SimResult(data=df, metadata=meta, trace=trace)


def _mix_run(kind: str, index: int, seed: int, vehicle: dict, path: str, force: bool) -> str:
    """Simulate and write one mix run (top level, so ``spawn`` workers can run it)."""
    veh = vehicle_from_mapping(vehicle)
    sc = draw_mix(kind, index, seed=seed, vehicle=veh)
    stream = int(mix_spec(kind)["stream"])
    run_seed = int(np.random.SeedSequence([stream, seed, index, 1]).generate_state(1)[0])
    res = simulate(sc, vehicle=veh, seed=run_seed)
    res.metadata["mix"] = {"kind": kind, "index": index, "seed": seed}
    return str(res.write(path, force=force))


def generate_mix(
    kind: str,
    runs: int,
    out_dir: str | Path,
    *,
    seed: int = 0,
    workers: int = 2,
    progress: Progress = None,
    force: bool = False,
    vehicle: VehicleParams | None = None,
) -> list[Path]:
    """Simulate a train or test mix in parallel, one Parquet file per run.

    Parameters
    ----------
    kind : {"train-mix", "test-mix"}
        Which mix; the two never share a run (own seed stream and manoeuvre rotation).
    runs : int
        Number of runs.
    out_dir : str or Path
        Folder for ``<kind>-000.parquet`` ... (created).
    seed : int
        User seed.
    workers : int
        Worker processes (``spawn``); 1 runs in this process.
    progress : callable, optional
        ``progress(done, total)``.
    force : bool
        Overwrite existing files.
    vehicle : VehicleParams, optional
        Vehicle; Table 4 by default.

    Returns
    -------
    list of Path
        The files written, in run order.
    """
    if kind not in MIX_KINDS:
        raise TireforceError(f"unknown mix {kind!r} (use one of {', '.join(MIX_KINDS)})")
    if runs < 1:
        raise TireforceError("runs must be at least 1")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    veh = (vehicle if vehicle is not None else load_vehicle()).to_dict()
    paths = [out / f"{kind}-{i:03d}.parquet" for i in range(runs)]
    if not force:
        existing = [p for p in paths if p.exists()]
        if existing:
            raise OutputExistsError(f"{existing[0]} exists; use --force (force=True) to overwrite")
    done = 0
    if progress:
        progress(0, runs)
    if workers <= 1 or runs == 1:
        for i, pth in enumerate(paths):
            _mix_run(kind, i, seed, veh, str(pth), force)
            done += 1
            if progress:
                progress(done, runs)
        return paths
    with ProcessPoolExecutor(max_workers=min(workers, runs), mp_context=get_context("spawn")) as ex:
        futures = [
            ex.submit(_mix_run, kind, i, seed, veh, str(pth), force) for i, pth in enumerate(paths)
        ]
        for fut in futures:
            fut.result()
            done += 1
            if progress:
                progress(done, runs)
    return paths


__all__ = ["SimResult", "SimulationError", "generate_mix", "simulate"]
