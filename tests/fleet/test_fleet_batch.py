"""`tireforce batch` on a LocalCluster of two worker processes, against `tireforce estimate`.

Expectations come from outside the code under test: the estimates from `tireforce
estimate` of each file (its own step-by-step loop), the error lines that command prints,
the faults injected into the logs, and summary numbers recomputed here by hand.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from tireforce.cli import app
from tireforce.fleet import read_estimates, run_batch
from tireforce.fleet.store import PARTITION_FILE, partition_dir
from tireforce.fleet.summary import count_events
from tireforce.types import FLAG_BITS

from .conftest import CHANNELS, CORRUPT, DROPPED, GOOD, UNITS, log_path

pytestmark = pytest.mark.xdist_group("fleet")


def batch(model, logs, out, *extra):
    args = ["batch", "--model", str(model), "--inputs", str(logs / "**" / "*.mf4")]
    args += ["--channels", str(CHANNELS), "--out", str(out), *extra]
    return CliRunner().invoke(app, args)


def assert_same_estimates(got: pd.DataFrame, ref: pd.DataFrame) -> None:
    assert list(got.columns) == list(ref.columns)
    assert len(got) == len(ref)
    for c in ref.columns:
        if ref[c].dtype.kind == "f":
            np.testing.assert_allclose(got[c].to_numpy(), ref[c].to_numpy(), rtol=0, atol=1e-9)
        else:
            assert (got[c].astype(str).to_numpy() == ref[c].astype(str).to_numpy()).all(), c


@pytest.fixture(scope="module")
def first_run(fleet_model, fleet_logs, reference, cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp("fleet") / "results"
    # three tasks of two or three logs: the two bad logs share tasks with good ones
    sched = ("--scheduler", cluster.scheduler_address, "--logs-per-task", "3")
    res = batch(fleet_model, fleet_logs, out, *sched)
    return out, res


def test_every_output_equals_tireforce_estimate(first_run, reference):
    out, res = first_run
    assert res.exit_code == 1, res.output  # two logs failed, the others went on
    assert "7 logs, 2 failed" in res.output
    for log_id in GOOD:
        part = pd.read_parquet(partition_dir(out, log_id) / PARTITION_FILE)
        assert_same_estimates(part, reference[log_id])
    # the whole dataset: hive partitions by log id, nothing of the failed logs
    ds = read_estimates(out)
    assert sorted(ds["log_id"].unique()) == sorted(GOOD)
    for log_id in GOOD:
        sub = ds[ds["log_id"] == log_id].sort_values("t").drop(columns="log_id")
        assert_same_estimates(sub.reset_index(drop=True), reference[log_id])
    # no temporary file left anywhere
    assert not [p for p in out.rglob(".*")]


def test_failed_logs_carry_the_one_line_reason_of_estimate(first_run, reference):
    out, _res = first_run
    summary = pd.read_parquet(out / "summary.parquet")
    by_id = summary.set_index("log_id")
    for log_id in (CORRUPT, UNITS):
        assert by_id.loc[log_id, "status"] == "failed"
        assert by_id.loc[log_id, "error"] == reference[log_id]
        assert "\n" not in by_id.loc[log_id, "error"]
        assert pd.isna(by_id.loc[log_id, "rows"])
    assert "not a readable MDF file" in by_id.loc[CORRUPT, "error"]
    assert "'omega_fl'" in by_id.loc[UNITS, "error"] and "rpm" in by_id.loc[UNITS, "error"]
    html = (out / "report" / "index.html").read_text()
    assert CORRUPT in html and "Failed logs" in html


def test_summary_rows_by_hand(first_run, reference):
    out, _res = first_run
    summary = pd.read_parquet(out / "summary.parquet").set_index("log_id")
    assert set(summary.index) == {*GOOD, CORRUPT, UNITS}
    for log_id in GOOD:
        ref = reference[log_id]
        row = summary.loc[log_id]
        t = ref["t"].to_numpy()
        dt = 0.01  # the simulator's 100 Hz raster
        assert row["status"] == "done" and pd.isna(row["error"])
        assert row["rows"] == len(ref) == 400
        assert row["duration_s"] == pytest.approx(t[-1] - t[0])
        assert row["valid_share"] == pytest.approx(ref["valid"].sum() / len(ref))
        assert row["mu_observable_share"] == pytest.approx(ref["mu_observable"].mean())
        mu_obs = np.sort(ref["mu"][ref["mu_observable"]].to_numpy())
        if mu_obs.size:
            assert row["mu_q50"] == pytest.approx(np.median(mu_obs))
            assert mu_obs[0] <= row["mu_q05"] <= row["mu_q25"] <= row["mu_q75"] <= mu_obs[-1]
        assert row["max_abs_ltr"] == pytest.approx(ref["ltr"].abs().max())
        roll = ref["rollover"].to_numpy()
        edges = int(roll[0]) + int(((~roll[:-1]) & roll[1:]).sum())
        assert row["rollover_events"] == edges
        time_cols = [c for c in summary.columns if c.startswith("time_")]
        assert sum(row[c] for c in time_cols) == pytest.approx(len(ref) * dt, rel=1e-6)
        for road in ref["road_type"].unique():
            assert row[f"time_{road}_s"] == pytest.approx((ref["road_type"] == road).sum() * dt)
        for name, bit in FLAG_BITS.items():
            assert row[f"flag_{name}_rows"] == int(((ref["flags"] & bit) != 0).sum())
    # the injected dropout: omega_fl missing on (at least) the 17 rows past the 3-cycle hold
    n_dropped = DROPPED.stop - DROPPED.start + 1
    drop = summary.loc["e_dropout.mf4"]
    assert n_dropped - 3 <= drop["flag_missing_input_rows"] <= n_dropped + 10
    assert drop["input_fault_rows"] >= drop["flag_missing_input_rows"]
    assert drop["valid_share"] <= 1 - (n_dropped - 3) / 400
    assert summary.loc["a_sine.mf4", "flag_missing_input_rows"] == 0


def test_report_has_the_three_figures(first_run):
    out, _res = first_run
    html = (out / "report" / "index.html").read_text()
    for name in ("mu.png", "rollover.png", "faults.png"):
        assert (out / "report" / name).stat().st_size > 5000
        assert name in html


def test_count_events_by_hand():
    assert count_events(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == 3
    assert count_events(np.array([1, 1, 0], bool)) == 1
    assert count_events(np.zeros(0, bool)) == 0


def test_rerun_skips_done_retries_failed_and_follows_changed_logs(
    fleet_model, logs_copy, reference, cluster, tmp_path
):
    out = tmp_path / "results"
    sched = ("--scheduler", cluster.scheduler_address)
    assert batch(fleet_model, logs_copy, out, *sched).exit_code == 1
    parts = {k: partition_dir(out, k) / PARTITION_FILE for k in GOOD}
    stamps = {k: p.stat().st_mtime_ns for k, p in parts.items()}
    # dry run: lists, runs nothing, writes nothing
    res = batch(fleet_model, logs_copy, out, "--dry-run")
    assert res.exit_code == 0, res.output
    assert "7 logs: 0 run, 0 rerun, 2 retry, 5 skip" in res.output
    # the corrupt log is repaired (now a copy of a good log), another log changes content
    log_path(logs_copy, CORRUPT).write_bytes(log_path(logs_copy, "a_sine.mf4").read_bytes())
    changed = log_path(logs_copy, "b_serpentine.mf4")
    changed.write_bytes(log_path(logs_copy, "c_mujump.mf4").read_bytes())
    res = batch(fleet_model, logs_copy, out, *sched)
    assert res.exit_code == 1, res.output  # the unit mistake is still there
    assert "7 logs: 3 to estimate, 4 already done" in res.output
    for k in ("a_sine.mf4", "c_mujump.mf4", "day2__d_sweep.mf4", "e_dropout.mf4"):
        assert parts[k].stat().st_mtime_ns == stamps[k]  # skipped: not rewritten
    est = lambda k: pd.read_parquet(partition_dir(out, k) / PARTITION_FILE)  # noqa: E731
    assert_same_estimates(est(CORRUPT), reference["a_sine.mf4"])
    assert_same_estimates(est("b_serpentine.mf4"), reference["c_mujump.mf4"])
    status = json.loads((out / "status" / f"{UNITS}.json").read_text())
    assert status["status"] == "failed"
    assert status["error"] == f"{log_path(logs_copy, UNITS)}: " + reference[UNITS].split(": ", 1)[1]
    # another model in the same folder needs --force
    other = tmp_path / "model2"
    shutil.copytree(fleet_model, other)
    manifest = json.loads((other / "manifest.json").read_text())
    manifest["metadata"]["note"] = "a different model"
    (other / "manifest.json").write_text(json.dumps(manifest))
    res = batch(other, logs_copy, out, *sched)
    assert res.exit_code == 2 and "another model" in res.output
    # a folder that is not batch results is never written into
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    res = batch(fleet_model, logs_copy, foreign, *sched)
    assert res.exit_code == 2 and "refusing" in res.output
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


class _Interrupt(Exception):
    pass


def test_resume_after_an_interrupted_run(fleet_model, fleet_logs, reference, cluster, tmp_path):
    out = tmp_path / "results"
    seen = []

    def stop_after_first(rec):
        seen.append(rec["log_id"])
        raise _Interrupt

    with pytest.raises(_Interrupt):
        run_batch(
            fleet_model,
            str(fleet_logs / "**" / "*.mf4"),
            out,
            channels=CHANNELS,
            scheduler=cluster.scheduler_address,
            on_result=stop_after_first,
        )
    assert len(seen) == 1
    assert not (out / "summary.parquet").exists()
    # what a crash mid-write leaves: hidden half files beside the real ones
    half = partition_dir(out, "a_sine.mf4") / ".tmp-part-0.parquet.x1y2"
    half.parent.mkdir(parents=True, exist_ok=True)
    half.write_bytes(b"PAR1 half a file")
    (out / "status" / ".tmp-b_serpentine.mf4.json.z9").write_text('{"status": "do')
    res = batch(fleet_model, fleet_logs, out, "--scheduler", cluster.scheduler_address)
    assert res.exit_code == 1, res.output
    # the logs whose records were written before the interruption (the worker writes each
    # as its log finishes; the tasks in flight may finish too) are skipped
    done = int(re.search(r"(\d+) already done", res.output).group(1))
    assert 1 <= done <= len(GOOD)
    assert json.loads((out / "status" / f"{seen[0]}.json").read_text())["status"] == "done"
    assert not [p for p in out.rglob(".*")]
    for log_id in GOOD:
        part = pd.read_parquet(partition_dir(out, log_id) / PARTITION_FILE)
        assert_same_estimates(part, reference[log_id])


def test_a_killed_worker_task_reruns_elsewhere(
    fleet_model, fleet_logs, reference, cluster, tmp_path
):
    """A worker plugin kills its worker process when the task of one log starts, once."""
    import cloudpickle
    from distributed import Client, WorkerPlugin

    marker = tmp_path / "killed-once"
    target = "c_mujump.mf4"

    class KillOnce(WorkerPlugin):
        name = "test-kill-once"

        def transition(self, key, start, finish, **kwargs):
            import os

            if finish == "executing" and target in str(key) and not marker.exists():
                marker.write_text(str(os.getpid()))
                os._exit(1)

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with Client(cluster.scheduler_address) as client:
        client.register_plugin(KillOnce())
        try:
            out = tmp_path / "results"
            res = batch(fleet_model, fleet_logs, out, "--scheduler", cluster.scheduler_address)
        finally:
            client.unregister_worker_plugin("test-kill-once")
            cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
        client.wait_for_workers(2, timeout=60)
        loads = client.run(
            lambda dask_worker: [
                p.loads for n, p in dask_worker.plugins.items() if n.startswith("tireforce-model")
            ]
        )
    assert marker.exists(), "the worker was not killed"
    assert res.exit_code == 1, res.output
    assert "7 logs, 2 failed" in res.output
    status = json.loads((out / "status" / f"{target}.json").read_text())
    assert status["status"] == "done"
    for log_id in GOOD:
        part = pd.read_parquet(partition_dir(out, log_id) / PARTITION_FILE)
        assert_same_estimates(part, reference[log_id])
    # the model is loaded once per worker (the restarted one loaded it once, too)
    assert all(v and all(n == 1 for n in v) for v in loads.values()), loads


def test_single_machine_commands_do_not_import_dask():
    code = (
        "import sys, tireforce.cli, tireforce.fleet, tireforce.cli.estimate\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_default_local_cluster_of_two_workers(fleet_model, fleet_logs, reference, tmp_path):
    out = tmp_path / "results"
    args = ["batch", "--model", str(fleet_model), "--inputs", str(fleet_logs / "[ab]_*.mf4")]
    args += ["--channels", str(CHANNELS), "--out", str(out), "--workers", "2"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "local cluster of 2 workers" in res.output
    for log_id in ("a_sine.mf4", "b_serpentine.mf4"):
        part = pd.read_parquet(partition_dir(out, log_id) / PARTITION_FILE)
        assert_same_estimates(part, reference[log_id])


def test_usage_errors_are_one_line_and_write_nothing(fleet_model, fleet_logs, tmp_path):
    out = tmp_path / "results"
    res = batch(fleet_model, fleet_logs, out, "--dry-run")
    assert res.exit_code == 0 and "7 logs: 7 run, 0 rerun, 0 retry, 0 skip" in res.output
    assert "day2__d_sweep.mf4" in res.output
    res = batch(fleet_model, fleet_logs, out, "--workers", "2", "--scheduler", "tcp://x:1")
    assert res.exit_code == 2 and "not both" in res.output
    res = batch(fleet_model, tmp_path / "nowhere", out)
    assert res.exit_code == 2 and "no log file matches" in res.output
    res = batch(tmp_path / "no-model", fleet_logs, out)
    assert res.exit_code == 2 and "not a tireforce model" in res.output
    assert not out.exists()


def test_a_task_rerun_after_a_lost_worker_skips_the_logs_it_finished(
    fleet_model, fleet_logs, reference, cluster, tmp_path
):
    """The worker running the task of a_sine + b_serpentine dies right after a_sine's status
    record is written; the rerun of the task elsewhere keeps that record and estimates only
    b_serpentine."""
    import cloudpickle
    from distributed import Client, WorkerPlugin

    out = tmp_path / "results"
    marker = tmp_path / "killed-once"
    first = out / "status" / "a_sine.mf4.json"

    class KillAfterFirstLog(WorkerPlugin):
        name = "test-kill-after-first"

        def transition(self, key, start, finish, **kwargs):
            import os
            import threading
            import time

            if finish != "executing" or "a_sine.mf4+b_serpentine.mf4" not in str(key):
                return
            if marker.exists():
                return

            def watch():
                while not first.exists():
                    time.sleep(0.002)
                marker.write_text(first.read_text())
                os._exit(1)

            threading.Thread(target=watch, daemon=True).start()

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with Client(cluster.scheduler_address) as client:
        client.register_plugin(KillAfterFirstLog())
        try:
            args = ["batch", "--model", str(fleet_model)]
            args += ["--inputs", str(fleet_logs / "[ab]_*.mf4"), "--channels", str(CHANNELS)]
            args += ["--out", str(out), "--scheduler", cluster.scheduler_address]
            res = CliRunner().invoke(app, [*args, "--logs-per-task", "2"])
        finally:
            client.unregister_worker_plugin("test-kill-after-first")
            cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
        client.wait_for_workers(2, timeout=60)
    assert marker.exists(), "the worker was not killed"
    assert res.exit_code == 0, res.output
    # a_sine's record is the one the killed worker wrote, not a second estimate
    assert json.loads(first.read_text()) == json.loads(marker.read_text())
    second = json.loads((out / "status" / "b_serpentine.mf4.json").read_text())
    assert second["worker"] != json.loads(marker.read_text())["worker"]
    for log_id in ("a_sine.mf4", "b_serpentine.mf4"):
        part = pd.read_parquet(partition_dir(out, log_id) / PARTITION_FILE)
        assert_same_estimates(part, reference[log_id])


def test_grouping_balances_bytes_and_keeps_every_log_once():
    from tireforce.fleet.grouping import group_logs, groups_of, task_count

    sizes = [50, 10, 10, 10, 10, 10, 40, 30, 20, 20]  # 210 bytes
    groups = group_logs(sizes, 3)
    assert sorted(i for g in groups for i in g) == list(range(10))
    assert all(g == sorted(g) for g in groups)  # log-id order inside a task
    loads = [sum(sizes[i] for i in g) for g in groups]
    # LPT by hand: 50 | 40 | 30, then 20 -> 30's, 20 -> 40's, 10s -> the lightest each time
    assert loads == [70, 70, 70]
    assert loads == sorted(loads, reverse=True)
    assert [len(g) for g in groups_of([1] * 10, 2, logs_per_task=1)] == [1] * 10
    assert sorted(len(g) for g in groups_of([1] * 10, 2, logs_per_task=4)) == [3, 3, 4]
    # by bytes: 1000 logs of 1 MiB on 4 workers -> 1000 MiB / 64 MiB = 16 tasks
    assert task_count([2**20] * 1000, 4) == 16
    assert task_count([2**20] * 5, 4) == 5  # never more tasks than logs
    assert task_count([100] * 100, 10) == 30  # small logs: 3 tasks per worker


def test_an_unreadable_log_leaves_no_half_built_mdf(tmp_path, monkeypatch):
    """asammdf's constructor fails on the corrupt log and leaves a half-built MDF4 whose
    ``__del__`` raised (an "exception ignored" per unreadable log): the reader releases it."""
    import gc

    from tireforce.io.mdf import MdfError, read_mdf
    from tireforce.io.mf4bus import read_mf4_bus_arrays

    bad = tmp_path / CORRUPT
    bad.write_bytes(b"MDF     4.10    not really" * 20)  # as the fleet's corrupt log
    ignored = []
    monkeypatch.setattr(sys, "unraisablehook", ignored.append)
    with pytest.raises(MdfError, match="not a readable MDF file"):
        read_mdf(bad, channels=CHANNELS)
    assert read_mf4_bus_arrays(bad) is None
    gc.collect()
    assert [str(u.exc_value) for u in ignored] == []
