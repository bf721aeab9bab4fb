"""`tireforce convert`: turn an MDF4 or CAN log (with DBC and channel map) into a contract
Parquet (or CSV) file."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import Progress, guarded


def _summary(meta: dict) -> list[str]:
    """Short human-readable lines about what the reader found."""
    lines = []
    can = meta.get("can")
    if can:
        lines.append(
            f"frames {can['frames']}, unknown {can['unknown_total']}, decode errors "
            f"{can['decode_errors_total']}, error frames {can['error_frames']}"
        )
        for name, m in can.get("messages", {}).items():
            if m["gaps"]["count"]:
                lines.append(
                    f"  {name}: {m['gaps']['count']} gap(s), longest {m['gaps']['longest_s']:.3f} s"
                )
    for col, st in meta.get("channels", {}).items():
        if st.get("stale_rows"):
            lines.append(f"  {col}: {st['stale_rows']} stale row(s) set to NaN")
        if st.get("flagged_samples"):
            lines.append(
                f"  {col}: {st['flagged_samples']} sample(s) invalid (sentinel or quality "
                "signal), NaN"
            )
    notes = meta.get("dbc_warnings") or []
    if notes:
        lines.append(f"DBC loaded non-strict ({len(notes)} note(s); unused messages only):")
        lines.extend(f"  {n}" for n in notes[:5])
        if len(notes) > 5:
            lines.append(f"  ... and {len(notes) - 5} more")
    return lines


def register(app: typer.Typer) -> None:
    """Add the `convert` command to the app."""

    @app.command("convert")
    @guarded
    def convert(
        input: Annotated[
            Path, typer.Option("--input", "-i", help="MF4, BLF, ASC, Parquet or CSV.")
        ],
        out: Annotated[Path, typer.Option("--out", "-o", help="Contract .parquet or .csv file.")],
        channels: Annotated[
            Path | None, typer.Option("--channels", help="Channel map TOML (logs).")
        ] = None,
        dbc: Annotated[
            list[Path] | None, typer.Option("--dbc", help="Sensor DBC (CAN logs); repeatable.")
        ] = None,
        raster: Annotated[
            float | None,
            typer.Option("--raster", help="Output step in s (default: wheel-speed cycle)."),
        ] = None,
        resample: Annotated[
            str | None, typer.Option("--resample", help="hold (causal, default) or linear.")
        ] = None,
        vehicle: Annotated[
            Path | None,
            typer.Option("--vehicle", help="Vehicle TOML (plausibility, wheel radius)."),
        ] = None,
        force: Annotated[bool, typer.Option("--force", help="Overwrite OUT.")] = False,
    ) -> None:
        """Convert an MDF4 or CAN log (with DBC and channel map) into a contract Parquet file."""
        from tireforce.io import convert_log
        from tireforce.io.dbc import DbcWarning
        from tireforce.params import load_vehicle

        veh = load_vehicle(vehicle) if vehicle is not None else None
        bar = Progress("reading", unit="it")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DbcWarning)  # the summary lists the notes
                written, meta = convert_log(
                    input,
                    out,
                    force=force,
                    channels=channels,
                    dbc=list(dbc) if dbc else None,
                    raster=raster,
                    resample=resample,
                    vehicle=veh,
                    progress=bar,
                )
        finally:
            bar.close()
        n = meta.get("rows")
        typer.echo(f"wrote {written}" + (f" ({n} rows)" if n else ""))
        for line in _summary(meta):
            typer.echo(line)
