"""Where balancectl finds its robot descriptions and scenarios.

``models/`` and ``scenarios/`` live beside the package in the source tree (the Makefile installs the
project in editable mode). ``BALANCECTL_MODELS`` overrides the models folder, ``BALANCECTL_RESULTS``
the default results folder (the tests point it into their ``tmp_path``).
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def models_dir() -> Path:
    """The folder of ``<robot>.yaml`` files."""
    env = os.environ.get("BALANCECTL_MODELS")
    return Path(env) if env else REPO_ROOT / "models"


def scenarios_dir() -> Path:
    """The folder of the shipped scenarios."""
    return REPO_ROOT / "scenarios"


def results_dir() -> Path:
    """Where runs go by default."""
    env = os.environ.get("BALANCECTL_RESULTS")
    return Path(env) if env else REPO_ROOT / "results"


def available_robots() -> list[str]:
    """Robot names: the stems of the YAML files in ``models_dir()``."""
    return sorted(p.stem for p in models_dir().glob("*.yaml"))
