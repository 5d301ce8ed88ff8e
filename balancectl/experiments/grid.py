"""The grid of a sweep: ``--grid KEY=v1,v2,...`` or ``KEY=start:stop:step`` (an inclusive numeric
range), and the sweep file (YAML) that holds the same: ``scenario`` (relative to the file), ``set``,
``grid`` (key -> list of YAML values), ``workers``, ``scheduler``, ``out``, ``plots``, ``x``, ``y``
(:func:`load_sweep_file`). Commas inside ``[...]``/``{...}`` do not split, as for ``compare
--vary``."""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from balancectl.errors import ScenarioError
from balancectl.experiments.variants import parse_vary

_RANGE = re.compile(r"^\s*(-?[0-9.eE+-]+)\s*:\s*(-?[0-9.eE+-]+)\s*:\s*([0-9.eE+-]+)\s*$")


# ------------------------------------------------------------------------------------ grid
@dataclass(frozen=True)
class GridAxis:
    """One axis of the grid: a dotted scenario key and its values as YAML text."""

    key: str
    values: tuple[str, ...]


def _number_text(x: float) -> str:
    """A range value as short text: 20 rather than 20.0, 0.1 rather than 0.10000000000000001."""
    r = round(x, 12)
    return str(int(r)) if float(r).is_integer() else repr(r)


def parse_grid(text: str) -> GridAxis:
    """``KEY=v1,v2,...`` or ``KEY=start:stop:step`` (inclusive, numeric) -> GridAxis.
    Raises ScenarioError on bad syntax."""
    key, equals, rest = text.partition("=")
    match = _RANGE.match(rest) if equals else None
    if match is None:
        key, values = parse_vary(text)
        return GridAxis(key, tuple(values))
    try:
        start, stop, step = (float(g) for g in match.groups())
    except ValueError:
        raise ScenarioError(f"--grid {text!r}: expected KEY=start:stop:step numbers") from None
    if step <= 0 or stop < start:
        raise ScenarioError(
            f"--grid {text!r}: a range start:stop:step needs step > 0 and stop >= start"
        )
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    return GridAxis(key.strip(), tuple(_number_text(start + i * step) for i in range(n)))


def value_text(value: Any) -> str:
    """A YAML value of a sweep file as override text (JSON is YAML: ``"off"`` stays a string)."""
    return json.dumps(value, separators=(",", ":"))


def value_label(text: str) -> str:
    """The value as shown in tables and on axes: the text without JSON quotes."""
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return text[1:-1]
    return text


# ------------------------------------------------------------------------------ sweep file
@dataclass(frozen=True)
class SweepSpec:
    """A sweep as a file or the command line gives it (paths as given)."""

    scenario: Path
    grid: tuple[GridAxis, ...] = ()
    sets: tuple[str, ...] = ()
    workers: int | None = None
    scheduler: str | None = None
    out: Path | None = None
    plots: tuple[str, ...] = ()
    x: str | None = None
    y: str | None = None


_FILE_KEYS = ("scenario", "set", "grid", "workers", "scheduler", "out", "plots", "x", "y")


def is_sweep_file(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a YAML mapping with a ``grid`` key (a scenario has none). Read as
    the scenario loader reads (a regular file, its size and node caps): anything else is not a
    sweep file, and the loader then names what is wrong with it."""
    from balancectl.scenario import parse_yaml
    from balancectl.scenario.yaml_reader import read_capped

    try:
        data, _ = parse_yaml(read_capped(Path(path), str(path)), str(path))
    except ScenarioError:
        return False
    return isinstance(data, dict) and "grid" in data


def load_sweep_file(path: str | os.PathLike[str]) -> SweepSpec:
    """Read a sweep file (module docstring). Raises ScenarioError with the file and key."""
    from balancectl.scenario import parse_yaml
    from balancectl.scenario.loader import display_path

    path = Path(path)
    where = display_path(path)
    from balancectl.scenario.yaml_reader import read_capped

    text = read_capped(path, where)  # a regular file, at most MAX_FILE_BYTES, never blocks
    data, lines = parse_yaml(text, where)

    def bad(key: str, message: str) -> ScenarioError:
        line = lines.get((key,), (where, None))[1] if key else None
        return ScenarioError(f"{where}:{line or '?'} {key}: {message}")

    if not isinstance(data, dict):
        raise bad("", "expected a mapping with scenario and grid")
    unknown = sorted(set(data) - set(_FILE_KEYS), key=str)
    if unknown:
        raise bad(str(unknown[0]), f"unknown key; valid keys: {list(_FILE_KEYS)}")
    if not isinstance(data.get("scenario"), str) or not data["scenario"]:
        raise bad("scenario", "expected the scenario file (relative to this file)")
    grid = data.get("grid")
    if not isinstance(grid, dict) or not grid:
        raise bad("grid", "expected a mapping KEY: [value, ...] with at least one key")
    axes = []
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise bad("grid", f"{key}: expected a non-empty list of values, got {values!r}")
        texts = tuple(value_text(v) for v in values)
        if len(set(texts)) != len(texts):
            raise bad("grid", f"{key}: a value is repeated")
        axes.append(GridAxis(str(key), texts))
    sets = data.get("set") or []
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        raise bad("set", "expected a list of KEY=VALUE strings")
    workers = data.get("workers")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise bad("workers", f"expected a whole number >= 1, got {workers!r}")
    plots = data.get("plots") or []
    if not isinstance(plots, list) or not all(isinstance(p, str) for p in plots):
        raise bad("plots", "expected a list of metric names")
    for key in ("scheduler", "out", "x", "y"):
        if data.get(key) is not None and not isinstance(data[key], str):
            raise bad(key, f"expected a string, got {data[key]!r}")
    out = data.get("out")
    return SweepSpec(
        scenario=Path(os.path.normpath(path.parent / data["scenario"])),
        grid=tuple(axes),
        sets=tuple(sets),
        workers=workers,
        scheduler=data.get("scheduler"),
        out=Path(os.path.normpath(path.parent / out)) if out else None,
        plots=tuple(plots),
        x=data.get("x"),
        y=data.get("y"),
    )
