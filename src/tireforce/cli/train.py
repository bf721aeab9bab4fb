"""`tireforce train`: train the LM-MMSOFNN modules on contract datasets and write a model directory."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tireforce.cli._common import Progress, guarded


def _expand(paths: list[str]) -> list[Path]:
    """Files given directly, plus every .parquet/.csv inside given directories."""
    out: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            out.extend(
                sorted(q for q in path.iterdir() if q.suffix.lower() in (".parquet", ".csv"))
            )
        else:
            out.append(path)
    return out


def simulate_training_mix(vehicle, *, family: str = "randomised", runs: int = 16, seed: int = 0):
    """:func:`tireforce.simulator.plants.randomised_training_mix` with a progress bar."""
    from tireforce.simulator.plants import randomised_training_mix

    bar = Progress("simulating", unit="run")
    try:
        return randomised_training_mix(vehicle, family=family, runs=runs, seed=seed, progress=bar)
    finally:
        bar.close()


def register(app: typer.Typer) -> None:
    """Add the `train` command to the app."""

    @app.command(
        "train", context_settings={"allow_extra_args": True, "ignore_unknown_options": False}
    )
    @guarded
    def train(
        ctx: typer.Context,
        out: Annotated[Path, typer.Option("--out", help="Model directory to write.")],
        data: Annotated[
            list[str] | None,
            typer.Option(
                "--data",
                help="Training datasets (Parquet/CSV with truth) or folders of them; "
                "`--data F1 F2 ...` or repeated --data.",
            ),
        ] = None,
        from_vehicle: Annotated[
            str | None,
            typer.Option(
                "--from-vehicle",
                help="Vehicle TOML: train on a simulated, domain-randomised mix around this car "
                "(no recorded data needed).",
            ),
        ] = None,
        runs: Annotated[
            int, typer.Option("--runs", help="--from-vehicle: number of simulated runs.")
        ] = 16,
        family: Annotated[
            str,
            typer.Option("--family", help="--from-vehicle: plant family of the randomisation."),
        ] = "randomised",
        vehicle: Annotated[
            str | None, typer.Option("--vehicle", help="Vehicle TOML (stored with the model).")
        ] = None,
        feature_set: Annotated[
            str, typer.Option("--feature-set", help="'extended' or 'paper' module inputs.")
        ] = "extended",
        conditioning: Annotated[
            str, typer.Option("--conditioning", help="'default' (MA 10) or 'paper' (MA 100).")
        ] = "default",
        mode: Annotated[
            str | None,
            typer.Option(
                "--mode",
                help="'physics' (observers + bounded residual; default with the extended "
                "features) or 'networks' (force networks; default with --feature-set paper).",
            ),
        ] = None,
        road_modules: Annotated[
            str, typer.Option("--road-modules", help="'per-road' or 'single' (ablation).")
        ] = "per-road",
        road_decision: Annotated[
            str,
            typer.Option(
                "--road-decision",
                help="'physics' (planar-equation check, default) or 'mu' (paper: nearest "
                "prototype on the friction estimate).",
            ),
        ] = "physics",
        learner: Annotated[str, typer.Option("--learner", help="Learner registry key.")] = "sofnn",
        learner_params: Annotated[
            str | None,
            typer.Option(
                "--learner-params", help="JSON dict for the learner, e.g. '{\"max_rules\": 8}'."
            ),
        ] = None,
        seed: Annotated[int, typer.Option("--seed")] = 0,
        stride: Annotated[int, typer.Option("--stride", help="Train on every k-th sample.")] = 2,
        force: Annotated[
            bool, typer.Option("--force", help="Replace an existing model dir.")
        ] = False,
    ) -> None:
        """Train the LM-MMSOFNN modules on contract datasets and write a model directory.

        Road types and their sub-modules come from the `mu` column of the training data,
        snapped to the configured road types. With --from-vehicle car.toml no data is needed:
        tireforce simulates a domain-randomised mix around that car (vehicle, tire, sensor and
        IMU-mounting spread of --family, mu-blind manoeuvres on every road, seeded by --seed)
        and stores what it trained on in the model's metadata (`trained_on`).
        """
        from tireforce.errors import OutputExistsError, TireforceError
        from tireforce.io.tabular import read_dataset
        from tireforce.params import load_vehicle
        from tireforce.pipeline import EstimatorConfig, OnlineEstimator

        extra = [a for a in ctx.args if not a.startswith("-")]
        if len(extra) != len(ctx.args):
            raise TireforceError(f"unknown option(s): {[a for a in ctx.args if a.startswith('-')]}")
        if from_vehicle is not None:
            if data or extra:
                raise TireforceError("give either --data or --from-vehicle, not both")
            if vehicle is not None and Path(vehicle).resolve() != Path(from_vehicle).resolve():
                raise TireforceError("--vehicle and --from-vehicle name different files")
            vehicle = from_vehicle
            files = []
        else:
            files = _expand(list(data or []) + extra)
            if not files:
                raise TireforceError(
                    "no training data given (--data F1 F2 ... or --from-vehicle car.toml)"
                )
        if out.exists() and not force:
            raise OutputExistsError(f"{out} exists; use --force to replace it")
        veh = load_vehicle(vehicle)
        try:
            params = json.loads(learner_params) if learner_params else {}
        except json.JSONDecodeError as exc:
            raise TireforceError(f"--learner-params is not valid JSON: {exc}") from None
        try:
            config = EstimatorConfig(
                feature_set=feature_set,
                mode=mode,
                conditioning=conditioning,
                road_modules=road_modules,
                road_decision=road_decision,
                learner=learner,
                learner_params=params,
                seed=seed,
                train_stride=stride,
            )
        except ValueError as exc:
            raise TireforceError(str(exc)) from None
        origin = None
        if from_vehicle is not None:
            datasets, origin = simulate_training_mix(veh, family=family, runs=runs, seed=seed)
            n = sum(len(d) for d in datasets)
            typer.echo(
                f"training on {runs} simulated runs around {veh.name!r} ({family}), {n} samples",
                err=True,
            )
        else:
            datasets = []
            for f in files:
                df, _meta = read_dataset(f, require_truth=True, vehicle=veh)
                datasets.append(df)
            n = sum(len(d) for d in datasets)
            typer.echo(f"training on {len(files)} file(s), {n} samples", err=True)
        bar = Progress("training modules", unit="module")
        try:
            est = OnlineEstimator(veh, config).fit(datasets, progress=bar)
        finally:
            bar.close()
        if origin is not None:
            est.metadata_["trained_on"] = origin
        for warning in est.metadata_.get("warnings", []):
            typer.echo(f"warning: {warning}", err=True)
        est.save(out, force=force)
        rules = {k: m.n_rules for k, m in est.modules_.items()}
        rules.update({k: r.learner_.n_rules_ for k, r in est.model_.residuals.items()})
        typer.echo(f"wrote {out} ({len(rules)} modules; rules: {rules})")
