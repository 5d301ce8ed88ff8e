"""Figure plumbing shared by every figure: canvases, units, event marks, legends, notes."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from balancectl.analysis.plots.data import RunData

FORMATS = ("png", "pdf", "svg")
DPI = 120
AXIS_NAMES = ("x", "y", "z")
AXIS_COLORS = ("tab:blue", "tab:orange", "tab:green")
FOOT_COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple")
PUSH_COLOR = "tab:orange"
FALL_COLOR = "tab:red"
# Measured: a thick pale line; desired: a thin dashed line on top, so both show where they agree.
MEASURED: dict[str, Any] = {"lw": 2.2, "alpha": 0.55}
DESIRED: dict[str, Any] = {"lw": 1.0, "ls": "--"}


TILT_FIGURE_MIN_DEG = 1.0  # [deg] a run whose soles tilt less than this gets no foot_tilt figure
COM_MIN_SPAN = 0.01  # [m] CoM and CoP panels span at least 1 cm (micrometre wiggles stay flat)
TOP_VIEW_REACH = 0.15  # [m] the top view shows data up to this far outside the support polygon
TILT_MIN_SPAN_DEG = 2.0  # [deg] tilt panels span at least this: contact jitter stays flat


def new_figure(width: float, height: float) -> Figure:
    """A Figure on an Agg canvas with constrained layout (no overlapping labels)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def pretty_units(units: str) -> str:
    return units.replace("^2", "²").replace("^3", "³")


def split_units(units: str) -> tuple[str, str]:
    """``"N; N m"`` -> ("N", "N m") (the linear and angular parts of a 6-vector's units)."""
    parts = [u.strip() for u in units.split(";")]
    return (parts[0], parts[1]) if len(parts) == 2 else (units, units)


def mark_events(ax: Axes, run: RunData, color: str | None = None) -> None:
    """Shade the push windows and mark a fall/divergence by a vertical line at its time."""
    for t0, t1, _, _ in run.push_windows:
        ax.axvspan(t0, t1, color=PUSH_COLOR, alpha=0.18, lw=0, zorder=0)
    if run.ended_badly:
        ax.axvline(run.end_time, color=color or FALL_COLOR, ls="--", lw=1.2, zorder=3)


def event_handles(run: RunData) -> list[Any]:
    """Legend entries for what :func:`mark_events` draws."""
    handles: list[Any] = []
    for i, (t0, t1, force, link) in enumerate(run.push_windows):
        label = f"push {np.linalg.norm(force):.0f} N on {link}, {t0:g}-{t1:g} s"
        handles.append(Patch(color=PUSH_COLOR, alpha=0.3, label=label if i < 2 else None))
    if run.ended_badly:
        handles.append(
            Line2D([], [], color=FALL_COLOR, ls="--", label=f"{run.status} at {run.end_time:.2f} s")
        )
    return [h for h in handles if h.get_label() and not h.get_label().startswith("_")]


def time_axis(ax: Axes, run: RunData, ylabel: str, last: bool = True) -> None:
    mark_events(ax, run)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.ticklabel_format(axis="y", useOffset=False)
    if run.t.size:
        span = max(run.t_last - float(run.t[0]), 1e-9)
        ax.set_xlim(float(run.t[0]), run.t_last + 0.01 * span)
    if last:
        ax.set_xlabel("time [s]")


def min_span(ax: Axes, span: float) -> None:
    """Widen the y range about its centre to at least ``span`` (flat signals stay flat)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def legend(ax: Axes, extra: Sequence[Any] = (), outside: bool = False, **kw: Any) -> None:
    handles, _ = ax.get_legend_handles_labels()
    handles = [*handles, *extra]
    if not handles:
        return
    if outside:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), **kw)
    else:
        ax.legend(handles=handles, loc="best", framealpha=0.8, **kw)


def note(ax: Axes, text: str) -> None:
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize=9,
        color="0.35",
        wrap=True,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"},
    )


# --------------------------------------------------------------------------------- figures
