"""Contacts: measured vs desired wrenches at the soles, and the top view of CoPs and ZMP in the
support polygon."""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.ticker import MaxNLocator

from balancectl.analysis.plots.data import RunData, cop_world, support_polygon, zmp
from balancectl.analysis.plots.style import (
    AXIS_COLORS,
    AXIS_NAMES,
    COM_MIN_SPAN,
    DESIRED,
    FOOT_COLORS,
    MEASURED,
    TOP_VIEW_REACH,
    event_handles,
    legend,
    min_span,
    new_figure,
    pretty_units,
    split_units,
    time_axis,
)


def contact_wrench_figure(run: RunData) -> Figure:
    """Per foot: force and moment at the sole origin, world axes, measured vs desired."""
    feet = run.feet or ["(none)"]
    fig = new_figure(5.0 * len(feet) + 1.5, 6.5)
    axes = np.asarray(fig.subplots(2, len(feet), sharex=True, squeeze=False))
    for j, foot in enumerate(feet):
        w = run.get(f"contacts/{foot}/wrench")
        w_d = run.get(f"contacts/{foot}/wrench_desired")
        f_u, m_u = split_units(run.units(f"contacts/{foot}/wrench", "N; N m"))
        for k, (label, units) in enumerate((("f", f_u), ("m", m_u))):
            ax = axes[k, j]
            for i in range(3):
                if w is not None:
                    ax.plot(run.t, w[:, 3 * k + i], color=AXIS_COLORS[i], **MEASURED)
                if w_d is not None:
                    ax.plot(run.t, w_d[:, 3 * k + i], color=AXIS_COLORS[i], **DESIRED)
            part = "force" if k == 0 else "moment"
            time_axis(ax, run, f"{part} {label} [{pretty_units(units)}]", last=k == 1)
        notes = []
        if foot in run.welded_feet:
            notes.append("welded to the world: the weld's reaction is not a contact, measured = 0")
        contact = run.get(f"contacts/{foot}/in_contact")
        if contact is not None and not contact.any():
            notes.append("never in contact")
        if w_d is None:
            notes.append("no desired wrench")
        axes[0, j].set_title(f"{foot} foot" + (f"\n({'; '.join(notes)})" if notes else ""))
    handles = [
        Line2D([], [], color=AXIS_COLORS[i], label=f"{AXIS_NAMES[i]} component") for i in range(3)
    ]
    # the legend names only what is drawn: "desired (dashed)" when a desired wrench was logged
    has_desired = any(run.get(f"contacts/{foot}/wrench_desired") is not None for foot in feet)
    handles.append(Line2D([], [], color="0.3", label="measured", **MEASURED))
    if has_desired:
        handles.append(Line2D([], [], color="0.3", label="desired (dashed)", **DESIRED))
    axes[0, -1].legend(
        handles=[*handles, *event_handles(run)], loc="upper left", bbox_to_anchor=(1.01, 1)
    )
    what = "measured vs desired" if has_desired else "measured (no desired wrench logged)"
    fig.suptitle(run.title(f"Contact wrenches at the sole origins (world axes): {what}"))
    return fig


def draw_top_view(ax: Axes, run: RunData, compact: bool = False) -> None:
    """The support polygon, each foot's CoP and the ZMP in the world x-y plane."""
    poly = support_polygon(run)
    pts: list[np.ndarray] = []
    for foot, rect in poly.feet.items():
        color = FOOT_COLORS[run.feet.index(foot) % len(FOOT_COLORS)] if foot in run.feet else "0.5"
        ax.add_patch(Polygon(rect, closed=True, fc=color, alpha=0.08, ec=color, lw=0.8))
        pts.append(rect)
    if poly.hull is not None and len(poly.hull) >= 3:
        label = "support polygon" if poly.feet else "CoP hull"
        ls = "-" if poly.feet else ":"
        ax.add_patch(
            Polygon(poly.hull, closed=True, fill=False, ec="k", lw=1.2, ls=ls, label=label)
        )
        pts.append(poly.hull)
    for j, foot in enumerate(run.feet):
        c = cop_world(run, foot)
        if c is not None and np.isfinite(c).any():
            color = FOOT_COLORS[j % len(FOOT_COLORS)]
            ax.plot(c[:, 0], c[:, 1], color=color, lw=1.0, label=f"CoP {foot}")
    com = run.get("com/position")
    if com is not None:
        ax.plot(com[:, 0], com[:, 1], color="tab:purple", lw=1.0, alpha=0.8, label="CoM (ground)")
        _endpoints(ax, com[:, :2], "tab:purple")
    z = zmp(run)
    if z is not None:
        ax.plot(z[:, 0], z[:, 1], color="k", lw=1.4, label="ZMP")
        _endpoints(ax, z, "k")
    z_d = zmp(run, desired=True)
    if z_d is not None:
        ax.plot(z_d[:, 0], z_d[:, 1], color="0.45", lw=1.0, ls="--", label="ZMP desired")
    ax.set_aspect("equal", adjustable="box")
    if pts:  # frame the polygon and the data near it (points far off, as in a fall, leave it)
        poly_pts = np.concatenate(pts)
        near_lo = poly_pts.min(axis=0) - TOP_VIEW_REACH
        near_hi = poly_pts.max(axis=0) + TOP_VIEW_REACH
        data = [poly_pts]
        for line in ax.get_lines():
            xy = np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float)
            keep = np.isfinite(xy).all(axis=1) & (xy >= near_lo).all(axis=1)
            keep &= (xy <= near_hi).all(axis=1)
            data.append(xy[keep])
        allp = np.concatenate(data)
        lo, hi = allp.min(axis=0) - 0.02, allp.max(axis=0) + 0.02
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.grid(True, alpha=0.3)
    notes = [poly.note]
    if z is None:
        notes.append("no measured ZMP" + (" (welded foot)" if run.welded_feet else ""))
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.yaxis.set_major_locator(MaxNLocator(6))
    title = "top view" if compact else "top view\n" + textwrap.fill("; ".join(notes), 60)
    ax.set_title(title, fontsize=9)


def endpoint_handles(ax: Axes) -> list[Line2D]:
    """Legend entries explaining the top view's markers, when :func:`_endpoints` drew any."""
    if not getattr(ax, "_balancectl_endpoints", False):
        return []
    return [
        Line2D([], [], marker="o", color="0.3", ms=4, ls="none", label="start (o)"),
        Line2D([], [], marker="x", color="0.3", ms=6, ls="none", label="end (x)"),
    ]


def _endpoints(ax: Axes, xy: np.ndarray, color: str) -> None:
    ok = np.flatnonzero(np.isfinite(xy).all(axis=1))
    if ok.size:
        ax._balancectl_endpoints = True  # type: ignore[attr-defined]
        ax.plot(*xy[ok[0]], marker="o", color=color, ms=4, ls="none")
        ax.plot(*xy[ok[-1]], marker="x", color=color, ms=6, ls="none")


def cop_zmp_figure(run: RunData) -> Figure:
    """Top view of CoPs and ZMP in the support polygon, and their x and y over time."""
    fig = new_figure(12.0, 6.5)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
    top = fig.add_subplot(grid[:, 0])
    draw_top_view(top, run)
    ax_x = fig.add_subplot(grid[0, 1])
    ax_y = fig.add_subplot(grid[1, 1], sharex=ax_x)
    series: list[tuple[str, np.ndarray, dict[str, Any]]] = []
    for j, foot in enumerate(run.feet):
        c = cop_world(run, foot)
        if c is not None:
            series.append((f"CoP {foot}", c, {"color": FOOT_COLORS[j % len(FOOT_COLORS)]}))
    z = zmp(run)
    if z is not None:
        series.append(("ZMP", z, {"color": "k", "lw": 1.4}))
    z_d = zmp(run, desired=True)
    if z_d is not None:
        series.append(("ZMP desired", z_d, {"color": "0.45", "ls": "--"}))
    com = run.get("com/position")
    if com is not None:
        series.append(("CoM (ground)", com, {"color": "tab:purple", "alpha": 0.8}))
    for k, ax in enumerate((ax_x, ax_y)):
        for label, data, style in series:
            ax.plot(run.t, data[:, k], label=label, **{"lw": 1.0, **style})
        time_axis(ax, run, f"world {AXIS_NAMES[k]} [m]", last=k == 1)
        min_span(ax, COM_MIN_SPAN)
    polygon = [h for h in top.get_legend_handles_labels()[0] if isinstance(h, Polygon)]
    legend(ax_x, [*polygon, *endpoint_handles(top), *event_handles(run)], outside=True, fontsize=8)
    fig.suptitle(run.title("Centres of pressure and ZMP"))
    return fig
