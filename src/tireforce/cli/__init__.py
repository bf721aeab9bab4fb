"""The ``tireforce`` command line: a thin layer over the library API.

Each command lives in its own module (``tireforce.cli.<command>``) exposing
``register(app)``; the modules hold no logic beyond argument parsing, progress bars and
error messages.
"""

from __future__ import annotations

import importlib
import os

# single-sample numerical paths must not be slowed by BLAS thread oversubscription on
# small machines; the library sets limits with threadpoolctl where it matters, and the
# CLI pins the default before numpy is imported by any command.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
# arrow's default mimalloc pool keeps the pages of every Parquet chunk it decoded (the peak
# memory of `estimate` grows with the log); the C allocator gives them back. Read
# when pyarrow is first imported, so set here (tireforce.io.stream measures it).
os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")

import typer  # noqa: E402

from tireforce import __version__  # noqa: E402

COMMANDS = ("simulate", "train", "estimate", "evaluate", "demo", "convert", "live", "batch")

app = typer.Typer(
    name="tireforce",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    help="Online estimation of road friction and per-wheel tire forces (Fx, Fy, Fz) "
    "from IMU, wheel speed and wheel angle sensors.",
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tireforce {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
) -> None:
    """tireforce: a virtual sensor for road friction and three-directional tire forces."""
    from tireforce.cli import _common

    _common.DEBUG = debug


for _name in COMMANDS:
    importlib.import_module(f"tireforce.cli.{_name}").register(app)


def main() -> None:
    """Entry point of the ``tireforce`` console script."""
    app()
