"""Pictures of benchmark results: completeness against resolution, MotionBenchMaker per mode."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..io_util import atomic_savefig
from .prediction import ClearancePrediction
from .tables import to_float, truthy

__all__ = ["PREDICTION_LABEL", "plot_completeness", "plot_mbm"]

PREDICTION_LABEL = "predicted by clearance (cells smaller than it)"


_COLOURS = {"inner": "tab:green", "inner_walk": "tab:olive", "outer": "tab:red",
            "exact": "tab:blue"}
_STYLES = {"link": "-", "joint": "--", "global": ":"}
_MARKERS = ["o", "s", "^", "D", "v"]

#: (approx, bound, planner) -> [(N, success rate, invalid rate)]
_Series = dict[tuple[str, str, str], list[tuple[float, float, float]]]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt: Any, fig: Any, path: str | os.PathLike, title: str, **layout: Any) -> None:
    if title:
        fig.suptitle(title)
    fig.tight_layout(**layout)
    try:
        atomic_savefig(fig, Path(path), dpi=110)
    finally:
        plt.close(fig)


def _completeness_series(rows: Sequence[dict[str, Any]]
                         ) -> tuple[_Series, dict[tuple[str, str], tuple[float, float]]]:
    """Rows with a resolution as series per (approx, bound, planner); exact rows as
    ``{(approx, planner): (success rate, invalid rate)}``."""
    series: _Series = {}
    flat: dict[tuple[str, str], tuple[float, float]] = {}
    for r in rows:
        res = to_float(r.get("resolution"))
        succ, inv = to_float(r.get("success_rate")), to_float(r.get("invalid_rate"))
        if math.isnan(res):
            flat[(str(r["approx"]), str(r["planner"]))] = (succ, inv)
            continue
        key = (str(r["approx"]), str(r["bound"]), str(r["planner"]))
        series.setdefault(key, []).append((res, succ, inv))
    return series, flat


def _first_connected(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Per bound, the smallest N at which FREE cells connect start and goal."""
    first: dict[str, float] = {}
    for r in rows:
        if truthy(r.get("free_connected")) and not math.isnan(to_float(r.get("resolution"))):
            b = str(r.get("bound"))
            first[b] = min(first.get(b, math.inf), to_float(r["resolution"]))
    return first


def _draw_rates(axes: Any, series: _Series, flat: dict[tuple[str, str], tuple[float, float]],
                several_planners: bool) -> None:
    """Success (left) and invalid-path (right) rates: a line per series, exact as flat lines."""
    for i, (key, pts) in enumerate(sorted(series.items())):
        approx, bound, planner = key
        pts.sort()
        x = [p[0] for p in pts]
        label = f"{approx}, {bound}" + (f", {planner}" if several_planners else "")
        kw = dict(color=_COLOURS.get(approx), linestyle=_STYLES.get(bound, "-"),
                  marker=_MARKERS[i % len(_MARKERS)], label=label)
        axes[0].plot(x, [p[1] for p in pts], **kw)
        axes[1].plot(x, [p[2] for p in pts], **kw)
    for (approx, planner), (succ, inv) in sorted(flat.items()):
        label = "exact (no map)" + (f", {planner}" if several_planners else "")
        axes[0].axhline(succ, color=_COLOURS.get(approx, "k"), linestyle="-.", label=label)
        if not math.isnan(inv):
            axes[1].axhline(inv, color=_COLOURS.get(approx, "k"), linestyle="-.", label=label)


def _resolution_axis(ax: Any, ylabel: str, ticks: Sequence[float],
                     prediction: ClearancePrediction | None,
                     first_connected: dict[str, float]) -> None:
    """A log2 resolution axis with N* and the measured connection resolutions marked."""
    ax.set_xscale("log", base=2)
    if ticks:
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
    ax.set_xlabel("resolution N (cells per joint)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    if prediction is not None:
        ax.axvline(prediction.resolution, color="k", linestyle="--", alpha=0.7,
                   label=f"{PREDICTION_LABEL}: N* = {prediction.resolution:.3g}")
    for bound, n_conn in first_connected.items():
        ax.axvline(n_conn, color="tab:green", linestyle=_STYLES.get(bound, "-"), alpha=0.3,
                   linewidth=4, zorder=0,
                   label=f"FREE cells connect start and goal ({bound} bound, measured)")


def plot_completeness(rows: Sequence[dict[str, Any]], path: str | os.PathLike, *,
                      prediction: ClearancePrediction | None = None, title: str = "") -> None:
    """Success rate and invalid-path rate against resolution (log2 axis), one line per series.

    A series is one (approx, bound, planner) combination; exact rows (no map) are drawn as
    horizontal dashed lines. The vertical line marks N* of
    :func:`cspace_ompl.bench.clearance_prediction`.

    Args:
        rows: Rows of :func:`cspace_ompl.bench.completeness_sweep` (or read back from its CSV).
        path: PNG file to write.
        prediction: The clearance prediction to draw, if any.
        title: Figure title.
    """
    plt = _pyplot()
    series, flat = _completeness_series(rows)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), sharex=True)
    _draw_rates(axes, series, flat, len({str(r["planner"]) for r in rows}) > 1)
    ticks = sorted({p[0] for pts in series.values() for p in pts})
    first_connected = _first_connected(rows)
    for ax, ylab in zip(axes, ("success rate", "returned paths failing certified verification")):
        _resolution_axis(ax, ylab, ticks, prediction, first_connected)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    _save(plt, fig, path, title, rect=(0, 0.17 + 0.02 * max(0, len(labels) // 3 - 3), 1, 1))


def plot_mbm(rows: Sequence[dict[str, Any]], path: str | os.PathLike, title: str = "") -> None:
    """Per mode: found / certified / colliding counts (bars) and planning times (box plot)."""
    plt = _pyplot()
    modes = list(dict.fromkeys(str(r["mode"]) for r in rows))
    planned = [r for r in rows if not truthy(r.get("skipped"))]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    width = 0.25
    for k, (what, colour) in enumerate((("found", "tab:blue"), ("certified", "tab:green"),
                                        ("colliding", "tab:red"))):
        vals = [sum(1 for r in planned if r["mode"] == m and truthy(r.get(what))) for m in modes]
        axes[0].bar([i + (k - 1) * width for i in range(len(modes))], vals, width, label=what,
                    color=colour)
    axes[0].set_xticks(range(len(modes)), modes)
    axes[0].set_ylabel("problems")
    axes[0].legend(fontsize=8)
    times = [[to_float(r["time"]) for r in planned if r["mode"] == m and truthy(r.get("found"))]
             for m in modes]
    axes[1].boxplot([t if t else [math.nan] for t in times])
    axes[1].set_xticks(range(1, len(modes) + 1), modes)
    axes[1].set_yscale("log")
    axes[1].set_ylabel("planning time of found paths [s]")
    _save(plt, fig, path, title)
