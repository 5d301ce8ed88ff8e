"""Shared fixtures: the iCub model (loaded once) and a seeded random generator."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.model.robot import Robot, load_robot


@pytest.fixture(scope="session")
def icub() -> Robot:
    return load_robot("icub")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20161021)
