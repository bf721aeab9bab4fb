"""Several short logs per task: a size-balanced grouping of the logs of a batch.

The one driver (client + scheduler) spends CPU time per task whatever the task holds
(``results/bench.json``, fleet: ``driver + scheduler CPU per task``), so with one log per
task it caps the logs/s of a cluster. Logs are therefore packed into
tasks: as many tasks as the bytes to read need (``task_bytes`` each), at least a few per
worker so the last tasks do not leave workers idle, and at most ``max_logs`` logs in one.
The logs are assigned largest first to the task with the fewest bytes so far (the LPT rule
of multiprocessor scheduling, within 4/3 of the best makespan); inside a task the logs keep
their log-id order and run one after another, each as its own fresh stream. Pure functions,
no dask.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

#: bytes of log files per task (a task then runs for seconds, the driver's cost per task is noise)
TASK_BYTES = 64 * 2**20
#: at most this many logs in one task
MAX_LOGS_PER_TASK = 256
#: at least this many tasks per worker (load balance at the end of a batch)
TASKS_PER_WORKER = 3


def task_count(
    sizes: Sequence[int],
    workers: int,
    *,
    task_bytes: int = TASK_BYTES,
    max_logs: int = MAX_LOGS_PER_TASK,
    tasks_per_worker: int = TASKS_PER_WORKER,
) -> int:
    """Number of tasks for logs of these sizes [bytes] on ``workers`` workers.

    ``max(bytes / task_bytes, logs / max_logs, tasks_per_worker * workers)``, rounded up,
    and never more than the logs.
    """
    n = len(sizes)
    if n == 0:
        return 0
    total = float(sum(max(int(s), 1) for s in sizes))
    k = max(
        math.ceil(total / task_bytes),
        math.ceil(n / max_logs),
        tasks_per_worker * max(int(workers), 1),
    )
    return min(k, n)


def group_logs(sizes: Sequence[int], n_tasks: int) -> list[list[int]]:
    """Split logs into ``n_tasks`` tasks of about equal bytes.

    Parameters
    ----------
    sizes : sequence of int
        Size of each log [bytes] (a proxy of its rows).
    n_tasks : int
        Number of tasks (1 ... number of logs).

    Returns
    -------
    list of list of int
        Indices into ``sizes``, ascending inside each task; the tasks heaviest first (the
        order to submit them in); no empty task.
    """
    n = len(sizes)
    if n == 0:
        return []
    k = min(max(int(n_tasks), 1), n)
    heap = [(0, 0, g) for g in range(k)]  # (bytes, logs, task)
    members: list[list[int]] = [[] for _ in range(k)]
    for i in sorted(range(n), key=lambda i: (-int(sizes[i]), i)):
        load, count, g = heapq.heappop(heap)
        members[g].append(i)
        heapq.heappush(heap, (load + max(int(sizes[i]), 1), count + 1, g))
    loads = {g: load for load, _, g in heap}
    order = sorted(range(k), key=lambda g: (-loads[g], min(members[g])))
    return [sorted(members[g]) for g in order if members[g]]


def groups_of(
    sizes: Sequence[int], workers: int, logs_per_task: int | None = None
) -> list[list[int]]:
    """The tasks of a batch: ``logs_per_task`` logs each when given (the last may hold
    fewer, sizes still balanced), else :func:`task_count` of them."""
    n = len(sizes)
    if logs_per_task is not None:
        if logs_per_task < 1:
            raise ValueError("logs_per_task must be at least 1")
        return group_logs(sizes, math.ceil(n / logs_per_task))
    return group_logs(sizes, task_count(sizes, workers))


__all__ = [
    "MAX_LOGS_PER_TASK",
    "TASKS_PER_WORKER",
    "TASK_BYTES",
    "group_logs",
    "groups_of",
    "task_count",
]
