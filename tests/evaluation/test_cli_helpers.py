"""Pure helpers of the evaluate and demo commands."""

from __future__ import annotations

import pytest

from tireforce.cli.demo import fresh_output_dir
from tireforce.cli.evaluate import expand_data_paths
from tireforce.errors import OutputExistsError
from tireforce.evaluation import parse_baselines


def test_demo_never_reuses_a_folder(tmp_path):
    default = tmp_path / "demo-output"
    assert fresh_output_dir(None, default) == default
    default.mkdir()
    assert fresh_output_dir(None, default).name == "demo-output-2"
    (tmp_path / "demo-output-2").mkdir()
    assert fresh_output_dir(None, default).name == "demo-output-3"
    with pytest.raises(OutputExistsError):
        fresh_output_dir(default, default)
    assert fresh_output_dir(tmp_path / "x", default) == tmp_path / "x"


def test_expand_data_paths(tmp_path):
    (tmp_path / "b.parquet").write_text("")
    (tmp_path / "a.csv").write_text("")
    (tmp_path / "notes.txt").write_text("")
    single = tmp_path / "c.parquet"
    got = expand_data_paths([tmp_path, single])
    assert [p.name for p in got] == ["a.csv", "b.parquet", "c.parquet"]


def test_parse_baselines():
    assert parse_baselines("all") == [
        "floor",
        "kmeans-rbf",
        "physobs",
        "dugoff",
        "dugoff-mu",
        "pure-physics",
    ]
    assert parse_baselines("none") == []
    assert parse_baselines(["dugoff,physobs", "dugoff"]) == ["dugoff", "physobs"]
    with pytest.raises(ValueError, match="unknown baseline"):
        parse_baselines("kalman")
