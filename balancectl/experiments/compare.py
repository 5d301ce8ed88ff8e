"""``balancectl compare``: run variants of a scenario in parallel, or take finished logs, and put
them side by side: one table of their ``/metrics`` and overlay figures.

    from balancectl.experiments.compare import compare_logs, compare_scenario
    result = compare_scenario("scenarios/nava_one_foot.yaml", ["controller.variant=classical,corrected"],
                              out_dir="results/cmp")
    result.table.rows()          # [(metric, [value per run]), ...]  read from each log's /metrics
    compare_logs(["a/run.h5", "b/run.h5"], out_dir="results/cmp2")

Variants: each ``--vary KEY=v1,v2,...`` gives one value list (commas inside ``[...]`` or ``{...}``
do not split: ``pushes.0.force=[20,0,0],[40,0,0]``); several ``--vary`` make their Cartesian
product. A variant is the scenario file with ``--set`` overrides, then its own ``KEY=value``
assignments; every variant is validated before any is run. The runs go to a process pool
(``spawn`` context, ``workers`` processes, default ``os.cpu_count()``); a worker gets only the
scenario path, the override strings and the log path, and calls :func:`balancectl.runner.run`.
Each log is ``<out_dir>/<variant>/run.h5``; the table goes to ``compare.csv`` and
``compare.json`` and the overlays to ``compare_*.png`` beside them.

Every number of the table is read from the logs' ``/metrics``, never taken from a worker's
return value or recomputed. In JSON a NaN is written as ``null``; in CSV as ``nan``, every float
with ``repr`` (it reads back exactly).
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import math
import os
import re
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from itertools import product
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import yaml

from balancectl.errors import BalancectlError, ScenarioError

# The order of the table's first rows; any other metric follows, sorted.
METRIC_ORDER = (
    "status",
    "t_end",
    "fell",
    "fall_time",
    "joint_error_norm_end",
    "joint_error_norm_max",
    "com_error_rms",
    "com_error_max",
    "momentum_error_rms",
    "momentum_linear_error_rms",
    "momentum_angular_error_rms",
    "cop_margin_min",
    "recovery_time",
    "real_time_factor",
    "wall_time",
)
# Keys of the resolved scenario that never name a difference worth a label.
_LABEL_IGNORED = ("description", "log")
_MAX_LABEL_KEYS = 3
_MAX_LABEL_CHARS = 48  # a longer label (say, a whole push table) gives way to the folder name

ProgressFn = Callable[["VariantOutcome", int, int], None]


# ------------------------------------------------------------------------------- variants
@dataclass(frozen=True)
class Variant:
    """One run of a compare: the assignments that make it, and where its log goes."""

    assignments: tuple[tuple[str, str], ...]  # (KEY, value text) of its --vary values
    overrides: tuple[str, ...]  # --set then the assignments, as KEY=VALUE strings
    log_path: Path
    member: int | None = None  # the seed of an ensemble member (--ensemble N), else None

    @property
    def group(self) -> str:
        """The label of the variant, the same for every member of its ensemble."""
        return key_label([k for k, _ in self.assignments], [v for _, v in self.assignments])

    @property
    def label(self) -> str:
        return self.group if self.member is None else f"{self.group} #{self.member}"


@dataclass
class VariantOutcome:
    """What a worker reports: where the log is, or why there is none. Not the table's source."""

    variant: Variant
    status: str | None = None  # the run's status; None when the worker failed before a log
    error: str | None = None
    wall_time: float = math.nan  # [s]


def key_label(keys: Sequence[str], values: Sequence[Any]) -> str:
    """``"variant=classical, kp_ang=2"``: each key by its last dotted part when those are
    distinct, else in full."""
    short = [k.rsplit(".", 1)[-1] for k in keys]
    names = short if len(set(short)) == len(short) else list(keys)
    return ", ".join(f"{k}={v}" for k, v in zip(names, values, strict=True))


def split_values(text: str) -> list[str]:
    """``"a,b"`` -> ["a", "b"]; commas inside brackets, braces or quotes do not split."""
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur).strip())
    return parts


def parse_vary(text: str) -> tuple[str, list[str]]:
    """``KEY=v1,v2,...`` -> (KEY, [v1, v2, ...]); raises ScenarioError on bad syntax."""
    key, equals, values = text.partition("=")
    key = key.strip()
    if not equals or not key:
        raise ScenarioError(
            f"--vary {text!r}: expected KEY=v1,v2,... (e.g. controller.variant=classical,corrected)"
        )
    items = split_values(values)
    if not all(items):
        raise ScenarioError(f"--vary {text!r}: empty value in the list (values: {items})")
    if len(set(items)) != len(items):
        raise ScenarioError(f"--vary {text!r}: a value is repeated")
    return key, items


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-") or "variant"


def plan_variants(
    scenario: str | os.PathLike[str],
    varies: Sequence[str],
    sets: Sequence[str] = (),
    out_dir: str | os.PathLike[str] | None = None,
    ensemble: int = 1,
) -> tuple[list[Variant], Path]:
    """The variants of ``scenario`` (validated, every one) and the output folder.

    ``ensemble`` N > 1: each variant is run N times, member i with ``seed=i`` (so with its own
    seeded perturbation of the initial state, ``initial_state.perturbation``, which must then be
    > 0); the logs go to ``<variant>/seed-<i>/run.h5``.

    Raises ScenarioError for a bad ``--vary`` or ensemble and InvalidScenarioError (with the file,
    line and key) for a variant the schema rejects."""
    from balancectl.scenario import load_scenario

    if ensemble < 1:
        raise ScenarioError(f"--ensemble: expected a whole number >= 1, got {ensemble}")
    if not varies and ensemble == 1:
        raise ScenarioError("compare SCENARIO needs at least one --vary KEY=v1,v2,...")
    parsed = [parse_vary(v) for v in varies] if varies else []
    keys = [k for k, _ in parsed]
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"--vary: a key is given twice ({keys})")
    base = load_scenario(Path(scenario), list(sets))
    if out_dir is None:
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S")
        from balancectl.paths import results_dir

        out_dir = results_dir() / base.scenario.name / f"compare-{stamp}"
    out = Path(out_dir)
    variants: list[Variant] = []
    used: set[str] = set()
    for combo in product(*[[(k, v) for v in values] for k, values in parsed]):
        overrides = (*sets, *(f"{k}={v}" for k, v in combo))
        loaded = load_scenario(Path(scenario), list(overrides))  # validate before anything runs
        name = _slug("_".join(f"{k.rsplit('.', 1)[-1]}-{v}" for k, v in combo)) if combo else "base"
        while name in used:
            name += "-"
        used.add(name)
        if ensemble == 1:
            variants.append(Variant(tuple(combo), tuple(overrides), out / name / "run.h5"))
            continue
        if not loaded.scenario.initial_state.perturbation > 0:
            raise ScenarioError(
                f"--ensemble {ensemble}: {scenario}: initial_state.perturbation is 0, so the "
                f"{ensemble} runs would be identical; set it (e.g. --set "
                "initial_state.perturbation=1e-4, in rad)"
            )
        for i in range(ensemble):
            variants.append(
                Variant(
                    tuple(combo),
                    (*overrides, f"seed={i}"),
                    out / name / f"seed-{i}" / "run.h5",
                    member=i,
                )
            )
    return variants, out


# One BLAS/OpenMP thread per worker: the pool already has a process per core, and the matrices
# are small (n + 6 = 29 for iCub); more threads only fight over the cores. A value the user set
# is kept.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_init() -> None:
    """Runs in each spawned worker before numpy is imported there."""
    for name in _THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def _run_one(scenario: str, overrides: tuple[str, ...], log_path: str, force: bool) -> dict:
    """Worker: one variant. Returns plain data (exceptions may not pickle)."""
    try:
        from balancectl.runner import run
        from balancectl.scenario import load_scenario

        result = run(load_scenario(scenario, list(overrides)), Path(log_path), force)
        return {"status": result.status, "error": None, "wall_time": result.wall_time}
    except BalancectlError as exc:
        return {"status": None, "error": str(exc), "wall_time": math.nan}
    except Exception as exc:  # reported, not raised: the other variants still run
        return {"status": None, "error": f"{type(exc).__name__}: {exc}", "wall_time": math.nan}


def n_processes(workers: int | None, n_variants: int) -> int:
    """``workers`` (default ``os.cpu_count()``), at most one per variant."""
    return max(1, min(workers or os.cpu_count() or 1, n_variants))


def run_variants(
    scenario: str | os.PathLike[str],
    variants: Sequence[Variant],
    workers: int | None = None,
    force: bool = False,
    progress: ProgressFn | None = None,
) -> list[VariantOutcome]:
    """Run every variant, ``workers`` processes at a time (default ``os.cpu_count()``); the
    outcomes come back in the order of ``variants``. ``workers=1`` runs in this process."""
    scenario = str(Path(scenario).resolve())
    n_workers = n_processes(workers, len(variants))
    outcomes: list[VariantOutcome | None] = [None] * len(variants)
    done = 0

    def record(i: int, data: dict) -> None:
        nonlocal done
        outcomes[i] = VariantOutcome(variants[i], data["status"], data["error"], data["wall_time"])
        done += 1
        if progress is not None:
            progress(outcomes[i], done, len(variants))  # type: ignore[arg-type]

    if n_workers == 1:
        for i, v in enumerate(variants):
            record(i, _run_one(scenario, v.overrides, str(v.log_path), force))
    else:
        with ProcessPoolExecutor(
            max_workers=n_workers, mp_context=get_context("spawn"), initializer=_worker_init
        ) as pool:
            futures = {
                pool.submit(_run_one, scenario, v.overrides, str(v.log_path), force): i
                for i, v in enumerate(variants)
            }
            for future in as_completed(futures):
                record(futures[future], future.result())
    return [o for o in outcomes if o is not None]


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
class CompareTable:
    """Metrics side by side: one row per metric, one column per run."""

    runs: list[RunEntry]
    metric_names: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.metric_names:
            names = {k for r in self.runs for k in r.metrics}
            first = [k for k in METRIC_ORDER if k in names]
            self.metric_names = first + sorted(names - set(first))

    def value(self, run: int, metric: str) -> Any:
        """The value as read from the log (None when that log lacks the metric)."""
        return self.runs[run].metrics.get(metric)

    def rows(self) -> list[tuple[str, list[Any]]]:
        return [(m, [self.value(i, m) for i in range(len(self.runs))]) for m in self.metric_names]

    # -- outputs
    def to_json_data(self) -> dict[str, Any]:
        return {
            "metrics": list(self.metric_names),
            "runs": [
                {
                    "label": r.label,
                    "path": str(r.path),
                    "status": r.status,
                    "reason": r.reason,
                    "overrides": list(r.overrides),
                    "metrics": {k: _json_value(v) for k, v in r.metrics.items()},
                }
                for r in self.runs
            ],
        }

    def to_csv_text(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(["metric", *(r.label for r in self.runs)])
        writer.writerow(["log", *(str(r.path) for r in self.runs)])
        for metric, values in self.rows():
            writer.writerow([metric, *(_csv_value(v) for v in values)])
        return buf.getvalue()

    def write(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        csv_path, json_path = out / "compare.csv", out / "compare.json"
        csv_path.write_text(self.to_csv_text(), encoding="utf-8")
        json_path.write_text(
            json.dumps(self.to_json_data(), indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        return [csv_path, json_path]

    def to_rich(self) -> Any:
        from rich.table import Table

        table = Table(title=f"compare: {len(self.runs)} run(s), /metrics of each log")
        table.add_column("metric", style="bold")
        for r in self.runs:
            table.add_column(r.label, justify="right", overflow="fold")
        for metric, values in self.rows():
            cells = [_cell(metric, v) for v in values]
            table.add_row(metric, *cells)
        return table


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "tolist"):
        return _json_value(v.tolist())
    if isinstance(v, list):
        return [_json_value(x) for x in v]
    return v


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _cell(metric: str, v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "[red]yes[/red]" if (v and metric == "fell") else ("yes" if v else "no")
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    if metric == "status" and v != "completed":
        return f"[red]{v}[/red]"
    return str(v)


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
) -> CompareTable:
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
    return CompareTable(runs)


# -------------------------------------------------------------------------------- figures
def overlay_figures(paths: Sequence[str | os.PathLike[str]], labels: Sequence[str]) -> dict:
    """Figures with every run on the same axes (stem -> Figure): ``compare_errors`` (joint error
    norm, CoM error norm, momentum error norms), ``compare_com`` (CoM per axis, desired dashed),
    and the overlays the controllers declare (``compare_ramv``: Delta-omega per axis) when a run
    has their signals."""
    import numpy as np

    from balancectl.analysis import plots
    from balancectl.log.reader import RunLog

    logs = [RunLog(p) for p in paths]
    try:
        runs = [plots.RunData(log, label) for log, label in zip(logs, labels, strict=True)]
        colors = [f"C{i % 10}" for i in range(len(runs))]
        figs = {}

        fig = plots.new_figure(13.0, 8.0)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        titles = ["|q_j − q_j^d|", "|x_G − x_G^d|", "|H_L − H_L^d|", "|H_ω − H_ω^d|"]
        units = ["rad", "mm", "kg m/s", "kg m²/s"]
        has_data = [False] * 4
        for run, color in zip(runs, colors, strict=True):
            series: list[Any] = [plots.joint_error_norm(run), None, None, None]
            x, x_d = run.get("com/position"), run.get("com/position_desired")
            if x is not None and x_d is not None:
                series[1] = 1e3 * np.linalg.norm(x - x_d, axis=1)
            got = plots.momentum_error(run)
            if got is not None and got[1]:
                series[2] = np.linalg.norm(got[0][:, :3], axis=1)
                series[3] = np.linalg.norm(got[0][:, 3:], axis=1)
            for k, (ax, data) in enumerate(zip(axes, series, strict=True)):
                if data is not None:
                    ax.plot(run.t, data, color=color, lw=1.2, label=run.label)
                    has_data[k] = True
                _overlay_events(ax, run, color)
        for k, ax in enumerate(axes):
            ax.set_title(titles[k])
            ax.set_ylabel(f"{titles[k]} [{units[k]}]")
            ax.grid(True, alpha=0.3)
            if k >= 2:
                ax.set_xlabel("time [s]")
            if not has_data[k]:
                plots.note(ax, "not in these logs (no desired value logged)")
        _overlay_legend(axes[1], runs)
        fig.suptitle(_overlay_title(runs, "Errors"))
        figs["compare_errors"] = fig

        fig = plots.new_figure(12.0, 8.0)
        axes = fig.subplots(3, 1, sharex=True)
        for run, color in zip(runs, colors, strict=True):
            x, x_d = run.get("com/position"), run.get("com/position_desired")
            for i, ax in enumerate(axes):
                if x is not None:
                    ax.plot(run.t, x[:, i], color=color, lw=1.2, label=run.label)
                if x_d is not None:
                    ax.plot(run.t, x_d[:, i], color=color, lw=0.9, ls="--")
                _overlay_events(ax, run, color)
        for i, ax in enumerate(axes):
            ax.set_ylabel(f"CoM {plots.AXIS_NAMES[i]} [m]")
            ax.grid(True, alpha=0.3)
            ax.ticklabel_format(axis="y", useOffset=False)
            plots.min_span(ax, plots.COM_MIN_SPAN)
        axes[-1].set_xlabel("time [s]")
        _overlay_legend(axes[0], runs, desired=True)
        fig.suptitle(_overlay_title(runs, "Centre of mass (desired dashed)"))
        figs["compare_com"] = fig

        for overlay in _declared_overlays():
            drawn = _overlay_figure(runs, colors, overlay)
            if drawn is not None:
                figs[overlay.name] = drawn
        return figs
    finally:
        for log in logs:
            log.close()


def _declared_overlays() -> list[Any]:
    """Every controller's declared compare overlays (balancectl/signals.py Overlay)."""
    import balancectl.controllers  # noqa: F401  (the registry: fills the declarations' table)
    from balancectl.signals import declared

    return [o for settings in declared().values() for o in settings.overlays]


def _overlay_figure(runs: Sequence[Any], colors: Sequence[str], overlay: Any) -> Any | None:
    """A controller's declared overlay: its signal per element for every run (solid), its
    reference dashed; None when no run has the signal."""
    from balancectl.analysis import plots

    if not any(r.signal(overlay.signal) for r in runs):
        return None
    fig = plots.new_figure(12.0, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    for run, color in zip(runs, colors, strict=True):
        d = run.signal(overlay.signal)
        ref = run.signal(overlay.reference) if overlay.reference else None
        for i, ax in enumerate(axes):
            if d is not None and i < d[0].shape[1]:
                ax.plot(run.t, d[0][:, i], color=color, lw=1.2, label=run.label)
            if ref is not None and i < ref[0].shape[1]:
                ax.plot(run.t, ref[0][:, i], color=color, lw=0.9, ls="--")
            _overlay_events(ax, run, color)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"{overlay.symbol} {plots.AXIS_NAMES[i]} [{overlay.units}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    _overlay_legend(axes[0], runs, desired=True, desired_label=overlay.reference_label)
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
    ax: Any, runs: Sequence[Any], desired: bool = False, desired_label: str = "desired"
) -> None:
    """One entry per run, then what the line styles, shading and dotted lines mean."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from balancectl.analysis.plots import PUSH_COLOR

    handles: list[Any] = [
        Line2D([], [], color=f"C{i % 10}", lw=1.2, label=r.label) for i, r in enumerate(runs)
    ]
    if desired:
        handles.append(Line2D([], [], color="0.3", ls="--", lw=0.9, label=desired_label))
    if any(r.push_windows for r in runs):
        handles.append(Patch(color=PUSH_COLOR, alpha=0.25, label="push"))
    for i, r in enumerate(runs):
        if r.ended_badly:
            label = f"{r.label}: {r.status} at {r.end_time:.2f} s"
            handles.append(Line2D([], [], color=f"C{i % 10}", ls=":", label=label))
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
    table: CompareTable
    out_dir: Path
    written: list[Path]  # table files, then figures
    outcomes: list[VariantOutcome] = field(default_factory=list)  # scenario mode only
    ensembles: list[EnsembleStats] = field(default_factory=list)  # --ensemble N > 1 only

    @property
    def failed(self) -> list[VariantOutcome]:
        return [o for o in self.outcomes if o.error is not None]


@dataclass
class EnsembleStats:
    """One variant's ensemble: every metric of its members' /metrics as median and range."""

    label: str
    paths: list[Path]  # the members' logs, in seed order
    statuses: list[str]
    values: dict[str, list[Any]]  # metric -> one value per member (as read from the logs)

    @property
    def n(self) -> int:
        return len(self.paths)

    def numbers(self, metric: str) -> list[float]:
        """The members' finite values of a numeric metric."""
        out = []
        for v in self.values.get(metric, []):
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                out.append(float(v))
        return out

    def summary(self, metric: str) -> dict[str, Any]:
        """{"median", "min", "max", "n_finite"} of a numeric metric (NaN when no member has a
        finite value); for ``status`` the count of each status."""
        if metric == "status":
            counts: dict[str, int] = {}
            for st in self.statuses:
                counts[st] = counts.get(st, 0) + 1
            return counts
        vals = self.values.get(metric, [])
        if vals and all(isinstance(v, bool) for v in vals):
            return {"true": sum(vals), "n": len(vals)}
        x = sorted(self.numbers(metric))
        if not x:
            return {"median": math.nan, "min": math.nan, "max": math.nan, "n_finite": 0}
        k = len(x)
        median = x[k // 2] if k % 2 else 0.5 * (x[k // 2 - 1] + x[k // 2])
        return {"median": median, "min": x[0], "max": x[-1], "n_finite": k}

    def text(self, metric: str, fmt: str = ".4g") -> str:
        s = self.summary(metric)
        if metric == "status":
            return ", ".join(f"{n} {st}" for st, n in s.items())
        if "true" in s:
            return f"{s['true']}/{s['n']}"
        if not s["n_finite"]:
            return "nan"
        return f"{s['median']:{fmt}} [{s['min']:{fmt}}, {s['max']:{fmt}}]"


def ensemble_stats(table: CompareTable, outcomes: Sequence[VariantOutcome]) -> list[EnsembleStats]:
    """The table's runs grouped by variant (members of one ensemble), in the variants' order."""
    by_path = {str(r.path): r for r in table.runs}
    groups: dict[str, EnsembleStats] = {}
    for o in outcomes:
        run = by_path.get(str(o.variant.log_path))
        if run is None or o.variant.member is None:
            continue
        g = groups.setdefault(o.variant.group, EnsembleStats(o.variant.group, [], [], {}))
        g.paths.append(run.path)
        g.statuses.append(run.status)
        for m in table.metric_names:
            g.values.setdefault(m, []).append(run.metrics.get(m))
    return list(groups.values())


def write_ensembles(ensembles: Sequence[EnsembleStats], out: Path) -> list[Path]:
    """``compare_ensemble.json`` (every metric's median, range and members' values) and
    ``compare_ensemble.csv`` ("median [min, max]" per variant)."""
    if not ensembles:
        return []
    metrics = [m for m in ensembles[0].values]
    data = {
        "variants": [
            {
                "label": e.label,
                "n": e.n,
                "logs": [str(p) for p in e.paths],
                "status": e.summary("status"),
                "metrics": {
                    m: {
                        **{k: _json_value(v) for k, v in e.summary(m).items()},
                        "values": [_json_value(v) for v in e.values[m]],
                    }
                    for m in metrics
                    if m != "status"
                },
            }
            for e in ensembles
        ]
    }
    json_path, csv_path = out / "compare_ensemble.json", out / "compare_ensemble.csv"
    json_path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["metric", *(f"{e.label} (N={e.n})" for e in ensembles)])
    for m in metrics:
        writer.writerow([m, *(e.text(m, ".6g") for e in ensembles)])
    csv_path.write_text(buf.getvalue(), encoding="utf-8")
    return [json_path, csv_path]


def ensemble_rich(ensembles: Sequence[EnsembleStats]) -> Any:
    from rich.table import Table

    table = Table(title="ensembles: median [min, max] of each log's /metrics")
    table.add_column("metric", style="bold")
    for e in ensembles:
        table.add_column(f"{e.label} (N={e.n})", justify="right", overflow="fold")
    for m in ensembles[0].values if ensembles else []:
        table.add_row(m, *(e.text(m) for e in ensembles))
    return table


def compare_logs(
    paths: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str] | None = None,
    formats: str | Iterable[str] = ("png",),
    labels: Sequence[str] | None = None,
    overrides: Sequence[tuple[str, ...]] | None = None,
    figures: bool = True,
) -> CompareResult:
    """Table (CSV, JSON) and overlay figures of finished logs."""
    from balancectl.analysis.plots import parse_formats, save_figures

    if not paths:
        raise BalancectlError("compare needs at least one log")
    fmts = parse_formats(formats)
    table = read_table(paths, labels, overrides)
    if out_dir is None:
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S")
        from balancectl.paths import results_dir

        out_dir = results_dir() / "compare" / stamp
    out = Path(out_dir)
    written = table.write(out)
    if figures:
        figs = overlay_figures([r.path for r in table.runs], [r.label for r in table.runs])
        written += save_figures(figs, out, fmts)
    return CompareResult(table, out, written)


def compare_scenario(
    scenario: str | os.PathLike[str],
    varies: Sequence[str],
    sets: Sequence[str] = (),
    out_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    force: bool = False,
    formats: str | Iterable[str] = ("png",),
    progress: ProgressFn | None = None,
    figures: bool = True,
    on_plan: Callable[[list[Variant], int], None] | None = None,
    ensemble: int = 1,
) -> CompareResult:
    """Run the variants of ``scenario`` in parallel, then :func:`compare_logs` on their logs.
    ``on_plan(variants, processes)`` is called once they are validated, before they run.
    ``ensemble`` N > 1: N seeded members per variant (:func:`plan_variants`), summarised as
    median and range (``result.ensembles``, ``compare_ensemble.json``/``.csv``)."""
    from balancectl.analysis.plots import parse_formats

    formats = parse_formats(formats)  # a bad format fails before the runs
    variants, out = plan_variants(scenario, varies, sets, out_dir, ensemble)
    if not force:
        existing = [str(v.log_path) for v in variants if v.log_path.exists()]
        if existing:
            raise BalancectlError(
                f"{existing[0]} exists ({len(existing)} log(s) in all); pass --force to"
                " overwrite, or --out another folder"
            )
    if on_plan is not None:
        on_plan(variants, n_processes(workers, len(variants)))
    outcomes = run_variants(scenario, variants, workers, force, progress)
    finished = [o for o in outcomes if o.error is None and o.variant.log_path.is_file()]
    if not finished:
        errors = "; ".join(f"{o.variant.label}: {o.error}" for o in outcomes)
        raise BalancectlError(f"no variant produced a log: {errors}")
    result = compare_logs(
        [o.variant.log_path for o in finished],
        out,
        formats,
        labels=[o.variant.label for o in finished],
        overrides=[o.variant.overrides for o in finished],
        figures=figures,
    )
    result.outcomes = outcomes
    if ensemble > 1:
        result.ensembles = ensemble_stats(result.table, outcomes)
        result.written[2:2] = write_ensembles(result.ensembles, out)
    return result
