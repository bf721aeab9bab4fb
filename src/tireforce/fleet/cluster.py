"""Running a batch on Dask: one task per log, the model loaded once per worker.

The scheduler is a :class:`dask.distributed.LocalCluster` of single-threaded worker
processes by default, or an existing cluster by its address (its workers need tireforce
and must see the logs and the results folder under the same paths). The model's files
travel to every worker, new and restarted ones included, in a worker plugin that loads
the estimator once when the worker starts.

Failure handling: a log that fails with a :class:`~tireforce.errors.TireforceError` (or
cannot be opened) comes back as a ``failed`` record with its one-line reason; an
unexpected exception is retried (``retries``) and then recorded the same way; a task whose
worker died is rerun on another worker by the scheduler (up to
``distributed.scheduler.allowed-failures`` times). Each record is written to the results
folder as soon as it arrives, so an interrupted run loses at most the logs in flight.

Only this module imports dask, and only ``tireforce batch`` imports this module.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import time
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tireforce.errors import TireforceError
from tireforce.fleet.logs import estimate_log
from tireforce.fleet.store import (
    PlannedLog,
    atomic_write_json,
    partition_dir,
    status_path,
    write_partition,
)
from tireforce.fleet.summary import summarize_estimates

try:  # the [fleet] extra
    from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker
except ImportError:  # pragma: no cover - depends on the environment
    Client = LocalCluster = as_completed = get_worker = None
    WorkerPlugin = object

#: Dask task retries after an unexpected exception (a lost worker is handled apart).
DEFAULT_RETRIES = 2


class ClusterError(TireforceError):
    """The Dask cluster cannot be started or reached."""


def plugin_name(model_hash: str) -> str:
    """Name of the worker plugin that holds the model with this hash."""
    return f"tireforce-model-{model_hash[:16]}"


class ModelPlugin(WorkerPlugin):
    """Worker plugin: loads the model once per worker process from the shipped files.

    Parameters
    ----------
    files : dict
        Relative path -> bytes of the model directory (:func:`~tireforce.fleet.hashing.model_files`).
    model_hash : str
        Their hash; checked again on the worker after the files are written.
    """

    #: registering it again under the same name (same model hash) keeps the loaded model
    idempotent = True

    def __init__(self, files: dict[str, bytes], model_hash: str) -> None:
        self.files = files
        self.model_hash = model_hash
        self.name = plugin_name(model_hash)
        self.estimator = None
        self.loads = 0

    def setup(self, worker) -> None:
        from tireforce.fleet.hashing import model_digest
        from tireforce.pipeline import OnlineEstimator

        with tempfile.TemporaryDirectory(prefix="tireforce-model-") as tmp:
            for rel, data in self.files.items():
                p = Path(tmp, rel)
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(data)
            if model_digest(tmp) != self.model_hash:
                raise ClusterError("the model files arrived damaged on the worker")
            self.estimator = OnlineEstimator.load(tmp)
        self.loads += 1


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type name when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def estimate_task(
    log_id: str,
    path: str,
    content_hash: str,
    results: str,
    model_hash: str,
    channels=None,
    dbc=None,
) -> dict[str, Any]:
    """Estimate one log on a worker, write its partition and return its status record.

    Returns
    -------
    dict
        ``status`` ``"done"`` with the summary numbers of
        :func:`~tireforce.fleet.summary.summarize_estimates`, or ``"failed"`` with
        ``error``, plus the identity of the log, the worker, ``elapsed_s`` (wall) and
        ``cpu_s`` (CPU of the worker process) [s].
    """
    t0, c0 = time.perf_counter(), time.process_time()
    worker = get_worker()
    plugin = worker.plugins.get(plugin_name(model_hash))
    if plugin is None or plugin.estimator is None:
        raise ClusterError(f"worker {worker.address} has no model {model_hash[:12]} loaded")
    est = plugin.estimator
    rec: dict[str, Any] = {
        "log_id": log_id,
        "path": path,
        "content_hash": content_hash,
        "model_hash": model_hash,
        "worker": worker.address,
    }
    try:
        df, _meta = estimate_log(est, path, channels=channels, dbc=dbc)
    except (TireforceError, OSError) as exc:
        return {
            **rec,
            "status": "failed",
            "error": one_line(exc),
            "elapsed_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0,
        }
    write_partition(
        results,
        log_id,
        df,
        {
            "input": path,
            "content_hash": content_hash,
            "model_hash": model_hash,
            "estimator": repr(est),
        },
    )
    rec.update(summarize_estimates(df, est.road_names))
    return {
        **rec,
        "status": "done",
        "error": None,
        "elapsed_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
    }


def local_cluster(workers: int | None = None):
    """A :class:`~distributed.LocalCluster` of single-threaded worker processes.

    Parameters
    ----------
    workers : int, optional
        Worker processes (default: one per core).

    Notes
    -----
    No dashboard; the scheduler's small HTTP server takes a free port, so several
    clusters on one machine do not compete for 8787.
    """
    if LocalCluster is None:
        raise ClusterError("tireforce batch needs dask: pip install 'tireforce[fleet]'")
    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
        silence_logs=logging.ERROR,
    )


def _connect(workers: int | None, scheduler: str | None):
    """A client on an existing scheduler, or on a new local cluster (closed with it)."""
    if Client is None:
        raise ClusterError("tireforce batch needs dask: pip install 'tireforce[fleet]'")
    try:
        if scheduler:
            return Client(scheduler, timeout="20s"), None
        cluster = local_cluster(workers)
        return Client(cluster), cluster
    except (OSError, TimeoutError) as exc:
        where = scheduler or "a local cluster"
        raise ClusterError(f"cannot start or reach {where}: {one_line(exc)}") from None


def run_logs(
    planned: Sequence[PlannedLog],
    *,
    results: str | Path,
    model_files: dict[str, bytes],
    model_hash: str,
    channels=None,
    dbc=None,
    workers: int | None = None,
    scheduler: str | None = None,
    retries: int = DEFAULT_RETRIES,
    on_result: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Estimate the planned logs (all but the skipped ones) on a Dask cluster.

    Parameters
    ----------
    planned : sequence of PlannedLog
        From :func:`tireforce.fleet.store.plan`.
    results : str or Path
        Results folder (prepared).
    model_files, model_hash
        The model to ship (:func:`~tireforce.fleet.hashing.model_files`) and its hash.
    channels, dbc
        As for :func:`~tireforce.fleet.logs.estimate_log`.
    workers : int, optional
        Worker processes of the local cluster (default: one per core).
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``) instead.
    retries : int
        Retries of a task after an unexpected exception.
    on_result : callable, optional
        Called with each record as it arrives (after it is written).

    Returns
    -------
    list of dict
        The status records of the logs that ran, in order of completion.
    """
    todo = [p for p in planned if p.action != "skip"]
    if not todo:
        return []
    results = str(Path(results).resolve())
    client, cluster = _connect(workers, scheduler)
    records = []
    try:
        client.register_plugin(ModelPlugin(model_files, model_hash))
        token = uuid.uuid4().hex[:8]
        futures = {}
        for p in todo:
            fut = client.submit(
                estimate_task,
                p.log.log_id,
                p.log.path,
                p.content_hash,
                results,
                model_hash,
                channels,
                dbc,
                key=f"tireforce-estimate-{p.log.log_id}-{token}",
                retries=retries,
                pure=False,
            )
            futures[fut] = p
        for fut in as_completed(futures):
            p = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # after retries / too many lost workers: record it
                rec = {
                    "log_id": p.log.log_id,
                    "path": p.log.path,
                    "content_hash": p.content_hash,
                    "model_hash": model_hash,
                    "status": "failed",
                    "error": f"{type(exc).__name__}: {one_line(exc)}",
                }
            if rec["status"] != "done":  # no estimates of an older run beside a failure
                shutil.rmtree(partition_dir(results, p.log.log_id), ignore_errors=True)
            atomic_write_json(status_path(results, p.log.log_id), rec)
            records.append(rec)
            if on_result is not None:
                on_result(rec)
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return records
