"""`balancectl render`: an offscreen replay of a real (short) run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from balancectl.analysis import render
from balancectl.cli import app
from balancectl.errors import BalancectlError
from balancectl.log import RunLog
from balancectl.model.robot import load_robot
from balancectl.model.state import RobotState
from balancectl.runner import run
from balancectl.scenario import load_scenario
from balancectl.sim.pybullet_plant import PyBulletScene, _relocate_meshes

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SIZE = (160, 120)


@pytest.fixture(scope="module")
def pushed(tmp_path_factory) -> Path:
    """The posture baseline pushed with 100 N from 0.1 s to 0.2 s, 0.5 s long."""
    overrides = ["duration=0.5", "pushes.0.t_start=0.1", "pushes.0.force=[100,0,0]"]
    out = tmp_path_factory.mktemp("render") / "run"
    return run(load_scenario(SCENARIOS / "push_forward.yaml", overrides), out).path


@pytest.fixture(scope="module")
def frames(pushed):
    with RunLog(pushed) as log:
        return render.render_frames(log, fps=10.0, size=SIZE)


def _arrow_pixels(frame: Image.Image) -> int:
    a = np.asarray(frame).astype(int)
    return int(np.sum(np.all(np.abs(a - np.array(render.ARROW_COLOR)) < 12, axis=2)))


def test_one_frame_per_video_tick_through_the_world(frames):
    """0.5 s at 10 fps: 6 frames of the requested size, posed from the robot's prepared URDF (the
    log's URDF is the one the robot loads here), with the robot in view (not one flat colour)."""
    images, notes, kind = frames
    assert len(images) == 6 and kind == "robot" and notes == []
    for im in images:
        assert im.size == SIZE
        centre = np.asarray(im)[30:100, 50:110]
        assert centre.std() > 20


def test_push_arrow_is_drawn_during_the_push_only(frames):
    """The push arrow (its colour) is on the frames at 0.1-0.4 s (the 0.1 s push is shown for
    0.3 s) and absent at 0 s and 0.5 s."""
    images, _, _ = frames
    counts = [_arrow_pixels(im) for im in images]
    assert counts[0] == 0 and counts[5] == 0
    assert min(counts[1:4]) > 20, counts


def test_render_gif_and_its_frame_count(pushed, tmp_path):
    """render_log writes a GIF with the 6 frames, each held 1/fps and the last one second."""
    out = tmp_path / "run.gif"
    result = render.render_log(pushed, out, fps=10.0, size=SIZE)
    assert result.frames == 6 and out.is_file()
    with Image.open(out) as im:
        assert im.n_frames == 6 and im.size == SIZE
        im.seek(5)
        assert im.info["duration"] == 1000


def test_frames_drawn_by_two_processes_equal_those_drawn_here(pushed, tmp_path, monkeypatch):
    """The process pool (spawned workers, each its own PyBullet client) writes the very same GIF
    as one process."""
    monkeypatch.setattr(render, "MIN_FRAMES_PER_PROCESS", 2)
    monkeypatch.setattr(render, "CHUNK", 2)
    one, two = tmp_path / "one.gif", tmp_path / "two.gif"
    render.render_log(pushed, one, fps=10.0, size=SIZE, workers=1)
    render.render_log(pushed, two, fps=10.0, size=SIZE, workers=2)
    assert one.read_bytes() == two.read_bytes()


def test_render_mp4(pushed, tmp_path):
    """With imageio-ffmpeg, an MP4 of the replay (frames plus a one-second hold)."""
    import imageio.v2 as imageio

    out = tmp_path / "run.mp4"
    render.render_log(pushed, out, fps=10.0, size=SIZE)
    reader = imageio.get_reader(out)
    n = sum(1 for _ in reader)
    reader.close()
    assert n == 6 + 9


def test_log_urdf_scene_poses_links_like_the_model(pushed, icub):
    """Both scenes (the log's URDF text, and the robot's prepared URDF) put every link where
    Pinocchio's forward kinematics puts it, for a logged state: the renderer's one base conversion
    (PyBullet's base pose is the inertial frame's) checked against an independent model."""
    with RunLog(pushed) as log:
        i = len(log) // 2
        s = RobotState(
            log["state/base_position"][i],
            log["state/base_orientation"][i],
            log["state/joint_positions"][i],
            np.zeros(3),
            np.zeros(3),
            np.zeros(icub.n),
        )
        fallback = PyBulletScene.for_urdf_text(log.urdf, log.joint_names, {})
    own = PyBulletScene.for_robot(load_robot("icub"))
    assert (fallback.kind, own.kind) == ("log-urdf", "robot")
    try:
        own.pose(s)
        fallback.pose(s)
        for link in ("root_link", "chest", "l_foot", "r_hand", "head"):
            T = icub.model.frame_pose(s, link)
            p_own, R_own = own.link_pose(link)
            p_log, R_log = fallback.link_pose(link)
            np.testing.assert_allclose(p_log, p_own, atol=1e-12)
            np.testing.assert_allclose(R_log, R_own, atol=1e-12)
            # PyBullet's forward kinematics against Pinocchio's: measured ~7e-9 m and ~1.2e-7 in
            # the rotation entries apart on this log's state (PyBullet's own link frames)
            np.testing.assert_allclose(p_own, T.translation, atol=1e-7)
            np.testing.assert_allclose(R_own, T.rotation, atol=1e-6)
        np.testing.assert_allclose(fallback.link_pose("root_link")[0], s.p_base, atol=1e-9)
        assert own.link_pose("no_such_link") is None
    finally:
        own.close()
        fallback.close()


def test_missing_meshes_become_spheres():
    """A mesh file that is not here (and not under this Python's share/) is drawn as a sphere."""
    text = '<geometry><mesh filename="/nowhere/share/x/y.stl" scale="1 1 1"/></geometry>'
    fixed, missing = _relocate_meshes(text)
    assert missing == 1 and "<sphere" in fixed and "/nowhere" not in fixed


def test_unknown_video_suffix_is_refused(pushed, tmp_path):
    """Only .gif and .mp4 are written; the message lists them."""
    with pytest.raises(BalancectlError, match=r"write one of \['.gif', '.mp4'\]"):
        render.render_log(pushed, tmp_path / "run.avi")


def test_cli_render_bad_size_exits_2(pushed, tmp_path):
    """`balancectl render --size 100` exits 2 with the expected form."""
    r = CliRunner().invoke(
        app, ["render", str(pushed), "--out", str(tmp_path / "x.gif"), "--size", "100"]
    )
    assert r.exit_code == 2
    assert "WIDTHxHEIGHT" in r.output
