"""`tireforce demo`: simulate, train, estimate and evaluate end to end on the built-in default."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import Progress, guarded

DEFAULT_OUT = Path("demo-output")


def fresh_output_dir(requested: Path | None, default: Path = DEFAULT_OUT) -> Path:
    """The folder the demo writes into; never an existing one.

    An explicit ``--out`` that exists is refused; the default ``demo-output`` becomes
    ``demo-output-2``, ``-3``, ... when taken.
    """
    from tireforce.errors import OutputExistsError

    if requested is not None:
        if requested.exists():
            raise OutputExistsError(f"{requested} exists; the demo never writes over a folder")
        return requested
    if not default.exists():
        return default
    k = 2
    while Path(f"{default}-{k}").exists():
        k += 1
    return Path(f"{default}-{k}")


def register(app: typer.Typer) -> None:
    """Add the `demo` command to the app."""

    @app.command(
        "demo",
        help="Simulate the paper's runs and a training mix, train, estimate, evaluate with the "
        "baselines, print Tables 5-10 beside the paper's numbers and write an HTML report.",
    )
    @guarded
    def demo(
        out: Annotated[
            Path | None,
            typer.Option("--out", "-o", help="Output folder (default demo-output, never reused)."),
        ] = None,
        quick: Annotated[
            bool, typer.Option("--quick", help="Smaller training mix (about a minute).")
        ] = False,
        seeds: Annotated[
            int, typer.Option("--seeds", help="Training seeds to average (the paper uses 5).")
        ] = 1,
        workers: Annotated[
            int, typer.Option("--workers", help="Processes for the simulation and the module fits.")
        ] = 2,
    ) -> None:
        from tireforce.report import write_report
        from tireforce.report.reproduction import run_reproduction

        target = fresh_output_dir(out)
        target.mkdir(parents=True)
        start = time.perf_counter()

        def note(msg: str) -> None:
            typer.echo(f"[{time.perf_counter() - start:6.1f} s] {msg}", err=True)

        bars: list[Progress] = []

        def progress_factory(desc: str) -> Progress:
            for b in bars:
                b.close()
            bars.clear()
            bars.append(Progress(desc, unit="step"))
            return bars[-1]

        note(f"writing into {target}/")
        try:
            rep = run_reproduction(
                target / "data",
                seeds=tuple(range(seeds)),
                train_runs=6 if quick else 20,
                test_runs=2 if quick else 4,
                physics_first=True,
                workers=workers,
                note=note,
                progress_factory=progress_factory,
            )
        finally:
            for b in bars:
                b.close()
        text = rep.format_report()
        typer.echo(text)
        (target / "tables.txt").write_text(text, encoding="utf-8")
        (target / "results.json").write_text(
            json.dumps(
                {
                    "seeds": [r.to_dict() for r in rep.results],
                    "timings_s": rep.timings,
                    "config": rep.config,
                },
                indent=1,
                default=str,
            ),
            encoding="utf-8",
        )
        note("writing the report")
        sections = [
            ("Timings [s]", "\n".join(f"{k:>18}: {v:7.1f}" for k, v in rep.timings.items())),
            ("tireforce configuration", json.dumps(rep.config, indent=1, default=str)),
        ]
        if len(rep.results) > 1:
            for g in rep.group_names():
                sections.append(
                    (f"NRMS (%) mean ± sd over seeds: {g}", rep.mean_sd_table(g).to_string())
                )
        index = write_report(
            rep.results[0],
            target / "report",
            rep.datasets,
            training_history=rep.training_history,
            title="tireforce demo: LM-MMSOFNN vs the paper's comparisons",
            sections=sections,
        )
        note(f"done in {time.perf_counter() - start:.0f} s; report: {index}")
