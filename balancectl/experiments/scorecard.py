"""``balancectl scorecard``: a declared suite of balance trials (:mod:`.suite`) run for several
controllers on one or both plant engines, and its table.

    from balancectl.experiments.scorecard import run_scorecard
    from balancectl.experiments.suite import load_suite
    suite = load_suite("scenarios/suites/balance.yaml")
    card = run_scorecard(suite, ["classical", "ramv"], engines=["pybullet"], workers=2)
    card.rows[0].status, card.rows[0].com_error_rms
    card.write()                     # scorecard.json, .csv, .md in card.out_dir

How each trial runs, on one batch engine (:mod:`.engine`) for the whole scorecard:

* a plain trial is one run per controller and engine; an *ensemble* (``ensemble: N``) is N runs
  with seeds 0..N-1, each with its own Gaussian perturbation of q_j(0)
  (``initial_state.perturbation``): where the outcome is sensitive (a roll onto an edge) the row
  says how many of the N survived and gives each metric's median. All of them are one plan
  (:mod:`.plan`: longest first; a run whose log at its path is the same run is taken from the
  run cache, :mod:`.cache`, unless ``fresh``);
* a ``max_push`` trial is max-push's bisection (:func:`.maxpush.max_push`), every controller and
  engine of the trial one variant of the same search (its rounds fill the engine's workers); a
  repeated search reuses the trials already run (unless ``fresh``).

The metrics of a row are those the runs wrote (each log's ``/metrics``,
:mod:`balancectl.analysis.metrics`; their units in :mod:`balancectl.log.metric_units`), of the run
itself, of the median of the ensemble's members that completed (of all of them when none did: a
fallen member's tracking error is not the controller's), or, for a push trial, of the run of the
largest push survived:

* ``status``: completed, fell or diverged (an ensemble: the count of each); ``survived``: the
  fraction of the trial's runs that completed (a push trial: 1 when the lowest force survived);
* ``max_force_N``, ``max_impulse_Ns``: the largest push survived (force for its duration);
* ``com_error_rms`` [m]: RMS of |x_com - x_com^d| (the tracking error; NaN without a CoM
  reference, the posture baseline); ``joint_error_norm_end`` [rad]: |q_j - q_j^d| at the end (the
  final posture error); ``cop_margin_min`` [m]: the smallest distance of a CoP inside its sole's
  rectangle (negative: outside) over the rows in contact;
* ``settle_time`` [s]: from the end of the disturbance (the end of the last push of the run's
  resolved scenario, :func:`disturbance_end`; t = 0 without a push) to the time from which
  |x_com - x_com^d| stays within :data:`balancectl.analysis.metrics.SETTLE_BAND` to the end of
  the run; +inf ("not settled") when it is outside the band at the end or the run did not
  complete, NaN (n/a) without a CoM reference. An ensemble's is the median over *all* its members,
  a member that did not settle ranking as +inf (so the median is "not settled" when fewer than
  half settled), and ``settled`` counts the members that did.
"""

from __future__ import annotations

import math
import os
import re
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from balancectl.experiments.suite import (
    ControllerChoice,
    Suite,
    SuiteError,
    TrialRun,
)

# The metrics a row takes from its runs' /metrics (the row's other figures are the push bound).
ROW_METRICS = ("com_error_rms", "joint_error_norm_end", "cop_margin_min", "settle_time")
SURVIVED = "completed"
RESULT_STATUSES = ("completed", "fell", "diverged")  # a run that ended by itself


@dataclass
class ScorecardRow:
    """One trial of one controller on one engine (module docstring)."""

    trial: str
    controller: str
    engine: str
    kind: str  # "run", "ensemble" or "max_push"
    statuses: list[str] = field(default_factory=list)  # each run's status (push: the bound's run)
    logs: list[Path] = field(default_factory=list)
    metrics: dict[str, float] = field(default_factory=dict)  # ROW_METRICS (median of members)
    members: dict[str, list[float]] = field(default_factory=dict)  # metric -> each member's
    max_force_N: float | None = None
    max_impulse_Ns: float | None = None
    fail_force_N: float | None = None
    fail_status: str | None = None
    push_runs: int = 0
    settled: int | None = None  # runs that settled (None: no CoM reference, or no run)
    note: str = ""
    error: str | None = None

    @property
    def survived(self) -> float:
        """The fraction of the trial's runs that completed (push: 1 if any force survived)."""
        if self.kind == "max_push":
            return 1.0 if self.max_force_N is not None else 0.0
        if not self.statuses:
            return math.nan
        return sum(s == SURVIVED for s in self.statuses) / len(self.statuses)

    @property
    def status(self) -> str:
        """completed / fell / diverged, or for an ensemble the count of each (``2 completed,
        1 fell``); a push trial: the status of the bound's run ('-' when none survived)."""
        if self.error is not None and not self.statuses:
            return "error"
        counts = _stats(self.statuses, {}).summary("status")
        if len(self.statuses) == 1:
            return self.statuses[0]
        return ", ".join(f"{n} {s}" for s, n in counts.items()) or "-"

    def value(self, metric: str) -> float:
        return self.metrics.get(metric, math.nan)

    @property
    def outcome(self) -> str:
        """The summary cell: ``completed``, ``fell``, ``2/3 survived``, ``85 N (8.5 N s)``."""
        if self.error is not None and not self.statuses and self.kind != "max_push":
            return "error"
        if self.kind == "max_push":
            if self.error is not None:
                return "error"
            if self.max_force_N is None:
                return "falls at the lowest push"
            bound = f"{self.max_force_N:.4g} N ({self.max_impulse_Ns:.3g} N s)"
            return bound if self.fail_force_N is not None else f">= {bound}"
        if self.kind == "ensemble":
            k = sum(s == SURVIVED for s in self.statuses)
            return f"{k}/{len(self.statuses)} survived"
        return self.status

    def json(self) -> dict[str, Any]:
        return {
            "trial": self.trial,
            "controller": self.controller,
            "engine": self.engine,
            "kind": self.kind,
            "outcome": self.outcome,
            "status": self.status,
            "statuses": list(self.statuses),
            "survived": self.survived,
            "max_force_N": self.max_force_N,
            "max_impulse_Ns": self.max_impulse_Ns,
            "fail_force_N": self.fail_force_N,
            "fail_status": self.fail_status,
            "push_runs": self.push_runs,
            **{m: self.value(m) for m in ROW_METRICS},
            "settled": self.settled,
            "members": {m: list(v) for m, v in self.members.items()},
            "logs": [str(p) for p in self.logs],
            "note": self.note,
            "error": self.error,
        }


@dataclass
class Scorecard:
    suite: Suite
    controllers: list[ControllerChoice]
    engines: list[str]
    rows: list[ScorecardRow]
    out_dir: Path
    runs: int = 0  # runs simulated or taken from the caches
    cached: int = 0  # runs taken from the run cache (or a max-push trial already run)
    wall_time: float = math.nan  # [s] the whole scorecard
    figures: list[Path] = field(default_factory=list)  # the max-push figures
    written: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> list[ScorecardRow]:
        """Rows with a run that left no log (an error, not a result)."""
        return [r for r in self.rows if r.error is not None]

    def table(self) -> Any:
        """The ResultTable (scorecard.csv, the JSON rows): a row per trial x controller x engine."""
        from balancectl.experiments.table import Column, ResultTable

        columns = [
            Column("trial", lambda r: r.trial, justify="left"),
            Column("controller", lambda r: r.controller, justify="left"),
            Column("engine", lambda r: r.engine, justify="left"),
            Column("outcome", lambda r: r.outcome, justify="left"),
            Column("status", lambda r: r.status, rich=False),
            Column("survived", lambda r: r.survived),
            Column("max_force_N", lambda r: r.max_force_N),
            Column("max_impulse_Ns", lambda r: r.max_impulse_Ns),
            Column("fail_force_N", lambda r: r.fail_force_N, rich=False),
            *(Column(m, _metric_of(m)) for m in ROW_METRICS),
            Column("settled", lambda r: r.settled, rich=False),
            Column("logs", lambda r: ";".join(str(p) for p in r.logs), rich=False),
            Column("note", lambda r: r.error or r.note, rich=False),
        ]
        meta = {
            "suite": str(self.suite.path),
            "name": self.suite.spec.name,
            "controllers": {c.name: list(c.overrides) for c in self.controllers},
            "engines": list(self.engines),
            "runs": self.runs,
            "cached": self.cached,
            "wall_time_s": self.wall_time,
            "units": {m: _units(m) for m in ("max_force_N", "max_impulse_Ns", *ROW_METRICS)},
        }
        return ResultTable(
            f"scorecard: {self.suite.spec.name}",
            self.rows,
            columns,
            lambda r: r.json(),
            meta=meta,
            stem="scorecard",
        )

    def columns(self) -> list[tuple[str, str]]:
        """The summary's columns: (controller, engine), engine shown only with two engines."""
        return [(c.name, e) for c in self.controllers for e in self.engines]

    def column_label(self, controller: str, engine: str) -> str:
        return controller if len(self.engines) == 1 else f"{controller} ({engine})"

    def row(self, trial: str, controller: str, engine: str) -> ScorecardRow:
        for r in self.rows:
            if (r.trial, r.controller, r.engine) == (trial, controller, engine):
                return r
        raise KeyError((trial, controller, engine))

    def summary_rich(self) -> Any:
        """The terminal table: a row per trial, a column per controller (and engine)."""
        from rich.markup import escape
        from rich.table import Table

        table = Table(title=f"scorecard: {self.suite.spec.name} ({', '.join(self.engines)})")
        table.add_column("trial", style="bold")
        for c, e in self.columns():
            table.add_column(self.column_label(c, e), overflow="fold")
        for trial in self.suite.spec.trials:
            cells = []
            for c, e in self.columns():
                r = self.row(trial, c, e)
                text = escape(_short(r))
                good = r.survived == 1.0
                cells.append(text if good else f"[red]{text}[/red]")
            table.add_row(trial, *cells)
        return table

    def markdown(self) -> str:
        """scorecard.md: the summary (trial x controller) and the metrics, as Markdown tables."""
        head = ["trial", *(self.column_label(c, e) for c, e in self.columns())]
        lines = [
            f"Scorecard of `{self.suite.file}` ({', '.join(self.engines)}): "
            f"`balancectl scorecard {self.suite.file} "
            + " ".join(f"--controller {c.name}" for c in self.controllers)
            + (" --engine both" if len(self.engines) == 2 else f" --engine {self.engines[0]}")
            + "`",
            "",
            _md_row(head),
            _md_row(["---"] * len(head)),
        ]
        for trial in self.suite.spec.trials:
            lines.append(
                _md_row([trial, *(_short(self.row(trial, c, e)) for c, e in self.columns())])
            )
        lines += ["", _md_row(DETAIL_HEADER), _md_row(["---"] * len(DETAIL_HEADER))]
        for r in self.rows:
            lines.append(_md_row(detail_cells(r)))
        return "\n".join(lines) + "\n"

    def write(self, out_dir: str | os.PathLike[str] | None = None) -> list[Path]:
        """scorecard.json, scorecard.csv and scorecard.md (the HTML page is the report layer's:
        balancectl/report/scorecard_page.py, written by the command)."""
        out = Path(out_dir or self.out_dir)
        csv_path, json_path = self.table().write(out)
        md = out / "scorecard.md"
        md.write_text(self.markdown(), encoding="utf-8")
        self.written = [json_path, csv_path, md]
        return self.written


DETAIL_HEADER = [
    "trial",
    "controller",
    "engine",
    "outcome",
    "survived",
    "max push [N]",
    "max push [N s]",
    "CoM RMS error [m]",
    "final posture error [rad]",
    "CoP margin [m]",
    "time to settle [s]",
]


def detail_cells(r: ScorecardRow) -> list[str]:
    """A row of the metrics table (Markdown and HTML): SI units, 3 significant digits."""
    return [
        r.trial,
        r.controller,
        r.engine,
        r.outcome,
        f"{r.survived:.3g}",
        "-" if r.max_force_N is None else f"{r.max_force_N:.4g}",
        "-" if r.max_impulse_Ns is None else f"{r.max_impulse_Ns:.3g}",
        *(_metric_text(r, m) for m in ROW_METRICS),
    ]


def _metric_text(r: ScorecardRow, metric: str) -> str:
    """3 significant digits; n/a where it does not apply (no CoM reference: the posture
    baseline); a time to settle of +inf: 'not settled'; an ensemble's time to settle says how
    many of its members settled."""
    v = r.value(metric)
    text = f"{v:.3g}" if math.isfinite(v) else "not settled" if v == math.inf else "n/a"
    if metric == "settle_time" and r.kind == "ensemble" and r.settled is not None:
        text += f" ({r.settled}/{len(r.statuses)} settled)"
    return text


def _short(r: ScorecardRow) -> str:
    """A summary cell: the outcome; for a fall, when."""
    return r.outcome


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _metric_of(m: str) -> Callable[[ScorecardRow], float]:
    return lambda r: r.value(m)


def _units(m: str) -> str:
    from balancectl.log.metric_units import metric_units

    return {"max_force_N": "N", "max_impulse_Ns": "N s"}.get(m) or metric_units(m)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-") or "x"


def _stats(statuses: Sequence[str], values: dict[str, list[float]]) -> Any:
    """The runs as an :class:`.ensemble.EnsembleStats` (its status counts and medians)."""
    from balancectl.experiments.ensemble import EnsembleStats

    return EnsembleStats("", [], list(statuses), values)


def disturbance_end(resolved_yaml: str) -> float:
    """[s] the end of the last push of a resolved scenario (``t_start + duration``); 0 without
    a push: where a run's time to settle is counted from."""
    import yaml

    pushes = (yaml.safe_load(resolved_yaml) or {}).get("pushes") or []
    return max((float(p["t_start"]) + float(p["duration"]) for p in pushes), default=0.0)


def _log_metrics(path: Path) -> tuple[str, dict[str, float]]:
    """(status, ROW_METRICS) of a log, as the run wrote them, but the time to settle counted from
    the end of the disturbance (:func:`disturbance_end`) and +inf when the run did not settle
    (it ended outside the band, or did not complete) though it has a CoM reference."""
    from balancectl.log import RunLog

    with RunLog(path) as log:
        status, logged, resolved = log.status, dict(log.metrics), log.resolved_yaml
    metrics = {m: _number(logged.get(m)) for m in ROW_METRICS}
    settle = metrics["settle_time"]
    if math.isfinite(settle):
        metrics["settle_time"] = max(0.0, settle - disturbance_end(resolved))
    elif math.isfinite(metrics["com_error_rms"]):  # a CoM reference, and no settling
        metrics["settle_time"] = math.inf
    return status, metrics


def _number(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


# ------------------------------------------------------------------------------------ the plan
def variant_label(run: TrialRun, engines: Sequence[str]) -> str:
    """A push search's variant of one controller (and engine, with two)."""
    return run.controller if len(engines) == 1 else f"{run.controller}@{run.engine}"


def member_logs(run: TrialRun, out: Path) -> list[Path]:
    """Where each member's log goes: runs/<trial>/<controller>/<engine>[/seed-<i>]/run.h5."""
    base = out / "runs" / _slug(run.trial) / _slug(run.controller) / run.engine
    if len(run.members) == 1:
        return [base / "run.h5"]
    return [base / f"seed-{i}" / "run.h5" for i in range(len(run.members))]


@dataclass
class CheckReport:
    """What ``--check`` resolves: the runs, the push searches' expected trials, the estimate."""

    runs: list[TrialRun]
    plain_runs: int
    push_trials: int  # expected trials of the searches (module docstring of check_scorecard)
    estimate_s: float  # [s] the estimated wall time on ``workers`` workers
    workers: int

    @property
    def total(self) -> int:
        return self.plain_runs + self.push_trials


def expected_push_trials(spec: Any) -> int:
    """The trials a max-push search of one variant makes when its first ``high`` fails: ``low``
    and ``high``, one per halving of the bracket down to ``tol`` (one trial per round; a round
    with spare worker slots splits the bracket further), then ``verify`` checks above it."""
    halvings = max(0, math.ceil(math.log2((spec.high - spec.low) / spec.tol)))
    return 2 + halvings + spec.verify


def check_scorecard(
    suite: Suite,
    controllers: Sequence[ControllerChoice],
    engines: Sequence[str],
    workers: int | None = None,
    deep: bool = True,
) -> CheckReport:
    """Resolve every trial's scenario for every controller and engine without running any (the
    schema; with ``deep``, also what ``run`` refuses before its engine starts: names against the
    robot, the controller's own checks, :func:`balancectl.runner.check_scenario`), count the runs
    and estimate the wall time from :func:`.plan.estimate_wall` (the plan's cost per physics step).
    Raises SuiteError naming the trial."""
    from balancectl.experiments.engine import n_workers
    from balancectl.experiments.plan import estimate_wall
    from balancectl.scenario import load_scenario

    runs = suite.resolve(controllers, engines)
    plain = pushes = 0
    busy = 0.0
    issues = []
    for r in runs:
        loaded = load_scenario(r.scenario, list(r.members[0]))
        if deep:
            from balancectl.runner import check_scenario

            try:
                check_scenario(loaded)
            except SuiteError:
                raise
            except Exception as exc:  # InvalidScenarioError or BalancectlError: located here
                why = "; ".join(str(exc).splitlines())
                issues.append(
                    suite.issue(("trials", r.trial), f"with {r.controller!r} on {r.engine}: {why}")
                )
                continue
        each = estimate_wall(loaded.scenario)
        if r.max_push is not None:
            n = expected_push_trials(r.max_push)
            pushes += n
            busy += n * each
        else:
            plain += len(r.members)
            busy += len(r.members) * each
    if issues:
        raise SuiteError(issues)
    w = n_workers(workers)
    return CheckReport(runs, plain, pushes, busy / w, w)


ProgressFn = Callable[[str], None]


def run_scorecard(
    suite: Suite,
    controllers: Sequence[ControllerChoice],
    engines: Sequence[str] = ("pybullet",),
    out_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    fresh: bool = False,
    progress: ProgressFn | None = None,
) -> Scorecard:
    """Run the suite (module docstring) and return its scorecard (not yet written: ``write``).
    Raises SuiteError for bad input before anything runs."""
    from balancectl.experiments.engine import make_engine
    from balancectl.outputs import check_writable

    t0 = time.perf_counter()
    runs = suite.resolve(controllers, engines)
    if out_dir is None:
        from balancectl.paths import results_dir

        out_dir = results_dir() / "scorecard" / _slug(suite.spec.name)
    out = Path(out_dir)
    check_writable(out)
    say = progress or (lambda text: None)
    card = Scorecard(suite, list(controllers), list(engines), [], out)
    engine = make_engine(workers)
    try:
        by_log = _run_plain(card, [r for r in runs if r.max_push is None], engine, fresh, say)
        searches = {}
        for trial in suite.spec.trials:
            mine = [r for r in runs if r.trial == trial and r.max_push is not None]
            if mine:
                searches[trial] = _run_push_search(card, trial, mine, engine, fresh, say)
    finally:
        engine.close()
    for r in runs:
        if r.max_push is None:
            card.rows.append(_plain_row(r, member_logs(r, out), by_log))
        else:
            label = variant_label(r, engines)
            (mrow,) = [m for m in searches[r.trial].rows if m.label == label]
            card.rows.append(_push_row(r, mrow))
    card.wall_time = time.perf_counter() - t0
    return card


def _run_plain(
    card: Scorecard, plain: Sequence[TrialRun], engine: Any, fresh: bool, say: ProgressFn
) -> dict[str, Any]:
    """Every member of every plain trial, one plan on ``engine`` (the run cache unless
    ``fresh``); counts them in ``card``; their outcomes by log path."""
    from balancectl.experiments.plan import ProgressLine, plan_runs, run_plan
    from balancectl.experiments.variants import Variant

    items = []
    for r in plain:
        for i, (overrides, log) in enumerate(
            zip(r.members, member_logs(r, card.out_dir), strict=True)
        ):
            assignments = (("trial", r.trial), ("controller", r.controller), ("engine", r.engine))
            member = i if len(r.members) > 1 else None
            items.append((r.scenario, Variant(assignments, overrides, log, member)))
    planned = plan_runs(items)
    stream: Any = _Say(say)  # a text stream for ProgressLine
    line = ProgressLine(planned, engine.slots(), "[scorecard]", stream)
    outcomes = run_plan(planned, engine, force=fresh, progress=line, reuse=not fresh)
    card.runs += len(outcomes)
    card.cached += sum(o.cached for o in outcomes)
    return {str(o.variant.log_path): o for o in outcomes}


def _run_push_search(
    card: Scorecard,
    trial: str,
    mine: Sequence[TrialRun],
    engine: Any,
    fresh: bool,
    say: ProgressFn,
) -> Any:
    """The max-push search of one push trial, every controller and engine a variant, on
    ``engine``; counts its trials (and those done before) and keeps its figure in ``card``;
    its :class:`.maxpush.MaxPushReport`."""
    from balancectl.experiments.maxpush import PushVariant, max_push

    mp = mine[0].max_push
    assert mp is not None
    variants = [PushVariant(variant_label(r, card.engines), r.members[0]) for r in mine]
    say(f"[scorecard] {trial}: max-push search of {len(variants)} variant(s)")

    def tick(round_: int, label: str, f: float, outcome: Any) -> None:
        what = "done before" if outcome.skipped else outcome.table_status
        say(f"[scorecard] {trial} round {round_} {label}: F = {f:.3f} N {what}")

    report = max_push(
        mine[0].scenario,
        mp.link,
        mp.direction,
        mp.duration,
        variants,
        (),
        mp.t_start,
        mp.low,
        mp.high,
        mp.tol,
        mp.max_force,
        card.out_dir / "max-push" / _slug(trial),
        force=fresh,
        progress=tick,
        engine=engine,
        verify=mp.verify,
    )
    card.figures += [p for p in report.written if p.suffix == ".png"]
    for s in report.searches:
        card.runs += len(s.trials)
        card.cached += sum(t.outcome.skipped for t in s.trials)
    return report


class _Say:
    """A text stream for ProgressLine that hands each line to ``say``."""

    def __init__(self, say: ProgressFn) -> None:
        self.say = say

    def write(self, text: str) -> None:
        if text.strip():
            self.say(text.rstrip("\n"))

    def flush(self) -> None:
        pass


def _plain_row(r: TrialRun, logs: list[Path], by_log: dict[str, Any]) -> ScorecardRow:
    kind = "ensemble" if len(r.members) > 1 else "run"
    row = ScorecardRow(r.trial, r.controller, r.engine, kind, logs=list(logs))
    errors = []
    for log in logs:
        o = by_log.get(str(log))
        if o is None or o.status is None:
            errors.append(getattr(o, "error", None) or "no log")
            continue
        status, metrics = _log_metrics(log)
        row.statuses.append(status)
        if status not in RESULT_STATUSES:  # error, interrupted: not a result of the controller
            errors.append(f"{log}: the run ended {status}")
        for m in ROW_METRICS:
            row.members.setdefault(m, []).append(metrics[m])
    if errors:
        row.error = "; ".join(sorted(set(errors)))
    _summarise(row)
    if kind == "run":
        row.members = {}
    return row


def _summarise(row: ScorecardRow) -> None:
    """A row's metrics from its runs' (``row.members``, module docstring): the medians over the
    runs that completed (all runs when none did), the time to settle over all runs (+inf for a
    run that did not settle), and how many settled."""
    if not row.statuses:
        return
    done = [i for i, s in enumerate(row.statuses) if s == SURVIVED] or list(
        range(len(row.statuses))
    )
    over = {m: [v[i] for i in done] for m, v in row.members.items() if m != "settle_time"}
    stats = _stats([row.statuses[i] for i in done], over)
    row.metrics = {m: stats.summary(m)["median"] for m in over}
    settle = row.members["settle_time"]
    if all(math.isnan(v) for v in settle):  # no CoM reference
        row.metrics["settle_time"] = math.nan
    else:
        row.metrics["settle_time"] = statistics.median(settle)
        row.settled = sum(math.isfinite(v) for v in settle)
    if row.kind == "ensemble":
        k, n = sum(s == SURVIVED for s in row.statuses), len(row.statuses)
        which = (
            f"the {k} of {n} members that completed" if k else f"all {n} members (none completed)"
        )
        row.note = f"metrics: median of {which}" + (
            "" if row.settled is None else f"; time to settle: {row.settled} of {n} settled"
        )


def _push_row(r: TrialRun, m: Any) -> ScorecardRow:
    row = ScorecardRow(r.trial, r.controller, r.engine, "max_push")
    row.max_force_N, row.max_impulse_Ns = m.max_force, m.max_impulse
    row.fail_force_N, row.fail_status = m.fail_force, m.failed_status
    row.push_runs, row.note, row.error = m.runs, m.note, m.error
    if m.survived_log is not None:
        status, metrics = _log_metrics(m.survived_log)
        row.statuses, row.logs = [status], [m.survived_log]
        row.members = {k: [v] for k, v in metrics.items()}
        _summarise(row)
        row.members = {}
    if m.failed_log is not None:
        row.logs.append(m.failed_log)
    return row
