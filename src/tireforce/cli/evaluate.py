"""`tireforce evaluate`: score a model (and the baselines) against ground truth: tables and report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import Progress, guarded

_DATA_SUFFIXES = (".parquet", ".csv")


def expand_data_paths(paths) -> list[Path]:
    """Files from a list of files and folders (a folder gives its .parquet/.csv files, sorted)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(q for q in p.iterdir() if q.suffix in _DATA_SUFFIXES)
        else:
            out.append(p)
    return out


def register(app: typer.Typer) -> None:
    """Add the `evaluate` command to the app."""

    @app.command(
        "evaluate",
        help="Score a model and the baselines against ground truth. Prints, per file and "
        "pooled, the paper's error tables (rows NRMS/RMSE/MAE, columns per wheel, one table per "
        "direction) with the paper's published numbers beside, mu MAE, road-type accuracy, the "
        "mu-jump response and the LTR error; optionally writes JSON and an HTML report.",
    )
    @guarded
    def evaluate(
        model: Annotated[
            Path, typer.Option("--model", "-m", help="Model directory (tireforce train).")
        ],
        data: Annotated[
            list[Path],
            typer.Option("--data", "-d", help="Datasets with ground truth (files or folders)."),
        ],
        more_data: Annotated[
            list[Path] | None, typer.Argument(help="More datasets (after --data F1 F2 ...).")
        ] = None,
        baselines: Annotated[
            str,
            typer.Option(
                "--baselines",
                help="Baselines to run beside tireforce: all, none, or a comma list of "
                "floor, kmeans-rbf, physobs, dugoff, pure-physics.",
            ),
        ] = "none",
        train_data: Annotated[
            list[Path] | None,
            typer.Option("--train-data", help="Training data for the kmeans-rbf baseline."),
        ] = None,
        json_out: Annotated[
            Path | None, typer.Option("--json", help="Write all scores as JSON.")
        ] = None,
        report: Annotated[
            Path | None, typer.Option("--report", help="Write an HTML report with figures here.")
        ] = None,
        force: Annotated[
            bool, typer.Option("--force", help="Overwrite --json / --report.")
        ] = False,
    ) -> None:
        """Score a model and the baselines against ground truth (see ``help``)."""
        from tireforce.errors import OutputExistsError
        from tireforce.evaluation import BASELINE_LABELS, build_baselines, evaluate, parse_baselines
        from tireforce.io.tabular import read_dataset
        from tireforce.pipeline import OnlineEstimator

        if json_out is not None and json_out.exists() and not force:
            raise OutputExistsError(f"{json_out} exists (use --force)")
        if report is not None and report.exists() and any(report.iterdir()) and not force:
            raise OutputExistsError(f"{report} exists and is not empty (use --force)")
        try:
            names = parse_baselines(baselines)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--baselines") from None
        if "kmeans-rbf" in names and not train_data:
            typer.echo("note: kmeans-rbf skipped: it needs --train-data to be trained", err=True)
            names.remove("kmeans-rbf")

        est = OnlineEstimator.load(model)
        vehicle = getattr(est, "vehicle", None)
        config = getattr(est, "config", None)
        files = expand_data_paths([*data, *(more_data or [])])
        if not files:
            raise FileNotFoundError("no dataset given (--data)")
        datasets = []
        for f in files:
            df, _meta = read_dataset(f, require_truth=True, vehicle=vehicle)
            datasets.append((f.stem, df))
        train = None
        if "kmeans-rbf" in names:
            train = [
                read_dataset(f, require_truth=True, vehicle=vehicle)[0]
                for f in expand_data_paths(train_data)
            ]
        bar = Progress("training kmeans-rbf", unit="step")
        try:
            base = build_baselines(
                names,
                vehicle=vehicle,
                config=config,
                train_datasets=train,
                progress=bar if train else None,
                estimator=est,
            )
        finally:
            bar.close()
        estimators = {"tireforce": est, **base}
        bar = Progress("evaluating", unit="run")
        try:
            result = evaluate(estimators, datasets, labels=BASELINE_LABELS, progress=bar)
        finally:
            bar.close()

        for name in result.datasets:
            typer.echo(result.format_tables(name, paper=[]))
            typer.echo("")
        typer.echo(result.format_tables("pooled"))
        if json_out is not None:
            json_out.parent.mkdir(parents=True, exist_ok=True)
            json_out.write_text(result.to_json())
            typer.echo(f"wrote {json_out}")
        if report is not None:
            from tireforce.report import write_report

            index = write_report(
                result,
                report,
                datasets,
                training_history=getattr(est, "training_history_", None),
                force=force,
            )
            typer.echo(f"wrote {index}")
