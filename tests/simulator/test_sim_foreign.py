"""The foreign test plant (CommonRoad multi-body model) comes out in ISO axes, contract-shaped."""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.simulator.foreign import ForeignRun, simulate_foreign, vehicle_file

pytest.importorskip("vehiclemodels")


@pytest.fixture(scope="module")
def left_step():
    run = ForeignRun(
        "left-step", 3.0, 60.0, [{"kind": "step", "t0": 0.5, "amplitude": 0.03}], sensors="ideal"
    )
    return simulate_foreign(run)


def test_foreign_plant_left_turn_in_iso_axes(left_step):
    d = left_step.iloc[-50:]
    assert (d["yaw_rate"] > 0).all() and (d["ay"] > 0).all()  # ISO: left turn, y left
    assert (d["fy_fl"] > 0).all() and (d["fy_rr"] > 0).all()
    assert (d["fz_fl"] < d["fz_fr"]).all() and (d["fz_rl"] < d["fz_rr"]).all()  # left unloads
    assert (d["true_roll"] > 0).all()  # ISO roll: left side up in a left turn
    # the four loads carry the car: m g with the package's g = 9.81
    total = d[["fz_fl", "fz_fr", "fz_rl", "fz_rr"]].sum(axis=1)
    np.testing.assert_allclose(total, vehicle_file().mass * 9.81, rtol=0.01)
    # steady turn: a_y = u r within the roll-gravity term of the body-fixed accelerometer
    ur = d["true_u"] * d["true_yaw_rate"]
    np.testing.assert_allclose(d["true_ay"], ur, rtol=0.05)


def test_foreign_plant_writes_the_contract_inputs(left_step):
    assert set(ESTIMATOR_INPUTS) <= set(left_step.columns) | {"u"}
    assert np.isfinite(left_step.to_numpy(dtype=float, na_value=np.nan)).all()
