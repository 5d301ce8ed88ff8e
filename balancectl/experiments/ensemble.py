"""``compare --ensemble N``: each variant's N seeded members summarised, metric by metric, as
median and range of what their logs' ``/metrics`` say (``compare_ensemble.json`` and ``.csv``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from balancectl.experiments.table import Column, ResultTable
from balancectl.experiments.variants import VariantOutcome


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


def ensemble_stats(table: Any, outcomes: Sequence[VariantOutcome]) -> list[EnsembleStats]:
    """The table's runs grouped by variant (members of one ensemble), in the variants' order;
    ``table``: the compare's :class:`~balancectl.experiments.compare.CompareRuns`."""
    by_path = {str(r.path): r for r in table.entries}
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


def ensemble_table(ensembles: Sequence[EnsembleStats]) -> ResultTable:
    """The ensembles' ResultTable: a row per metric ("median [min, max]"), a column per variant;
    JSON: every metric's median, range and members' values."""
    metrics = list(ensembles[0].values) if ensembles else []
    columns = [
        Column("name", lambda e: f"{e.label} (N={e.n})", csv=False, rich=False),
        *(Column(m, _text_of(m, ".6g"), show=_text_of(m, ".4g")) for m in metrics),
    ]
    return ResultTable(
        "ensembles: median [min, max] of each log's /metrics",
        list(ensembles),
        columns,
        lambda e: _ensemble_json(e, metrics),
        records_key="variants",
        transposed=True,
        header_column="name",
        stem="compare_ensemble",
    )


def _text_of(metric: str, fmt: str) -> Any:
    return lambda e: e.text(metric, fmt)


def _ensemble_json(e: EnsembleStats, metrics: Sequence[str]) -> dict[str, Any]:
    return {
        "label": e.label,
        "n": e.n,
        "logs": [str(p) for p in e.paths],
        "status": e.summary("status"),
        "metrics": {
            m: {**e.summary(m), "values": list(e.values[m])} for m in metrics if m != "status"
        },
    }


def write_ensembles(ensembles: Sequence[EnsembleStats], out: Path) -> list[Path]:
    """``compare_ensemble.json`` and ``compare_ensemble.csv`` (json first)."""
    if not ensembles:
        return []
    csv_path, json_path = ensemble_table(ensembles).write(out)
    return [json_path, csv_path]
