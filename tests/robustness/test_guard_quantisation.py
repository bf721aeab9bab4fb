"""The input guard's false alarms do not depend on the CAN signals' resolution (issues 12, 15).

Production CAN signals are quantised (wheel speeds 0.01-0.03 km/h, accelerations
0.035 m/s^2, yaw rate 0.1 deg/s, steering 0.1 deg: :data:`tireforce.report.quantisation.LEVELS`).
A guard whose alarms on clean data grow with the wheel-speed resolution raises them on every
production car. A clean validation-split run of the brush-tire family whose rear wheel spins
up in a traction loss (~47 rad/s^2, 0.1 s before its deviation from the car's speed says it
slips): on main, quantised, the wheel gate held the spin-up back as spikes wherever a_x's
quantisation ended the corroborated transient that covered it unquantised (100 Hz:
55 -> 58/63/58 wheel-spike rows, 95 -> 97/102/97 alarm rows at 0.01/0.02/0.03 km/h).

Expectation (not from the detectors' equations): the run is clean (no fault injected), so a
quantised copy of it must raise no more alarm rows than the unquantised one, up to
``TOLERANCE`` rows: a gate statistic near its threshold flips either way under any
perturbation of the readings (on 64 validation runs of three seeds, 50/100/200 Hz and the
three levels, the quantised count of alarm rows other than ``stale_input`` is below the
clean one in 84 of 576 comparisons and above it in 128), and a spike the gate rejects costs
up to two rows (the spike and a neighbour the predictor held back).

Not covered here: stale a_x / a_y on runs with a nearly noiseless accelerometer, which
quantised at 0.035 m/s^2 hold one value for 1-2 s (``test_guard_stuck_quantised``: the
stuck check now asks a physical reference); and on 28 of the 576 comparisons the quantised
run still raises more than ``TOLERANCE`` extra non-stale rows (28 on main too; not met).
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.faults import ALARM_BITS, guard_flags, resample
from tireforce.report.quantisation import LEVELS, column_steps, quantise
from tireforce.simulator.plants import plant_mix

RATES = (50.0, 100.0, 200.0)
#: Extra alarm rows allowed on the quantised copy (the module docstring).
TOLERANCE = 2


@pytest.fixture(scope="module")
def run():
    """sedan-brush-validation-s1-003: a clean validation run with a traction-loss spin-up."""
    r = plant_mix("sedan-brush", "validation", 4, seed=1)[3]
    return r.simulate().data, r.plant.vehicle_file


def _alarm_rows(df, vehicle):
    _, flags, _, _ = guard_flags(df, vehicle)
    return int(np.count_nonzero(flags & ALARM_BITS))


@pytest.mark.parametrize("rate", RATES)
def test_can_quantised_inputs_raise_no_more_guard_alarms(run, rate):
    data, vehicle = run
    df = resample(data, rate)
    clean = _alarm_rows(df, vehicle)
    for name, level in LEVELS.items():
        q = quantise(df, column_steps(level, vehicle.wheel_radius))
        assert _alarm_rows(q, vehicle) <= clean + TOLERANCE, (rate, name, clean)
