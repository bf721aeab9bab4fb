"""The fault matrix of issue 15 as tests: each fault injected into a held-out simulator run.

For every fault the input guard handles: no traceback, no NaN out, the affected rows
flagged within the allowed latency (0.1 s; 0.2 s stuck; 1 s bias), no row ``valid``
while the input is known corrupt, and recovery within 1.5x of the clean run's NRMS
(against the simulator's truth) over the 5 s after the fault. Faults the estimator does
not meet yet are ``xfail(strict=True)`` with the measured reason, so a fix shows up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.faults import FAULTS, score_fault
from tireforce.pipeline import EstimatorConfig, OnlineEstimator
from tireforce.simulator import simulate
from tireforce.types import FLAG_BITS

TRAIN = [
    ("paper-sim", 0, 12.0),
    ("iso7401-sine", 1, 10.0),
    ("iso4138-circle", 2, 14.0),
    ("brake-in-turn", 3, 10.0),
    ("paper-mu-jump", 4, 12.0),
]
FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}


@pytest.fixture(scope="module")
def model():
    data = [simulate(n, seed=s, duration=d).data for n, s, d in TRAIN]
    return OnlineEstimator(config=EstimatorConfig(learner_params=FAST)).fit(data)


@pytest.fixture(scope="module")
def test_run(model):
    """A held-out run (other seed, longer) and its clean estimate."""
    clean = simulate("paper-mu-jump", seed=12, duration=20.0).data
    return clean, model.predict(clean)


def _score(model, test_run, name):
    clean, clean_est = test_run
    return score_fault(model.predict, clean, FAULTS[name], seed=12, clean_estimate=clean_est)


GUARD_FAULTS = [
    "nan_burst",
    "stuck",
    "spikes",
    "wheel_zero",
    "time_jump",
    "ax_bias",
    "reversing",
    "no_u",
    "rate_50hz",
    "rate_200hz",
    "time_gap",
    "ay_in_g",
    "steer_degrees_mid",
]


@pytest.mark.parametrize("name", GUARD_FAULTS)
def test_fault_is_flagged_and_recovered(model, test_run, name):
    s = _score(model, test_run, name)
    assert s.outcome == "ok", s.outcome
    assert s.nan_out == 0
    if s.corrupt_rows:
        assert s.latency <= s.latency_allowed + 1e-9, s.latency
    assert s.valid_while_corrupt == 0
    if math.isfinite(s.recovery):
        assert s.recovery <= 1.5, (s.recovery, s.extra)


@pytest.mark.parametrize("name", ["duplicate_stamp", "steer_degrees", "wheel_rpm"])
def test_file_level_faults_are_clear_refusals(model, test_run, name):
    s = _score(model, test_run, name)
    assert s.outcome.startswith("refused:"), s.outcome
    assert "\n" not in s.outcome


def test_duplicate_stamp_message_reads_plain_numbers(model, test_run):
    s = _score(model, test_run, "duplicate_stamp")
    assert "np.float64" not in s.outcome
    assert "has t=7.99 after t=7.99" in s.outcome  # row 800 of a 100 Hz run copied from 799


def test_standstill_is_flagged(model, test_run):
    s = _score(model, test_run, "standstill")
    assert s.outcome == "ok" and s.nan_out == 0
    assert s.latency <= 0.1
    assert s.extra["rest_rows_flagged"] > 0.95


def test_standstill_forces_are_static(model, test_run):
    s = _score(model, test_run, "standstill")
    # static loads m g b / (2 l), m g a / (2 l): the injector writes them as truth
    assert s.extra["fz_rest_error_N"] < 300.0
    assert s.extra["fy_rest_max_N"] < 100.0
    assert s.recovery <= 1.5


def test_model_with_torques_runs_without_them(model, test_run):
    s = _score(model, test_run, "no_torque")
    assert s.outcome == "ok", s.outcome


@pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-20 (results/faults.json on 904ef66): no-torque recovery "
    "2.01x / 2.12x on the two files (2.38x / 2.55x before the relaxation length 0); the "
    "accelerometer's noise and bias in m a_x, common to the four wheels, are what the "
    "torque-free split lacks (issue 15's goal 1.5x)",
)
def test_no_torque_recovery_within_goal(model, test_run):
    s = _score(model, test_run, "no_torque")
    assert s.recovery <= 1.5, (s.recovery, s.extra)


def test_reversing_rows_are_flagged_invalid(model, test_run):
    clean, _ = test_run
    inj = FAULTS["reversing"].inject(clean, np.random.default_rng(0))
    est = model.predict(inj.data)
    t = est["t"].to_numpy()
    rows = (t >= inj.onset) & (t < inj.end)
    assert np.all(est["flags"].to_numpy()[rows] & FLAG_BITS["reversing"])
    assert not est["valid"].to_numpy()[rows].any()


def _mu_and_road_after(model, test_run, name):
    """Largest |mu - mu clean| and the share of rows whose road type differs from the clean
    run's, over the rows from 1 s after the fault's end (rows matched on the drive's time).

    |mu - mu clean| is the least over a shift of one sample either way: where the tires first
    show friction mu falls from the prior by up to 0.1 a sample, and a fault that restarts the
    inputs' low-pass may move that first update by one sample (measured: 0.093 at the row of
    the first update, 0.006 one sample later). A displaced mu, the failure this test is for
    (issue 15: pushed to gravel or ice for the rest of the file), is off at every shift.
    """
    clean, clean_est = test_run
    inj = FAULTS[name].inject(clean, np.random.default_rng(12))
    est = model.predict(inj.data)
    t = inj.data["t"].to_numpy()
    base_t = t.copy()
    if name == "standstill":
        base_t = t - 5.0
    elif name == "time_jump":
        base_t = np.where(t >= inj.onset, t - 5.0, t)
    end = inj.end if math.isfinite(inj.end) else inj.onset + inj.latency
    if name == "standstill":
        end = float(clean["t"].iloc[0]) + 5.0  # the drive's start, in clean time, + 5 s
    rows = base_t >= end + 1.0
    ref = clean_est.set_index(clean["t"].to_numpy()).reindex(
        base_t[rows], method="nearest", tolerance=1e-6
    )
    mu, mu_ref = est["mu"].to_numpy()[rows], ref["mu"].to_numpy()
    shifted = [np.abs(mu - mu_ref)]
    shifted += [np.abs(mu[1:] - mu_ref[:-1]), np.abs(mu[:-1] - mu_ref[1:])]
    dmu = shifted[0].copy()
    dmu[1:] = np.fmin(dmu[1:], shifted[1])
    dmu[:-1] = np.fmin(dmu[:-1], shifted[2])
    road = est["road_type"].to_numpy()[rows] != ref["road_type"].to_numpy()
    return float(np.nanmax(dmu)), float(np.mean(road))


@pytest.mark.parametrize(
    "name",
    [
        "standstill",
        "time_gap",
        "nan_burst",
        "spikes",
        "wheel_zero",
        "stuck",
        "time_jump",
        "ax_bias",  # a_x bridged by the EKF: the friction update goes on (fusion.effective_fault_mask)
    ],
)
def test_faults_do_not_move_mu_or_the_road_type(model, test_run, name):
    dmu, road_differs = _mu_and_road_after(model, test_run, name)
    assert dmu <= 0.05, dmu
    assert road_differs <= 0.01, road_differs
