"""``balancectl max-push``: the largest push each controller variant survives, by bisection.

    from balancectl.experiments.maxpush import max_push
    report = max_push("scenarios/max_push_two_feet.yaml", link="torso", direction="x",
                      duration=0.1, variants=["classical", "corrected", "ramv"], workers=2)
    report.rows[0].max_force, report.rows[0].max_impulse   # [N], [N s] survived
    report.written                                          # max_push.csv, .json, .png

A *variant* is a set of ``--set`` overrides applied after ``sets``: ``LABEL: KEY=VALUE; KEY=VALUE``
(the label is optional), or the name of a preset (``presets``: name -> overrides; default every
study's, which the studies keep as data in ``studies/*/presets.yaml``,
:func:`balancectl.experiments.presets.known_presets`). With no variant, the scenario as it is.
Each trial replaces the scenario's pushes by one push of ``F u`` [N] (``u`` the unit
``direction``) on ``link``, at ``t_start``
(default: the scenario's first push's, else 1 s) for ``duration`` [s]; its impulse is
``F duration`` [N s]. A trial *survives* when its run ends ``completed`` (not fell, diverged).

The search, for every variant at once: the first round tries ``low`` and ``high``; while ``high``
survives it doubles (up to ``max_force``). Then each round splits every open bracket
``[survived, failed)`` into equal parts, ``k`` trials per variant, ``k`` chosen so that the round
fills whole waves of the engine's worker threads (the widest brackets get the spare slots), until
every bracket is at most ``tol`` [N] wide. A last round tries ``verify`` forces 5 %, 10 %, ...
above each failure: survival is not always monotone in F near the bound (a fall is a sensitive
outcome), so the table notes any survival found there; the bound stays the largest survival below
the smallest failure (a conservative figure). The trials are sweep points (:mod:`.points`): the
batch engine runs them (:mod:`.engine`: local processes, or Dask with a ``scheduler``), each log
is ``<out>/runs/<id>/run.h5`` named by the hash of its resolved scenario, and a repeated search
reuses every trial already run by the same code (the run cache's rule, :func:`.cache.reusable`;
after a code change every trial runs again). The bracket assumes survival is
monotone in F; a trial that contradicts it is kept in the note.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from balancectl.errors import ScenarioError
from balancectl.experiments.engine import BatchEngine, make_engine
from balancectl.experiments.points import (
    COMPLETE_STATUSES,
    PointOutcome,
    SweepPoint,
    make_point,
    run_points,
)
from balancectl.experiments.presets import known_presets
from balancectl.experiments.table import Column, ResultTable
from balancectl.experiments.variants import key_label

Presets = Mapping[str, Sequence[str]]  # a variant's name -> the overrides that make it
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
VERIFY_STEP = 0.05  # the check trials sit 5 %, 10 %, ... above each failure bound
FORCE_DECIMALS = 3  # trial forces are rounded to 1 mN, so that a repeated search finds its runs


@dataclass(frozen=True)
class PushVariant:
    label: str
    overrides: tuple[str, ...]


def parse_variant(text: str, presets: Presets | None = None) -> PushVariant:
    """A name of ``presets`` (default: every study's, :func:`.presets.known_presets`; ``{}``:
    none), or ``[LABEL:] KEY=VALUE[; KEY=VALUE ...]``. Raises ScenarioError listing the names."""
    text = text.strip()
    presets = known_presets() if presets is None else presets
    if text in presets:
        return PushVariant(text, tuple(presets[text]))
    label, colon, rest = text.partition(":")
    if not colon or "=" in label or not label.strip():
        label, rest = "", text
    overrides = tuple(s.strip() for s in rest.split(";") if s.strip())
    if not overrides or any("=" not in o for o in overrides):
        names = f"a preset {sorted(presets)} or " if presets else ""
        raise ScenarioError(
            f"--variant {text!r}: expected {names}[LABEL:] KEY=VALUE[; KEY=VALUE ...]"
            " (e.g. 'corrected: controller.variant=corrected')"
        )
    if not label.strip():
        keys, values = zip(*(o.split("=", 1) for o in overrides), strict=True)
        label = key_label([k.strip() for k in keys], [v.strip() for v in values])
    return PushVariant(label.strip(), overrides)


def parse_direction(text: str) -> tuple[float, float, float]:
    """``x``, ``-y``, ``+z`` or ``a,b,c`` (``[a,b,c]``) -> a unit vector (world axes)."""
    t = text.strip().lower()
    sign = -1.0 if t.startswith("-") else 1.0
    axis = t.lstrip("+-")
    if axis in _AXES:
        return tuple(sign * c for c in _AXES[axis])  # type: ignore[return-value]
    parts = [p for p in re.split(r"[,\s]+", t.strip("[]() ")) if p]
    try:
        v = [float(p) for p in parts]
    except ValueError:
        v = []
    norm = math.sqrt(sum(c * c for c in v)) if len(v) == 3 else 0.0
    if not (math.isfinite(norm) and norm > 0):
        raise ScenarioError(
            f"--direction {text!r}: expected x, y, z (optionally signed: -x) or three numbers a,b,c"
        )
    return (v[0] / norm, v[1] / norm, v[2] / norm)


def push_override(
    link: str, t_start: float, duration: float, u: Sequence[float], force: float
) -> str:
    """``pushes=[...]``: the one push of a trial (replaces the scenario's pushes)."""
    f = [round(force * c, FORCE_DECIMALS) + 0.0 for c in u]  # + 0.0: no -0.0 in the text
    push = {"link": link, "t_start": t_start, "duration": duration, "force": f, "point": [0, 0, 0]}
    return "pushes=" + json.dumps([push], separators=(",", ": "))


# ---------------------------------------------------------------------------------- search
@dataclass
class Trial:
    force: float  # [N]
    outcome: PointOutcome

    @property
    def survived(self) -> bool:
        return self.outcome.error is None and self.outcome.status == "completed"

    @property
    def decided(self) -> bool:
        return self.outcome.error is None and self.outcome.status in COMPLETE_STATUSES


@dataclass
class VariantSearch:
    """The bracket of one variant: ``lo`` survived, ``hi`` failed (None until known)."""

    variant: PushVariant
    trials: list[Trial] = field(default_factory=list)
    error: str | None = None
    note: str = ""

    def _best(self) -> tuple[Trial | None, Trial | None]:
        failed = [t for t in self.trials if t.decided and not t.survived]
        hi = min(failed, key=lambda t: t.force) if failed else None
        below = [t for t in self.trials if t.survived and (hi is None or t.force < hi.force)]
        lo = max(below, key=lambda t: t.force) if below else None
        return lo, hi

    @property
    def lo(self) -> Trial | None:
        return self._best()[0]

    @property
    def hi(self) -> Trial | None:
        return self._best()[1]

    def width(self) -> float:
        lo, hi = self._best()
        if lo is None or hi is None:
            return math.inf
        return hi.force - lo.force

    def add(self, trial: Trial) -> None:
        self.trials.append(trial)
        if not trial.decided and self.error is None:
            why = trial.outcome.error or f"the run ended {trial.outcome.status}"
            self.error = f"F = {trial.force:g} N: {why}"


@dataclass
class MaxPushRow:
    """The result of one variant."""

    label: str
    overrides: tuple[str, ...]
    max_force: float | None  # [N] the largest force survived (None: not even `low`)
    fail_force: float | None  # [N] the smallest force that failed (None: none up to max_force)
    duration: float  # [s]
    tolerance: float  # [N]
    runs: int
    survived_log: Path | None
    failed_log: Path | None
    failed_status: str | None
    note: str = ""
    error: str | None = None

    @property
    def max_impulse(self) -> float | None:
        """[N s] the impulse of the largest push survived."""
        return None if self.max_force is None else self.max_force * self.duration

    @property
    def fail_impulse(self) -> float | None:
        return None if self.fail_force is None else self.fail_force * self.duration


ProgressFn = Callable[[int, str, float, PointOutcome], None]  # round, variant, force, outcome


@dataclass
class MaxPushReport:
    scenario: Path
    link: str
    direction: tuple[float, float, float]
    duration: float
    t_start: float
    tolerance: float
    rows: list[MaxPushRow]
    out_dir: Path
    rounds: int
    searches: list[VariantSearch] = field(default_factory=list, repr=False)
    written: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> list[MaxPushRow]:
        return [r for r in self.rows if r.error is not None]

    def write(self, out_dir: str | os.PathLike[str] | None = None) -> list[Path]:
        """``max_push.csv`` and ``max_push.json``."""
        return self.table().write(out_dir or self.out_dir)

    def table(self) -> ResultTable:
        """A row per variant: the bound (force and impulse), the first failure, the runs."""
        u = ", ".join(f"{c:g}" for c in self.direction)

        def col(name: str, get: Callable[[MaxPushRow], Any], **kw: Any) -> Column:
            return Column(name, get, **kw)

        columns = [
            col("variant", lambda r: r.label, justify="left"),
            col("max_force_N", lambda r: r.max_force, header="max F [N]", show=_shown("max_force")),
            col(
                "max_impulse_Ns",
                lambda r: r.max_impulse,
                header="impulse [N s]",
                show=_shown("max_impulse"),
            ),
            col("fail_force_N", lambda r: r.fail_force, header="fails at [N]", show=_fails_at),
            col("fail_impulse_Ns", lambda r: r.fail_impulse, rich=False),
            col("fail_status", lambda r: r.failed_status or "", rich=False),
            col("tolerance_N", lambda r: r.tolerance, rich=False),
            col("runs", lambda r: r.runs, show=lambda r: str(r.runs)),
            col("survived_log", lambda r: r.survived_log or "", rich=False),
            col("failed_log", lambda r: r.failed_log or "", rich=False),
            col(
                "note",
                lambda r: r.error or r.note,
                show=lambda r: r.error or r.note,
                justify="left",
            ),
            col("overrides", lambda r: "; ".join(r.overrides), rich=False),
        ]
        meta = {
            "scenario": str(self.scenario),
            "link": self.link,
            "direction": list(self.direction),
            "duration": self.duration,
            "t_start": self.t_start,
            "tolerance_N": self.tolerance,
            "rounds": self.rounds,
        }
        searches = dict(zip((id(r) for r in self.rows), self.searches, strict=True))
        return ResultTable(
            f"max push: {self.link}, direction [{u}], {self.duration:g} s at"
            f" t = {self.t_start:g} s, tolerance {self.tolerance:g} N",
            self.rows,
            columns,
            lambda r: _row_json(r, searches[id(r)]),
            meta=meta,
            records_key="variants",
            stem="max_push",
        )


def _shown(attr: str) -> Callable[[MaxPushRow], str]:
    return lambda r: _fmt(getattr(r, attr))


def _fails_at(r: MaxPushRow) -> str:
    return _fmt(r.fail_force) + (f" ({r.failed_status})" if r.failed_status else "")


def _row_json(r: MaxPushRow, s: VariantSearch) -> dict[str, Any]:
    return {
        "label": r.label,
        "overrides": list(r.overrides),
        "max_force_N": r.max_force,
        "max_impulse_Ns": r.max_impulse,
        "fail_force_N": r.fail_force,
        "fail_impulse_Ns": r.fail_impulse,
        "fail_status": r.failed_status,
        "runs": r.runs,
        "survived_log": None if r.survived_log is None else str(r.survived_log),
        "failed_log": None if r.failed_log is None else str(r.failed_log),
        "note": r.note,
        "error": r.error,
        "trials": [
            {
                "force_N": t.force,
                "status": t.outcome.status,
                "error": t.outcome.error,
                "log": str(t.outcome.point.log_path) if t.outcome.point.valid else None,
            }
            for t in sorted(s.trials, key=lambda t: t.force)
        ],
    }


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def _plan_round(
    searches: Sequence[VariantSearch], slots: int, max_force: float, tol: float
) -> dict[int, list[float]]:
    """The forces each open search tries next (search index -> forces); empty when done."""
    plan: dict[int, list[float]] = {}
    bisect: list[int] = []
    for i, s in enumerate(searches):
        lo, hi = s.lo, s.hi
        if s.error is not None or lo is None:
            continue  # an error, or not even `low` survived: nothing to search
        if hi is None:
            if lo.force < max_force:  # expand: no failure found yet
                plan[i] = [min(max_force, 2 * lo.force if lo.force > 0 else max_force)]
        elif hi.force - lo.force > tol:
            bisect.append(i)
    if bisect:
        waves = math.ceil((len(plan) + len(bisect)) / slots)
        spare = waves * slots - len(plan) - len(bisect)
        k = {i: 1 for i in bisect}
        # the spare slots go to the brackets that need the most rounds (widest relative to tol)
        while spare > 0:
            i = max(bisect, key=lambda i: searches[i].width() / (k[i] + 1))
            k[i] += 1
            spare -= 1
        for i in bisect:
            lo_f, hi_f = searches[i].lo.force, searches[i].hi.force  # type: ignore[union-attr]
            forces = [lo_f + (hi_f - lo_f) * j / (k[i] + 1) for j in range(1, k[i] + 1)]
            plan[i] = sorted({round(f, FORCE_DECIMALS) for f in forces} - {lo_f, hi_f})
    return {i: f for i, f in plan.items() if f}


def _check_round(
    searches: Sequence[VariantSearch], verify: int, step: float
) -> dict[int, list[float]]:
    """Forces above each bracketed failure, to find a survival there (a non-monotone bound)."""
    checks = {}
    for i, s in enumerate(searches):
        lo, hi = s.lo, s.hi
        if s.error is None and lo is not None and hi is not None and verify > 0:
            tried = {t.force for t in s.trials}
            forces = [
                round(hi.force * (1 + step * j), FORCE_DECIMALS) for j in range(1, verify + 1)
            ]
            checks[i] = [f for f in forces if f not in tried]
    return {i: f for i, f in checks.items() if f}


@dataclass
class _Round:
    """One round of trials: every planned force of every open search, run together."""

    scenario: str | os.PathLike[str]
    sets: Sequence[str]
    out: Path
    push: tuple[str, float, float, tuple[float, float, float]]  # link, t_start, duration, u
    searches: Sequence[VariantSearch]
    number: int

    def run(
        self,
        engine: BatchEngine,
        plan: dict[int, list[float]],
        force: bool,
        progress: ProgressFn | None,
    ) -> None:
        points: list[SweepPoint] = []
        owners: list[tuple[int, float]] = []
        for i, forces in plan.items():
            for f in forces:
                push = push_override(*self.push, f)
                overrides = [*self.sets, *self.searches[i].variant.overrides, push]
                points.append(make_point(self.scenario, overrides, self.out))
                owners.append((i, f))

        def report(outcome: PointOutcome, done: int, total: int) -> None:
            if progress is not None:
                i, f = owners[points.index(outcome.point)]
                progress(self.number, self.searches[i].variant.label, f, outcome)

        outcomes = run_points(engine, points, force, report)
        for (i, f), outcome in zip(owners, outcomes, strict=True):
            self.searches[i].add(Trial(f, outcome))


def max_push(
    scenario: str | os.PathLike[str],
    link: str,
    direction: str | Sequence[float] = "x",
    duration: float = 0.1,
    variants: Iterable[str | PushVariant] = (),
    sets: Sequence[str] = (),
    t_start: float | None = None,
    low: float = 0.0,
    high: float = 400.0,
    tol: float = 2.0,
    max_force: float = 3200.0,
    out_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    progress: ProgressFn | None = None,
    engine: BatchEngine | None = None,
    figure: bool = True,
    formats: str | Iterable[str] = ("png",),
    verify: int = 3,
    presets: Presets | None = None,
) -> MaxPushReport:
    """Bisect every variant's largest survivable push (module docstring), write the table and
    return it. ``verify``: trials above each failure bound (VERIFY_STEP apart) that test the
    monotonicity the bisection assumes; ``presets``: the variant names ``variants`` may use
    (default: every study's, :func:`.presets.known_presets`).
    Raises ScenarioError for bad input (before any run)."""
    if duration <= 0:
        raise ScenarioError(f"--duration must be > 0 s, got {duration:g}")
    if not (0 <= low < high <= max_force) or tol <= 0:
        raise ScenarioError(
            f"need 0 <= low < high <= max_force and tol > 0; got low {low:g}, high {high:g},"
            f" max_force {max_force:g}, tol {tol:g}"
        )
    u = parse_direction(direction) if isinstance(direction, str) else _unit(direction)
    parsed = _variants(scenario, variants, presets)
    t_start, out_dir = _push_window(scenario, sets, t_start, duration, out_dir)
    out = Path(out_dir)
    searches = [VariantSearch(v) for v in parsed]
    # Every variant must be a valid scenario with a valid push (the link is checked by the run).
    for s in searches:
        p = make_point(
            scenario,
            [*sets, *s.variant.overrides, push_override(link, t_start, duration, u, high)],
            out,
        )
        if not p.valid:
            s.error = f"invalid variant: {p.error}"
    from balancectl.outputs import check_writable

    check_writable(out)  # read-only, unwritable or full: one line, before a cluster starts
    own = engine is None
    engine = engine or make_engine(workers, scheduler)
    try:
        new_round = functools.partial(_Round, scenario, sets, out, (link, t_start, duration, u))
        rounds = _search(
            new_round, searches, engine, (low, high, tol, max_force, verify), force, progress
        )
    finally:
        if own:
            engine.close()
    rows = [_row(s, duration, tol, low, max_force) for s in searches]
    report_ = MaxPushReport(
        Path(scenario).resolve(), link, u, duration, t_start, tol, rows, out, rounds, searches
    )
    report_.written = report_.write()
    if figure and any(s.trials for s in searches):
        from balancectl.analysis.plots import parse_formats, save_figures

        report_.written += save_figures(
            {"max_push": max_push_figure(report_)}, out, parse_formats(formats)
        )
    return report_


def _search(
    new_round: Callable[..., _Round],
    searches: Sequence[VariantSearch],
    engine: BatchEngine,
    bounds: tuple[float, float, float, float, int],
    force: bool,
    progress: ProgressFn | None,
) -> int:
    """The rounds of the search (module docstring) on ``engine``: ``low`` and ``high``, then
    expansion and bisection until every bracket is within ``tol``, then the ``verify`` checks;
    ``bounds`` = (low, high, tol, max_force, verify); ``new_round(searches, number)`` makes a
    round. Returns the number of rounds."""
    low, high, tol, max_force, verify = bounds
    rounds = 0
    plan = {i: [low, high] for i, s in enumerate(searches) if s.error is None}
    while plan:
        rounds += 1
        new_round(searches, rounds).run(engine, plan, force, progress)
        plan = _plan_round(searches, engine.slots(), max_force, tol)
    checks = _check_round(searches, int(verify), VERIFY_STEP)
    if checks:
        rounds += 1
        new_round(searches, rounds).run(engine, checks, force, progress)
    return rounds


def _variants(
    scenario: str | os.PathLike[str],
    variants: Iterable[str | PushVariant],
    presets: Presets | None,
) -> list[PushVariant]:
    """The variants parsed (the scenario as it is when there is none); labels must differ."""
    parsed = [v if isinstance(v, PushVariant) else parse_variant(v, presets) for v in variants]
    if not parsed:
        parsed = [PushVariant(Path(scenario).stem, ())]
    labels = [v.label for v in parsed]
    if len(set(labels)) != len(labels):
        raise ScenarioError(f"--variant: a label is given twice ({labels})")
    return parsed


def _push_window(
    scenario: str | os.PathLike[str],
    sets: Sequence[str],
    t_start: float | None,
    duration: float,
    out_dir: str | os.PathLike[str] | None,
) -> tuple[float, str | os.PathLike[str]]:
    """(t_start, out_dir) with their defaults from the scenario (its first push's start, else
    1 s; ``results/<name>/max-push``); the push must end within the run."""
    from balancectl.scenario import load_scenario

    base = load_scenario(Path(scenario), list(sets))  # a bad file or --set fails here
    if t_start is None:
        t_start = float(base.scenario.pushes[0].t_start) if base.scenario.pushes else 1.0
    if t_start + duration > base.scenario.duration:
        raise ScenarioError(
            f"the push ({duration:g} s at t = {t_start:g} s) ends after the run"
            f" (duration {base.scenario.duration:g} s)"
        )
    if out_dir is None:
        from balancectl.paths import results_dir

        out_dir = results_dir() / base.scenario.name / "max-push"
    return t_start, out_dir


def _unit(v: Sequence[float]) -> tuple[float, float, float]:
    return parse_direction(",".join(str(float(c)) for c in v))


def _row(s: VariantSearch, duration: float, tol: float, low: float, max_force: float) -> MaxPushRow:
    lo, hi = s.lo, s.hi
    notes = []
    if s.error is None:
        if lo is None:
            notes.append(f"does not survive the lowest force ({low:g} N)")
        elif hi is None:
            notes.append(f"survives up to max_force ({max_force:g} N): no failure found")
        else:
            notes.append(f"bracket {hi.force - lo.force:.3g} N (tolerance {tol:g} N)")
        contradictions = [
            t for t in s.trials if t.survived and hi is not None and t.force > hi.force
        ]
        if contradictions and hi is not None:
            fs = ", ".join(f"{t.force:g}" for t in contradictions)
            notes.append(f"not monotone: survived {fs} N above the failure at {hi.force:g} N")
    return MaxPushRow(
        s.variant.label,
        s.variant.overrides,
        None if lo is None else lo.force,
        None if hi is None else hi.force,
        duration,
        tol,
        len(s.trials),
        None if lo is None else lo.outcome.point.log_path,
        None if hi is None else hi.outcome.point.log_path,
        None if hi is None else hi.outcome.status,
        "; ".join(notes),
        s.error,
    )


def max_push_figure(report: MaxPushReport) -> Any:
    """Every trial of every variant on a force axis: survived (green) or not (red), the bound."""
    from balancectl.analysis import plots

    fig = plots.new_figure(9.0, 1.6 + 0.7 * len(report.searches))
    ax = fig.subplots()
    for k, (s, r) in enumerate(zip(report.searches, report.rows, strict=True)):
        ok = [t.force for t in s.trials if t.survived]
        bad = [t.force for t in s.trials if t.decided and not t.survived]
        ax.plot(
            ok, [k] * len(ok), "o", color="tab:green", ms=6, label="survived" if k == 0 else None
        )
        ax.plot(
            bad,
            [k] * len(bad),
            "x",
            color=plots.FALL_COLOR,
            ms=7,
            mew=2,
            label="fell / diverged" if k == 0 else None,
        )
        if r.max_force is not None:
            ax.plot([r.max_force], [k], "|", color="black", ms=18, mew=2)
            ax.annotate(
                f"{r.max_force:.4g} N ({r.max_impulse:.3g} N s)",
                (r.max_force, k),
                textcoords="offset points",
                xytext=(4, 8),
                fontsize=8,
            )
    ax.set_yticks(range(len(report.rows)), [r.label for r in report.rows])
    ax.set_ylim(-0.6, len(report.rows) - 0.4)
    ax.set_xlabel(f"push force on {report.link} [N] ({report.duration:g} s)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    u = ", ".join(f"{c:g}" for c in report.direction)
    fig.suptitle(f"Largest push survived: {report.scenario.name}, direction [{u}]")
    return fig
