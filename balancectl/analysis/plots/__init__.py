"""The standard figures of one run, built from its HDF5 log alone (``balancectl plot``).

    from balancectl.analysis.plots import figures, plot_log
    with RunLog("run.h5") as log:
        figs = figures(log)             # {"summary": Figure, "momentum_error": Figure, ...}
    plot_log("run.h5", "plots/", ["png", "pdf"])   # -> [Path, ...]

Figures (the file stems) and their panels:

* ``summary``: the key panels on one sheet: |q_j - q_j^d|, momentum error norms, CoM error,
  vertical contact forces, the top view of CoPs and ZMP, and the ``/metrics`` numbers.
* ``momentum_error``: H - H^d, linear [kg m/s] and angular [kg m^2/s] per axis (Nava et al. 2016,
  Fig. 1). A log without H^d (posture baseline) shows H itself, and says so.
* ``joint_error``: |q_j - q_j^d| (Nava et al. 2016, Figs. 2-5), and the same norm per limb (the
  limbs: the robot YAML's ``limbs:`` map).
* ``com``: CoM desired vs actual per axis, and the error x_G - x_G^d (Nava et al. 2016, Fig. 7).
* ``contact_wrenches``: per foot, force and moment at the sole origin (world axes), measured
  (solid) vs desired (dashed).
* ``cop_zmp``: top view of the support polygon with each foot's CoP and the ZMP (measured, and
  desired from the desired wrenches) in the world, and their x and y over time.
* ``joint_torques``: the applied torques, one panel per limb.
* the figures the controllers declare (``plots`` of their settings models, balancectl/signals.py),
  each when the log has its signals: ``ramv`` (Kanamiya's relative angular momentum/velocity
  controller): the angular momentum split into its CRB and coupling parts, Delta-omega vs its
  reference, omega_C vs omega_B, foot tilt.
* ``foot_tilt`` (runs without a controller figure whose soles tilt more than 1 deg): sole roll,
  pitch and tilt from ``contacts/<foot>/sole_pose``.

Every figure has units on its axes, the scenario name, controller and status in its title, push
windows shaded and a fall (or divergence) marked by a red line at the end. Figures are
``matplotlib.figure.Figure`` objects on an Agg canvas, never pyplot: no global state, no display,
and a test can inspect the axes and lines.

Reading the log alone: the scenario comes from ``/scenario/resolved_yaml``; the foot rectangles
from ``models/<robot>.yaml`` when that file exists where the log is plotted. Without it the
support polygon is the convex hull of the logged CoPs, and the panel says so, and the per-limb
panels show all joints as one group.

A controller's signals are looked up under ``/controller/`` by their declared names and aliases
(:func:`balancectl.analysis.plots.data.declared_spellings`), compared case-insensitively with
``_``, ``-`` and ``/`` ignored, against the dataset's last path component
(``controller/ramv/omega_C`` matches ``omega_C``).

The figures live in modules by subject: ``tracking`` (momentum, joints, CoM, torques), ``contacts``
(wrenches, CoP/ZMP), ``ramv`` (RAM/V, foot tilt), ``summary``; ``data`` reads the log and derives
the signals, ``style`` is the plumbing. The names below are re-exported here.
"""

from __future__ import annotations

import importlib
import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from balancectl.analysis.plots.contacts import (
    contact_wrench_figure,
    cop_zmp_figure,
    draw_top_view,
)
from balancectl.analysis.plots.data import (
    RunData,
    SupportPolygon,
    convex_hull,
    cop_world,
    joint_error_norm,
    joint_groups,
    momentum_error,
    quat_to_matrices,
    sole_tilt,
    support_polygon,
    zmp,
)
from balancectl.analysis.plots.ramv import foot_tilt_figure, ramv_figure, support_feet
from balancectl.analysis.plots.style import (
    AXIS_COLORS,
    AXIS_NAMES,
    COM_MIN_SPAN,
    DPI,
    FALL_COLOR,
    FOOT_COLORS,
    FORMATS,
    PUSH_COLOR,
    event_handles,
    legend,
    mark_events,
    min_span,
    new_figure,
    note,
    pretty_units,
    split_units,
    time_axis,
)
from balancectl.analysis.plots.summary import summary_figure
from balancectl.analysis.plots.tracking import (
    com_figure,
    joint_error_figure,
    joint_torque_figure,
    momentum_error_figure,
)
from balancectl.errors import BalancectlError
from balancectl.log.reader import RunLog
from balancectl.outputs import check_writable, write_atomic

FIGURES = (
    ("summary", summary_figure),
    ("momentum_error", momentum_error_figure),
    ("joint_error", joint_error_figure),
    ("com", com_figure),
    ("contact_wrenches", contact_wrench_figure),
    ("cop_zmp", cop_zmp_figure),
    ("joint_torques", joint_torque_figure),
    # here: the figures the controllers declare (RunData.controller_plots)
    ("foot_tilt", lambda run: None if run.controller_plots() else foot_tilt_figure(run)),
)


def figures(log: RunLog, only: Iterable[str] | None = None) -> dict[str, Figure]:
    """The standard figures of one log, by file stem (see the module docstring)."""
    if not len(log):
        raise BalancectlError(f"{log.path}: the log has no rows to plot")
    wanted = set(only) if only is not None else None
    run = RunData(log)
    out: dict[str, Figure] = {}
    declared = [(p.name, _draw_function(p.draw)) for p in run.controller_plots()]
    for name, build in (*FIGURES[:-1], *declared, FIGURES[-1]):
        if wanted is not None and name not in wanted:
            continue
        fig = build(run)
        if fig is not None:
            out[name] = fig
    return out


def _draw_function(draw: Any) -> Any:
    """A declared plot's drawing function: the callable, or the one its ``"module:function"``
    path names (imported now)."""
    if callable(draw):
        return draw
    module, _, attr = str(draw).partition(":")
    return getattr(importlib.import_module(module), attr)


def parse_formats(formats: str | Iterable[str]) -> list[str]:
    """``"png,pdf"`` or ``["png"]`` -> ["png", "pdf"]; raises on an unknown format."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out = [f.strip().lower().lstrip(".") for f in items if f.strip()]
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise BalancectlError(
            f"unknown figure format(s) {bad or formats!r}; available formats: {list(FORMATS)}"
        )
    return list(dict.fromkeys(out))


def save_figures(
    figs: dict[str, Figure], out_dir: str | os.PathLike[str], formats: Iterable[str]
) -> list[Path]:
    """Each figure in each format into ``out_dir``, each file rendered in memory and written
    whole or not at all (balancectl/outputs.py): a full disk, a read-only folder, Ctrl-C or
    SIGTERM leave no partial or 0-byte file (OutputLocationError naming the file)."""
    out = Path(out_dir)
    check_writable(out)  # before any figure is drawn: one line naming the folder
    written = []
    for name, fig in figs.items():
        for fmt in formats:
            path = out / f"{name}.{fmt}"
            image = io.BytesIO()
            fig.savefig(image, format=fmt, dpi=DPI)
            write_atomic(path, image.getbuffer())
            written.append(path)
    return written


def default_plot_dir(path: str | os.PathLike[str]) -> Path:
    """``<log folder>/plots``."""
    return Path(path).parent / "plots"


def plot_log(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    formats: str | Iterable[str] = ("png",),
) -> list[Path]:
    """Write the standard figures of the log at ``path`` into ``out_dir`` (default
    ``<log folder>/plots``) in each format; return the files written."""
    fmts = parse_formats(formats)
    out = Path(out_dir or default_plot_dir(path))
    with RunLog(path) as log:
        check_writable(out)  # a full disk or a read-only folder, before the figures are drawn
        figs = figures(log)
        return save_figures(figs, out, fmts)


__all__ = [
    "AXIS_COLORS",
    "AXIS_NAMES",
    "COM_MIN_SPAN",
    "DPI",
    "FALL_COLOR",
    "FIGURES",
    "FOOT_COLORS",
    "FORMATS",
    "PUSH_COLOR",
    "RunData",
    "SupportPolygon",
    "com_figure",
    "contact_wrench_figure",
    "convex_hull",
    "cop_world",
    "cop_zmp_figure",
    "default_plot_dir",
    "draw_top_view",
    "event_handles",
    "figures",
    "foot_tilt_figure",
    "joint_error_figure",
    "joint_error_norm",
    "joint_groups",
    "joint_torque_figure",
    "legend",
    "mark_events",
    "min_span",
    "momentum_error",
    "momentum_error_figure",
    "new_figure",
    "note",
    "parse_formats",
    "plot_log",
    "pretty_units",
    "quat_to_matrices",
    "ramv_figure",
    "save_figures",
    "sole_tilt",
    "split_units",
    "summary_figure",
    "support_feet",
    "support_polygon",
    "time_axis",
    "zmp",
]
