"""Tables of README.md and docs/ generated from the results files, never typed by hand.

A generated block in a Markdown file is delimited by::

    <!-- results: cross-plant.json nrms:validation -->
    ...generated table...
    <!-- /results -->

where ``cross-plant.json`` names a file in ``results/`` and ``nrms:validation`` a view of it
(:data:`VIEWS`). ``python -m tireforce.report.results_tables`` rewrites every block of
README.md and docs/*.md from the results files; ``--check`` only reports the blocks that
differ (the test suite runs the check, so a number that differs from its results file fails).

The results files and the one command that writes each: ``cross-plant.json`` (``make
reproduce``), ``bench.json`` (``make bench``: the speed benchmarks, view ``bench:<module>``),
``faults.json`` (``make faults``), ``observers.json``, ``sideslip.json``, ``friction.json`` and
``integrate.json`` (``python -m benchmarks.bench_<name>``), ``quantisation.json`` and
``own-plant.json`` (``make reproduce``: ``python -m tireforce.report.quantisation`` and
``python -m tireforce.report.own_plant``; the own-plant file has the cross-plant layout, so the
``nrms``, ``pooled`` and ``scalars`` views read it too).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[3]
RESULTS = ROOT / "results"
DOCUMENTS = ("README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")))
BLOCK = re.compile(r"<!-- results: (\S+) (\S+) -->\n(.*?)<!-- /results -->", re.DOTALL)
WHEELS = ("fl", "fr", "rl", "rr")
DIRS = (("fx", "Fx"), ("fy", "Fy"), ("fz", "Fz"))
METHOD_NAMES = {
    "tireforce": "tireforce",
    "floor": "physics floor",
    "dugoff-mu": "Dugoff on tireforce's μ",
    "tireforce-residual": "tireforce + per-road residual",
}


def _f(v, digits: int = 2) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _ms(cell: dict[str, Any], digits: int = 2) -> str:
    if cell.get("mean") is None:
        return "n/a"
    return f"{cell['mean']:.{digits}f} ± {cell['sd']:.{digits}f}"


def _split_label(split: str) -> str:
    return "validation" if split == "validation" else split.split(":", 1)[1] + " (test)"


def view_nrms(doc: dict[str, Any], split: str) -> str:
    """Per-run NRMS [%], mean ± sd over runs and seeds; ✓/✗: below/above the floor's mean."""
    tab = doc["tables"][split]
    beats = tab["beats_floor"]
    lines = [
        f"Per-run NRMS (%) on {_split_label(split)}: mean ± sd over {tab['floor']['runs']} runs "
        f"({len(doc['seeds'])} seeds); ✓ = mean below the physics floor's, ✗ = not.",
        "",
        "| method | force | fl | fr | rl | rr |",
        "|---|---|---|---|---|---|",
    ]
    for m in doc["methods"]:
        for _d, label in DIRS:
            cells = []
            for w in WHEELS:
                c = f"{label}{w}"
                mark = "" if m == "floor" else (" ✓" if beats[m][c] else " ✗")
                cells.append(_ms(tab[m]["nrms"][c]) + mark)
            lines.append(f"| {METHOD_NAMES.get(m, m)} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def view_pooled(doc: dict[str, Any], split: str) -> str:
    """Pooled NRMS [%] (mean over seeds) and per-run RMSE [N] (mean over runs)."""
    tab = doc["tables"][split]
    lines = [
        f"Pooled NRMS (%) and RMSE (N, mean over runs) on {_split_label(split)}.",
        "",
        "| method | force | pooled NRMS fl / fr / rl / rr | RMSE (N) fl / fr / rl / rr |",
        "|---|---|---|---|",
    ]
    for m in doc["methods"]:
        for _d, label in DIRS:
            pooled = " / ".join(_f(tab[m]["pooled_nrms"][f"{label}{w}"]) for w in WHEELS)
            rmse = " / ".join(_f(tab[m]["rmse"][f"{label}{w}"]["mean"], 0) for w in WHEELS)
            lines.append(f"| {METHOD_NAMES.get(m, m)} | {label} | {pooled} | {rmse} |")
    return "\n".join(lines) + "\n"


def view_scalars(doc: dict[str, Any], split: str) -> str:
    """mu, road type, LTR and the mu step, mean ± sd over runs."""
    tab = doc["tables"][split]
    lines = [
        f"Friction, road type and load transfer on {_split_label(split)} (mean ± sd over runs).",
        "",
        "| method | mean NRMS (%) | μ MAE | μ MAE observable | observable share | road type "
        "right | right when observable | abs LTR MAE | μ steps: runs, detection (s), "
        "settling (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m in doc["methods"]:
        s = tab[m]["scalars"]
        step = (
            f"{s['mu_step_runs']}, {_ms(s['mu_step_detection_s'])}, {_ms(s['mu_step_settling_s'])}"
        )
        lines.append(
            f"| {METHOD_NAMES.get(m, m)} | {tab[m]['mean_nrms']:.2f} | {_ms(s['mu_mae'], 3)} | "
            f"{_ms(s['mu_mae_observable'], 3)} | {_ms(s['observable_share'])} | "
            f"{_ms(s['road_type_accuracy'])} | {_ms(s['road_type_accuracy_observable'])} | "
            f"{_ms(s['ltr_mae'], 4)} | {step} |"
        )
    return "\n".join(lines) + "\n"


def view_decisions(doc: dict[str, Any], _arg: str = "") -> str:
    """The design choices decided on validation, with their scores."""
    seeds = doc.get("decision_seeds", [0])  # files before 2026-12-20 decided on seed 0
    which = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"
    lines = [
        f"| choice | what | criterion (validation, {which}) | scores | default | chosen "
        "(beats the default by the margin) |",
        "|---|---|---|---|---|---|",
    ]
    for name, d in doc["decisions"].items():
        direction = "lower is better" if d["lower_is_better"] else "higher is better"
        scores = ", ".join(f"{k}: {_f(v, 4)}" for k, v in d["validation_scores"].items())
        margin = f" ({100 * d['margin']:g} %)" if "margin" in d else ""
        lines.append(
            f"| `{name}` | {d['what']} | {d['criterion']} ({direction}) | {scores} | "
            f"{d['default']} | **{d['chosen']}**{margin} |"
        )
    return "\n".join(lines) + "\n"


def view_meta(doc: dict[str, Any], _arg: str = "") -> str:
    """Provenance of the results file."""
    git = doc.get("git") or {}
    runs = doc["runs_per_seed"]
    return (
        f"Results file: commit `{(git.get('commit') or 'unknown')[:10]}`"
        f"{' (uncommitted changes in src/)' if git.get('dirty') else ''}, created "
        f"{doc['created_utc']}, seeds {doc['seeds']}, per seed {runs['train']} training, "
        f"{runs['validation']} validation and {runs['test']} test runs per test family, "
        f"{doc['wall_seconds']:.0f} s wall on a {doc['machine']['cpus']}-CPU machine.\n"
    )


def _num(v) -> str:
    """A benchmark value: 4 significant digits, integers as they are."""
    if isinstance(v, bool) or not isinstance(v, float):
        return str(v)
    if v != 0 and (abs(v) >= 1e6 or abs(v) < 1e-3):
        return f"{v:.3g}"
    return f"{v:.4g}"


def view_bench(doc: dict[str, Any], arg: str) -> str:
    """Rows of one benchmark module (``bench:<module>``, or ``bench:<module>:<text>`` for the
    rows whose name contains ``<text>``), with the provenance of the measurement."""
    module, _, part = arg.partition(":")
    if module not in doc["modules"]:
        raise KeyError(f"bench.json has no {module!r}: run `python -m benchmarks.run {module}`")
    entry = doc["modules"][module]
    rows = [r for r in entry["rows"] if part in r["name"]]
    if not rows:
        raise KeyError(f"bench.json: no row of {module!r} contains {part!r}")
    git, mach = entry.get("git") or {}, entry["machine"]
    load = "/".join(
        f"{x:.1f}" for x in entry["load_average_before"][:1] + entry["load_average_after"][:1]
    )
    lines = []
    lines += [
        f"`python -m benchmarks.run {module}`: commit `{(git.get('commit') or 'unknown')[:10]}`"
        f"{' (uncommitted changes)' if git.get('dirty') else ''}, {entry['created_utc']}, "
        f"{mach['cpu']} ({mach['cpus']} CPUs, shared; 1-min load average {load} before/after), "
        f"Python {mach['python']}, numba {mach['numba']}; {entry['wall_s']:.0f} s wall.",
        "",
    ]
    lines += ["| figure | value | unit | beside it |", "|---|---|---|---|"]
    for r in rows:
        extra = ", ".join(
            f"{k} {_num(v)}"
            for k, v in r.items()
            if k not in {"benchmark", "name", "value", "unit"}
        )
        lines.append(f"| {r['name']} | {_num(r['value'])} | {r.get('unit', '')} | {extra} |")
    return "\n".join(lines) + "\n"


def view_benchgrid(doc: dict[str, Any], arg: str) -> str:
    """Rows named ``<model>.<metric>`` of one benchmark module as a grid, metrics by models;
    a cell with a goal is marked ✓ (met) or ✗ (missed), the goal in the last column."""
    text = view_bench(doc, arg)
    head, _, _ = text.partition("| figure |")
    entry = doc["modules"][arg.partition(":")[0]]
    models: list[str] = []
    metrics: dict[str, dict[str, Any]] = {}
    for r in entry["rows"]:
        model, _, metric = r["name"].partition(".")
        if model not in models:
            models.append(model)
        m = metrics.setdefault(metric, {"unit": r.get("unit", ""), "goal": "", "cells": {}})
        mark = ""
        if "meets_goal" in r:
            mark = " ✓" if r["meets_goal"] else " ✗"
            m["goal"] = m["goal"] or r.get("goal", "")
        m["cells"][model] = _num(r["value"]) + mark
    lines = [
        "| figure | unit | " + " | ".join(models) + " | goal |",
        "|---|---|" + "---|" * len(models) + "---|",
    ]
    for metric, m in metrics.items():
        cells = " | ".join(m["cells"].get(model, "—") for model in models)
        lines.append(f"| {metric} | {m['unit']} | {cells} | {m['goal']} |")
    return head + "\n".join(lines) + "\n"


def _provenance(doc: dict[str, Any], command: str) -> str:
    git = doc.get("git") or {}
    return (
        f"`{command}`: commit `{(git.get('commit') or 'unknown')[:10]}`"
        f"{' (uncommitted changes in src/)' if git.get('dirty') else ''}, created "
        f"{doc['created_utc']}, seeds {doc['seeds']}, {doc['wall_seconds']:.0f} s wall on a "
        f"{doc['machine']['cpus']}-CPU machine."
    )


def view_quantisation(doc: dict[str, Any], arg: str = "") -> str:
    """The quantisation goal (``quantisation.json``): ``""`` the movement per channel (mean over
    runs at the coarsest level, worst over runs and levels), ``alone`` each sensor group
    quantised alone, ``runs`` the worst of every run."""
    goal = doc["goal_pct"]
    levels = list(doc["levels"])
    head = _provenance(doc, "python -m tireforce.report.quantisation")
    if arg == "":
        coarse = levels[-1]
        lines = [
            head,
            "",
            f"RMS(estimate on quantised inputs − estimate on the same inputs) in % of the static "
            f"wheel load: mean over runs at {coarse} / worst over runs and the levels "
            f"({', '.join(levels)}); ✓ = worst below the goal's {goal:g} %, ✗ = not. "
            f"Goal {'met' if doc['goal_met'] else 'not met'}: worst {doc['worst']['pct']:.2f} % "
            f"({doc['worst']['channel']}, {doc['worst']['run']}).",
            "",
            "| test runs | method | force | fl | fr | rl | rr |",
            "|---|---|---|---|---|---|---|",
        ]
        for split, tab in doc["tables"].items():
            for m in doc["methods"]:
                for _d, label in DIRS:
                    cells = []
                    for w in WHEELS:
                        c = f"{label}{w}"
                        worst = tab[m]["worst"][c]
                        mark = " ✓" if worst < goal else " ✗"
                        cells.append(
                            f"{tab[m]['levels'][coarse][c]['mean']:.2f} / {worst:.2f}{mark}"
                        )
                    lines.append(
                        f"| {split} ({tab['runs']} runs) | {METHOD_NAMES.get(m, m)} | {label} | "
                        + " | ".join(cells)
                        + " |"
                    )
        return "\n".join(lines) + "\n"
    if arg == "alone":
        lines = [
            f"tireforce: each sensor group quantised alone at {levels[-1]}; worst over runs and "
            "wheels, % of the static wheel load.",
            "",
            "| test runs | quantised alone | Fx | Fy | Fz |",
            "|---|---|---|---|---|",
        ]
        for split, tab in doc["tables"].items():
            for g, cells in tab["tireforce"]["alone_max"].items():
                worst = [max(cells[f"{label}{w}"] for w in WHEELS) for _d, label in DIRS]
                lines.append(f"| {split} | {g} | " + " | ".join(f"{v:.2f}" for v in worst) + " |")
        return "\n".join(lines) + "\n"
    if arg == "runs":
        coarse = levels[-1]
        lines = [
            f"tireforce per run: worst over wheels and levels, % of the static wheel load "
            f"(✗ = at or above {goal:g} %); rows whose validity flags differ at {coarse}.",
            "",
            "| run | Fx | Fy | Fz | flag rows changed |",
            "|---|---|---|---|---|",
        ]
        for recs in doc["records"].values():
            for r in recs:
                tf = r["tireforce"]
                worst = [max(tf["worst"][f"{label}{w}"] for w in WHEELS) for _d, label in DIRS]
                cells = [f"{v:.2f}{' ✗' if v >= goal else ''}" for v in worst]
                lines.append(
                    f"| {r['run']} | "
                    + " | ".join(cells)
                    + f" | {tf['flag_rows_changed'][coarse]} |"
                )
        return "\n".join(lines) + "\n"
    raise KeyError(f"unknown quantisation view {arg!r} (use '', 'alone' or 'runs')")


def view_owngoal(doc: dict[str, Any], _arg: str = "") -> str:
    """The own-plant goal (``own-plant.json``): floor beaten per channel, Fx and Fz bounded."""
    first = next(iter(doc["goals"].values()))
    bound = next(iter(first.values()))["fx_fz_bound_pct"]
    runs = doc["runs_per_seed"]
    lines = [
        _provenance(doc, "python -m tireforce.report.own_plant")
        + f" Per seed {runs['train']} training and {runs['test']} test runs of the family itself.",
        "",
        f"| family | method | every channel below the floor | Fx ≤ {bound:g} % per wheel (mean "
        f"per run) | Fz ≤ {bound:g} % per wheel (mean per run) | worst run Fx / Fz (%) | goal |",
        "|---|---|---|---|---|---|---|",
    ]
    for fam, per_method in doc["goals"].items():
        for m, g in per_method.items():
            tf = doc["tables"][f"test:{fam}"][m]
            floor = (
                "✓"
                if g["beats_floor_every_channel"]
                else "✗ " + ", ".join(g["channels_not_beating_floor"])
            )
            bounded = []
            for label in ("Fx", "Fz"):
                cells = []
                for w in WHEELS:
                    c = f"{label}{w}"
                    mark = " ✓" if g["fx_fz_within_bound"][c] else " ✗"
                    cells.append(f"{_f(tf['nrms'][c]['mean'])}{mark}")
                bounded.append(" / ".join(cells))
            worst = " / ".join(
                _f(max((g["worst_run"][f"{label}{w}"] or {}).get("nrms") or 0.0 for w in WHEELS))
                for label in ("Fx", "Fz")
            )
            lines.append(
                f"| {fam} | {METHOD_NAMES.get(m, m)} | {floor} | {bounded[0]} | {bounded[1]} | "
                f"{worst} | {'met' if g['met'] else 'not met'} |"
            )
    return "\n".join(lines) + "\n"


VIEWS: dict[str, Callable[[dict[str, Any], str], str]] = {
    "nrms": view_nrms,
    "pooled": view_pooled,
    "scalars": view_scalars,
    "decisions": view_decisions,
    "meta": view_meta,
    "bench": view_bench,
    "benchgrid": view_benchgrid,
    "quantisation": view_quantisation,
    "owngoal": view_owngoal,
}


def render(results_file: str, view: str, results_dir: Path = RESULTS) -> str:
    """The text of one block."""
    doc = json.loads((results_dir / results_file).read_text())
    name, _, arg = view.partition(":")
    if name not in VIEWS:
        raise KeyError(f"unknown results view {view!r} (known: {', '.join(VIEWS)})")
    return VIEWS[name](doc, arg)


def rewrite(text: str, results_dir: Path = RESULTS) -> str:
    """``text`` with every generated block rendered anew."""

    def sub(m: re.Match) -> str:
        body = render(m.group(1), m.group(2), results_dir)
        return f"<!-- results: {m.group(1)} {m.group(2)} -->\n{body}<!-- /results -->"

    return BLOCK.sub(sub, text)


def stale_blocks(path: Path, results_dir: Path = RESULTS) -> list[str]:
    """The blocks of ``path`` whose text differs from their results file."""
    text = path.read_text()
    out = []
    for m in BLOCK.finditer(text):
        if render(m.group(1), m.group(2), results_dir) != m.group(3):
            out.append(f"{path.name}: {m.group(1)} {m.group(2)}")
    return out


def main(argv: list[str] | None = None) -> int:
    """Rewrite (or ``--check``) the generated blocks of the documents."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    bad = []
    new = {}
    for rel in DOCUMENTS:
        path = ROOT / rel
        try:
            if args.check:
                bad += stale_blocks(path)
            else:
                new[path] = rewrite(path.read_text())
        except (
            KeyError,
            FileNotFoundError,
            json.JSONDecodeError,
        ) as exc:  # one line, no file touched
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            print(f"error: {rel}: a results block cannot be rendered: {msg}", file=sys.stderr)
            return 2
    for path, text in new.items():
        path.write_text(text)
    for b in bad:
        print(f"stale: {b}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
