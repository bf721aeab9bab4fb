"""Shared fixtures of the fleet tests: one model, one set of MDF4 logs, one Dask cluster.

Built once per session (and on one xdist worker, the tests carry the ``fleet`` group):
a small model trained quickly on two simulated runs, five simulated test runs written as
vendor-style MDF4 logs (one with 20 dropped wheel-speed samples, one in a subfolder), a
corrupt log and a log with a unit mistake, the output of ``tireforce estimate`` for every
log (the reference), and a ``LocalCluster`` of two single-threaded worker processes.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from tireforce.cli import app
from tireforce.contract import ESTIMATOR_INPUTS

HERE = Path(__file__).parent
CHANNELS = HERE / "vendor-mf4.toml"
FAST_SOFNN = {"n_rules_init": 3, "max_rules": 5, "lm_every": 40, "batch_epochs": 2, "window": 100}

#: log id -> (scenario, seed); durations 4 s at 100 Hz
GOOD = {
    "a_sine.mf4": ("iso7401-sine", 11),
    "b_serpentine.mf4": ("paper-sim", 12),
    "c_mujump.mf4": ("paper-mu-jump", 13),
    "day2__d_sweep.mf4": ("sine-sweep", 14),
    "e_dropout.mf4": ("brake-in-turn", 15),
}
#: rows of e_dropout.mf4 whose omega_fl sample is dropped (NaN)
DROPPED = slice(150, 169)
CORRUPT = "x_corrupt.mf4"
UNITS = "y_degs_as_rpm.mf4"


def _sensors(scenario: str, seed: int) -> pd.DataFrame:
    from tireforce.simulator import simulate

    d = simulate(scenario, seed=seed, duration=4.0).data
    return d[[c for c in ESTIMATOR_INPUTS if c in d.columns]].copy()


@pytest.fixture(scope="session")
def fleet_model(tmp_path_factory) -> Path:
    """A small model directory trained on two simulated runs."""
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import simulate

    runs = [
        simulate("paper-sim", seed=1, duration=6.0).data,
        simulate("paper-mu-jump", seed=2, duration=6.0).data,
    ]
    cfg = EstimatorConfig(learner_params=FAST_SOFNN, train_stride=4, min_road_samples=100)
    est = OnlineEstimator(config=cfg).fit(runs)
    return est.save(tmp_path_factory.mktemp("fleet") / "model")


def log_path(root: Path, log_id: str) -> Path:
    return root.joinpath(*log_id.split("__"))


@pytest.fixture(scope="session")
def fleet_logs(tmp_path_factory) -> Path:
    """A folder of logs: five good MDF4 logs, a corrupt one and one with a unit mistake."""
    from tireforce.io import load_channel_map, write_mdf

    cm = load_channel_map(CHANNELS)
    root = tmp_path_factory.mktemp("fleet") / "logs"
    for log_id, (scenario, seed) in GOOD.items():
        s = _sensors(scenario, seed)
        if log_id == "e_dropout.mf4":
            s.loc[DROPPED, "omega_fl"] = np.nan
        write_mdf(s, log_path(root, log_id), channels=cm)
    (root / CORRUPT).write_bytes(b"MDF     4.10    not really" * 20)
    s = _sensors("iso7401-sine", 16)
    for w in ("fl", "fr", "rl", "rr"):  # a logger that stored deg/s under an rpm label
        s[f"omega_{w}"] *= 6.0
    write_mdf(s, root / UNITS, channels=cm)
    return root


def run_estimate(model: Path, log: Path, out: Path) -> tuple[pd.DataFrame | None, str]:
    """`tireforce estimate` of one log: (estimates or None, the CLI's output)."""
    res = CliRunner().invoke(
        app,
        ["estimate", "--model", str(model), "--input", str(log), "--out", str(out)]
        + ["--channels", str(CHANNELS)],
    )
    if res.exit_code != 0:
        return None, res.output
    return pd.read_parquet(out), res.output


@pytest.fixture(scope="session")
def reference(fleet_model, fleet_logs, tmp_path_factory) -> dict:
    """log id -> `tireforce estimate` output (DataFrame) or its error line (str)."""
    out = tmp_path_factory.mktemp("fleet") / "reference"
    ref = {}
    for log_id in [*GOOD, CORRUPT, UNITS]:
        df, text = run_estimate(
            fleet_model, log_path(fleet_logs, log_id), out / f"{log_id}.parquet"
        )
        if df is None:
            lines = [ln for ln in text.splitlines() if ln.startswith("error: ")]
            ref[log_id] = lines[0].removeprefix("error: ")
        else:
            ref[log_id] = df
    return ref


@pytest.fixture(scope="session")
def cluster():
    """A LocalCluster of two single-threaded worker processes (its scheduler address)."""
    from tireforce.fleet.cluster import local_cluster

    with local_cluster(2) as c:
        yield c


@pytest.fixture
def logs_copy(fleet_logs, tmp_path) -> Path:
    """A private copy of the log folder (tests that change logs)."""
    dst = tmp_path / "logs"
    shutil.copytree(fleet_logs, dst)
    return dst
