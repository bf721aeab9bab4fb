"""Chunked `estimate`: the same values as stepping the whole file, refusals across chunk
borders, nothing overwritten or half-written."""

from __future__ import annotations

import filecmp

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.errors import DataContractError, OutputExistsError
from tireforce.io.stream import estimate_file
from tireforce.io.tabular import write_dataset
from tireforce.pipeline import EstimatorConfig, OnlineEstimator
from tireforce.simulator import simulate

FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("stream")
    train = [simulate("paper-sim", seed=0, duration=8.0).data]
    est = OnlineEstimator(config=EstimatorConfig(learner_params=FAST)).fit(train)
    df = simulate("paper-mu-jump", seed=5, duration=12.0).data
    df.loc[300:320, "ay"] = np.nan
    write_dataset(df, root / "in.parquet")
    df.to_csv(root / "in.csv", index=False)
    est.reset()
    sensors = df[[c for c in ESTIMATOR_INPUTS if c in df.columns]]
    whole = pd.DataFrame([est.step(s).to_row() for s in sensors.to_dict("records")])
    return root, est, df, whole


@pytest.mark.parametrize("suffix", ["parquet", "csv"])
def test_chunked_estimate_equals_stepping_the_whole_file(setup, suffix):
    root, est, _df, whole = setup
    meta = {"model": "m"}
    write_dataset(whole, root / f"whole.{suffix}", force=True, metadata=meta)
    s = estimate_file(
        est, root / f"in.{suffix}", root / f"chunked.{suffix}", chunk_rows=257, metadata=meta
    )
    assert s.rows == len(whole) and s.invalid == int((~whole["valid"]).sum()) > 0
    if suffix == "csv":
        assert filecmp.cmp(root / "whole.csv", root / "chunked.csv", shallow=False)
    else:
        a, b = pq.read_table(root / "whole.parquet"), pq.read_table(root / "chunked.parquet")
        assert a.schema.equals(b.schema, check_metadata=True) and a.equals(b)
        assert pq.ParquetFile(root / "chunked.parquet").num_row_groups > 1


def test_backward_stamp_across_a_chunk_border_is_refused(setup):
    root, est, df, _ = setup
    bad = df.copy()
    bad.loc[257, "t"] = bad.loc[256, "t"]  # the first row of the second chunk
    bad.to_csv(root / "bad.csv", index=False)
    with pytest.raises(DataContractError, match=r"row 257 has t=2\.56 after t=2\.56"):
        estimate_file(est, root / "bad.csv", root / "bad_out.csv", chunk_rows=257)
    assert not (root / "bad_out.csv").exists()
    assert not (root / "bad_out.csv.partial").exists()


def test_existing_output_is_not_overwritten(setup):
    root, est, _, _ = setup
    out = root / "keep.csv"
    out.write_text("mine\n")
    with pytest.raises(OutputExistsError):
        estimate_file(est, root / "in.csv", out)
    assert out.read_text() == "mine\n"


def test_csv_comments_are_skipped_as_pandas_skips_them(setup):
    """``#`` lines (and the rest of a line after ``#``) are not data, as with
    ``pandas.read_csv(comment="#")``: the estimate is that of the file without them."""
    root, est, df, whole = setup
    lines = (root / "in.csv").read_text().splitlines()
    noted = ["# logged on the test track", lines[0], *lines[1:300], "# a note mid-file"]
    noted += [lines[300] + " # dropout starts", *lines[301:]]
    (root / "noted.csv").write_text("\n".join(noted) + "\n")
    s = estimate_file(est, root / "noted.csv", root / "noted_est.csv", chunk_rows=257)
    assert s.rows == len(df)
    write_dataset(whole, root / "whole_plain.csv", force=True)
    assert filecmp.cmp(root / "whole_plain.csv", root / "noted_est.csv", shallow=False)


def test_text_in_a_csv_sensor_column_is_refused_naming_it(setup):
    root, est, df, _ = setup
    bad = df.astype({"yaw_rate": object})
    bad.loc[600, "yaw_rate"] = "n/a?"  # in the third chunk of 257 rows
    bad.to_csv(root / "text.csv", index=False)
    with pytest.raises(DataContractError, match=r"column 'yaw_rate' must be numeric"):
        estimate_file(est, root / "text.csv", root / "text_out.csv", chunk_rows=257)
    assert not (root / "text_out.csv").exists()
