"""mu on a tire family we did not build the sources on: a brush-model (Fiala-type, combined
slip) tire of the cross-plant ``sedan-brush`` family, validation split (never the test
split), against the simulator's true mu. Inputs: the simulator's forces and slips with
realistic noise (benchmarks/friction_inputs.truth_inputs), so that the test measures the
friction sources and the fusion, not today's observers."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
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


@lru_cache(maxsize=2)
def _brush_ice_run(window_off=False):
    """sedan-brush, validation split, seed 0, run 3: mu-blind manoeuvre on ice (mu 0.25);
    ``window_off``: the bend read against the vehicle file's stiffness alone."""
    run = plant_mix("sedan-brush", "validation", 4, seed=0)[3]
    df = run.simulate().data
    settings = FusionSettings(slope_window_lateral=0.0) if window_off else None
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


def test_brush_tire_mu_mae_over_observable_samples_meets_the_goal():
    """The brush tire's slip stiffness at small slip is below the vehicle file's (rear axle
    8.9-10.8 against 12.5 per rad on this family's validation runs, lower on ice): read
    against the file's, the bend reads early and mu low (0.062 on the observable samples,
    measured 2026-12-20); read against the axle's window slope where it is significantly
    below the file's (FusionSettings.slope_lateral_lower_only, the default) mu MAE over the
    observable samples is within the issue's goal 0.05 (measured 0.012, 67 % observable)."""
    df, out, _, keep = _brush_ice_run()
    obs = out["mu_observable"].to_numpy() & keep
    err = np.abs(out["mu"].to_numpy() - df["mu"].to_numpy())
    assert err[obs].mean() <= 0.05, err[obs].mean()


def test_with_the_files_stiffness_alone_the_brush_tire_reads_low():
    """The cause, shown: with the window off the same run reads mu low on its observable
    samples, beyond the goal (the bias the window's stiffness removes)."""
    df, out, _, keep = _brush_ice_run(window_off=True)
    obs = out["mu_observable"].to_numpy() & keep
    bias = (out["mu"].to_numpy() - df["mu"].to_numpy())[obs]
    assert np.abs(bias).mean() > 0.05 and np.median(bias) < 0.0
