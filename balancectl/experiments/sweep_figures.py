"""The figures of a sweep: per metric, a heatmap when two keys vary, a line plot when one does (or
when more do: one line per combination of the others)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from balancectl.errors import BalancectlError
from balancectl.experiments.grid import value_label
from balancectl.experiments.sweep_table import SweepRow, SweepRows
from balancectl.experiments.table import METRIC_ORDER
from balancectl.experiments.variants import key_label

# Metrics plotted when none are asked for.
DEFAULT_PLOTS = ("survived", "joint_error_norm_max", "com_error_rms")
DERIVED_METRICS = ("survived",)  # computed from /status, not stored in /metrics


def _numeric(text: str) -> float | None:
    try:
        x = float(value_label(text))
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _as_float(v: Any) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


PLOTTABLE = (*DERIVED_METRICS, *(m for m in METRIC_ORDER if m != "status"))


def check_metrics(metrics: Iterable[str], table: SweepRows | None = None) -> list[str]:
    """The metrics asked for, checked against those a run writes (and those of ``table``);
    raises BalancectlError listing the valid ones."""
    valid = list(dict.fromkeys([*PLOTTABLE, *(table.metric_names if table else [])]))
    names = list(dict.fromkeys(metrics))
    bad = [m for m in names if m not in valid]
    if bad:
        raise BalancectlError(f"unknown metric(s) {bad}; available metrics: {valid}")
    return names


def sweep_figures(
    table: SweepRows,
    metrics: Iterable[str] = DEFAULT_PLOTS,
    x: str | None = None,
    y: str | None = None,
) -> dict[str, Any]:
    """One figure per metric (stem ``sweep_<metric>``) over the grid: a heatmap of ``x`` by ``y``
    when two keys vary (default: the first two that do), a line plot over ``x`` otherwise (one
    line per combination of the other keys). Points without a log are marked, not hidden."""
    varying = [k for k in table.keys if len({r.values.get(k) for r in table.rows}) > 1]
    for name, key in (("x", x), ("y", y)):
        if key is not None and key not in table.keys:
            raise BalancectlError(f"--{name} {key!r}: not a grid key; grid keys: {table.keys}")
    if not varying:
        return {}
    x = x or varying[0]
    if y is None and len(varying) == 2:
        y = next(k for k in varying if k != x)
    figs = {}
    for metric in check_metrics(metrics, table):
        if y is not None and y != x:
            figs[f"sweep_{metric}"] = _heatmap(table, metric, x, y)
        else:
            figs[f"sweep_{metric}"] = _lines(table, metric, x)
    return figs


def _axis_values(table: SweepRows, key: str) -> list[str]:
    return list(dict.fromkeys(r.values[key] for r in table.rows))


def _short_key(key: str) -> str:
    return key if len(key) <= 28 else "…" + key[-27:]


def _title(table: SweepRows, metric: str) -> str:
    statuses: dict[str, int] = {}
    for r in table.rows:
        statuses[r.status] = statuses.get(r.status, 0) + 1
    counts = ", ".join(f"{n} {s}" for s, n in statuses.items())
    return f"{metric} over the sweep of {Path(table.scenario).name}\n{len(table.rows)} points: {counts}"


def _heatmap(table: SweepRows, metric: str, x: str, y: str) -> Any:
    import numpy as np

    from balancectl.analysis import plots

    xs, ys = _axis_values(table, x), _axis_values(table, y)
    Z = np.full((len(ys), len(xs)), np.nan)
    notes: dict[tuple[int, int], str] = {}
    others = [k for k in table.keys if k not in (x, y)]
    for r in table.rows:
        i, j = ys.index(r.values[y]), xs.index(r.values[x])
        v = _as_float(r.value(metric))
        if r.log is None:
            notes[(i, j)] = r.status
        elif math.isfinite(v):
            worst = min if metric == "survived" else max  # over the keys not on the axes
            Z[i, j] = v if math.isnan(Z[i, j]) else worst(Z[i, j], v)
    fig = plots.new_figure(max(6.0, 1.0 + 0.7 * len(xs)), max(4.5, 1.5 + 0.45 * len(ys)))
    ax = fig.subplots()
    boolean = metric in DERIVED_METRICS or all(
        isinstance(r.value(metric), bool) for r in table.rows if r.log is not None
    )
    import matplotlib

    name = "viridis" if not boolean else "RdYlGn" if metric == "survived" else "RdYlGn_r"
    cmap = matplotlib.colormaps[name].with_extremes(bad="0.85")  # grey: no value
    vmin, vmax = (0.0, 1.0) if boolean else (None, None)
    image = ax.imshow(
        np.ma.masked_invalid(Z), origin="lower", aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax
    )
    ax.set_xticks(range(len(xs)), [value_label(v) for v in xs], rotation=45 if len(xs) > 8 else 0)
    ax.set_yticks(range(len(ys)), [value_label(v) for v in ys])
    ax.set_xlabel(_short_key(x))
    ax.set_ylabel(_short_key(y))
    bar = fig.colorbar(image, ax=ax)
    bar.set_label(metric + (" (1 = yes)" if boolean else ""))
    if len(xs) * len(ys) <= 400:
        for i in range(len(ys)):
            for j in range(len(xs)):
                if (i, j) in notes and math.isnan(Z[i, j]):
                    text = notes[(i, j)]
                elif math.isnan(Z[i, j]):
                    text = "nan"
                elif boolean:
                    text = (
                        ("yes" if Z[i, j] else "no")
                        if metric != "survived"
                        else ("ok" if Z[i, j] else "lost")
                    )
                else:
                    text = f"{Z[i, j]:.3g}"
                shade = float(np.asarray(image.norm(Z[i, j]))) if math.isfinite(Z[i, j]) else 1.0
                dark = not boolean and shade < 0.45
                color = "white" if dark else "black"  # readable on viridis' dark end
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)
    if others:
        ax.set_title(f"worst over {', '.join(others)}", fontsize=9)
    fig.suptitle(_title(table, metric))
    return fig


def _lines(table: SweepRows, metric: str, x: str) -> Any:
    from balancectl.analysis import plots

    xs = _axis_values(table, x)
    numeric = all(_numeric(v) is not None for v in xs)
    pos = {v: (_numeric(v) if numeric else float(i)) for i, v in enumerate(xs)}
    others = [k for k in table.keys if k != x and len({r.values[k] for r in table.rows}) > 1]
    groups: dict[tuple[str, ...], list[SweepRow]] = {}
    for r in table.rows:
        groups.setdefault(tuple(r.values[k] for k in others), []).append(r)
    fig = plots.new_figure(8.0, 5.0)
    ax = fig.subplots()
    for n, (combo, rows) in enumerate(list(groups.items())[:20]):
        rows = sorted(rows, key=lambda r: pos[r.values[x]])  # type: ignore[arg-type,return-value]
        px = [float(pos[r.values[x]] or 0.0) for r in rows]
        py = [_as_float(r.value(metric)) for r in rows]
        label = key_label(others, [value_label(v) for v in combo]) if others else metric
        color = f"C{n % 10}"
        ax.plot(px, py, "-o", color=color, lw=1.3, ms=4, label=label)
        bad = [(a, b) for a, b, r in zip(px, py, rows, strict=True) if r.status != "completed"]
        if bad and metric != "survived":
            ax.plot(*zip(*bad, strict=True), "x", color=plots.FALL_COLOR, ms=8, mew=2)
    if not numeric:
        ax.set_xticks(range(len(xs)), [value_label(v) for v in xs], rotation=30)
    missing = [r for r in table.rows if r.log is None]
    if missing:
        plots.note(ax, f"{len(missing)} point(s) without a log (invalid or failed): not drawn")
    ax.set_xlabel(_short_key(x))
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    if others or any(r.status != "completed" for r in table.rows):
        from matplotlib.lines import Line2D

        handles, _ = ax.get_legend_handles_labels()
        if any(r.status != "completed" for r in table.rows) and metric != "survived":
            handles.append(
                Line2D([], [], ls="", marker="x", color=plots.FALL_COLOR, label="not completed")
            )
        ax.legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(_title(table, metric))
    return fig
