"""The a_y unit test in fast yaw transients at the limit: a clean a_y is not named g.

Issue 15 (round 3): in a steep yaw transient at the limit the car yaws while its
velocity barely turns (a_y = u r + v_dot with v_dot near -0.9 u r: the simulator's
truth shows |a_y| below 0.3 |u r| with |u r| above 5 m/s^2), and for a few samples
g a_y crosses u r. Each such sample gave the kinematic unit test (``_ay_unit``) an
unbounded log-likelihood ratio; a tenth of a second of them named g, a_y was excluded and
the bridge turned the estimate's F_y by up to 1.7 kN (the quantisation worst case of issue
12). Each sample's evidence is now clipped (``DetectorSettings.ay_unit_clip``, chosen on
the validation and training runs of the four plant families; these two are the validation
runs where the unclipped test named g).

Truth: the simulator's a_y is in m/s^2 throughout, so no row of these clean runs may carry
``unit_change``, at 50, 100 and 200 Hz, unquantised and quantised like production CAN
signals (:mod:`tireforce.report.quantisation`, the coarsest level). a_y switched to g while
the same runs corner is still named within 0.1 s (from the injection).
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.faults import GENERALISATION, guard_flags, resample, score_variant
from tireforce.params.vehicle import GRAVITY
from tireforce.report.quantisation import LEVELS, column_steps, quantise
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

UNIT = FLAG_BITS["unit_change"]
RATES = (50.0, 100.0, 200.0)


@pytest.fixture(scope="module")
def limit_runs():
    """The two validation runs the false naming was measured on (MF and brush sedans)."""
    out = []
    for family, k in (("sedan-mf", 3), ("sedan-brush", 1)):
        r = plant_mix(family, "validation", k + 1, seed=0)[k]
        out.append((r.name, r.simulate().data, r.plant.vehicle_file))
    return out


def _limit_transient_rows(df):
    """Rows where the car yaws far faster than its a_y says (truth): v_dot ~ -u r."""
    ur = df["true_u"].to_numpy() * df["true_yaw_rate"].to_numpy()
    ay = df["true_ay"].to_numpy()
    return (np.abs(ur) > 5.0) & (np.abs(ay) < 0.3 * np.abs(ur))


@pytest.mark.parametrize("quantised", [False, True])
def test_clean_a_y_in_a_limit_transient_is_not_named_g(limit_runs, quantised):
    level = LEVELS[list(LEVELS)[-1]]
    for name, df, vehicle in limit_runs:
        assert _limit_transient_rows(df).sum() >= 20, name  # the situation is there
        if quantised:
            df = quantise(df, column_steps(level, vehicle.wheel_radius))
        for rate in RATES:
            d = resample(df, rate)
            t, flags, ok, _ = guard_flags(d, vehicle)
            unit = (flags & UNIT) != 0
            assert not unit.any(), (name, rate, quantised, t[unit][:5])


def test_a_y_in_g_while_these_runs_corner_is_still_named_within_0_1_s(limit_runs):
    inject = GENERALISATION["ay_in_g"][0]
    n = 0
    for name, df, vehicle in limit_runs:
        for rate in RATES:
            d = resample(df, rate)
            _, flags, _, _ = guard_flags(d, vehicle)
            t = d["t"].to_numpy()
            corner = np.flatnonzero(
                (np.abs(d["true_ay"].to_numpy()) > 2.0) & (t > t[0] + 2.0) & (t < t[-1] - 1.5)
            )
            for k in (0.2, 0.5, 0.8):
                v = inject(d, None, GRAVITY, onset=t[corner[int(k * (corner.size - 1))]])
                s = score_variant(v, flags, vehicle)
                assert s["latency"] <= 0.1 + 1e-9, (name, rate, v.onset, s)
                assert s["valid_while_corrupt"] == 0, (name, rate, v.onset, s)
                n += 1
    assert n == 18
