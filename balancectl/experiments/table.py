"""The one result table of ``compare``, ``sweep`` and ``max-push``: rich, CSV and JSON from one place.

    table = ResultTable("sweep: 6 point(s)", records, columns, json_record=point_json,
                        meta={"scenario": ...}, records_key="points")
    table.write(out, "sweep")          # sweep.csv, sweep.json
    console.print(table.to_rich())

A table is a list of *records* (any objects: a run, a sweep point, a max-push variant) and the
:class:`Column` s that read a cell from a record. CSV has a row per record and a column per CSV
column (``transposed``: the other way round, a row per column, headed by the ``header_column``'s
values: ``compare.csv``); JSON is ``meta`` then ``records_key`` -> each record's ``json_record``;
rich shows the rich columns (at most ``max_rows`` records). Every cell comes from the record as it
was read from its log: in JSON a NaN is ``null``, in CSV ``nan`` and every float is ``repr`` (it
reads back exactly).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# The order of the first metrics; any other metric follows, sorted.
METRIC_ORDER = (
    "status",
    "t_end",
    "fell",
    "fall_time",
    "joint_error_norm_end",
    "joint_error_norm_max",
    "com_error_rms",
    "com_error_max",
    "settle_time",
    "momentum_error_rms",
    "momentum_linear_error_rms",
    "momentum_angular_error_rms",
    "cop_margin_min",
    "recovery_time",
    "real_time_factor",
    "wall_time",
)


def ordered_metrics(names: set[str]) -> list[str]:
    """``names`` in METRIC_ORDER, then the others sorted."""
    first = [k for k in METRIC_ORDER if k in names]
    return first + sorted(names - set(first))


def json_value(v: Any) -> Any:
    """A value as JSON data: non-finite floats as None, numpy values as lists or numbers."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "tolist"):
        return json_value(v.tolist())
    if isinstance(v, list):
        return [json_value(x) for x in v]
    if isinstance(v, dict):
        return {k: json_value(x) for k, x in v.items()}
    return v


def csv_value(v: Any) -> str:
    """A value as CSV text: '' for None, ``repr`` of a float (it reads back exactly)."""
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def rich_cell(metric: str, v: Any) -> str:
    """A value for a rich table cell: ``n/a`` where the metric does not apply (missing or NaN),
    4 significant digits, status in colour (the units are in the row's or column's label)."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "[red]yes[/red]" if (v and metric == "fell") else ("yes" if v else "no")
    if isinstance(v, float):
        return "n/a" if math.isnan(v) else f"{v:.4g}"
    if metric == "status" and v != "completed":
        return f"[red]{v}[/red]"
    return str(v)


def _with_units(label: str) -> str:
    """A metric's row label with its units (``cop_margin_min [m]``, the bracket escaped from rich's
    markup); other labels as they are."""
    from rich.markup import escape

    from balancectl.log.metric_units import metric_units

    units = metric_units(label)
    return escape(f"{label} [{units}]") if units else label


@dataclass(frozen=True)
class Column:
    """One column: its name (CSV header, rich header unless ``header``), how to read the cell from
    a record, where it appears, and the rich text of a record's cell (``show``; default
    :func:`rich_cell` of the value)."""

    name: str
    get: Callable[[Any], Any]
    header: str | None = None
    csv: bool = True
    rich: bool = True
    show: Callable[[Any], str] | None = None
    justify: str = "right"

    def text(self, record: Any) -> str:
        if self.show is not None:
            return self.show(record)
        return rich_cell(self.name, self.get(record))


@dataclass
class ResultTable:
    """Records and the columns that read them (module docstring)."""

    title: str
    records: Sequence[Any]
    columns: Sequence[Column]
    json_record: Callable[[Any], dict[str, Any]]
    meta: dict[str, Any] = field(default_factory=dict)
    records_key: str = "rows"
    transposed: bool = False
    header_column: str = ""  # transposed: the column whose values head the record columns
    corner: str = "metric"  # transposed: the first header cell
    max_rows: int | None = None  # rich: the records shown (the rest counted in the caption)
    stem: str = "table"  # write(): <stem>.csv and <stem>.json

    def column(self, name: str) -> list[Any]:
        """Every record's value of the column ``name``."""
        (col,) = [c for c in self.columns if c.name == name]
        return [col.get(r) for r in self.records]

    def to_json_data(self) -> dict[str, Any]:
        records = [json_value(self.json_record(r)) for r in self.records]
        return {**json_value(self.meta), self.records_key: records}

    def to_csv_text(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        cols = [c for c in self.columns if c.csv]
        if self.transposed:
            (head,) = [c for c in self.columns if c.name == self.header_column]
            writer.writerow([self.corner, *(csv_value(head.get(r)) for r in self.records)])
            for c in cols:
                writer.writerow([c.name, *(csv_value(c.get(r)) for r in self.records)])
        else:
            writer.writerow([c.name for c in cols])
            for r in self.records:
                writer.writerow([csv_value(c.get(r)) for c in cols])
        return buf.getvalue()

    def write(self, out_dir: str | os.PathLike[str], stem: str | None = None) -> list[Path]:
        """``<stem>.csv`` and ``<stem>.json`` in ``out_dir`` (made if needed)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        stem = stem or self.stem
        csv_path, json_path = out / f"{stem}.csv", out / f"{stem}.json"
        csv_path.write_text(self.to_csv_text(), encoding="utf-8")
        text = json.dumps(self.to_json_data(), indent=2, allow_nan=False)
        json_path.write_text(text + "\n", encoding="utf-8")
        return [csv_path, json_path]

    def to_rich(self) -> Any:
        from rich.table import Table

        table = Table(title=self.title)
        cols = [c for c in self.columns if c.rich]
        shown = list(self.records[: self.max_rows] if self.max_rows else self.records)
        if self.transposed:
            (head,) = [c for c in self.columns if c.name == self.header_column]
            table.add_column(self.corner, style="bold")
            for r in shown:
                table.add_column(str(head.get(r)), justify="right", overflow="fold")
            for c in cols:
                table.add_row(_with_units(c.header or c.name), *(c.text(r) for r in shown))
        else:
            for c in cols:
                table.add_column(c.header or c.name, justify=c.justify, overflow="fold")  # type: ignore[arg-type]
            for r in shown:
                table.add_row(*(c.text(r) for c in cols))
        if len(shown) < len(self.records):
            more = len(self.records) - len(shown)
            table.caption = f"... {more} more in {self.stem}.csv"
        return table
