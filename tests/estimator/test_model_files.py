"""Malformed model directories: a one-line error naming the file and the key, never a traceback.

The corruptions are drawn at random (hypothesis): a file of the model directory (the
manifest or a module), a place in its JSON tree, and a change there (key removed, value
replaced by a string, a number, null, a list or an object, an array cut short or made
ragged), or the file truncated. Through `tireforce estimate` the command must either
run or exit with status 2 and one line naming the file.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tireforce.cli import app
from tireforce.errors import ModelFileError
from tireforce.io.tabular import write_dataset
from tireforce.modelstore import load_model


@pytest.fixture(scope="module")
def model_dir(trained, tmp_path_factory):
    est, _ = trained
    return est.save(tmp_path_factory.mktemp("model") / "m")


@pytest.fixture(scope="module")
def sensor_file(toy, tmp_path_factory):
    p = tmp_path_factory.mktemp("input") / "in.parquet"
    write_dataset(toy(150, seed=77, mu=0.6), p)
    return p


def _paths(obj, prefix=()):
    """Every place in a JSON tree: (path of keys/indices)."""
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list) and obj and not all(isinstance(x, int | float) for x in obj):
        for i, v in enumerate(obj[:3]):
            yield from _paths(v, (*prefix, i))
    elif isinstance(obj, list) and obj:
        yield (*prefix, 0)


REPLACEMENTS = ["bad", None, -1, 1e308, [], {}, [1.0, "x"], True, [[1.0], [2.0, 3.0]]]


def _corrupt(data, path, action):
    """Apply ``action`` at ``path`` (in place); returns a description."""
    if not path:
        return REPLACEMENTS[action % len(REPLACEMENTS)], "whole file replaced"
    parent = data
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    if action == len(REPLACEMENTS) and isinstance(parent, dict):
        del parent[key]
        return data, f"removed {path}"
    if action == len(REPLACEMENTS) + 1 and isinstance(parent[key], list) and parent[key]:
        parent[key] = parent[key][:-1]
        return data, f"shortened {path}"
    parent[key] = REPLACEMENTS[action % len(REPLACEMENTS)]
    return data, f"replaced {path}"


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_corrupted_model_gives_one_line_error(model_dir, sensor_file, tmp_path, data):
    files = ["manifest.json", *sorted(p.name for p in (model_dir / "modules").iterdir())]
    name = data.draw(st.sampled_from(files), label="file")
    work = tmp_path / f"m{np.random.default_rng().integers(1 << 30)}"
    shutil.copytree(model_dir, work)
    target = work / name if name == "manifest.json" else work / "modules" / name
    text = target.read_text()
    if data.draw(st.booleans(), label="truncate"):
        cut = data.draw(st.integers(0, len(text) - 1), label="cut")
        target.write_text(text[:cut])
    else:
        doc = json.loads(text)
        places = list(_paths(doc))
        path = data.draw(st.sampled_from(places), label="place")
        action = data.draw(st.integers(0, len(REPLACEMENTS) + 1), label="action")
        doc, _ = _corrupt(doc, path, action)
        target.write_text(json.dumps(doc))
    try:
        load_model(work)
    except ModelFileError as exc:
        msg = str(exc)
        assert "\n" not in msg
        assert str(work) in msg, msg  # names the file (or the directory for its manifest)
    out = tmp_path / f"{work.name}.parquet"
    res = CliRunner().invoke(
        app, ["estimate", "--model", str(work), "--input", str(sensor_file), "--out", str(out)]
    )
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    if res.exit_code != 0:
        assert res.exit_code == 2, res.output
        lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
        assert len(lines) == 1 and str(work) in lines[0], res.output
    shutil.rmtree(work)


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda m: m["mu_sigma_table"].__setitem__("sigma", ["x"] * 9), "mu_sigma_table.sigma"),
        (lambda m: m["training_ranges"].__setitem__("u", [0.0]), "training_ranges.u"),
        (lambda m: m["training_ranges"].__setitem__("u", ["a", 1.0]), "training_ranges.u"),
        (lambda m: m.__setitem__("format_version", 99), "format_version"),
        (lambda m: m.pop("sets"), "sets"),
        (lambda m: m["sets"][0].__setitem__("mu_range", "wide"), "sets[0].mu_range"),
    ],
)
def test_manifest_errors_name_the_key(model_dir, tmp_path, edit, key):
    work = tmp_path / "m"
    shutil.copytree(model_dir, work)
    manifest = json.loads((work / "manifest.json").read_text())
    edit(manifest)
    (work / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelFileError) as info:
        load_model(work)
    assert "manifest.json" in str(info.value) and key in str(info.value)
    assert "retrain" in str(info.value) or "version" in str(info.value)


@pytest.mark.parametrize("key", ["centres", "weights"])
def test_module_errors_name_the_file(model_dir, tmp_path, key):
    work = tmp_path / "m"
    shutil.copytree(model_dir, work)
    path = work / "modules" / "mu.json"
    mod = json.loads(path.read_text())
    arr = mod["model"]["arrays"][key]
    if key == "centres":
        arr[0][0] = "x"  # a string among the centres
    else:
        mod["model"]["arrays"][key] = arr[:-1]  # a weight array of the wrong shape
    path.write_text(json.dumps(mod))
    with pytest.raises(ModelFileError) as info:
        load_model(work)
    assert "modules/mu.json" in str(info.value), str(info.value)
