"""`tireforce train --from-vehicle car.toml`: a model from a car's parameters alone."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from tireforce.cli import app
from tireforce.params import load_vehicle
from tireforce.pipeline import OnlineEstimator
from tireforce.simulator.plants import randomised_training_mix


def test_train_from_vehicle_records_what_it_trained_on(tmp_path):
    car = tmp_path / "car.toml"
    car.write_text(load_vehicle().replace(name="heavy", mass=1650.0).to_toml())
    model = tmp_path / "m"
    runner = CliRunner()
    args = ["train", "--from-vehicle", str(car), "--runs", "2", "--seed", "5", "--out", str(model)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    meta = json.loads((model / "manifest.json").read_text())["metadata"]["trained_on"]
    assert meta["vehicle_file"]["mass"] == 1650.0
    assert meta["family"]["name"] == "randomised" and meta["seed"] == 5
    assert len(meta["runs"]) == 2
    # the drawn plants are centred on the given car: loaded from 1650 kg up, never below
    assert all(1650.0 <= r["mass"] <= 1650.0 * 1.2 for r in meta["runs"])
    assert OnlineEstimator.load(model).vehicle.mass == 1650.0
    # the same seed draws the same runs
    _, origin = randomised_training_mix(load_vehicle(car), runs=2, seed=5)
    assert origin["runs"] == meta["runs"]


def test_train_from_vehicle_and_data_exclude_each_other(tmp_path):
    car = tmp_path / "car.toml"
    car.write_text(load_vehicle().to_toml())
    res = CliRunner().invoke(
        app, ["train", "--from-vehicle", str(car), "--data", str(car), "--out", str(tmp_path / "m")]
    )
    assert res.exit_code != 0
    assert "not both" in res.output
