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


def register(app: typer.Typer) -> None:
    """Add the `train` command to the app."""

    @app.command(
        "train", context_settings={"allow_extra_args": True, "ignore_unknown_options": False}
    )
    @guarded
    def train(
        ctx: typer.Context,
        data: Annotated[
            list[str],
            typer.Option(
                "--data",
                help="Training datasets (Parquet/CSV with truth) or folders of them; "
                "`--data F1 F2 ...` or repeated --data.",
            ),
        ],
        out: Annotated[Path, typer.Option("--out", help="Model directory to write.")],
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
        snapped to the configured road types.
        """
        from tireforce.errors import OutputExistsError, TireforceError
        from tireforce.io.tabular import read_dataset
        from tireforce.params import load_vehicle
        from tireforce.pipeline import EstimatorConfig, OnlineEstimator

        extra = [a for a in ctx.args if not a.startswith("-")]
        if len(extra) != len(ctx.args):
            raise TireforceError(f"unknown option(s): {[a for a in ctx.args if a.startswith('-')]}")
        files = _expand(list(data) + extra)
        if not files:
            raise TireforceError("no training data given (--data F1 F2 ...)")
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
        for warning in est.metadata_.get("warnings", []):
            typer.echo(f"warning: {warning}", err=True)
        est.save(out, force=force)
        rules = {k: m.n_rules for k, m in est.modules_.items()}
        rules.update({k: r.learner_.n_rules_ for k, r in est.model_.residuals.items()})
        typer.echo(f"wrote {out} ({len(rules)} modules; rules: {rules})")
