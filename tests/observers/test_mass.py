"""The loaded-mass observer against the simulator's true plant mass.

The estimator is given the vehicle file (Table 4's 1412 kg); the simulated car carries a
payload (its mass and inertias x 1.15). Expectations come from the plant, not from the
observer's equations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.assembly import NOMINAL_DT, run_recording, step_recording
from tireforce.observers import mass as M
from tireforce.observers.mass import MassStage
from tireforce.params import load_vehicle
from tireforce.sensors.stage import InputGuardStage
from tireforce.simulator import Scenario, simulate

PAYLOAD = 1.15


@pytest.fixture(scope="module")
def cars():
    file = load_vehicle()
    k = PAYLOAD
    plant = file.replace(
        name="loaded",
        mass=k * file.mass,
        yaw_inertia=k * file.yaw_inertia,
        roll_inertia=k * file.roll_inertia,
        pitch_inertia=k * file.pitch_inertia,
    )
    return file, plant


def _traction(plant, seed=5, rate=100.0):
    """A straight run with two traction phases (1.5 and 0.8 m/s^2) between cruises."""
    sc = Scenario(
        name="mass-traction",
        duration=16.0,
        speed_kmh=50.0,
        output_rate=rate,
        speed=[
            {"kind": "hold", "duration": 3.0},
            {"kind": "accel", "accel": 1.5, "duration": 3.0},
            {"kind": "hold", "duration": 3.0},
            {"kind": "accel", "accel": 0.8, "duration": 3.0},
            {"kind": "hold"},
        ],
    )
    return simulate(sc, vehicle=plant, seed=seed).data


@pytest.fixture(scope="module")
def traction_run(cars):
    return _traction(cars[1])


@pytest.fixture(scope="module")
def cruise_run(cars):
    sc = Scenario(name="mass-cruise", duration=12.0, speed_kmh=80.0)
    return simulate(sc, vehicle=cars[1], seed=6).data


def _mass_track(file, df, step=False):
    """m_hat, sigma per sample [kg] of the guard and the mass stage over a recording."""
    stages = [InputGuardStage(dt=NOMINAL_DT, vehicle=file), MassStage(file)]
    if not step:
        return run_recording(stages, df)["mass"]
    return step_recording(stages, df, ("mass",))["mass"]


def test_converges_to_the_plant_mass_in_traction(cars, traction_run):
    file, plant = cars
    m = _mass_track(file, traction_run)
    m_hat, sigma = m[-1, :2]
    # the file is 13 % light; after two traction phases within 2.5 % of the plant's mass
    # (seeds 5-8: -1.0 to -1.1 %, the prior at the file's mass still pulls a little) ...
    assert abs(m_hat - plant.mass) < 0.025 * plant.mass, (m_hat, plant.mass)
    # ... and the sigma shrank from the prior's and covers the error within 3 sigma
    assert sigma < 0.5 * M.PRIOR_SIGMA * file.mass
    assert abs(m_hat - plant.mass) < 3.0 * sigma
    # before the first traction phase it is the prior
    t = traction_run["t"].to_numpy()
    assert m[t < 3.0, 0] == pytest.approx(file.mass, abs=1e-9)


def test_a_drive_without_traction_keeps_the_prior(cars, cruise_run):
    file, _ = cars
    m = _mass_track(file, cruise_run)
    np.testing.assert_array_equal(m[:, 0], file.mass)
    sigma0 = M.PRIOR_SIGMA * file.mass
    assert np.all(m[:, 1] >= sigma0 - 1e-9)
    assert np.all(m[:, 1] <= 1.001 * sigma0)  # only the (slow) random walk


def test_batch_equals_step(cars, traction_run):
    file, _ = cars
    df = traction_run.iloc[::2].reset_index(drop=True)  # 50 Hz as well
    batch = _mass_track(file, df)
    step = _mass_track(file, df, step=True)
    np.testing.assert_allclose(step, batch, atol=1e-9, rtol=0)


def test_observer_off_is_the_file(cars, traction_run):
    file, _ = cars
    stages = [InputGuardStage(dt=NOMINAL_DT, vehicle=file), MassStage(file, adapt=False)]
    m = run_recording(stages, traction_run)["mass"]
    np.testing.assert_array_equal(m[:, 0], file.mass)
    np.testing.assert_array_equal(m[:, 1], M.PRIOR_SIGMA * file.mass)


def test_nan_burst_and_ax_spike_do_not_move_it(cars, traction_run):
    """0.3 s of NaN in a_x and the torques mid-traction, and one a_x spike of 5 m/s^2 in the
    second: m_hat moves by less than 0.5 % of the file's mass at any sample (measured:
    0.08 %; the filters restart after the burst, the guard and the gates take the spike)."""
    file, _ = cars
    clean_track = _mass_track(file, traction_run)
    clean = clean_track[-1, 0]
    df = traction_run.copy()
    t = df["t"].to_numpy()
    burst = (t >= 4.0) & (t < 4.3)
    for c in ("ax", "torque_fl", "torque_fr", "torque_rl", "torque_rr"):
        df.loc[burst, c] = math.nan
    k = int(np.searchsorted(t, 10.0))
    df.loc[k, "ax"] = df.loc[k, "ax"] + 5.0
    faulted = _mass_track(file, df)
    assert np.isfinite(faulted).all()
    assert abs(faulted[-1, 0] - clean) < 0.005 * file.mass, (faulted[-1, 0], clean)
    assert np.max(np.abs(faulted[:, 0] - clean_track[:, 0])) < 0.005 * file.mass


def test_braking_with_motor_torques_only_is_not_a_lighter_car(cars):
    """Our plants' hub torques lack the friction brakes: a hard braking phase must not move
    the estimate (the drive gate), nor its sigma beyond the random walk."""
    file, plant = cars
    sc = Scenario(
        name="mass-brake",
        duration=10.0,
        speed_kmh=80.0,
        speed=[{"kind": "hold", "duration": 3.0}, {"kind": "brake", "decel": 5.0,
                                                   "duration": 3.0}, {"kind": "hold"}],
    )  # fmt: skip
    df = simulate(sc, vehicle=plant, seed=7).data
    m = _mass_track(file, df)
    np.testing.assert_array_equal(m[:, 0], file.mass)


def test_commonroad_plant_torques_with_brakes():
    """The CommonRoad multi-body plant (its torques include the brakes; the estimator has its
    data sheet, whose mass is the plant's): on its accelerating sweep the estimate stays
    within the bounds and near the plant's mass; its other runs have no usable traction
    and keep the prior."""
    pytest.importorskip("vehiclemodels")
    from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file

    file = vehicle_file()
    run = next(r for r in FOREIGN_RUNS if "accel" in r.name)
    df = simulate_foreign(run, seed=0)
    m = _mass_track(file, df)
    lo, hi = M.MASS_BOUNDS
    assert np.all((m[:, 0] >= lo * file.mass) & (m[:, 0] <= hi * file.mass))
    # the data sheet is the plant's mass: the estimate stays within 5 % and its final
    # 3 sigma of it (measured: -2.7 %, 1.3 sigma: the file's drag is not the plant's)
    assert abs(m[-1, 0] - file.mass) < 0.05 * file.mass
    assert abs(m[-1, 0] - file.mass) < 3.0 * m[-1, 1]
    assert m[-1, 1] <= M.PRIOR_SIGMA * file.mass * 1.001


def test_refresh_scales_the_observers(cars):
    """The ride model's static loads follow m_hat (sum = m_hat g), the planar equations' m and
    I_z by the ratio; ratio 1 is exactly the file's parameters."""
    from tireforce.observers import axle_lateral as al
    from tireforce.observers import vertical_load as vl
    from tireforce.observers import wheel_spin as ws
    from tireforce.observers.stage import refresh_mass

    file, _ = cars
    pv, pw, pl = vl.pack_params(file), ws.pack_params(file), al.pack_params(file)
    p0 = np.concatenate([pv, pw, pl])
    refresh_mass(np.array([1.2 * file.mass, 0.0]), pv, pw, pl, p0)
    g = 9.80665
    assert pv[vl.P_FZ0 : vl.P_FZ0 + 4].sum() == pytest.approx(1.2 * file.mass * g, rel=1e-9)
    assert pv[vl.P_MS] == pytest.approx(1.2 * file.mass - 4 * file.unsprung_mass, rel=1e-12)
    assert pw[ws.P_M] == pytest.approx(1.2 * file.mass, rel=1e-12)
    assert pl[al.P_IZ] == pytest.approx(1.2 * file.yaw_inertia, rel=1e-12)
    refresh_mass(np.array([file.mass, 0.0]), pv, pw, pl, p0)
    np.testing.assert_array_equal(np.concatenate([pv, pw, pl]), p0)


def test_drawn_wide_spread_plants():
    """Drawn plants of the wide spread (the randomised family's training runs of seed 2: none
    used to choose the observer's constants): every run whose traction moved the estimate is
    within 3 sigma and 5 % of its plant's mass, and their mean error is less than half the
    file's (measured: 1.3 % against 9.5 % over 4 runs); the others keep the prior."""
    from tireforce.simulator.plants import plant_mix

    errs, file_errs = [], []
    for r in plant_mix("randomised", "train", 8, seed=2):
        file, true = r.plant.vehicle_file, r.plant.vehicle.mass
        m_hat, sigma = _mass_track(file, r.simulate().data)[-1, :2]
        if m_hat == file.mass:  # no traction: the prior and its sigma
            assert sigma >= M.PRIOR_SIGMA * file.mass - 1e-9
            continue
        assert abs(m_hat - true) < 3.0 * sigma, (r.name, m_hat, true, sigma)
        assert abs(m_hat - true) < 0.05 * true, (r.name, m_hat, true)
        errs.append(abs(m_hat - true) / true)
        file_errs.append(abs(file.mass - true) / true)
    assert len(errs) >= 3
    assert np.mean(errs) < 0.5 * np.mean(file_errs), (errs, file_errs)


@pytest.mark.parametrize("rate", [50.0, 200.0])
def test_the_sample_rate_does_not_matter(cars, traction_run, rate):
    """The filters and the measurement noise are in seconds: at 50 and 200 Hz the estimate is
    as close to the plant's mass (measured: -1.6 / -0.7 %) and its sigma within 5 % of the
    100 Hz one."""
    file, plant = cars
    ref = _mass_track(file, traction_run)[-1]
    m_hat, sigma = _mass_track(file, _traction(plant, rate=rate))[-1, :2]
    assert abs(m_hat - plant.mass) < 0.025 * plant.mass, (rate, m_hat)
    assert sigma == pytest.approx(ref[1], rel=0.05)


def test_stability_control_pulses_in_traction_are_not_a_heavier_car(cars):
    """The simulator's stability control brakes the inner rear wheel against understeer
    while the car accelerates on ice (1.5 m/s^2 from 60 km/h, an open-loop 0.06 rad, 1 Hz
    steer sine): brake torques of up to 480 N m that the hub torques do not report, on
    2.4 s of driving samples with a steer below STEER_MAX. Such a torque reads as a
    heavier car, so the estimate must not rise above the plant's mass by more than 2.5 %
    (the accuracy test_converges_to_the_plant_mass_in_traction demands of a clean traction
    run) on any sample, and it still learns (within half the prior's sigma of the plant's
    mass; the file is 13 % light). The slip-spread gate is what keeps it there: without it
    (SLIP_MAX infinite) the same run ends 4.1 % heavy. Measured (default / no slip gate,
    largest excess over the plant's mass): seed 3 -1.2 / +4.1 %; seeds 4-6 -1.2 to -1.4 /
    +3.3 to +5.8 %; steer 0.05-0.08 rad, 0.8-1.2 Hz, 50 km/h, 2 m/s^2 (seed 3): -0.7 to +0.4
    / +2.1 to +6.7 %."""
    file, plant = cars
    sc = Scenario(
        name="mass-esc",
        duration=8.0,
        speed_kmh=60.0,
        steering={"mode": "open_loop", "inputs": [
            {"kind": "sine", "t0": 2.0, "amplitude": 0.06, "frequency": 1.0, "cycles": 6}]},
        speed=[{"kind": "hold", "duration": 2.0}, {"kind": "accel", "accel": 1.5}],
        road=[{"start": 0.0, "left": "ice"}],
        esc=True,
    )  # fmt: skip
    df = simulate(sc, vehicle=plant, seed=3).data
    brake = df[[f"true_brake_torque_{w}" for w in ("fl", "fr", "rl", "rr")]].to_numpy()
    drive = df[[f"torque_{w}" for w in ("fl", "fr", "rl", "rr")]].to_numpy().sum(axis=1)
    steer = np.abs(df[["delta_fl", "delta_fr"]].to_numpy()).max(axis=1)
    pulse = (np.abs(brake).max(axis=1) > 100.0) & (drive > 0.0) & (steer < M.STEER_MAX)
    assert pulse.sum() / sc.output_rate > 1.0  # the scenario does what it says [s]
    m = _mass_track(file, df)[:, 0]
    assert np.max(m - plant.mass) < 0.025 * plant.mass, np.max(m - plant.mass) / plant.mass
    assert abs(m[-1] - plant.mass) < 0.5 * M.PRIOR_SIGMA * plant.mass, m[-1] / plant.mass
    stages = [InputGuardStage(dt=NOMINAL_DT, vehicle=file), MassStage(file)]
    stages[1].p[M.P_SLIP] = math.inf
    no_gate = run_recording(stages, df)["mass"][:, 0]
    assert np.max(no_gate - plant.mass) > 0.025 * plant.mass, np.max(no_gate) / plant.mass
