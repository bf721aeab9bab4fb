"""Running a batch on Dask: several logs per task, the model loaded once per worker.

The scheduler is a :class:`dask.distributed.LocalCluster` of single-threaded worker
processes by default, or an existing cluster by its address (its workers need tireforce
and must see the logs and the results folder under the same paths). The model's files
travel to every worker, new and restarted ones included, in a worker plugin that loads
the estimator once when the worker starts.

Tasks: the logs are packed into tasks of about equal bytes
(:mod:`tireforce.fleet.grouping`), so the driver's cost per task is shared by several
short logs; inside a task the logs run one after another, each a fresh stream.

Failure handling, per log: a log that fails with a :class:`~tireforce.errors.TireforceError`
(or cannot be opened) gets a ``failed`` record with its one-line reason and the next log
of the task goes on; an unexpected exception is retried (``retries``) and then recorded
the same way. The worker writes each log's partition and then its status record as the
log finishes, so an interrupted run loses at most the logs in flight, and a task whose
worker died, rerun on another worker by the scheduler (up to
``distributed.scheduler.allowed-failures`` times), skips the logs its first attempt
finished.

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
from tireforce.fleet.grouping import groups_of
from tireforce.fleet.logs import estimate_log
from tireforce.fleet.store import (
    PARTITION_FILE,
    PlannedLog,
    atomic_write_json,
    partition_dir,
    read_status,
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


def _failed(rec: dict[str, Any], error: str, t0: float, c0: float) -> dict[str, Any]:
    return {
        **rec,
        "status": "failed",
        "error": error,
        "elapsed_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
    }


def _done_before(results: str, rec: dict[str, Any]) -> dict[str, Any] | None:
    """The status record of this log when an earlier attempt of this task (a lost worker)
    already estimated it with this content and model."""
    old = read_status(results, rec["log_id"])
    if (
        old is not None
        and old.get("status") == "done"
        and old.get("content_hash") == rec["content_hash"]
        and old.get("model_hash") == rec["model_hash"]
        and (partition_dir(results, rec["log_id"]) / PARTITION_FILE).is_file()
    ):
        return old
    return None


def estimate_one(
    est,
    log_id: str,
    path: str,
    content_hash: str,
    results: str,
    model_hash: str,
    channels=None,
    dbc=None,
    retries: int = DEFAULT_RETRIES,
    worker: str = "",
) -> dict[str, Any]:
    """Estimate one log as a fresh stream, write its partition and then its status record.

    A :class:`~tireforce.errors.TireforceError` or ``OSError`` is the log's one-line
    failure; another exception is retried ``retries`` times, then recorded as a failure
    (``Type: message``). A failed log's partition of an earlier run is removed.

    Returns
    -------
    dict
        The status record (as written to ``status/<log_id>.json``).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    rec: dict[str, Any] = {
        "log_id": log_id,
        "path": path,
        "content_hash": content_hash,
        "model_hash": model_hash,
        "worker": worker,
    }
    out = _done_before(results, rec)
    if out is not None:
        return out
    for attempt in range(retries + 1):
        try:
            df, _meta = estimate_log(est, path, channels=channels, dbc=dbc)
        except (TireforceError, OSError) as exc:
            out = _failed(rec, one_line(exc), t0, c0)
            break
        except Exception as exc:  # unexpected: retried, then recorded
            if attempt < retries:
                continue
            out = _failed(rec, f"{type(exc).__name__}: {one_line(exc)}", t0, c0)
            break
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
        out = {
            **rec,
            "status": "done",
            "error": None,
            "elapsed_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0,
        }
        break
    if out["status"] != "done":  # no estimates of an older run beside a failure
        shutil.rmtree(partition_dir(results, log_id), ignore_errors=True)
    atomic_write_json(status_path(results, log_id), out)
    return out


def estimate_task(
    items: Sequence[tuple[str, str, str]],
    results: str,
    model_hash: str,
    channels=None,
    dbc=None,
    retries: int = DEFAULT_RETRIES,
    topic: str | None = None,
) -> list[dict[str, Any]]:
    """Estimate the logs of one task on a worker, one after another (:func:`estimate_one`).

    Parameters
    ----------
    items : sequence of (log_id, path, content_hash)
    results, model_hash, channels, dbc, retries
        As for :func:`estimate_one`.
    topic : str, optional
        Dask event topic on which ``(log_id, rows)`` is sent as each log finishes (the
        progress bars of the driver).

    Returns
    -------
    list of dict
        The status records, in the order of ``items``; each is already written.
    """
    worker = get_worker()
    plugin = worker.plugins.get(plugin_name(model_hash))
    if plugin is None or plugin.estimator is None:
        raise ClusterError(f"worker {worker.address} has no model {model_hash[:12]} loaded")
    out = []
    for log_id, path, content_hash in items:
        rec = estimate_one(
            plugin.estimator,
            log_id,
            path,
            content_hash,
            results,
            model_hash,
            channels,
            dbc,
            retries,
            worker.address,
        )
        out.append(rec)
        if topic is not None:
            worker.log_event(topic, (log_id, int(rec.get("rows") or 0)))
    return out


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


def _task_key(log_ids: Sequence[str], token: str) -> str:
    """Dask key of a task: its log ids (first and last beyond a few), the run's token."""
    ids = "+".join(log_ids)
    if len(ids) > 200:
        ids = f"{log_ids[0]}+...+{log_ids[-1]}({len(log_ids)})"
    return f"tireforce-estimate-{ids}-{token}"


def _lost_task(p: PlannedLog, results: str, model_hash: str, exc: BaseException) -> dict:
    """Record of a log whose task failed as a whole (after retries, lost workers): the
    record its worker wrote when the log itself was done, else a failure."""
    rec = {
        "log_id": p.log.log_id,
        "path": p.log.path,
        "content_hash": p.content_hash,
        "model_hash": model_hash,
    }
    old = _done_before(results, rec)
    if old is not None:
        return old
    out = {**rec, "status": "failed", "error": f"{type(exc).__name__}: {one_line(exc)}"}
    shutil.rmtree(partition_dir(results, p.log.log_id), ignore_errors=True)
    atomic_write_json(status_path(results, p.log.log_id), out)
    return out


def _n_workers(client, requested: int | None) -> int:
    """Workers to plan the tasks for: those the scheduler knows, or the requested number
    of a local cluster whose workers are still joining."""
    try:
        known = len(client.scheduler_info().get("workers", {}))
    except Exception:  # noqa: BLE001 - an estimate only: the requested count
        known = 0
    return max(known, requested or 0, 1)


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
    logs_per_task: int | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    on_progress: Callable[[str, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Estimate the planned logs (all but the skipped ones) on a Dask cluster.

    The logs are packed into tasks of about equal bytes
    (:func:`~tireforce.fleet.grouping.groups_of`); inside a task they run one after
    another, each a fresh stream with its own partition, status record and failure.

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
        Retries of a log (and of a task) after an unexpected exception.
    logs_per_task : int, optional
        About this many logs per task (default: by bytes, see
        :mod:`tireforce.fleet.grouping`); 1 gives one task per log.
    on_result : callable, optional
        Called with each record as its task returns (after it is written).
    on_progress : callable, optional
        ``on_progress(log_id, rows)`` as each log finishes on its worker (before its
        task returns; for progress bars, exceptions in it are ignored).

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
    token = uuid.uuid4().hex[:8]
    topic = f"tireforce-progress-{token}" if on_progress is not None else None
    try:
        client.register_plugin(ModelPlugin(model_files, model_hash))
        if topic is not None:

            def handler(event) -> None:
                try:
                    on_progress(*event[1])
                except Exception:  # noqa: BLE001, S110 - a progress bar must not stop the run
                    pass

            client.subscribe_topic(topic, handler)
        groups = groups_of([p.log.size for p in todo], _n_workers(client, workers), logs_per_task)
        futures = {}
        for members in groups:
            ps = [todo[i] for i in members]
            fut = client.submit(
                estimate_task,
                [(p.log.log_id, p.log.path, p.content_hash) for p in ps],
                results,
                model_hash,
                channels,
                dbc,
                retries,
                topic,
                key=_task_key([p.log.log_id for p in ps], token),
                retries=retries,
                pure=False,
            )
            futures[fut] = ps
        for fut in as_completed(futures):
            ps = futures[fut]
            try:
                recs = fut.result()
            except Exception as exc:  # after retries / too many lost workers: record it
                recs = [_lost_task(p, results, model_hash, exc) for p in ps]
            for rec in recs:
                records.append(rec)
                if on_result is not None:
                    on_result(rec)
            fut.release()
    finally:
        if topic is not None:
            try:
                client.unsubscribe_topic(topic)
            except Exception:  # noqa: BLE001, S110 - closing anyway
                pass
        client.close()
        if cluster is not None:
            cluster.close()
    return records
