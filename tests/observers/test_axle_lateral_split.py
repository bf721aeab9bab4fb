"""The left/right split of the lateral observer against the simulator's Magic Formula tire.

Expectations come from the tire, not from the observer: the MF cornering stiffness
Ky = p_Ky1 Fz0 sin(2 atan(Fz / (p_Ky2 Fz0))) (Pacejka 2012, eq. 4.E25) has the local load
exponent d ln Ky / d ln Fz = (1 - x^2) / (1 + x^2), x = Fz / (p_Ky2 Fz0); and the per-wheel
forces of a steady-state cornering run are the simulator's ``fy_*`` truth.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tireforce.observers.axle_lateral import (
    IDENTIFIED,
    AxleLateralObserver,
    pack_params,
    slip_utilisation,
)
from tireforce.observers.axle_tire import (
    brush_force,
    identify_axle_tire,
    identify_split_exponents,
)
from tireforce.params.vehicle import GRAVITY
from tireforce.simulator import get_scenario, simulate
from tireforce.simulator.tire import load_tire, tune_to_vehicle

from ._helpers import HAND_TIRE, WHEELS


def mf_local_exponent(fz, tire) -> float:
    """d ln Ky / d ln Fz of the MF stiffness at load ``fz`` [-] (module docstring)."""
    x = fz / (tire.p_ky2 * tire.fz_nominal)
    return (1.0 - x * x) / (1.0 + x * x)


def _training(runs):
    return [runs[("table4", n, 100.0)] for n in ("iso3888-2", "brake-in-turn", "iso7401-sine")]


@pytest.fixture(scope="module")
def exponents(runs):
    """Split exponents identified from three Table 4 runs of the shared fixture."""
    return identify_split_exponents(_training(runs))


@pytest.fixture(scope="module")
def tire_model(runs, vehicles):
    """The axle tire identified from the same runs (stiffness and split exponents)."""
    return identify_axle_tire(_training(runs), vehicles["table4"])


@pytest.fixture(scope="module")
def circle(vehicles):
    """Steady-state cornering on dry asphalt: 40 m radius at 50 km/h (a_y about 0.49 g)."""
    sc = replace(
        get_scenario("iso4138-circle"),
        name="circle-50",
        duration=14.0,
        speed_kmh=50.0,
        speed=[{"kind": "hold"}],
        road=[{"start": 0.0, "left": "dry_asphalt"}],
        steering={
            "mode": "path",
            "course": [
                {"kind": "straight", "length": 10.0},
                {"kind": "arc", "radius": 40.0, "angle": 150.0},
            ],
        },
    )
    return simulate(sc, vehicle=vehicles["table4"], seed=5).data


def test_identified_exponent_is_the_magic_formula_load_sensitivity(vehicles, exponents):
    veh = vehicles["table4"]
    tire = tune_to_vehicle(load_tire(), veh)
    l = veh.wheelbase
    fz_f = veh.mass * GRAVITY * veh.b / (2 * l)
    fz_r = veh.mass * GRAVITY * veh.a / (2 * l)
    expected = (mf_local_exponent(fz_f, tire), mf_local_exponent(fz_r, tire))
    # Table 4 tuned: x_f = 1.10, x_r = 0.59 -> -0.09 and 0.49; the cornering loads spread
    # about the static ones (the local exponent moves by about 0.1 per 10 % of load)
    for got, want in zip(exponents, expected, strict=True):
        assert got is not None
        assert abs(got - want) < 0.15, (exponents, expected)
    # and neither is the across-axle exponent of the vehicle file (0.21) nor the load split
    assert exponents[0] < 0.1 and exponents[1] > 0.35


def _share_errors(df, veh, load_exponent, tire_model):
    """Mean |s_est - s_true| of each axle's left share over the steady part of the circle,
    the observer fed with the simulator's truth (planar a_y, yaw rate, Fx, Fz, slip angles,
    mu), so the axle totals are right and only the split is tested."""
    obs = AxleLateralObserver(veh, load_exponent=load_exponent, tire_model=tire_model)
    cols = lambda p: df[[f"{p}{w}" for w in WHEELS]].to_numpy(float)  # noqa: E731
    out = obs.run(
        df["t"], df["true_ay"], df["true_yaw_rate"], df["delta_fl"], df["delta_fr"],
        cols("fx_"), cols("fz_"), cols("true_slip_angle_"), df["mu"],
    )  # fmt: skip
    truth, fz = cols("fy_"), cols("fz_")
    steady = np.abs(df["true_ay"].to_numpy()) > 0.9 * np.abs(df["true_ay"]).max()
    assert steady.sum() > 200
    err, spread = [], []
    for j in range(2):
        sl = slice(2 * j, 2 * j + 2)
        a_true, a_est = truth[steady, sl].sum(1), out["fy"][steady, sl].sum(1)
        err.append(
            float(np.mean(np.abs(out["fy"][steady, 2 * j] / a_est - truth[steady, 2 * j] / a_true)))
        )
        spread.append(float(np.mean(np.abs(np.log(fz[steady, 2 * j] / fz[steady, 2 * j + 1])))))
    return err, spread


def test_identified_split_on_steady_cornering_against_truth(vehicles, tire_model, circle):
    veh = vehicles["table4"]
    assert tire_model.split_exponent_front is not None
    ident, spread = _share_errors(circle, veh, IDENTIFIED, tire_model)
    load, _ = _share_errors(circle, veh, 1.0, None)
    # hand bound: ds/dp = s (1 - s) ln(Fz_l / Fz_r) <= ln(.)/4; an exponent off by 0.15
    # (the MF test above) and the utilisation blend's (1 - p) eta^2 at eta ~ 0.5 give
    # |ds| <= (0.15 + 0.25) ln(.)/4 per axle
    for j in range(2):
        bound = (0.15 + 0.25) * spread[j] / 4.0
        assert ident[j] < bound, (j, ident, bound)
    # the load split (p = 1) is off by the MF's flat stiffness: clearly worse
    assert ident[0] < 0.5 * load[0], (ident, load)
    assert ident[1] < load[1], (ident, load)


def test_identified_without_model_takes_the_implied_exponent(vehicles):
    veh = vehicles["table4"]
    p_id = pack_params(veh, load_exponent=IDENTIFIED, tire_model=None)
    p_im = pack_params(veh, load_exponent=None)
    from tireforce.observers import axle_lateral as al

    assert p_id[al.P_LOADEXP] == p_id[al.P_LOADEXP_R] == pytest.approx(0.21, abs=0.01)
    assert p_im[al.P_LOADEXP] == p_id[al.P_LOADEXP]
    with pytest.raises(ValueError, match="load_exponent"):
        pack_params(veh, load_exponent="by-guess")


def test_slip_utilisation_inverts_the_brush_tire():
    c, peak = 80000.0, 6000.0
    for util in (0.0, 0.2, 0.5, 0.8, 0.99):
        # z from 1 - (1 - z)^3 = util, the slip t = 3 F_peak z / C, the force by the brush law
        z = 1.0 - (1.0 - util) ** (1.0 / 3.0)
        t = 3.0 * peak * z / c
        if t > 0:
            assert slip_utilisation(brush_force(t, c, peak), t, c) == pytest.approx(util, abs=1e-9)
            assert slip_utilisation(-brush_force(t, c, peak), -t, c) == pytest.approx(
                util, abs=1e-9
            )
    assert slip_utilisation(peak, 0.3, c) == 1.0  # beyond the saturation slip 3 F_peak / C = 0.225
    assert slip_utilisation(1000.0, -0.01, c) == 0.0  # force against the slip (a transient)
    assert slip_utilisation(1000.0, math.nan, c) == 0.0


def test_identified_split_batch_equals_step(vehicles, exponents, circle):
    veh = vehicles["table4"]
    model = replace(HAND_TIRE, split_exponent_front=exponents[0],
                    split_exponent_rear=exponents[1])  # fmt: skip
    df = circle.iloc[:400]
    cols = lambda p: df[[f"{p}{w}" for w in WHEELS]].to_numpy(float)  # noqa: E731
    args = (df["t"].to_numpy(), df["true_ay"].to_numpy(), df["true_yaw_rate"].to_numpy(),
            df["delta_fl"].to_numpy(), df["delta_fr"].to_numpy(), cols("fx_"), cols("fz_"),
            cols("true_slip_angle_"), df["mu"].to_numpy())  # fmt: skip
    batch = AxleLateralObserver(veh, load_exponent=IDENTIFIED, tire_model=model).run(*args)
    one = AxleLateralObserver(veh, load_exponent=IDENTIFIED, tire_model=model)
    rows = np.array([one.step(*(a[k] for a in args))["fy"][0] for k in range(len(df))])
    assert np.max(np.abs(rows - batch["fy"])) <= 1e-9 * max(1.0, np.abs(batch["fy"]).max())
    assert math.isfinite(float(batch["fy"].sum()))


def test_identified_exponents_must_agree_with_the_vehicle_file(vehicles, exponents):
    """Table 4's tuned MF tire: the mean of the identified exponents is the file's 0.21
    (within the 0.15 of the MF test); exponents that contradict the file fall back to it."""
    from tireforce.observers.axle_lateral import implied_load_exponent, split_load_exponents

    veh = vehicles["table4"]
    assert abs(0.5 * (exponents[0] + exponents[1]) - implied_load_exponent(veh)) < 0.15
    model = replace(HAND_TIRE, split_exponent_front=exponents[0],
                    split_exponent_rear=exponents[1])  # fmt: skip
    assert split_load_exponents(veh, model) == exponents
    # a car whose file says C ~ Fz across the axles (p = 1) but whose training tires are flat
    linear = veh.replace(cornering_stiffness_rear=veh.cornering_stiffness_front * veh.a / veh.b)
    assert implied_load_exponent(linear) == pytest.approx(1.0)
    assert split_load_exponents(linear, model) == pytest.approx((1.0, 1.0))
