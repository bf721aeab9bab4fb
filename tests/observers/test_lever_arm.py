"""The IMU's lever arm (:mod:`tireforce.observers.lever_arm`) against the simulator's truth.

The simulator mounts the IMU off the CG (:mod:`tireforce.simulator.mounting`, rigid-body
specific force at the sensor); the truth is the plant's ``mounting.offset`` and the CG's
same plant with its IMU at the CG (the same seed draws the same sensor noise, so the two
accelerometers differ by the lever arm alone; ``true_ay`` also differs from the sensor by
roll's gravity). The run is a drawn ``sedan-foreign-mf`` plant (another car on another Magic
Formula tire than the Table 4 file the estimator is given) with its IMU moved to a wide
mounting, on the paper's 30 s double lane change and serpentine at 90 km/h (yaw transients).

Only y is identified (x stays at the file's value: the module docstring gives the measured
reason); the goal "x identified online" is not met.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tireforce.assembly import front_stages, run_recording
from tireforce.config import EstimatorConfig
from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers.lever_arm import (
    LeverArmStage,
    cg_accelerations,
    lever_arm_kernel,
    lever_arm_run_kernel,
    parameter_array,
)
from tireforce.observers.sideslip import identify
from tireforce.params import load_vehicle
from tireforce.params.vehicle import VehicleParameterError
from tireforce.sensors.guard import AX, AY, N_CHANNELS, YAW_RATE
from tireforce.simulator import get_scenario, simulate
from tireforce.simulator.mounting import Mounting, mount_imu
from tireforce.simulator.plants import plant_mix

OFFSET = (-0.40, 0.12, 0.0)
#: Tolerance on the identified y at the end of the run [m].
Y_TOL = 0.05


def _inputs(df):
    return df[[c for c in df.columns if c in ESTIMATOR_INPUTS]]


@pytest.fixture(scope="module")
def setting():
    veh = load_vehicle()
    tm = identify([r.simulate().data for r in plant_mix("sedan-mf", "train", 2)], veh)
    plant = plant_mix("sedan-foreign-mf", "validation", 1, seed=0)[0].plant
    df = simulate(get_scenario("paper-sim"), plant=replace(plant, mounting=Mounting(offset=OFFSET)),
                  seed=5).data  # fmt: skip
    at_cg = simulate(get_scenario("paper-sim"), plant=replace(plant, mounting=Mounting()),
                     seed=5).data  # fmt: skip
    return veh, tm, df, at_cg[["ax", "ay"]].to_numpy()


def _front(veh, tm, df, mode):
    return run_recording(front_stages(veh, EstimatorConfig(imu_lever_arm=mode), tm), _inputs(df))


def test_relation_inverts_the_simulators_mounting():
    """cg_accelerations undoes the simulator's rigid-body lever arm (planar rates)."""
    rng = np.random.default_rng(0)
    n = 50
    f = rng.normal(0, 3, (n, 3))
    rates = np.c_[np.zeros((n, 2)), rng.normal(0, 0.5, n)]
    dots = np.c_[np.zeros((n, 2)), rng.normal(0, 1.0, n)]
    fs, _ = mount_imu(f, rates, dots, Mounting(offset=OFFSET))
    for k in range(n):
        ax, ay = cg_accelerations(fs[k, 0], fs[k, 1], rates[k, 2], dots[k, 2], *OFFSET[:2])
        assert ax == pytest.approx(f[k, 0], abs=1e-12)
        assert ay == pytest.approx(f[k, 1], abs=1e-12)


def test_vehicle_file_keys():
    veh = load_vehicle()
    assert (veh.imu_x, veh.imu_y, veh.imu_z) == (0.0, 0.0, 0.0)
    assert veh.replace(imu_x=-0.4).imu_x == -0.4
    with pytest.raises(VehicleParameterError, match="imu_x"):
        veh.replace(imu_x=40.0)
    with pytest.raises(ValueError, match="imu_lever_arm"):
        EstimatorConfig(imu_lever_arm="guess")


def _error(z, at_cg):
    """RMS of the accelerometer axes against the sensor at the CG [m/s^2]."""
    return np.sqrt(np.mean((z[:, [AX, AY]] - at_cg) ** 2, axis=0))


def test_file_position_compensates_toward_the_cg(setting):
    """Measured: a_x 0.044 -> 0.007, a_y 0.140 -> 0.023 m/s^2 (the rest: the roll and pitch
    rates' terms with z = 0, the yaw-acceleration filter's lag and noise)."""
    veh, tm, df, at_cg = setting
    err = {}
    for mode, v in (("none", veh), ("file", veh.replace(imu_x=OFFSET[0], imu_y=OFFSET[1]))):
        err[mode] = _error(_front(v, tm, df, mode)["z"], at_cg)
    assert err["none"][1] > 0.1, err  # the lever arm is there to be compensated
    assert err["file"][1] < 0.3 * err["none"][1], err
    assert err["file"][0] < 0.3 * err["none"][0], err


def test_identified_y_converges_to_the_mounting(setting):
    """y from the yaw transients within Y_TOL (measured +0.13 for +0.12); x stays the file's."""
    veh, tm, df, at_cg = setting
    for x_file in (0.0, -0.2):
        S = _front(veh.replace(imu_x=x_file), tm, df, "identified")
        x, y, sx, sy = S["lever_arm"][-1, :4]
        assert x == x_file and sx == 0.0
        assert abs(y - OFFSET[1]) < Y_TOL, (y, sy)
        assert sy < 0.05
        assert abs(y - OFFSET[1]) < 3 * sy + 0.01
    # with y, a_x moves toward the CG's (measured 0.044 -> 0.017 m/s^2)
    S = _front(veh, tm, df, "identified")
    e_id = _error(S["z"], at_cg)
    e_raw = _error(_front(veh, tm, df, "none")["z"], at_cg)
    assert e_id[0] < 0.6 * e_raw[0], (e_id, e_raw)


def _raw_fields(setting):
    veh, tm, df, _ = setting
    S = _front(veh, tm, df, "none")  # mode none: z as the guard passed it
    return veh, S


def test_batch_equals_step(setting):
    veh, S = _raw_fields(setting)
    prm = parameter_array(veh, "identified")
    batch = LeverArmStage(veh, "identified")
    Zb = S["z"].copy()
    outb = np.empty_like(S["lever_arm"])
    lever_arm_run_kernel(Zb, S["ok"], S["t"], S["flags"], np.ascontiguousarray(S["sideslip"]),
                         prm, batch.st, outb)  # fmt: skip
    step = LeverArmStage(veh, "identified")
    Zs = S["z"].copy()
    outs = np.empty_like(outb)
    for i in range(len(Zs)):
        s = {"z": Zs[i], "ok": S["ok"][i], "t": S["t"][i], "flags": S["flags"][i],
             "sideslip": S["sideslip"][i], "lever_arm": outs[i]}  # fmt: skip
        step.step(s)
    np.testing.assert_allclose(outs, outb, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Zs, Zb, rtol=0, atol=1e-9)


def test_nan_burst_and_spikes_do_not_move_the_estimate(setting):
    """A 1 s NaN burst and ten 30 m/s^2 spikes in a_x, through the input guard."""
    veh, tm, df, _ = setting
    clean = _front(veh, tm, df, "identified")["lever_arm"]
    bad = df.copy()
    ax = bad["ax"].to_numpy().copy()
    t = bad["t"].to_numpy()
    ax[(t > 15.0) & (t < 16.0)] = np.nan
    spikes = np.searchsorted(t, np.linspace(20.0, 28.0, 10))
    ax[spikes] += 30.0
    bad["ax"] = ax
    hit = _front(veh, tm, bad, "identified")["lever_arm"]
    assert np.isfinite(hit[:, :4]).all()
    # bound: the clean estimate's own sigma at the end (the faults take some rows'
    # information away; they must not add a wrong one), and 0.05 m at any time
    assert abs(hit[-1, 1] - clean[-1, 1]) < clean[-1, 3], (hit[-1], clean[-1])
    assert np.max(np.abs(hit[:, 1] - clean[:, 1])) < 0.05
    assert abs(hit[-1, 1] - OFFSET[1]) < Y_TOL


def test_kernel_leaves_rejected_axes_alone():
    veh = load_vehicle().replace(imu_x=-0.4)
    prm = parameter_array(veh, "file")
    st = LeverArmStage(veh, "file").st

    z = np.full(N_CHANNELS, 1.0)
    z[YAW_RATE] = 0.5
    ok = np.ones(N_CHANNELS, bool)
    ok[AX] = False
    out = np.empty(5)
    lever_arm_kernel(z, ok, 0.0, 0, 20.0, 0.0, 0.01, prm, st, out)
    assert z[AX] == 1.0 and z[AY] == 1.0


def test_mode_none_leaves_the_accelerometer_alone(setting):
    """The default: z as the guard passed it (the estimate as before the stage existed)."""
    veh, tm, df, _ = setting
    z = _front(veh.replace(imu_x=-0.4, imu_y=0.1), tm, df, "none")["z"]
    raw = df[["ax", "ay"]].to_numpy()
    np.testing.assert_array_equal(z[:, [AX, AY]], raw)
