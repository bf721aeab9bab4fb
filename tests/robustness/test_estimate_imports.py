"""`tireforce estimate` on a Parquet log imports no scikit-learn and no pandas (issue 15,
memory).

scikit-learn (and the SciPy modules it pulls in, scipy.stats among them: ~60 MB resident)
is the training side of the SOFNN; a saved model runs as :class:`SOFNNNetwork`. numba
itself imports ``scipy`` and ``scipy.linalg.cython_blas`` where SciPy is installed, so only
the modules numba does not need are checked. pandas (~40 MB) is for reading tables whole
and for the batch frames: the stream goes from arrow to numpy and back. The estimate is
checked against the same model stepped in this process, written as a DataFrame by
``write_dataset`` (the way the command wrote it before): every column, its type and unit.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.io.tabular import write_dataset
from tireforce.pipeline import EstimatorConfig, OnlineEstimator
from tireforce.simulator import simulate

FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}
#: Packages `estimate` must not import (scikit-learn's, and SciPy's beyond numba's own).
HEAVY = ("sklearn", "scipy.stats", "scipy.optimize", "scipy.sparse", "scipy.signal", "pandas")

_CHILD = """
import json, runpy, sys
sys.argv = ["tireforce", *sys.argv[1:]]
try:
    runpy.run_module("tireforce", run_name="__main__")
except SystemExit as exc:
    assert not exc.code, exc.code
print("MODULES", json.dumps(sorted(sys.modules)))
"""


def _modules(args: list[str]) -> list[str]:
    """The modules `tireforce estimate ARGS` imported, in a fresh process."""
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, check=True
    )
    line = next(l for l in res.stdout.splitlines() if l.startswith("MODULES "))
    return json.loads(line.split(" ", 1)[1])


def test_estimate_on_parquet_or_csv_imports_no_sklearn_nor_pandas(tmp_path):
    train = [simulate("paper-sim", seed=0, duration=8.0).data]
    est = OnlineEstimator(config=EstimatorConfig(learner_params=FAST)).fit(train)
    est.save(tmp_path / "model")
    run = simulate("paper-mu-jump", seed=3, duration=6.0).data
    write_dataset(run, tmp_path / "log.parquet")
    write_dataset(run, tmp_path / "log.csv")
    for suffix in ("parquet", "csv"):
        modules = _modules(
            [
                "estimate",
                "--model",
                str(tmp_path / "model"),
                "--input",
                str(tmp_path / f"log.{suffix}"),
                "--out",
                str(tmp_path / f"est.{suffix}"),
            ]
        )
        loaded = [m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY)]
        assert loaded == [], suffix
        assert "tireforce.sofnn._regressor" not in modules
    # the same model stepped here (a fresh SOFNNRegressor-trained estimator, saved and loaded)
    ref = OnlineEstimator.load(tmp_path / "model")
    sensors = run[[c for c in ESTIMATOR_INPUTS if c in run.columns]].to_dict("records")
    rows = pd.DataFrame([ref.step(s).to_row() for s in sensors])
    write_dataset(rows, tmp_path / "ref.parquet")
    got, want = pq.read_table(tmp_path / "est.parquet"), pq.read_table(tmp_path / "ref.parquet")
    assert got.num_rows == len(run)
    assert got.schema.names == want.schema.names
    for f, g in zip(got.schema, want.schema, strict=True):  # types and units
        assert f.equals(g, check_metadata=True), (f, g)
    assert str(got.schema.field("road_type").type) == "large_string"
    assert str(got.schema.field("valid").type) == "bool"
    assert str(got.schema.field("flags").type) == "int64"
    for col in got.column_names:
        a, b = got[col].to_numpy(), want[col].to_numpy()
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=col)
        else:
            assert (a == b).all(), col
    # the CSV estimate (from the CSV log) holds the same rows, as pandas writes them
    write_dataset(rows, tmp_path / "ref.csv")
    assert (tmp_path / "est.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
