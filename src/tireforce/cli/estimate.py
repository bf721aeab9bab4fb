"""`tireforce estimate`: run the online estimator sample by sample over a log and write the estimate file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import Progress, guarded


def register(app: typer.Typer) -> None:
    """Add the `estimate` command to the app."""

    @app.command("estimate")
    @guarded
    def estimate(
        model: Annotated[Path, typer.Option("--model", help="Model directory from `train`.")],
        input: Annotated[
            Path,
            typer.Option(
                "--input", help="Sensor log (.parquet/.csv, or MDF/CAN with --channels/--dbc)."
            ),
        ],
        out: Annotated[Path, typer.Option("--out", help="Estimate file (.parquet or .csv).")],
        channels: Annotated[
            Path | None, typer.Option("--channels", help="Channel map TOML for MDF/CAN logs.")
        ] = None,
        dbc: Annotated[Path | None, typer.Option("--dbc", help="DBC file for CAN logs.")] = None,
        raster: Annotated[
            float | None,
            typer.Option(
                "--raster", help="Sample step in s for logs (default: wheel-speed cycle)."
            ),
        ] = None,
        force: Annotated[bool, typer.Option("--force", help="Overwrite the output file.")] = False,
    ) -> None:
        """Run the online estimator sample by sample over a log and write the estimate file.

        Only the contract's sensor columns are read (truth and `true_*` columns make no
        difference). Warns when the inputs leave the ranges seen in training. The log is
        read and written in chunks: memory does not grow with its length.
        """
        from tireforce.errors import OutputExistsError
        from tireforce.io.stream import estimate_file, fix_mmap_threshold

        fix_mmap_threshold()  # before the model's and the chunks' arrays are allocated
        from tireforce.pipeline import OnlineEstimator

        if out.exists() and not force:
            raise OutputExistsError(f"{out} exists; use --force to overwrite it")
        est = OnlineEstimator.load(model)

        def warn(report: dict[str, float]) -> None:
            worst = ", ".join(
                f"{k} {100 * v:.1f} %" for k, v in sorted(report.items(), key=lambda kv: -kv[1])[:6]
            )
            typer.echo(
                f"warning: inputs leave the training ranges (share of samples): {worst}; "
                "those rows carry the out_of_training_range flag",
                err=True,
            )

        bar = Progress("estimating", unit="sample")
        try:
            summary = estimate_file(
                est,
                input,
                out,
                channels=channels,
                dbc=dbc,
                raster=raster,
                force=force,
                metadata={"model": str(model), "input": str(input), "estimator": repr(est)},
                progress=bar,
                warn=warn,
            )
        finally:
            bar.close()
        typer.echo(f"wrote {out} ({summary.rows} samples; {summary.invalid} with bridged inputs)")
