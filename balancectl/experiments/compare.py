"""``balancectl compare``: run variants of a scenario in parallel, or take finished logs, and put
them side by side: one table of their ``/metrics`` and overlay figures.

    from balancectl.experiments.compare import compare_logs, compare_scenario
    result = compare_scenario("scenarios/nava_one_foot.yaml", ["controller.variant=classical,corrected"],
                              out_dir="results/cmp")
    result.runs.rows()           # [(metric, [value per run]), ...]  read from each log's /metrics
    compare_logs(["a/run.h5", "b/run.h5"], out_dir="results/cmp2")

Variants: each ``--vary KEY=v1,v2,...`` gives one value list (commas inside ``[...]`` or ``{...}``
do not split: ``pushes.0.force=[20,0,0],[40,0,0]``); several ``--vary`` make their Cartesian
product. A variant is the scenario file with ``--set`` overrides, then its own ``KEY=value``
assignments; every variant is validated before any is run (:mod:`.variants`). The runs go to the
batch engine (:mod:`.engine`: ``workers`` local processes, default ``os.cpu_count()``, or the one
passed in); a task gets only the scenario path, the override strings and the log path.
Each log is ``<out_dir>/<variant>/run.h5``; the table goes to ``compare.csv`` and
``compare.json`` and the overlays to ``compare_*.png`` beside them.

Every number of the table is read from the logs' ``/metrics``, never taken from a worker's
return value or recomputed. In JSON a NaN is written as ``null``; in CSV as ``nan``, every float
with ``repr`` (it reads back exactly).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
from collections.abc import Callable, Collection, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from balancectl.errors import BalancectlError
from balancectl.experiments.engine import BatchEngine, LocalEngine, make_engine
from balancectl.experiments.ensemble import EnsembleStats, ensemble_stats, write_ensembles
from balancectl.experiments.plan import plan_runs, run_plan
from balancectl.experiments.table import Column, ResultTable, ordered_metrics
from balancectl.experiments.variants import (
    Variant,
    VariantOutcome,
    key_label,
    plan_variants,
)

# Keys of the resolved scenario that never name a difference worth a label.
_LABEL_IGNORED = ("description", "log")
_MAX_LABEL_KEYS = 3
_MAX_LABEL_CHARS = 48  # a longer label (say, a whole push table) gives way to the folder name

ProgressFn = Callable[[VariantOutcome, int, int], None]


def n_processes(workers: int | None, n_variants: int) -> int:
    """``workers`` (default ``os.cpu_count()``), at most one per variant."""
    return max(1, min(workers or os.cpu_count() or 1, n_variants))


def run_variants(
    scenario: str | os.PathLike[str],
    variants: Sequence[Variant],
    workers: int | None = None,
    force: bool = False,
    progress: ProgressFn | None = None,
    engine: BatchEngine | None = None,
    scheduler: str | None = None,
    reuse: bool = False,
) -> list[VariantOutcome]:
    """Run every variant on ``engine`` (default: ``workers`` local processes, at most one per
    variant, ``workers=1`` in this process; with ``scheduler``, Dask: :func:`.engine.make_engine`),
    longest first (:mod:`.plan`); ``reuse``: a variant whose log at its path is the same run
    (:mod:`.cache`) is taken from it, not run. The outcomes come back in the order of
    ``variants``."""
    runs = plan_runs([(scenario, v) for v in variants])
    if engine is not None:
        return run_plan(runs, engine, force, progress, reuse)
    n = n_processes(workers, len(variants))
    own = make_engine(n, scheduler) if scheduler else LocalEngine(n, in_process=n == 1)
    with own:
        return run_plan(runs, own, force, progress, reuse)


# ---------------------------------------------------------------------------------- table
@dataclass
class RunEntry:
    """One column of the table: a finished log and what its /metrics say."""

    label: str
    path: Path
    status: str
    reason: str
    metrics: dict[str, Any]
    overrides: tuple[str, ...] = ()


@dataclass
class CompareRuns:
    """The finished logs side by side; :meth:`table` is their ResultTable (a row per metric)."""

    entries: list[RunEntry]
    metric_names: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.metric_names:
            self.metric_names = ordered_metrics({k for r in self.entries for k in r.metrics})

    def value(self, run: int, metric: str) -> Any:
        """The value as read from the log (None when that log lacks the metric)."""
        return self.entries[run].metrics.get(metric)

    def rows(self) -> list[tuple[str, list[Any]]]:
        n = len(self.entries)
        return [(m, [self.value(i, m) for i in range(n)]) for m in self.metric_names]

    def table(self) -> ResultTable:
        """``compare.csv`` (a row per metric, a column per run), ``compare.json``, rich."""
        columns = [
            Column("label", lambda r: r.label, csv=False, rich=False),
            Column("log", lambda r: str(r.path), rich=False),
            *(Column(m, _metric_of(m)) for m in self.metric_names),
        ]
        return ResultTable(
            f"compare: {len(self.entries)} run(s), /metrics of each log",
            self.entries,
            columns,
            _run_json,
            meta={"metrics": list(self.metric_names)},
            records_key="runs",
            transposed=True,
            header_column="label",
            stem="compare",
        )


def _metric_of(metric: str) -> Callable[[RunEntry], Any]:
    return lambda r: r.metrics.get(metric)


def _run_json(r: RunEntry) -> dict[str, Any]:
    return {
        "label": r.label,
        "path": str(r.path),
        "status": r.status,
        "reason": r.reason,
        "overrides": list(r.overrides),
        "metrics": r.metrics,
    }


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings and lists of mappings -> dotted keys (``pushes.0.force``)."""
    if isinstance(data, dict):
        items: Iterable[tuple[Any, Any]] = data.items()
    elif isinstance(data, list) and any(isinstance(v, dict) for v in data):
        items = enumerate(data)
    else:
        return {prefix[:-1]: data}
    out: dict[str, Any] = {}
    for k, v in items:
        out.update(_flatten(v, f"{prefix}{k}."))
    return out


def auto_labels(logs: Sequence[Any]) -> list[str]:
    """Labels telling the logs apart: the scenario keys whose values differ (up to three), else
    the logs' folder names; made unique."""
    flats = []
    for log in logs:
        try:
            data = yaml.safe_load(log.resolved_yaml)
        except (BalancectlError, yaml.YAMLError):
            data = {}
        flats.append(_flatten(data if isinstance(data, dict) else {}))
    keys = sorted({k for f in flats for k in f})
    differ = [
        k
        for k in keys
        if k.split(".", 1)[0] not in _LABEL_IGNORED
        and len({json.dumps(f.get(k), sort_keys=True, default=str) for f in flats}) > 1
    ]
    labels: list[str] = []
    if len(logs) > 1 and 0 < len(differ) <= _MAX_LABEL_KEYS:
        labels = [key_label(differ, [_short(f.get(k)) for k in differ]) for f in flats]
    if not labels or max(map(len, labels)) > _MAX_LABEL_CHARS:
        labels = [log.path.parent.name or log.path.stem for log in logs]
    return unique_labels(labels)


def _short(v: Any) -> str:
    return json.dumps(v, separators=(",", ":")) if isinstance(v, (list, dict)) else str(v)


def unique_labels(labels: Sequence[str]) -> list[str]:
    out: list[str] = []
    for label in labels:
        name, k = label, 2
        while name in out:
            name, k = f"{label} ({k})", k + 1
        out.append(name)
    return out


def read_table(
    paths: Sequence[str | os.PathLike[str]],
    labels: Sequence[str] | None = None,
    overrides: Sequence[tuple[str, ...]] | None = None,
) -> CompareRuns:
    """The table of finished logs: every number from each log's ``/metrics``."""
    from balancectl.log.reader import RunLog

    logs = [RunLog(p) for p in paths]
    try:
        names = unique_labels(list(labels)) if labels is not None else auto_labels(logs)
        runs = [
            RunEntry(
                names[i],
                log.path,
                log.status,
                log.reason,
                log.metrics,
                tuple(overrides[i]) if overrides else (),
            )
            for i, log in enumerate(logs)
        ]
    finally:
        for log in logs:
            log.close()
    return CompareRuns(runs)


# -------------------------------------------------------------------------------- figures
# Curves of one panel whose typical sizes (RMS) differ by more than this ratio get a log y axis
# (classical's |H~| RMS 0.0011 beside corrected's 0.28 is a flat line on a linear axis).
LOG_Y_RATIO = 100.0
_MEMBER = re.compile(r"^(.*) #\d+$")  # "variant=classical #2": member 2 of an ensemble


def variant_groups(labels: Sequence[str]) -> list[tuple[str, list[int]]]:
    """The runs grouped by variant: ensemble members (``"<variant> #<seed>"``) together, every
    other run alone; in order of first appearance."""
    groups: dict[str, list[int]] = {}
    for i, label in enumerate(labels):
        m = _MEMBER.match(label)
        groups.setdefault(m.group(1) if m else label, []).append(i)
    return list(groups.items())


def needs_log_y(curves: Sequence[Any]) -> bool:
    """True when the curves' RMS values differ by more than :data:`LOG_Y_RATIO`."""
    import numpy as np

    rms = []
    for c in curves:
        x = np.asarray(c, dtype=float)
        x = x[np.isfinite(x)]
        if len(x):
            rms.append(float(np.sqrt(np.mean(x**2))))
    positive = [r for r in rms if r > 0]
    return len(positive) >= 2 and max(positive) > LOG_Y_RATIO * min(positive)


def _band(ax: Any, runs: Sequence[Any], series: Sequence[Any], color: str, label: str) -> bool:
    """One variant on ``ax``: a single run as a line; an ensemble as its median (line) and
    min-max band (shaded) over the rows every member has. False when it has nothing to draw."""
    import numpy as np

    pairs = [(r, s) for r, s in zip(runs, series, strict=True) if s is not None]
    if not pairs:
        return False
    if len(pairs) == 1:
        r, s = pairs[0]
        ax.plot(r.t, s, color=color, lw=1.2, label=label)
        return True
    n = min(len(s) for _, s in pairs)
    t = pairs[0][0].t[:n]
    stack = np.vstack([np.asarray(s[:n], dtype=float) for _, s in pairs])
    ax.fill_between(
        t, np.nanmin(stack, axis=0), np.nanmax(stack, axis=0), color=color, alpha=0.22, lw=0
    )
    ax.plot(t, np.nanmedian(stack, axis=0), color=color, lw=1.4, label=label)
    return True


def overlay_figures(
    paths: Sequence[str | os.PathLike[str]], labels: Sequence[str], log_y: bool | None = None
) -> dict:
    """Figures with every run on the same axes (stem -> Figure): ``compare_errors`` (joint error
    norm, CoM error norm, momentum error norms), ``compare_com`` (CoM per axis, desired dashed),
    and the overlays the controllers declare (``compare_ramv``: Delta-omega per axis) when a run
    has their signals.

    One colour per variant; an ensemble's members (``--ensemble N``) are drawn as their median
    and min-max band. ``log_y``: the error panels on a log axis (None: where the curves' RMS
    differ by more than :data:`LOG_Y_RATIO`)."""
    import numpy as np

    from balancectl.analysis import plots
    from balancectl.log.reader import RunLog

    logs = [RunLog(p) for p in paths]
    try:
        runs = [plots.RunData(log, label) for log, label in zip(logs, labels, strict=True)]
        groups = variant_groups(labels)
        colors = [""] * len(runs)
        for g, (_, members) in enumerate(groups):
            for i in members:
                colors[i] = f"C{g % 10}"
        figs = {}

        fig = plots.new_figure(13.0, 8.0)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        titles = ["|q_j − q_j^d|", "|x_G − x_G^d|", "|H_L − H_L^d|", "|H_ω − H_ω^d|"]
        units = ["rad", "mm", "kg m/s", "kg m²/s"]
        per_run: list[list[Any]] = []
        for run in runs:
            series: list[Any] = [plots.joint_error_norm(run), None, None, None]
            x, x_d = run.get("com/position"), run.get("com/position_desired")
            if x is not None and x_d is not None:
                series[1] = 1e3 * np.linalg.norm(x - x_d, axis=1)
            got = plots.momentum_error(run)
            if got is not None and got[1]:
                series[2] = np.linalg.norm(got[0][:, :3], axis=1)
                series[3] = np.linalg.norm(got[0][:, 3:], axis=1)
            per_run.append(series)
        drawn: set[str] = set()
        for k, ax in enumerate(axes):
            curves = [s[k] for s in per_run if s[k] is not None]
            for name, members in groups:
                if _band(
                    ax,
                    [runs[i] for i in members],
                    [per_run[i][k] for i in members],
                    colors[members[0]],
                    name,
                ):
                    drawn.add(name)
            for run, color in zip(runs, colors, strict=True):
                _overlay_events(ax, run, color)
            ax.set_title(titles[k])
            ax.grid(True, alpha=0.3)
            if k >= 2:
                ax.set_xlabel("time [s]")
            if not curves:
                plots.note(ax, "not in these logs (no desired value logged)")
                ax.set_ylabel(f"{titles[k]} [{units[k]}]")
                continue
            log_axis = needs_log_y(curves) if log_y is None else log_y
            if log_axis and any(np.nanmax(c) > 0 for c in curves):
                ax.set_yscale("log")
            ax.set_ylabel(f"{titles[k]} [{units[k]}]" + (" (log)" if log_axis else ""))
        _overlay_legend(axes[1], runs, groups, colors, drawn=drawn)
        fig.suptitle(_overlay_title(runs, "Errors"))
        figs["compare_errors"] = fig

        fig = plots.new_figure(12.0, 8.0)
        axes = fig.subplots(3, 1, sharex=True)
        has_desired = False
        drawn = set()  # the names of the variants drawn in this figure
        for i, ax in enumerate(axes):
            for name, members in groups:
                color = colors[members[0]]
                xs = [runs[j].get("com/position") for j in members]
                xds = [runs[j].get("com/position_desired") for j in members]
                mr = [runs[j] for j in members]
                if _band(ax, mr, [None if x is None else x[:, i] for x in xs], color, name):
                    drawn.add(name)
                first = next(((r, x) for r, x in zip(mr, xds, strict=True) if x is not None), None)
                if first is not None:  # the members share the reference: one dashed line
                    has_desired = True
                    ax.plot(first[0].t, first[1][:, i], color=color, lw=0.9, ls="--")
            for run, color in zip(runs, colors, strict=True):
                _overlay_events(ax, run, color)
        for i, ax in enumerate(axes):
            ax.set_ylabel(f"CoM {plots.AXIS_NAMES[i]} [m]")
            ax.grid(True, alpha=0.3)
            ax.ticklabel_format(axis="y", useOffset=False)
            plots.min_span(ax, plots.COM_MIN_SPAN)
        axes[-1].set_xlabel("time [s]")
        _overlay_legend(axes[0], runs, groups, colors, desired=has_desired, drawn=drawn)
        what = "Centre of mass (desired dashed)" if has_desired else "Centre of mass"
        fig.suptitle(_overlay_title(runs, what))
        figs["compare_com"] = fig

        for overlay in _declared_overlays(runs):
            overlay_fig = _overlay_figure(runs, groups, colors, overlay)
            if overlay_fig is not None:
                figs[overlay.name] = overlay_fig
        return figs
    finally:
        for log in logs:
            log.close()


def _declared_overlays(runs: Sequence[Any]) -> list[Any]:
    """The compare overlays (balancectl/signals.py Overlay) the runs' own controllers declare
    for a signal they logged, each once, in the order of the runs."""
    found: list[Any] = []
    for run in runs:
        found += [o for o in run.controller_overlays() if o not in found]
    names = [o.name for o in found]
    if len(set(names)) != len(names):
        raise BalancectlError(f"two controllers declare different overlays of one name: {names}")
    return found


def _overlay_signal(run: Any, overlay: Any, name: str | None) -> Any | None:
    """``run``'s signal ``name`` for ``overlay``: None unless its own controller declares it."""
    if name is None or overlay not in run.controller_overlays():
        return None
    return run.signal(name)


def _overlay_figure(
    runs: Sequence[Any],
    groups: Sequence[tuple[str, list[int]]],
    colors: Sequence[str],
    overlay: Any,
) -> Any | None:
    """A controller's declared overlay: its signal per element, one colour per variant (an
    ensemble as its median and min-max band), its reference dashed; None when no run has it."""
    from balancectl.analysis import plots

    if not any(_overlay_signal(r, overlay, overlay.signal) for r in runs):
        return None
    fig = plots.new_figure(12.0, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    drawn: set[str] = set()
    for i, ax in enumerate(axes):
        for name, members in groups:
            color = colors[members[0]]
            mr = [runs[j] for j in members]
            ds = [_overlay_signal(r, overlay, overlay.signal) for r in mr]
            series = [d[0][:, i] if d is not None and i < d[0].shape[1] else None for d in ds]
            if _band(ax, mr, series, color, name):
                drawn.add(name)
            refs = [_overlay_signal(r, overlay, overlay.reference) for r in mr]
            k = next((j for j, r in enumerate(refs) if r is not None), None)
            ref = refs[k] if k is not None else None
            if k is not None and ref is not None and i < ref[0].shape[1]:
                ax.plot(mr[k].t, ref[0][:, i], color=color, lw=0.9, ls="--")
        for run, color in zip(runs, colors, strict=True):
            _overlay_events(ax, run, color)
        ax.set_ylabel(f"{overlay.symbol} {plots.AXIS_NAMES[i]} [{overlay.units}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    has_ref = any(_overlay_signal(r, overlay, overlay.reference) for r in runs)
    _overlay_legend(
        axes[0],
        runs,
        groups,
        colors,
        desired=has_ref,
        desired_label=overlay.reference_label,
        drawn=drawn,
    )
    fig.suptitle(_overlay_title(runs, overlay.title))
    return fig


def _overlay_events(ax: Any, run: Any, color: str) -> None:
    """Shade the run's pushes (lightly: several runs stack) and mark its fall in its colour."""
    from balancectl.analysis.plots import PUSH_COLOR

    for t0, t1, _, _ in run.push_windows:
        ax.axvspan(t0, t1, color=PUSH_COLOR, alpha=0.08, lw=0, zorder=0)
    if run.ended_badly:
        ax.axvline(run.end_time, color=color, ls=":", lw=1.5)


def _overlay_legend(
    ax: Any,
    runs: Sequence[Any],
    groups: Sequence[tuple[str, list[int]]],
    colors: Sequence[str],
    desired: bool = False,
    desired_label: str = "desired",
    drawn: set[str] | None = None,
) -> None:
    """One entry per variant drawn (``drawn``: their names; None: all; an ensemble: its median
    and its band), then what the line styles, shading and dotted lines mean, each only when
    drawn."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from balancectl.analysis.plots import PUSH_COLOR

    handles: list[Any] = []
    for name, members in groups:
        if drawn is not None and name not in drawn:
            continue
        color = colors[members[0]]
        if len(members) > 1:
            handles.append(Line2D([], [], color=color, lw=1.4, label=f"{name}: median"))
            handles.append(
                Patch(color=color, alpha=0.22, label=f"{name}: min–max of {len(members)} runs")
            )
        else:
            handles.append(Line2D([], [], color=color, lw=1.2, label=name))
    if desired:
        handles.append(Line2D([], [], color="0.3", ls="--", lw=0.9, label=desired_label))
    if any(r.push_windows for r in runs):
        handles.append(Patch(color=PUSH_COLOR, alpha=0.25, label="push"))
    for i, r in enumerate(runs):
        if r.ended_badly:
            label = f"{r.label}: {r.status} at {r.end_time:.2f} s (dotted)"
            handles.append(Line2D([], [], color=colors[i], ls=":", label=label))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)


def _overlay_title(runs: Sequence[Any], what: str) -> str:
    names = sorted({r.name for r in runs})
    statuses = ", ".join(f"{r.label}: {r.status}" for r in runs)
    if len(statuses) > 110:
        counts: dict[str, int] = {}
        for r in runs:
            counts[r.status] = counts.get(r.status, 0) + 1
        statuses = f"{len(runs)} runs: " + ", ".join(f"{n} {s}" for s, n in counts.items())
    return f"{what}: {', '.join(names)}\n{statuses}"


# --------------------------------------------------------------------------------- drivers
@dataclass
class CompareResult:
    runs: CompareRuns  # the logs compared; runs.table() their ResultTable
    out_dir: Path
    written: list[Path]  # table files, then figures
    outcomes: list[VariantOutcome] = field(default_factory=list)  # scenario mode only
    ensembles: list[EnsembleStats] = field(default_factory=list)  # --ensemble N > 1 only

    @property
    def failed(self) -> list[VariantOutcome]:
        return [o for o in self.outcomes if o.error is not None]

    @property
    def cached(self) -> list[VariantOutcome]:
        """The variants taken from the run cache (``reuse=True``), not run."""
        return [o for o in self.outcomes if o.cached]


def compare_logs(
    paths: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str] | None = None,
    formats: str | Iterable[str] = ("png",),
    labels: Sequence[str] | None = None,
    overrides: Sequence[tuple[str, ...]] | None = None,
    figures: bool | Collection[str] = True,
    log_y: bool | None = None,
) -> CompareResult:
    """Table (CSV, JSON) and overlay figures of finished logs (``log_y``: see
    :func:`overlay_figures`). ``figures``: all of them (True), none (False), or only those of
    these stems (e.g. ``{"compare_errors"}``: the others are not drawn)."""
    from balancectl.analysis.plots import parse_formats, save_figures

    if not paths:
        raise BalancectlError("compare needs at least one log")
    fmts = parse_formats(formats)
    runs = read_table(paths, labels, overrides)
    if out_dir is None:
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S")
        from balancectl.paths import results_dir

        out_dir = results_dir() / "compare" / stamp
    out = Path(out_dir)
    written = runs.table().write(out)
    if figures:
        figs = overlay_figures(
            [r.path for r in runs.entries], [r.label for r in runs.entries], log_y=log_y
        )
        if figures is not True:
            figs = {stem: fig for stem, fig in figs.items() if stem in figures}
        written += save_figures(figs, out, fmts)
    return CompareResult(runs, out, written)


def compare_scenario(
    scenario: str | os.PathLike[str],
    varies: Sequence[str],
    sets: Sequence[str] = (),
    out_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    force: bool = False,
    formats: str | Iterable[str] = ("png",),
    progress: ProgressFn | None = None,
    figures: bool | Collection[str] = True,
    on_plan: Callable[[list[Variant], int], None] | None = None,
    ensemble: int = 1,
    engine: BatchEngine | None = None,
    scheduler: str | None = None,
    log_y: bool | None = None,
    reuse: bool = False,
) -> CompareResult:
    """Run the variants of ``scenario`` in parallel, then :func:`compare_logs` on their logs.
    ``on_plan(variants, processes)`` is called once they are validated, before they run.
    ``ensemble`` N > 1: N seeded members per variant (:func:`plan_variants`), summarised as
    median and range (``result.ensembles``, ``compare_ensemble.json``/``.csv``). ``engine``: the
    batch engine to run them on (default: ``workers`` local processes, or Dask with ``scheduler``,
    made and closed here). ``reuse``: a variant whose log already at its path is the same run
    (the same resolved scenario, code and engine versions: :mod:`.cache`) is not run again
    (``result.cached``); a log there that is not (another run, interrupted, damaged) is run
    again and overwritten, without ``force``."""
    from balancectl.analysis.plots import parse_formats

    formats = parse_formats(formats)  # a bad format fails before the runs
    variants, out = plan_variants(scenario, varies, sets, out_dir, ensemble)
    if not force and not reuse:
        existing = [str(v.log_path) for v in variants if v.log_path.exists()]
        if existing:
            raise BalancectlError(
                f"{existing[0]} exists ({len(existing)} log(s) in all); pass --force to"
                " overwrite, --reuse to keep the logs of the same runs, or --out another folder"
            )
    if on_plan is not None:
        slots = engine.slots() if engine is not None else n_processes(workers, len(variants))
        on_plan(variants, slots)
    outcomes = run_variants(scenario, variants, workers, force, progress, engine, scheduler, reuse)
    finished = [o for o in outcomes if o.error is None and o.variant.log_path.is_file()]
    if not finished:
        errors = "; ".join(f"{o.variant.label}: {o.error}" for o in outcomes)
        kept = sum(o.variant.log_path.is_file() for o in outcomes)
        what = f"{kept} left a log with its status" if kept else "none left a log"
        raise BalancectlError(f"every variant failed ({what}): {errors}")
    result = compare_logs(
        [o.variant.log_path for o in finished],
        out,
        formats,
        labels=[o.variant.label for o in finished],
        overrides=[o.variant.overrides for o in finished],
        figures=figures,
        log_y=log_y,
    )
    result.outcomes = outcomes
    if ensemble > 1:
        result.ensembles = ensemble_stats(result.runs, outcomes)
        result.written[2:2] = write_ensembles(result.ensembles, out)
    return result
