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
