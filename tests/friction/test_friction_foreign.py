"""mu on a tire family we did not build the sources on: a brush-model (Fiala-type, combined
slip) tire of the cross-plant ``sedan-brush`` family, validation split (never the test
split), against the simulator's true mu. Inputs: the simulator's forces and slips with
realistic noise (benchmarks/friction_inputs.truth_inputs), so that the test measures the
friction sources and the fusion, not today's observers."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from _sims import sim  # noqa: F401  (puts the repository root on sys.path)
from benchmarks.friction_inputs import TRUTH_NOISE, truth_inputs, with_sigmas

from tireforce.friction.fusion import FrictionFusion, FusionSettings
from tireforce.metrics import snap_road_type
from tireforce.params import load_vehicle
from tireforce.road.posterior import RoadPosterior
from tireforce.simulator.plants import plant_mix

SIGMAS = {
    "fx": TRUTH_NOISE["fx"],
    "fy": TRUTH_NOISE["fy"],
    "slip_ratio": TRUTH_NOISE["kappa"],
    "slip_angle": TRUTH_NOISE["alpha"],
}


#: Issue 14's candidate (not the default, FusionSettings.slope_lateral_lower_only): each
#: axle's slip-slope window identifies its stiffness, which may only lower the file's.
WINDOW_LOWER = FusionSettings(slope_window_lateral=4.0, slope_lateral_values=0.0,
                              slope_lateral_lower_only=1.0)  # fmt: skip


@lru_cache(maxsize=2)
def _brush_ice_run(settings=None):
    """sedan-brush, validation split, seed 0, run 3: mu-blind manoeuvre on ice (mu 0.25)."""
    run = plant_mix("sedan-brush", "validation", 4, seed=0)[3]
    df = run.simulate().data
    inp = with_sigmas(truth_inputs(df, seed=0), SIGMAS)
    out = FrictionFusion(load_vehicle(), settings).run(inp)
    road = RoadPosterior().run(df["t"], out["mu"], out["mu_sigma"])
    t = df["t"].to_numpy()
    keep = t >= t[0] + 1.0  # the filters' first second left out, as in the scores
    return df, out, road, keep


def test_brush_tire_mu_is_observed_close_to_the_truth():
    df, out, road, keep = _brush_ice_run()
    mu = df["mu"].to_numpy()
    assert np.all(np.isfinite(out["mu"])) and np.all(out["mu_sigma"] > 0)
    obs = out["mu_observable"].to_numpy() & keep
    assert obs.sum() >= 0.25 * keep.sum()  # the least observable share
    err = np.abs(out["mu"].to_numpy() - mu)
    assert np.mean(err[obs] <= 0.1) >= 0.95, np.mean(err[obs] <= 0.1)
    # the road class named while observable is the true one (truth snapped to a class)
    right = road["road_type"].to_numpy() == snap_road_type(mu)
    assert np.mean(right[obs]) >= 0.9, np.mean(right[obs])


@pytest.mark.xfail(
    strict=True,
    reason="the brush tire's slip stiffness at small slip is below the vehicle file's (rear "
    "axle 8.9-10.8 against 12.5 per rad on this family's validation runs, lower on ice): the "
    "bend reads early, mu is low by 0.062 on the observable samples (goal <= 0.05); with the "
    "stiffness learned online (errors-in-variables update) it is 0.061 at stiffness_rel_sigma "
    "0.15 and 0.038 at 0.3, but at 0.3 this family's dry and snow validation runs are never "
    "observable (measured 2026-12-20, seed 0), so it is not the default",
)
def test_brush_tire_mu_mae_over_observable_samples_meets_the_goal():
    df, out, _, keep = _brush_ice_run()
    obs = out["mu_observable"].to_numpy() & keep
    err = np.abs(out["mu"].to_numpy() - df["mu"].to_numpy())
    assert err[obs].mean() <= 0.05, err[obs].mean()


def test_the_window_stiffness_that_only_lowers_the_files_meets_the_brush_goal():
    """Issue 14's candidate: the rear axle's window slope (the brush tire's own, below the
    file's) read against instead of the file's: mu MAE over observable samples <= 0.05 on
    the brush ice run, with at least 25 % of it observable (measured 0.044, 41 %; not the
    default: FusionSettings.slope_lateral_lower_only)."""
    df, out, _, keep = _brush_ice_run(WINDOW_LOWER)
    obs = out["mu_observable"].to_numpy() & keep
    assert obs.sum() >= 0.25 * keep.sum()
    err = np.abs(out["mu"].to_numpy() - df["mu"].to_numpy())
    assert err[obs].mean() <= 0.05, err[obs].mean()
