"""``balancectl replay``: the viser viewer of a run log, looked at in a real headless Chromium.

One short two-feet push log (iCub, Nava's momentum controller, 0.5 s, a 40 N push at 0.1-0.3 s)
serves every test. The browser tests read the screenshot's pixels by the overlays' colours
(``viz.replay.COLORS``): the robot, the CoM marker, the contact-force arrows and the push arrow
must be drawn, and the force arrows must vanish when their overlay is switched off.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.log.checksum import seal_attrs
from balancectl.viz import replay as viz
from tests.chromium import Browser, free_port, require_chromium

PUSH = "pushes=[{link: torso, t_start: 0.1, duration: 0.2, force: [40, 0, 0], point: [0, 0, 0]}]"
T_PUSH = 0.2  # [s] inside the push
SIZE = (800, 600)  # the control panel on the right leaves the robot in view
# hue ranges [deg] of what the view draws: iCub's red shell; viz.replay.COLORS of the overlays
HUES = {"robot_red": (345, 375), "com": (45, 65), "forces": (205, 235), "pushes": (285, 315)}


@pytest.fixture(scope="module")
def push_log(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "push"
    cmd = [sys.executable, "-m", "balancectl.cli", "run", "scenarios/nava_two_feet.yaml"]
    cmd += ["--set", "duration=0.5", "--set", PUSH, "--out", str(out)]
    root = Path(__file__).resolve().parents[1]
    subprocess.run(cmd, check=True, cwd=root, timeout=120, capture_output=True)
    return out / "run.h5"


def _counts(png: Path, panel: bool = True) -> dict[str, int]:
    """Pixels of each overlay's hue (lit and shaded, so by hue and saturation, not by exact
    colour) in the 3-D view: the page apart from viser's control panel (right), its software
    WebGL notice (top left) and its axes gizmo (bottom left)."""
    from PIL import Image

    img = Image.open(png).convert("RGB")
    rgb = np.asarray(img, dtype=np.int16)
    hsv = np.asarray(img.convert("HSV"), dtype=np.float64)
    h, w = rgb.shape[:2]
    mask = np.ones((h, w), dtype=bool)
    if panel:
        mask[:, int(0.57 * w) :] = False
    mask[:160, :330] = False
    mask[h - 90 :, :90] = False
    hue = hsv[..., 0] * 360.0 / 255.0  # [deg]
    sat, val = hsv[..., 1] / 255.0, hsv[..., 2] / 255.0
    colourful = mask & (sat > 0.5) & (val > 0.15)
    out = {"not_background": int(np.sum(mask & (np.abs(rgb - 255).sum(axis=-1) > 60)))}
    for name, (lo, hi) in HUES.items():
        out[name] = int(np.sum(colourful & ((hue - lo) % 360.0 < hi - lo)))
    return out


def _listening_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port`` (``/proc/net/tcp`` and tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                found.add(address)
    return found


def test_track_reads_the_log(push_log):
    """The replay reads base pose, joints, CoM, both feet and the push, with no note."""
    tr = viz.load_track(push_log)
    assert tr.robot == "icub" and len(tr.t) == tr.q_j.shape[0] == tr.p_base.shape[0]
    assert [f.name for f in tr.feet] == ["left", "right"]
    assert tr.pushes and tr.pushes[0]["link"] == "chest"  # the alias 'torso', resolved
    assert tr.available() == set(viz.OVERLAYS)
    assert tr.notes == []


def test_missing_signal_turns_its_overlay_off(push_log, tmp_path):
    """A log without com/position_desired and the left foot's wrench: those overlays are off,
    each with a one-line note; the viewer still starts."""
    log = tmp_path / "run.h5"
    log.write_bytes(push_log.read_bytes())
    with h5py.File(log, "a") as f:
        del f["com/position_desired"]
        del f["contacts/left/wrench"]
        seal_attrs(f)  # a log written without them
    tr = viz.load_track(log)
    assert "CoM reference off: the log has no com/position_desired" in tr.notes
    assert "left contact force off: the log has no contacts/left/wrench" in tr.notes
    assert "com_ref" not in tr.available() and "forces" in tr.available()
    replay = viz.Replay([tr], port=free_port())
    try:
        assert replay.shown["com_ref"] is False and replay.shown["com"] is True
        replay.seek(T_PUSH)  # no crash on the missing signals
    finally:
        replay.stop()


def test_viewer_listens_on_loopback_only(push_log):
    """``balancectl replay`` prints a 127.0.0.1 URL and its socket is bound to 127.0.0.1 only,
    never 0.0.0.0 (nor ::); SIGTERM ends it with exit 143 (SIGINT may be ignored where the
    tests run in a background job). The static client's server of --play
    is bound to 127.0.0.1 too."""
    import signal

    port = free_port()
    cmd = [sys.executable, "-m", "balancectl.cli", "replay", str(push_log), "--port", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    watchdog = threading.Timer(120.0, proc.kill)  # the time limit of readline() below
    watchdog.start()
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()  # "replay at URL": the scene is built, the server up
        assert first.startswith("replay at "), first + proc.communicate(timeout=30)[1]
        assert _listening_addresses(port) == {"0100007F"}  # 127.0.0.1, little-endian hex
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
        out = first + out
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert f"replay at http://127.0.0.1:{port}/?initialCameraPosition=" in out, out + err
    assert "0.0.0.0" not in out + err
    assert proc.returncode == 143, out + err

    path = Path(push_log).with_suffix(".empty.viser")
    path.write_bytes(b"")
    httpd = viz.serve_recording(path, free_port())
    try:
        assert _listening_addresses(httpd.server_address[1]) == {"0100007F"}
        import http.client

        conn = http.client.HTTPConnection("127.0.0.1", httpd.server_address[1], timeout=10)
        conn.request("GET", "/../../../../etc/hostname")  # nothing outside the client's folder
        assert conn.getresponse().status == 404
        conn.close()
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_replay_screenshot_shows_robot_com_and_forces(push_log, tmp_path):
    """In Chromium, at t = 0.2 s (during the push): the robot is drawn (thousands of non-white
    pixels, iCub's red among them), the CoM marker (yellow), the contact-force arrows (blue) and
    the push arrow (magenta) are visible; with the force overlay off the blue pixels go."""
    require_chromium()
    replay = viz.Replay([viz.load_track(push_log)], port=free_port())
    try:
        replay.seek(T_PUSH)
        with Browser(tmp_path, *SIZE) as browser:
            browser.open(f"{replay.url}/?{replay.camera_query()}")
            browser.wait_for("document.querySelector('canvas') !== null", timeout=60)
            time.sleep(2.0)  # the meshes arrive and are drawn (software WebGL)
            on = _counts(browser.screenshot(tmp_path / "replay.png"))
            replay.overlay_boxes["forces"].value = False  # as a click on the checkbox does
            deadline = time.monotonic() + 10  # the callback may run on viser's thread pool
            while replay.shown["forces"] and time.monotonic() < deadline:
                time.sleep(0.05)
            assert replay.shown["forces"] is False
            time.sleep(1.5)
            off = _counts(browser.screenshot(tmp_path / "replay_no_forces.png"))
    finally:
        replay.stop()
    assert on["not_background"] > 15_000, on
    assert on["robot_red"] > 1_000, on
    assert on["com"] > 15, on
    assert on["forces"] > 40, on
    assert on["pushes"] > 20, on
    assert off["forces"] < 0.1 * on["forces"], (on, off)
    assert off["robot_red"] > 0.8 * on["robot_red"], (on, off)


def test_saved_recording_plays_in_the_static_client(push_log, tmp_path):
    """``replay --save`` writes a .viser recording; viser's bundled static client, served from
    disk on 127.0.0.1 with no Python scene behind it, plays it: the robot is drawn and the
    playback bar is there."""
    require_chromium()
    rec = tmp_path / "run.viser"
    cmd = [sys.executable, "-m", "balancectl.cli", "replay", str(push_log), "--save", str(rec)]
    cmd += ["--fps", "10"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"wrote {rec}" in done.stdout and rec.stat().st_size > 100_000
    httpd = viz.serve_recording(rec, free_port())
    query = "initialCameraPosition=0.6,-1.2,0.8&initialCameraLookAt=0,0,0.45&initialCameraUp=0,0,1"
    try:
        with Browser(tmp_path, *SIZE) as browser:
            browser.open(viz.recording_url(httpd, query))
            browser.wait_for("document.querySelector('canvas') !== null", timeout=60)
            time.sleep(2.0)
            counts = _counts(browser.screenshot(tmp_path / "recording.png"), panel=False)
            inputs = browser.evaluate("[...document.querySelectorAll('input')].map(i => i.value)")
    finally:
        httpd.shutdown()
        httpd.server_close()
    assert counts["not_background"] > 15_000, counts
    assert counts["robot_red"] > 500, counts
    assert counts["forces"] > 40, counts
    assert "1x" in inputs, inputs  # the playback bar's speed control


def test_talos_on_mujoco_replays_with_every_mesh(tmp_path):
    """A TALOS log from the MuJoCo plant (0.2 s): every link with a <visual> of its URDF gets its
    meshes, placed by the logged state (the sole frames' origins from Pinocchio's kinematics equal
    the logged sole_pose), and --save writes a recording."""
    import xml.etree.ElementTree as ET

    out = tmp_path / "talos"
    cmd = [sys.executable, "-m", "balancectl.cli", "run", "scenarios/talos_push_forward.yaml"]
    cmd += ["--set", "duration=0.2", "--set", "plant.engine=mujoco", "--out", str(out)]
    root = Path(__file__).resolve().parents[1]
    subprocess.run(cmd, check=True, cwd=root, timeout=180, capture_output=True)
    tr = viz.load_track(out / "run.h5")
    assert (tr.robot, tr.engine) == ("talos", "mujoco") and tr.notes == []
    replay = viz.Replay([tr], port=free_port())
    try:
        urdf = ET.fromstring(tr.urdf)
        visual_links = {ln.get("name") for ln in urdf.findall("link") if ln.find("visual")}
        run = replay.runs[0]
        assert set(run.link_nodes) == visual_links
        from balancectl.model.config import load_robot_config

        config = load_robot_config("talos")
        k = len(tr.t) - 1
        poses = run.kin.poses(tr.p_base[k], tr.quat_base[k], tr.q_j[k])
        for foot in tr.feet:
            cfg = config.feet[foot.name]
            p_link, R_link = poses[cfg.link]
            p_sole = p_link + R_link @ np.array(cfg.position)
            np.testing.assert_allclose(p_sole, foot.sole_pose[k, :3], atol=1e-6)
        rec = replay.save(tmp_path / "talos.viser", fps=10)
        assert rec.stat().st_size > 100_000
    finally:
        replay.stop()


def test_play_advances_time_at_the_chosen_speed_and_pause_holds_it(push_log):
    """With ``play`` on at speed 0.25 the time runs (slower than the wall clock) and the slider
    follows; with ``play`` off it stays where it is."""
    replay = viz.Replay([viz.load_track(push_log)], port=free_port())
    loop = threading.Thread(target=replay.run_forever, daemon=True)
    loop.start()
    try:
        replay.speed.value = "0.25"
        replay.play.value = True
        start = time.monotonic()
        time.sleep(1.0)
        replay.play.value = False
        time.sleep(0.2)
        held = replay.t
        wall = time.monotonic() - start
        time.sleep(0.5)
        assert 0.15 < held <= 0.25 * wall + 0.05  # 1 s of play at 0.25: ~0.25 s
        assert replay.t == held and abs(float(replay.slider.value) - held) < 1e-9
    finally:
        replay.stop()
        loop.join(timeout=5)
    assert not loop.is_alive()
