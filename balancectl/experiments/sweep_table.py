"""The table of a sweep: a row per point, every number read from the point's log (``/metrics``,
``/status``), never from a worker's return value; ``survived`` is status ``completed``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from balancectl.errors import BalancectlError, shorten
from balancectl.experiments.grid import value_label
from balancectl.experiments.points import FAILED, PointOutcome, SweepPlan, short_names
from balancectl.experiments.table import Column, ResultTable, ordered_metrics

ERROR_CHARS = 160  # [characters] a point's error in the table and the summary


# ----------------------------------------------------------------------------------- table
@dataclass
class SweepRow:
    """One point of the table: grid values, how it ended, and its log's /metrics."""

    index: int
    id: str
    values: dict[str, str]  # key -> value text
    status: str
    reason: str
    error: str | None
    log: Path | None
    metrics: dict[str, Any]
    overrides: tuple[str, ...] = ()

    def value(self, metric: str) -> Any:
        """A metric, or ``survived`` (status completed; None for a point without a log)."""
        if metric == "survived":
            return None if self.log is None else self.status == "completed"
        return self.metrics.get(metric)


@dataclass
class SweepRows:
    """Every point's parameters and metrics, a row per point; :meth:`table` is their ResultTable."""

    keys: list[str]
    rows: list[SweepRow]
    scenario: str = ""
    metric_names: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.metric_names:
            self.metric_names = ordered_metrics(
                {k for r in self.rows for k in r.metrics} - {"status"}
            )

    def column(self, metric: str) -> list[Any]:
        return [r.value(metric) for r in self.rows]

    def table(self, max_rows: int = 60) -> ResultTable:
        """``sweep.csv`` (a row per point), ``sweep.json`` and the rich table (key values, status,
        three metrics, id or error; at most ``max_rows`` points)."""
        names = short_names(self.keys)
        shown = [
            m for m in ("joint_error_norm_max", "com_error_rms", "t_end") if m in self.metric_names
        ]
        columns = [
            Column("index", lambda r: r.index, rich=False),
            Column("id", lambda r: r.id, rich=False),
            *(Column(k, _grid_value(k), header=n) for k, n in zip(self.keys, names, strict=True)),
            Column("status", lambda r: r.status, justify="left"),
            Column("reason", lambda r: r.error or r.reason, rich=False),
            Column("log", lambda r: "" if r.log is None else str(r.log), rich=False),
            Column("survived", lambda r: r.value("survived"), rich=False),
            *(Column(m, _metric_of(m), rich=m in shown) for m in self.metric_names),
            Column("id / error", lambda r: r.error or r.id, csv=False, justify="left"),
        ]
        return ResultTable(
            f"sweep: {len(self.rows)} point(s), /metrics of each log",
            self.rows,
            columns,
            _row_json,
            meta={
                "scenario": self.scenario,
                "keys": list(self.keys),
                "metrics": ["survived", *self.metric_names],
            },
            records_key="points",
            max_rows=max_rows,
            stem="sweep",
        )


def _grid_value(key: str) -> Callable[[SweepRow], str]:
    return lambda r: value_label(r.values.get(key, ""))


def _metric_of(metric: str) -> Callable[[SweepRow], Any]:
    return lambda r: r.metrics.get(metric)


def _param(key: str, text: str) -> Any:
    """A grid value as JSON data (its YAML value; the text when it does not parse)."""
    from balancectl.scenario import parse_override

    try:
        return parse_override(f"{key}={text}").value
    except BalancectlError:
        return text


def _row_json(r: SweepRow) -> dict[str, Any]:
    return {
        "index": r.index,
        "id": r.id,
        "params": {k: _param(k, v) for k, v in r.values.items()},
        "overrides": list(r.overrides),
        "status": r.status,
        "reason": r.reason,
        "error": r.error,
        "log": None if r.log is None else str(r.log),
        "survived": r.value("survived"),
        "metrics": r.metrics,
    }


def read_table(plan: SweepPlan, outcomes: Sequence[PointOutcome]) -> SweepRows:
    """The table: every number from each point's log (``/metrics``, ``/status``)."""
    from balancectl.log import RunLog

    rows = []
    for o in outcomes:
        p = o.point
        status, reason, metrics, log = o.table_status, o.reason, {}, None
        if o.error is not None:  # a dead worker's message runs to hundreds of characters
            o.error = shorten(o.error, ERROR_CHARS)
        # A log, even of a task that failed (its worker died), says how the run ended: the
        # table shows its status (``interrupted`` for a killed worker), the error beside it.
        if p.valid and p.log_path is not None and p.log_path.is_file():
            try:
                with RunLog(p.log_path) as run_log:
                    status, reason, metrics = run_log.status, run_log.reason, run_log.metrics
                log = p.log_path
            except BalancectlError as exc:
                if o.error is None:
                    status, o.error = FAILED, f"unreadable log: {shorten(exc, ERROR_CHARS)}"
        rows.append(
            SweepRow(
                p.index,
                p.id,
                dict(p.assignments),
                status,
                reason,
                o.error,
                log,
                metrics,
                p.overrides,
            )
        )
    return SweepRows([a.key for a in plan.axes], rows, str(plan.scenario))
