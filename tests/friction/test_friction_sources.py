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
