"""The fleet page: ``report/index.html`` with PNG figures, made from the summary table alone.

Figures: the mu distribution of each log (box = quartiles, whiskers = 5 % and 95 %
quantiles over its mu-observable rows) and the spread of the per-log medians across the
fleet; the rollover-risk events and the largest |LTR| per log against the 0.8 limit; the
share of the fleet's rows carrying each flag bit and the logs with input faults.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import pandas as pd

from tireforce.fleet.store import atomic_write
from tireforce.fleet.summary import INPUT_FAULTS
from tireforce.physics.load_transfer import ROLLOVER_LTR_LIMIT
from tireforce.types import FLAG_BITS

#: Logs shown one by one in the per-log figures (the fleet-wide ones use all).
MAX_LOGS_SHOWN = 40

_CSS = """
body{font-family:system-ui,sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0 1.5em}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f3f3f3}
img{max-width:100%;border:1px solid #ddd;margin:0.3em 0 1em}
.err{color:#a00}
"""


def _save(fig, path: Path) -> None:
    atomic_write(path, lambda p: fig.savefig(p, format="png", dpi=100, metadata={"Software": None}))


def _shown(done: pd.DataFrame) -> pd.DataFrame:
    return done.iloc[:MAX_LOGS_SHOWN]


def fig_mu(done: pd.DataFrame):
    """Per-log mu boxes (quantiles) and the histogram of per-log median mu."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, width_ratios=(3, 1))
    shown = _shown(done[done["mu_q50"].notna()])
    stats = [
        {
            "label": r.log_id,
            "whislo": r.mu_q05,
            "q1": r.mu_q25,
            "med": r.mu_q50,
            "q3": r.mu_q75,
            "whishi": r.mu_q95,
            "fliers": [],
        }
        for r in shown.itertuples()
    ]
    if stats:
        ax.bxp(stats, showfliers=False)
        ax.tick_params(axis="x", labelrotation=90, labelsize=7)
    ax.set_ylabel("μ (μ-observable rows) [–]")
    ax.set_title("μ distribution per log (5/25/50/75/95 %)")
    med = done["mu_q50"].dropna().to_numpy(dtype=float)
    if med.size:
        ax2.hist(med, bins=min(20, max(5, med.size)), color="tab:blue")
    ax2.set_xlabel("median μ of a log [–]")
    ax2.set_ylabel("logs")
    ax2.set_title(f"across the fleet ({med.size} logs)")
    return fig


def fig_rollover(done: pd.DataFrame):
    """Rollover-risk events and max |LTR| per log."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    shown = _shown(done)
    x = np.arange(len(shown))
    ax.bar(x, shown["rollover_events"].astype(float), color="tab:red")
    ax.set_xticks(x, shown["log_id"].astype(str), rotation=90, fontsize=7)
    ax.set_ylabel("events (|LTR| > 0.8)")
    ax.set_title("rollover-risk events per log")
    ax2.plot(x, shown["max_abs_ltr"].astype(float), "o", color="tab:purple")
    ax2.axhline(ROLLOVER_LTR_LIMIT, color="k", ls="--", lw=1, label="limit 0.8")
    ax2.set_xticks(x, shown["log_id"].astype(str), rotation=90, fontsize=7)
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("max |LTR| [–]")
    ax2.legend(loc="lower right")
    ax2.set_title("largest load-transfer ratio per log")
    return fig


def fig_faults(done: pd.DataFrame):
    """Share of the fleet's rows per flag bit, and logs with input faults."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    total = float(done["rows"].sum()) if len(done) else 0.0
    names = list(FLAG_BITS)
    share = [float(done[f"flag_{n}_rows"].sum()) / total if total else 0.0 for n in names]
    colors = ["tab:red" if n in INPUT_FAULTS else "tab:gray" for n in names]
    ax.barh(names, [100 * s for s in share], color=colors)
    ax.invert_yaxis()
    ax.set_xlabel("rows of the fleet [%]")
    ax.set_title("flags across the fleet (red: input faults)")
    shown = _shown(done)
    rows = shown["rows"].astype(float).to_numpy()
    x = np.arange(len(shown))
    bottom = np.zeros(len(shown))
    for n in INPUT_FAULTS:
        v = 100 * shown[f"flag_{n}_rows"].astype(float).to_numpy() / np.maximum(rows, 1)
        ax2.bar(x, v, bottom=bottom, label=n)
        bottom += v
    ax2.set_xticks(x, shown["log_id"].astype(str), rotation=90, fontsize=7)
    ax2.set_ylabel("rows flagged [%] (stacked)")
    ax2.set_title("input faults per log")
    ax2.legend(fontsize=7)
    return fig


def write_fleet_report(summary: pd.DataFrame, out_dir: str | Path, title: str) -> Path:
    """Write ``index.html`` and its figures into ``out_dir`` (each file atomically).

    Parameters
    ----------
    summary : DataFrame
        The fleet summary (:func:`tireforce.fleet.summary.summary_frame`).
    out_dir : str or Path
        The report folder (created).
    title : str
        Page title.

    Returns
    -------
    Path
        ``index.html``.
    """
    out_dir = Path(out_dir)
    done = summary[summary["status"] == "done"].reset_index(drop=True)
    failed = summary[summary["status"] != "done"]
    figures = [
        ("mu.png", fig_mu, "μ distributions across logs"),
        ("rollover.png", fig_rollover, "Rollover risk"),
        ("faults.png", fig_faults, "Input faults across the fleet"),
    ]
    parts = [
        f"<!doctype html><meta charset='utf-8'><title>{html.escape(title)}</title>",
        f"<style>{_CSS}</style><h1>{html.escape(title)}</h1>",
        f"<p>{len(summary)} logs: {len(done)} estimated, {len(failed)} failed; "
        f"{int(done['rows'].sum()) if len(done) else 0} rows, "
        f"{float(done['duration_s'].sum()) / 3600 if len(done) else 0.0:.3f} h.",
    ]
    if len(done) > MAX_LOGS_SHOWN:
        parts.append(f" Per-log figures show the first {MAX_LOGS_SHOWN} logs by id.")
    parts.append("</p>")
    if len(failed):
        parts.append("<h2>Failed logs</h2><table><tr><th>log</th><th>reason</th></tr>")
        for r in failed.itertuples():
            parts.append(
                f"<tr><td>{html.escape(str(r.log_id))}</td>"
                f"<td class='err' style='text-align:left'>{html.escape(str(r.error))}</td></tr>"
            )
        parts.append("</table>")
    for name, make, heading in figures:
        if len(done):
            _save(make(done), out_dir / name)
            parts.append(f"<h2>{heading}</h2><img src='{name}' alt='{heading}'>")
    cols = [c for c in summary.columns if c not in ("path", "content_hash", "model_hash")]
    table = summary[cols].to_html(
        index=False, float_format=lambda v: f"{v:.4g}", na_rep="", border=0
    )
    parts.append(f"<h2>Summary</h2>{table}")
    text = "\n".join(parts)
    return atomic_write(out_dir / "index.html", lambda p: p.write_text(text, encoding="utf-8"))
