"""The brush-model source against the simulator's Magic Formula tire (not the brush model)."""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.friction.fusion import stiffness_priors
from tireforce.friction.sources import OBS_NONE, OBS_VALUE, brush_mu_observation
from tireforce.params import load_vehicle
from tireforce.simulator.tire import load_tire, magic_formula, tune_to_vehicle


def _observe(y, slip, c, sigma_y=0.01, sigma_slip=0.0005):
    out = np.empty(5)
    brush_mu_observation(
        y, slip, c, 0.0, sigma_y, sigma_slip, 0.0, 0.04, 0.15, 0.1, 3.0, 0.85, 0.12, out
    )
    return out


@pytest.mark.parametrize("mu", [0.85, 0.6, 0.35, 0.25])
def test_longitudinal_near_the_limit_reads_the_tires_mu(mu):
    veh = load_vehicle()
    tire = tune_to_vehicle(load_tire(), veh)
    fz = tire.fz_nominal
    c = stiffness_priors(veh)[0]
    # 80, 90 and 95 % of the peak force, on the rising side of the Magic Formula curve
    kappa = np.linspace(0.001, 0.3, 3000)
    fx, _ = magic_formula(kappa, 0.0, fz, mu, tire)
    peak = int(np.argmax(fx))
    for share in (0.8, 0.9, 0.95):
        i = int(np.argmin(np.abs(fx[:peak] - share * fx[peak])))
        o = _observe(fx[i] / fz, kappa[i], c)
        assert o[0] == OBS_VALUE
        # the brush curve is not the Magic Formula: its sigma must cover the difference,
        # and near the peak the value must be close
        assert abs(o[1] - mu) <= 2.0 * o[2]
        if share >= 0.9:
            assert abs(o[1] - mu) <= 0.15 * mu


def test_linear_region_carries_no_value():
    veh = load_vehicle()
    tire = tune_to_vehicle(load_tire(), veh)
    c = stiffness_priors(veh)[0]
    fx, _ = magic_formula(0.01, 0.0, tire.fz_nominal, 0.85, tire)  # 20 % of the dry peak
    assert _observe(float(fx) / tire.fz_nominal, 0.01, c)[0] == OBS_NONE


@pytest.mark.parametrize("mu", [0.85, 0.25])
def test_full_sliding_reads_mu_with_a_lower_bound(mu):
    veh = load_vehicle()
    tire = tune_to_vehicle(load_tire(), veh)
    c = stiffness_priors(veh)[0]
    fx, _ = magic_formula(-0.3, 0.0, tire.fz_nominal, mu, tire)  # locked far past the peak
    o = _observe(float(fx) / tire.fz_nominal, -0.3, c)
    assert o[0] == OBS_VALUE
    assert o[4] <= mu + 1e-9  # a sliding tire shows at most its peak friction
    assert abs(o[1] - mu) <= 2.0 * o[2]


def test_a_softer_tire_than_the_file_reads_no_bend_once_the_stiffness_is_uncertain():
    """A Magic Formula tire 30 % softer than the vehicle file at half of its dry grip: read
    against the file's stiffness taken as exact, the shortfall looks like a bend (a low mu);
    with the stiffness' distance from the file in its sigma (stiffness_sigma) no value is
    claimed, and the point's utilisation bound stays below the true mu."""
    from tireforce.friction.sources import stiffness_sigma

    veh = load_vehicle()
    soft = veh.replace(longitudinal_stiffness=0.7 * veh.longitudinal_stiffness)
    tire = tune_to_vehicle(load_tire(), soft)
    fz = tire.fz_nominal
    c_file = stiffness_priors(veh)[0]
    kappa = np.linspace(0.0005, 0.2, 4000)
    fx, _ = magic_formula(kappa, 0.0, fz, 0.85, tire)
    i = int(np.argmin(np.abs(fx / fz - 0.5 * 0.85)))
    y, k = float(fx[i] / fz), float(kappa[i])
    exact = _observe(y, k, c_file)
    assert exact[0] == OBS_VALUE and exact[1] < 0.6  # the false bend the file's c reads
    # the file's c learned down towards the tire's (0.7 c_file): its distance is the sigma
    c_learned = 0.75 * c_file
    out = np.empty(5)
    brush_mu_observation(y, k, c_learned, 0.0, 0.01, 0.0005,
                         stiffness_sigma(c_learned, (0.02 * c_file) ** 2, c_file),
                         0.04, 0.15, 0.1, 3.0, 0.85, 0.12, out)  # fmt: skip
    assert out[0] == OBS_NONE


def test_sliding_read_only_from_a_too_stiff_stiffness_gives_the_bound_alone():
    """A tire at 30 % of its grip (linear) read with a stiffness four times its own looks
    past the brush peak; with that stiffness' distance from the file in its sigma, only the
    utilisation bound (<= the true mu) comes out, no value."""
    from tireforce.friction.sources import stiffness_sigma

    veh = load_vehicle()
    tire = tune_to_vehicle(load_tire(), veh)
    fz = tire.fz_nominal
    c = stiffness_priors(veh)[0]
    fx, _ = magic_formula(0.01, 0.0, fz, 0.85, tire)
    y = float(fx) / fz
    out = np.empty(5)
    brush_mu_observation(y, 0.01, 4.0 * c, 0.0, 0.01, 0.0005, stiffness_sigma(4.0 * c, 0.0, c),
                         0.04, 0.15, 0.1, 3.0, 0.85, 0.12, out)  # fmt: skip
    assert out[0] == OBS_NONE
    assert np.isfinite(out[4]) and out[4] <= 0.85


def test_the_stiffness_is_learned_where_the_tire_is_linear():
    """stiffness_update on a Magic Formula tire tuned to 1.2 x the file's stiffness, at about
    15 % of its grip with mu known: the learned stiffness ends within 4 % of the tire's own
    slope at zero slip (from the curve, not the estimator; the brush bend correction is
    up to 4 % more than this Magic Formula curve's there); a point near the peak leaves it
    unchanged."""
    from tireforce.friction.sources import stiffness_update

    veh = load_vehicle()
    stiff = veh.replace(longitudinal_stiffness=1.2 * veh.longitudinal_stiffness)
    tire = tune_to_vehicle(load_tire(), stiff)
    fz = tire.fz_nominal
    c_file = stiffness_priors(veh)[0]
    f1, _ = magic_formula(1e-5, 0.0, fz, 0.85, tire)
    c_true = float(f1) / fz / 1e-5
    c, var = c_file, (0.15 * c_file) ** 2
    for k in np.tile(np.linspace(0.002, 0.005, 7), 30):
        fx, _ = magic_formula(k, 0.0, fz, 0.85, tire)
        c, var = stiffness_update(c, var, float(fx) / fz, k, 0.85, 0.8, 0.15, 0.01, 0.0, 0.003,
                                  0.6 * c_file, 1.4 * c_file)  # fmt: skip
    assert abs(c / c_true - 1.0) <= 0.04
    assert abs(c / c_file - 1.0) > 0.08  # it moved off the file's value
    fx, _ = magic_formula(0.1, 0.0, fz, 0.85, tire)
    assert stiffness_update(c, var, float(fx) / fz, 0.1, 0.85, 0.8, 0.15, 0.01, 0.0, 0.003,
                            0.6 * c_file, 1.4 * c_file) == (c, var)  # fmt: skip
