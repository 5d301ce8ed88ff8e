"""scenarios/nava_authors_two_feet.yaml on the authors' plant (issue 21): their 100 Hz controller
and the 2016 Gazebo iCub's 1 N m s/rad joint damping, uncompensated. With the damping the
classical law and the authors_matlab form stand on both engines; with plant.joint_damping=0 each
diverges (measured over 10 s: PyBullet at 1.2-1.9 s, MuJoCo at 1.3-2.6 s; with the damping all
complete 10 s at RMS |H~| 0.20-0.21, `balancectl run scenarios/nava_authors_two_feet.yaml --set
duration=10`). CI-sized: 3 s, past every undamped divergence."""

from __future__ import annotations

import pytest

from balancectl.runner import run
from balancectl.scenario import load_scenario
from tests.test_runner import SCENARIOS

DURATION = 3.0  # [s]: the latest undamped divergence measured is 2.63 s (MuJoCo, authors_matlab)
FORMS = {
    "classical": ["controller.variant=classical"],
    "authors_matlab": ["controller.postural=authors_matlab"],
}


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
@pytest.mark.parametrize("form", list(FORMS))
def test_the_authors_damping_holds_their_100_hz_controller(tmp_path, engine, form):
    sets = [f"duration={DURATION}", f"plant.engine={engine}", *FORMS[form]]
    path = SCENARIOS / "nava_authors_two_feet.yaml"
    loaded = load_scenario(path, sets)
    sc = loaded.scenario
    assert sc.control_rate == 100.0 and sc.plant.joint_damping == 1.0
    assert sc.controller.compensate_joint_damping is False
    damped = run(loaded, out=tmp_path / "damped.h5")
    assert damped.status == "completed", damped.reason
    assert damped.metrics["momentum_error_rms"] < 0.3
    assert damped.metrics["joint_error_norm_max"] < 1.0
    undamped = run(load_scenario(path, [*sets, "plant.joint_damping=0"]), out=tmp_path / "d0.h5")
    assert undamped.status == "diverged", (undamped.status, undamped.t_end)
    assert undamped.t_end < DURATION
