"""`tireforce simulate`: run a scenario of the open vehicle simulator and write a dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import Progress, guarded


def register(app: typer.Typer) -> None:
    """Add the `simulate` command to the app."""

    @app.command("simulate")
    @guarded
    def simulate(
        scenario: Annotated[
            str | None, typer.Option("--scenario", "-s", help="Scenario or mix name.")
        ] = None,
        out: Annotated[
            Path | None,
            typer.Option("--out", "-o", help="Output .parquet/.csv file (a folder for mixes)."),
        ] = None,
        list_: Annotated[bool, typer.Option("--list", help="List the scenarios and exit.")] = False,
        runs: Annotated[int, typer.Option("--runs", help="Number of runs of a mix.")] = 16,
        seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
        duration: Annotated[
            float | None, typer.Option("--duration", help="Override the duration [s].")
        ] = None,
        vehicle: Annotated[
            Path | None, typer.Option("--vehicle", help="Vehicle TOML file (Table 4 default).")
        ] = None,
        workers: Annotated[int, typer.Option("--workers", help="Processes for mixes.")] = 2,
        family: Annotated[
            str | None,
            typer.Option(
                "--family",
                help="Plant family (foreign vehicles, tires, sensors, IMU mounting): writes "
                "--runs mu-blind runs of --split into the --out folder.",
            ),
        ] = None,
        split: Annotated[
            str, typer.Option("--split", help="With --family: train, validation or test.")
        ] = "test",
        force: Annotated[bool, typer.Option("--force", help="Overwrite existing files.")] = False,
    ) -> None:
        """Simulate a scenario with the open vehicle simulator and write a contract dataset.

        With --family, simulate runs of a plant family instead (tireforce.simulator.plants:
        sedan-mf, sedan-foreign-mf, sedan-brush, randomised), centred on --vehicle if given.
        """
        from tireforce import simulator as sim
        from tireforce.params import load_vehicle

        if list_:
            for name in sim.list_scenarios():
                typer.echo(sim.describe_scenario(name))
            return
        veh = load_vehicle(vehicle) if vehicle is not None else None
        if family is not None:
            if scenario is not None or out is None:
                raise typer.BadParameter("--family needs --out and no --scenario")
            from tireforce.simulator.plants import write_plant_mix

            bar = Progress(f"simulate {family} {split}", unit="run")
            try:
                paths = write_plant_mix(
                    family, split, runs, out, seed=seed, vehicle_file=veh, force=force,
                    progress=bar,
                )  # fmt: skip
            finally:
                bar.close()
            typer.echo(f"wrote {len(paths)} runs to {out}")
            return
        if scenario is None or out is None:
            raise typer.BadParameter("--scenario and --out are required (or use --list)")
        bar = Progress(f"simulate {scenario}", unit="run" if scenario.endswith("-mix") else "step")
        try:
            if scenario in ("train-mix", "test-mix"):
                paths = sim.generate_mix(
                    scenario, runs, out, seed=seed, workers=workers, progress=bar,
                    force=force, vehicle=veh,
                )  # fmt: skip
                typer.echo(f"wrote {len(paths)} runs to {out}")
            else:
                res = sim.simulate(
                    scenario, vehicle=veh, seed=seed, duration=duration, progress=bar
                )
                path = res.write(out, force=force)
                typer.echo(f"wrote {path} ({len(res.data)} samples) and {path}.json")
        finally:
            bar.close()
