"""The controllers' gain blocks resolved by one helper (controllers/base.py required_gain): a gain
the scenario leaves null and the robot's YAML has no default for is an error naming the key and
the YAML entry that would give it, for the momentum and the RAM/V controllers alike."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.controllers import controller_settings, momentum_setup, ramv_setup
from balancectl.controllers.base import required_gain
from balancectl.controllers.momentum_settings import MomentumGainSettings
from balancectl.controllers.ramv_settings import RamvGainSettings
from balancectl.errors import ScenarioError


def test_a_missing_gain_names_the_robots_default(icub):
    full = controller_settings(icub, {"type": "momentum"}).gains
    with pytest.raises(ScenarioError, match=r"controller\.gains\.kp_ang: no value, and robot icub "
                       r"has no default \(models/icub\.yaml defaults\.momentum\.kp_ang\)"):  # fmt: skip
        momentum_setup.resolve_gains(icub, full.model_copy(update={"kp_ang": None}), "classical")
    ramv = controller_settings(icub, {"type": "ramv"}).gains
    for key in ("k_of", "k_limits"):
        with pytest.raises(ScenarioError, match=rf"gains\.{key}: .*defaults\.ramv\.{key}\)"):
            ramv_setup.resolve_gains(ramv.model_copy(update={key: None}), "icub")


def test_required_gain_broadcasts_as_the_controllers_read_it(icub):
    """A scalar to every joint, a joint-name mapping in the robot's order, the RAM/V limit
    gain a float; the resolved blocks hold the robot's defaults."""
    names = list(icub.config.joints)
    gains = MomentumGainSettings(kp_postural={j: float(i + 1) for i, j in enumerate(names)})
    np.testing.assert_array_equal(
        required_gain(gains, "kp_postural", icub.n, "icub", "momentum", names),
        np.arange(1, icub.n + 1, dtype=float),
    )
    resolved = ramv_setup.resolve_gains(controller_settings(icub, {"type": "ramv"}).gains, "icub")
    assert resolved.k_limits == float(icub.config.gains("ramv")["k_limits"])
    # a mapping where the gain is not per joint (the schema refuses it first; the helper too)
    block = RamvGainSettings.model_construct(k_pc={"x": 1.0})
    with pytest.raises(ScenarioError, match=r"controller\.gains\.k_pc: a per-joint mapping"):
        required_gain(block, "k_pc", 3, "icub", "ramv")
