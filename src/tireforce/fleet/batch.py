"""``tireforce batch`` as a library call: find the logs, plan, estimate, summarise, report.

:func:`plan_batch` needs no dask (it is all of ``--dry-run``); :func:`run_batch` imports
:mod:`tireforce.fleet.cluster` (dask) only when there is something to estimate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from tireforce.fleet.hashing import digest_of_files, file_digest, model_files
from tireforce.fleet.logs import find_logs
from tireforce.fleet.report import write_fleet_report
from tireforce.fleet.store import (
    PlannedLog,
    atomic_write,
    plan,
    prepare_results,
    read_status,
    remove_tmp_files,
)
from tireforce.fleet.summary import summary_frame


@dataclass(frozen=True)
class BatchPlan:
    """What a batch run will do.

    Attributes
    ----------
    logs : list of PlannedLog
        One entry per input log, sorted by log id.
    model_hash : str
        Hash of the model directory.
    model_files : dict
        The model's files (shipped to the workers).
    """

    logs: list[PlannedLog]
    model_hash: str
    model_files: dict[str, bytes]

    def count(self, action: str) -> int:
        """Number of logs with this action."""
        return sum(p.action == action for p in self.logs)


def plan_batch(model: str | Path, inputs: str | Sequence[str], results: str | Path) -> BatchPlan:
    """Find the logs, hash them and the model, and decide what to run (no side effects).

    Parameters
    ----------
    model : str or Path
        Model directory.
    inputs : str or sequence of str
        Glob patterns of the logs (``**`` recurses).
    results : str or Path
        Results folder (may not exist yet).

    Returns
    -------
    BatchPlan
    """
    files = model_files(model)
    model_hash = digest_of_files(files)
    logs = find_logs(list(inputs) if not isinstance(inputs, str) else inputs)
    digests = [file_digest(log.path) for log in logs]
    return BatchPlan(plan(results, logs, model_hash, digests), model_hash, files)


def run_batch(
    model: str | Path,
    inputs: str | Sequence[str],
    results: str | Path,
    *,
    channels=None,
    dbc=None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    logs_per_task: int | None = None,
    on_plan: Callable[[BatchPlan], None] | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    on_progress: Callable[[str, int], None] | None = None,
) -> pd.DataFrame:
    """Estimate every log not yet done, then write the fleet summary and page.

    Parameters
    ----------
    model : str or Path
        Model directory from ``tireforce train``.
    inputs : str or sequence of str
        Glob patterns of the logs.
    results : str or Path
        Results folder (see :mod:`tireforce.fleet.store`).
    channels : ChannelMap or path, optional
        Channel map of MDF/CAN logs (read once here, sent to the workers).
    dbc : path or name, optional
        DBC of CAN logs.
    workers : int, optional
        Worker processes of the local cluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler instead of a local cluster.
    force : bool
        Allow a results folder of another model (every log is estimated again).
    logs_per_task : int, optional
        About this many logs per Dask task (default: grouped by bytes, see
        :mod:`tireforce.fleet.grouping`).
    on_plan, on_result : callable, optional
        Called with the plan before any work, and with each log's record as its task
        returns.
    on_progress : callable, optional
        ``on_progress(log_id, rows)`` as each log finishes on its worker.

    Returns
    -------
    DataFrame
        The fleet summary (also in ``results/summary.parquet``).
    """
    from tireforce.io.channels import ChannelMap, load_channel_map

    if channels is not None and not isinstance(channels, ChannelMap):
        channels = load_channel_map(channels)
    if dbc is not None and Path(dbc).is_file():
        dbc = str(Path(dbc).resolve())
    bp = plan_batch(model, inputs, results)
    prepare_results(results, str(Path(model).resolve()), bp.model_hash, force)
    remove_tmp_files(results)
    if on_plan is not None:
        on_plan(bp)
    if any(p.action != "skip" for p in bp.logs):
        from tireforce.fleet.cluster import run_logs

        run_logs(
            bp.logs,
            results=results,
            model_files=bp.model_files,
            model_hash=bp.model_hash,
            channels=channels,
            dbc=dbc,
            workers=workers,
            scheduler=scheduler,
            logs_per_task=logs_per_task,
            on_result=on_result,
            on_progress=on_progress,
        )
    records = []
    for p in bp.logs:
        rec = read_status(results, p.log.log_id)
        if rec is None:  # cannot happen unless the folder is changed under us
            rec = {"log_id": p.log.log_id, "status": "failed", "error": "no status record"}
        records.append(rec)
    summary = summary_frame(records)
    results = Path(results)
    atomic_write(results / "summary.parquet", lambda p: summary.to_parquet(p, index=False))
    write_fleet_report(
        summary, results / "report", title=f"tireforce fleet summary: {results.name}"
    )
    return summary
