"""Fleet scale: estimate many logs on a Dask cluster, resumable, with a fleet summary.

``tireforce batch`` in library form. Short logs are packed several to a Dask task
(:mod:`~tireforce.fleet.grouping`); each log is estimated alone from its first
sample (causal inside the log, exactly what ``tireforce estimate`` writes for it); the
results folder holds a hive-partitioned Parquet dataset of the estimates (one partition per
log id), a status record per log, the fleet summary (Parquet) and an HTML page.

Modules: :mod:`~tireforce.fleet.logs` (finding and estimating one log),
:mod:`~tireforce.fleet.hashing` (content hashes), :mod:`~tireforce.fleet.store` (the results
folder, atomic writes, resume plans), :mod:`~tireforce.fleet.summary` (one row per log),
:mod:`~tireforce.fleet.report` (the page), :mod:`~tireforce.fleet.grouping` (logs per
task), :mod:`~tireforce.fleet.batch` (the whole run) and
:mod:`~tireforce.fleet.cluster` (the only one that imports dask, the ``[fleet]`` extra).
Importing this package does not import dask.
"""

from tireforce.fleet.batch import BatchPlan, plan_batch, run_batch
from tireforce.fleet.logs import LogFile, estimate_log, find_logs
from tireforce.fleet.store import read_estimates
from tireforce.fleet.summary import summarize_estimates, summary_frame

__all__ = [
    "BatchPlan",
    "LogFile",
    "estimate_log",
    "find_logs",
    "plan_batch",
    "read_estimates",
    "run_batch",
    "summarize_estimates",
    "summary_frame",
]
