"""Variants of a scenario, as ``compare --vary`` and ``--ensemble`` make them, and the runner task
that runs one (:func:`run_variant`, a :class:`balancectl.experiments.engine.Task` function).

Each ``--vary KEY=v1,v2,...`` gives one value list (commas inside ``[...]`` or ``{...}`` do not
split: ``pushes.0.force=[20,0,0],[40,0,0]``); several ``--vary`` make their Cartesian product.
The key ``preset`` names presets (``--vary preset=classical,ramv``, as ``compare --preset`` gives):
each value stands for that preset's overrides (:mod:`.presets`; an unknown name lists the known
ones). A variant is the scenario file with ``--set`` overrides, then its own ``KEY=value`` assignments;
every variant is validated before any is run (:func:`plan_variants`). A worker gets only the
scenario path, the override strings and the log path, and calls :func:`balancectl.runner.run`.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any

from balancectl.errors import BalancectlError, ScenarioError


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
    cached: bool = False  # taken from the run cache (its log already there), not run
    same_as: Path | None = None  # a copy of the log of this same run planned at another path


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


PRESET_KEY = "preset"  # --vary preset=NAME,...: each value a preset's overrides (compare --preset)


def _assignment(key: str, value: str) -> tuple[str, ...]:
    """The overrides of one ``--vary`` value: ``KEY=value``, or a preset's (key ``preset``)."""
    if key == PRESET_KEY:
        from balancectl.experiments.presets import expand_preset

        return expand_preset(value)
    return (f"{key}={value}",)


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
        overrides = (*sets, *(o for k, v in combo for o in _assignment(k, v)))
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


def run_variant(scenario: str, overrides: tuple[str, ...], log_path: str, force: bool) -> dict:
    """The task of one variant (in a worker): run it, return plain data (status, error, wall
    time [s]); a BalancectlError is returned as the error, anything else raises (the engine
    reports it)."""
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    try:
        result = run(load_scenario(scenario, list(overrides)), Path(log_path), force)
    except BalancectlError as exc:
        return {"status": None, "error": str(exc), "wall_time": math.nan}
    return {"status": result.status, "error": None, "wall_time": result.wall_time}
