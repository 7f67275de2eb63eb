"""Plots like the paper's Fig. 6: one panel per metric, the experiments side by side.

Each panel has a box per experiment (median, quartiles, whiskers at 1.5 IQR) over the
metric's population (``summary.POPULATIONS``: the plan's shape over the feasible plans, the
violation percentage and plan time over every planned run, the flight's metrics over the
flown runs), with every run drawn as a point on top (gid ``"METRIC/EXPERIMENT"``,
so the figure's data can be read back). A last panel gives the success rate per experiment
(bars with gid ``"success/EXPERIMENT"``; closed loop, beside the share of feasible plans,
``"feasible/EXPERIMENT"``). Off-screen (Agg) rendering only.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from companion.atomic_write import atomic_output
from companion.montecarlo.draws import EXPERIMENTS
from companion.montecarlo.summary import in_population

PANELS = (("flight_time_s", "flight time (s)"), ("path_length_m", "path length (m)"),
          ("avg_speed_mps", "average speed (m/s)"), ("violation_pct", "violation (%)"),
          ("rmsd_m", "terminal RMSD (m)"), ("plan_time_s", "plan time (s)"))
CLOSED_LOOP_PANELS = (("flown_rmsd_m", "flown vs planned RMSD (m)"),
                      ("mouth_offset_m", "mouth offset (m)"))
LABELS = {"standard": "standard", "1": "exp. 1", "2": "exp. 2", "3": "exp. 3"}


def panel_values(rows: list[dict[str, Any]], metric: str, experiment: str) -> np.ndarray:
    """The finite values of ``metric`` over the runs of ``experiment`` in the metric's
    population, in row order."""
    vals = [r.get(metric) for r in rows
            if r["experiment"] == experiment and in_population(r, metric)]
    return np.array([v for v in vals if isinstance(v, int | float) and not isinstance(v, bool)
                     and math.isfinite(v)], dtype=float)


def fig6(rows: list[dict[str, Any]], title: str = "") -> Figure:
    """The figure for ``rows`` (a campaign's rows, any experiments)."""
    panels = PANELS + tuple(p for p in CLOSED_LOOP_PANELS if rows and p[0] in rows[0])
    exps = [e for e in EXPERIMENTS if any(r["experiment"] == e for r in rows)]
    n = len(panels) + 1  # and the success rates
    ncol = 4 if n in (7, 8) else 3
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.4 * nrow), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    jitter = np.random.default_rng(0)  # fixed: the figure is reproducible
    for ax, (metric, label) in zip(axes, panels, strict=False):
        data = [panel_values(rows, metric, e) for e in exps]
        pos = np.arange(1, len(exps) + 1)
        keep = [i for i, d in enumerate(data) if d.size]
        if keep:
            ax.boxplot([data[i] for i in keep], positions=pos[keep], widths=0.55,
                       showfliers=False, medianprops={"color": "tab:red"})
        for p, e, d in zip(pos, exps, data, strict=True):
            (pts,) = ax.plot(p + jitter.uniform(-0.18, 0.18, d.size), d, "o", ms=2.5,
                             alpha=0.45, color="tab:blue")
            pts.set_gid(f"{metric}/{e}")
        ax.set_xticks(pos, [LABELS[e] for e in exps])
        ax.set_xlim(0.4, len(exps) + 0.6)
        ax.set_title(label)
        ax.grid(True, axis="y", alpha=0.3)
        _scale(ax, [d for d in data if d.size], metric)
    _success_panel(axes[len(panels)], rows, exps)
    for ax in axes[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


OUTLIER_FACTOR = 2.0  # a run past this many times the highest whisker is off the scale
TINY_M = 1e-6  # a length metric all below this is rounding (the terminal RMSD of a plan)


def _scale(ax: Any, data: list[np.ndarray], metric: str) -> None:
    """The panel's range for its boxes, not for one far run: with a run past
    ``OUTLIER_FACTOR`` times the highest whisker, the range ends above the whiskers and
    the panel says how many runs are off it and the largest (one 530 s flight of
    experiment 3 squashed the other experiments' flight times into a tenth of the panel).
    A length metric all below ``TINY_M`` is drawn on a 1 cm scale and said to be rounding
    (boxes of 1e-12 m looked like a threefold growth)."""
    if not data:
        return
    every = np.concatenate(data)
    if metric.endswith("_m") and float(np.abs(every).max()) < TINY_M:
        ax.set_ylim(-0.0005, 0.01)
        ax.text(0.5, 0.9, f"all below {float(np.abs(every).max()):.1e} m: rounding",
                transform=ax.transAxes, ha="center", fontsize="small")
        return
    whiskers = []
    for d in data:
        q1, q3 = np.percentile(d, [25.0, 75.0])
        whiskers.append(float(d[d <= q3 + 1.5 * (q3 - q1)].max()))
    top = max(whiskers)
    off = every[every > OUTLIER_FACTOR * max(top, 1e-12)]
    if off.size and top > 0.0:
        low = float(min(every.min(), 0.0))
        ax.set_ylim(low, 1.3 * top)
        ax.text(0.98, 0.96, f"{off.size} run{'' if off.size == 1 else 's'} off the scale, "
                f"up to {float(off.max()):.3g}", transform=ax.transAxes, ha="right",
                va="top", fontsize="small")


def success_rates(rows: list[dict[str, Any]], experiment: str) -> tuple[float, float]:
    """(% of runs with a feasible plan, % of successful runs) of ``experiment``."""
    group = [r for r in rows if r["experiment"] == experiment]
    if not group:
        return math.nan, math.nan
    return (100.0 * sum(bool(r.get("feasible")) for r in group) / len(group),
            100.0 * sum(bool(r.get("success")) for r in group) / len(group))


def _success_panel(ax: Any, rows: list[dict[str, Any]], exps: list[str]) -> None:
    pos = np.arange(1, len(exps) + 1)
    rates = np.array([success_rates(rows, e) for e in exps]).reshape(-1, 2)
    closed = bool(rows) and "docked" in rows[0]
    if closed:
        bars = ax.bar(pos - 0.2, rates[:, 0], 0.4, color="tab:gray", label="feasible plan")
        for b, e in zip(bars, exps, strict=True):
            b.set_gid(f"feasible/{e}")
    bars = ax.bar(pos + (0.2 if closed else 0.0), rates[:, 1], 0.4 if closed else 0.55,
                  color="tab:green", label="docked" if closed else "feasible plan")
    for b, e in zip(bars, exps, strict=True):
        b.set_gid(f"success/{e}")
    ax.set_xticks(pos, [LABELS[e] for e in exps])
    ax.set_xlim(0.4, len(exps) + 0.6)
    ax.set_ylim(0.0, 122.0)  # room above the bars for the legend (it covered them)
    ax.set_yticks(np.arange(0.0, 101.0, 20.0))
    ax.set_title("success (%)")
    ax.legend(loc="upper center", ncols=2, fontsize="small", frameon=False)
    ax.grid(True, axis="y", alpha=0.3)


def save_fig6(rows: list[dict[str, Any]], path: str | Path, title: str = "") -> Figure:
    """Render to ``path`` (PNG), whole or not at all (``companion.atomic_write``)."""
    fig = fig6(rows, title)
    with atomic_output(path) as f:
        fig.savefig(f, format="png", dpi=110)
    return fig
