"""Named variants (*presets*): a name -> the ``--set`` overrides that make it, kept as data.

    from balancectl.experiments.presets import known_presets
    known_presets()["corrected"]     # ("controller.variant=corrected",)

A study keeps its controllers' presets in ``presets.yaml`` beside its code
(``balancectl/studies/<paper>/presets.yaml``); this module reads those files as data and imports
no study (the tool's layers stay below the studies: ``tests/test_layers.py``), so ``max-push
--variant NAME`` and ``compare --preset NAME`` know every study's names. A file maps each name to
``{overrides: [KEY=VALUE, ...], description: text}``. A name given by two files, a file that is
not such a mapping, or an override without ``=`` is an error naming the file and the name.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import yaml

from balancectl.errors import ScenarioError

# Where the studies' preset files are (data only: nothing here imports balancectl.studies).
STUDIES_DIR = Path(__file__).resolve().parents[1] / "studies"
PRESET_FILE = "presets.yaml"


@dataclass(frozen=True)
class Preset:
    """One named variant: its overrides (applied after ``--set``) and the file it comes from."""

    name: str
    overrides: tuple[str, ...]
    description: str
    source: Path


def read_preset_file(path: str | os.PathLike[str]) -> dict[str, Preset]:
    """The presets of one ``presets.yaml``. Raises ScenarioError naming the file and the entry."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{path}: cannot read the presets: {exc}") from exc
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: expected a mapping NAME -> {{overrides: [...]}}")
    presets: dict[str, Preset] = {}
    for name, entry in data.items():
        overrides = entry.get("overrides") if isinstance(entry, dict) else None
        if (
            not isinstance(name, str)
            or not isinstance(overrides, list)
            or not overrides
            or not all(isinstance(o, str) and "=" in o for o in overrides)
        ):
            raise ScenarioError(
                f"{path}: preset {name!r}: expected {{overrides: [KEY=VALUE, ...], "
                f"description: text}}, got {entry!r}"
            )
        description = str(entry.get("description", "")).strip()
        presets[name] = Preset(name, tuple(overrides), description, path)
    return presets


def merge_presets(files: Iterable[str | os.PathLike[str]]) -> dict[str, Preset]:
    """Every file's presets; a name in two files is an error naming both."""
    merged: dict[str, Preset] = {}
    for file in files:
        for name, preset in read_preset_file(file).items():
            if name in merged:
                raise ScenarioError(
                    f"preset {name!r} is defined twice: {merged[name].source} and {preset.source}"
                )
            merged[name] = preset
    return merged


@lru_cache(maxsize=1)
def _studies_presets() -> dict[str, Preset]:
    return merge_presets(sorted(STUDIES_DIR.glob(f"*/{PRESET_FILE}")))


def known_presets() -> dict[str, tuple[str, ...]]:
    """Every study's presets, name -> overrides (read once per process)."""
    return {name: p.overrides for name, p in _studies_presets().items()}


def expand_preset(name: str, presets: Mapping[str, Sequence[str]] | None = None) -> tuple[str, ...]:
    """The overrides of preset ``name`` (of ``presets``, default :func:`known_presets`); an
    unknown name raises ScenarioError listing the known ones."""
    presets = known_presets() if presets is None else presets
    if name not in presets:
        raise ScenarioError(f"unknown preset {name!r}; known presets: {', '.join(sorted(presets))}")
    return tuple(presets[name])
