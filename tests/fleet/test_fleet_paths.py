"""The fleet's batch path (``OnlineEstimator.predict`` on the whole log) against the
streaming path of ``tireforce estimate`` (``tireforce.io.stream.estimate_file``: the log in
chunks, every sample stepped), on Parquet, CSV and CAN logs, with chunk borders inside the
logs: the same numbers to 1e-9."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from tireforce.cli import app
from tireforce.fleet.store import PARTITION_FILE, partition_dir

from .conftest import GOOD, _sensors
from .test_fleet_batch import assert_same_estimates

pytestmark = pytest.mark.xdist_group("fleet")

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="module")
def table_logs(tmp_path_factory) -> Path:
    from tireforce.io import write_dataset

    root = tmp_path_factory.mktemp("paths") / "tables"
    scenario, seed = GOOD["b_serpentine.mf4"]
    s = _sensors(scenario, seed)
    write_dataset(s, root / "serp.parquet")
    write_dataset(_sensors(*GOOD["a_sine.mf4"]), root / "sine.csv")
    return root


def _batch(model, pattern, out, cluster, *extra):
    args = ["batch", "--model", str(model), "--inputs", str(pattern), "--out", str(out)]
    res = CliRunner().invoke(app, [*args, "--scheduler", cluster.scheduler_address, *extra])
    assert res.exit_code == 0, res.output
    return out


def _streamed(model, log, out, chunk_rows, **kw) -> pd.DataFrame:
    from tireforce.io.stream import estimate_file
    from tireforce.pipeline import OnlineEstimator

    estimate_file(OnlineEstimator.load(model), log, out, chunk_rows=chunk_rows, **kw)
    return pd.read_parquet(out)


def test_batch_equals_streamed_estimate_on_tables(fleet_model, table_logs, cluster, tmp_path):
    out = _batch(fleet_model, table_logs / "*.*", tmp_path / "res", cluster, "--logs-per-task", "2")
    for name in ("serp.parquet", "sine.csv"):
        got = pd.read_parquet(partition_dir(out, name) / PARTITION_FILE)
        for chunk_rows in (97, 1 << 16):  # borders inside the 400-row log, and none
            ref = _streamed(
                fleet_model,
                table_logs / name,
                tmp_path / f"{name}-{chunk_rows}.parquet",
                chunk_rows,
            )
            assert len(ref) == 400
            assert_same_estimates(got, ref)


def test_batch_equals_streamed_estimate_on_a_can_log(fleet_model, cluster, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(DATA / "drive.blf", logs / "drive.blf")
    shutil.copy(DATA / "drive.asc", logs / "drive.asc")
    extra = ("--dbc", "paper-car", "--channels", "paper-car")
    out = _batch(fleet_model, logs / "drive.*", tmp_path / "res", cluster, *extra)
    for name in ("drive.blf", "drive.asc"):
        got = pd.read_parquet(partition_dir(out, name) / PARTITION_FILE)
        ref = _streamed(
            fleet_model,
            logs / name,
            tmp_path / f"{name}.parquet",
            150,
            channels="paper-car",
            dbc="paper-car",
        )
        assert len(ref) == 400
        assert_same_estimates(got, ref)
