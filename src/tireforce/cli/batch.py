"""`tireforce batch`: estimate many logs on a Dask cluster into a resumable results folder."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import guarded


def register(app: typer.Typer) -> None:
    """Add the `batch` command to the app."""

    @app.command("batch")
    @guarded
    def batch(
        model: Annotated[Path, typer.Option("--model", help="Model directory from `train`.")],
        inputs: Annotated[
            list[str],
            typer.Option(
                "--inputs",
                help="Glob of the logs, quoted ('logs/**/*.mf4'); may be given several times.",
            ),
        ],
        out: Annotated[Path, typer.Option("--out", help="Results folder (created or resumed).")],
        channels: Annotated[
            Path | None, typer.Option("--channels", help="Channel map TOML for MDF/CAN logs.")
        ] = None,
        dbc: Annotated[Path | None, typer.Option("--dbc", help="DBC file for CAN logs.")] = None,
        workers: Annotated[
            int | None,
            typer.Option(
                "--workers", min=1, help="Local worker processes (default: one per core)."
            ),
        ] = None,
        scheduler: Annotated[
            str | None,
            typer.Option(
                "--scheduler", help="Address of an existing Dask scheduler (tcp://HOST:8786)."
            ),
        ] = None,
        dry_run: Annotated[
            bool, typer.Option("--dry-run", help="List what would run and exit.")
        ] = False,
        force: Annotated[
            bool, typer.Option("--force", help="Reuse a results folder of another model.")
        ] = False,
        logs_per_task: Annotated[
            int | None,
            typer.Option(
                "--logs-per-task",
                min=1,
                help="About this many logs per Dask task (default: grouped by file size).",
            ),
        ] = None,
    ) -> None:
        """Estimate every log matching --inputs on a Dask cluster into a results folder.

        Short logs are packed several to a task (size-balanced); each log is estimated
        alone from its first sample, exactly as `tireforce estimate` would. Writes estimates/log_id=ID/ (hive-partitioned Parquet), summary.parquet
        and report/index.html. A rerun skips the logs done with the same content and model
        and retries the failed ones. Exit status 1 when some log failed.
        """
        from tireforce.errors import DataContractError
        from tireforce.fleet.batch import plan_batch, run_batch

        if workers is not None and scheduler is not None:
            raise DataContractError("give --workers or --scheduler, not both")
        if dry_run:
            bp = plan_batch(model, inputs, out)
            for p in bp.logs:
                typer.echo(f"{p.action:<6} {p.log.log_id}  ({p.log.size} bytes)  {p.log.path}")
            counts = ", ".join(f"{bp.count(a)} {a}" for a in ("run", "rerun", "retry", "skip"))
            typer.echo(
                f"{len(bp.logs)} logs: {counts}; model {bp.model_hash[:12]}; nothing written"
            )
            return
        from tqdm.auto import tqdm

        bars: dict[str, tqdm] = {}

        def on_plan(bp) -> None:
            todo = len(bp.logs) - bp.count("skip")
            typer.echo(
                f"{len(bp.logs)} logs: {todo} to estimate, {bp.count('skip')} already done "
                f"(model {bp.model_hash[:12]}) on "
                + (scheduler or f"a local cluster of {workers or os.cpu_count()} workers"),
                err=True,
            )
            kw = {"file": sys.stderr, "disable": None, "mininterval": 0.5}
            bars["logs"] = tqdm(total=todo, desc="logs", unit="log", position=0, **kw)
            bars["samples"] = tqdm(desc="samples", unit="sample", unit_scale=True, position=1, **kw)

        import threading

        counted: set[str] = set()
        lock = threading.Lock()

        def advance(log_id: str, rows: int) -> None:
            with lock:  # a log counts once, from its worker's event or its task's record
                if log_id in counted:
                    return
                counted.add(log_id)
                bars["logs"].update(1)
                if rows:
                    bars["samples"].update(rows)

        def on_result(rec) -> None:
            advance(rec["log_id"], int(rec.get("rows") or 0))
            if rec["status"] != "done":
                bars["logs"].write(f"failed: {rec['log_id']}: {rec['error']}", file=sys.stderr)

        try:
            summary = run_batch(
                model,
                inputs,
                out,
                channels=channels,
                dbc=dbc,
                workers=workers,
                scheduler=scheduler,
                force=force,
                logs_per_task=logs_per_task,
                on_plan=on_plan,
                on_result=on_result,
                on_progress=advance,
            )
        finally:
            for bar in bars.values():
                bar.close()
        n_failed = int((summary["status"] != "done").sum())
        typer.echo(
            f"wrote {out} ({len(summary)} logs, {n_failed} failed, "
            f"{int(summary['rows'].sum(skipna=True))} samples): estimates/, summary.parquet, "
            "report/index.html"
        )
        if n_failed:
            raise typer.Exit(1)
