"""`tireforce train` and `tireforce estimate` through the typer app."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
from typer.testing import CliRunner

from tireforce.cli import app
from tireforce.io.tabular import write_dataset


def test_train_then_estimate(tmp_path, toy, fast_sofnn):
    toy_run = toy
    d = tmp_path / "data"
    for k, mu in enumerate((0.85, 0.6, 0.25)):
        write_dataset(toy_run(900, seed=30 + k, mu=mu, steer_amp=0.04), d / f"run{k}.parquet")
    model = tmp_path / "model"
    runner = CliRunner()
    args = ["train", "--data", str(d / "run0.parquet"), str(d / "run1.parquet")]
    args += [str(d / "run2.parquet"), "--out", str(model), "--learner-params"]
    args += [json.dumps(fast_sofnn)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    # the toy runs carry no velocity truth: the sideslip model is the vehicle file's, said
    # in one line
    warnings = [ln for ln in res.output.splitlines() if ln.startswith("warning: sideslip")]
    assert len(warnings) == 1 and "true_u" in warnings[0]
    manifest = json.loads((model / "manifest.json").read_text())
    assert manifest["vehicle"]["mass"] == 1412.0
    assert set(manifest["training_ranges"]) >= {"u", "ay"}
    # refuses to overwrite the model without --force
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and "exists" in res.output
    test = toy_run(500, seed=40, mu=0.6)
    inp = tmp_path / "in.parquet"
    write_dataset(test, inp)
    out = tmp_path / "est.csv"
    res = runner.invoke(
        app, ["estimate", "--model", str(model), "--input", str(inp), "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    est = pd.read_csv(out)
    for c in ("t", "mu", "road_type", "fx_fl", "fz_rr", "ltr", "mu_sigma", "valid", "flags"):
        assert c in est.columns
    assert len(est) == len(test)
    # the estimate does not depend on truth columns in the input
    test2 = test.copy()
    test2["fy_fl"] = 0.0
    test2["mu"] = 0.1
    inp2 = tmp_path / "in2.parquet"
    write_dataset(test2, inp2)
    out2 = tmp_path / "est2.csv"
    res = runner.invoke(
        app, ["estimate", "--model", str(model), "--input", str(inp2), "--out", str(out2)]
    )
    assert res.exit_code == 0
    pd.testing.assert_frame_equal(pd.read_csv(out2), est)
    # never overwrites the output without --force; warns out of the training range
    res = runner.invoke(
        app, ["estimate", "--model", str(model), "--input", str(inp), "--out", str(out)]
    )
    assert res.exit_code == 2
    slow = toy_run(400, seed=41, speed=3.0)
    write_dataset(slow, tmp_path / "slow.parquet")
    res = runner.invoke(
        app,
        [
            "estimate",
            "--model",
            str(model),
            "--input",
            str(tmp_path / "slow.parquet"),
            "--out",
            str(tmp_path / "s.parquet"),
        ],
    )
    assert res.exit_code == 0 and "training ranges" in res.output
    s = pd.read_parquet(tmp_path / "s.parquet")
    assert np.isfinite(s["fz_fl"]).all()


def test_train_reports_missing_truth(tmp_path, toy):
    toy_run = toy
    p = tmp_path / "x.parquet"
    write_dataset(toy_run(300).drop(columns=["fx_fl"]), p)
    res = CliRunner().invoke(app, ["train", "--data", str(p), "--out", str(tmp_path / "m")])
    assert res.exit_code == 2 and "error" in res.output
