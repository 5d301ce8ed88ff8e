"""Shared fixtures: every test inside its tmp_path, the iCub model (loaded once) and a seeded random
generator."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.model.robot import Robot, load_robot


@pytest.fixture(autouse=True)
def _inside_tmp_path(tmp_path, monkeypatch) -> None:
    """Every test runs in its own ``tmp_path`` and sends default-located runs there: nothing a test
    writes lands in the repository (``odd/`` and ``wide/`` once did)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("BALANCECTL_RESULTS", str(tmp_path / "results"))


@pytest.fixture(scope="session")
def icub() -> Robot:
    return load_robot("icub")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20161021)


# The longest test files first (seconds each in `pytest -n 2 --durations=0`), so that under
# `make test`'s `-n auto --dist loadfile` the two workers start on them and no long file is left to
# run alone at the end. Only the order changes; every test still runs.
LONGEST_FIRST = (
    "test_demo.py",
    "test_ramv.py",
    "test_nava_forms_pybullet.py",
    "test_runner.py",
    "test_tsid.py",
    "test_plugins.py",
    "test_replay.py",
    "test_sweep.py",
    "test_maxpush.py",
    "test_report.py",
    "test_render.py",
    "test_wheel.py",
)


def pytest_collection_modifyitems(config, items) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: file order kept
