"""``balancectl render``: a replay of a run from its log, rendered offscreen (no display).

    from balancectl.analysis.render import render_log
    render_log("run.h5", "run.gif")        # or run.mp4 (needs the ``video`` extra)

Each frame puts the robot in the logged state (base pose and joint positions of the nearest log
row) in a DIRECT PyBullet client and renders it with PyBullet's software renderer
(``ER_TINY_RENDERER``). The camera follows the base (smoothed over 1 s), push forces are drawn as
red arrows pointing at the pushed link, and the time and the run's status are written on each
frame. The last frame is held for a second.

The robot model: when ``balancectl.model.robot.load_robot(<robot>)`` gives exactly the URDF the
log holds (``/model/urdf``), the scene loads the robot's prepared URDF; otherwise (the log comes
from another version of the model, or ``models/<robot>.yaml`` is not here) it loads the log's URDF
text itself, a mesh file it names that is missing here looked up under this Python's ``share/``
folder, else drawn as a small sphere. Either way the scene is the PyBullet plant's
(:class:`balancectl.sim.pybullet_plant.PyBulletScene`) and poses the base through the plant's one
conversion (the log's base pose is the URDF root frame's, PyBullet's that of the base inertial frame).

Frames of logs longer than a few seconds are drawn by several processes (``spawn``, one per
core by default), each with its own PyBullet client.

Writers: GIF with Pillow (always there, with matplotlib); MP4 with imageio + imageio-ffmpeg
(``pip install 'balancectl[video]'``; imageio-ffmpeg ships its own ffmpeg binary).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from balancectl.errors import BalancectlError
from balancectl.log.reader import RunLog
from balancectl.model.state import RobotState
from balancectl.sim.pybullet_plant import PyBulletScene

VIDEO_SUFFIXES = (".gif", ".mp4")
PUSH_ARROW_MIN_SHOWN = 0.3  # [s] a push shorter than this is drawn this long, so a frame shows it
PUSH_ARROW_M_PER_N = 0.005  # [m/N] arrow length per newton, clipped to [0.15, 0.5] m
CAMERA_SMOOTHING = 1.0  # [s] window of the moving average the camera target follows
HOLD_LAST = 1.0  # [s] the last frame is held this long
CAMERA_YAW = 30.0  # [deg] PyBullet camera yaw: 0 looks at the robot's left side (+x to the right)
CAMERA_PITCH = -12.0  # [deg]
ARROW_COLOR = (255, 140, 0)
TEXT_BOX = (255, 255, 255, 190)

ProgressFn = Callable[[int, int], None]


@dataclass
class RenderResult:
    path: Path
    frames: int
    size: tuple[int, int]  # (width, height) [px]
    fps: float
    wall_time: float  # [s]
    scene: str  # "robot" (the robot's prepared URDF) or "log-urdf" (the log's URDF text)
    notes: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------------- scenes
def _make_scene(log: RunLog) -> PyBulletScene:
    """The robot's own prepared URDF when the robot loads here with the very URDF of the log,
    else the log's URDF text; either posed by the PyBullet plant's one base conversion."""
    robot_name = str(log.attrs.get("robot", ""))
    urdf = log.urdf
    aliases: dict[str, str] = {}
    reason = f"models/{robot_name}.yaml not found here"
    try:
        from balancectl.model.robot import load_robot

        robot = load_robot(robot_name)
        aliases = dict(robot.config.link_aliases)
        if robot.urdf.text == urdf and list(robot.config.joints) == log.joint_names:
            return PyBulletScene.for_robot(robot)
        reason = f"the log's URDF differs from the one {robot_name} gives now"
    except (BalancectlError, OSError, ValueError):
        pass
    scene = PyBulletScene.for_urdf_text(urdf, log.joint_names, aliases)
    scene.notes.insert(0, f"posed from the log's URDF ({reason})")
    return scene


# ---------------------------------------------------------------------------------- drawing
def _matrix(flat: Any) -> np.ndarray:
    """PyBullet's column-major 16-list as a 4x4 matrix acting on column vectors."""
    return np.asarray(flat, dtype=float).reshape(4, 4).T


def project(points: np.ndarray, view: Any, proj: Any, size: tuple[int, int]) -> np.ndarray:
    """(N, 3) world points -> (N, 2) pixel coordinates (x right, y down) of a camera image."""
    w, h = size
    homo = np.concatenate([np.atleast_2d(points), np.ones((len(np.atleast_2d(points)), 1))], 1)
    clip = homo @ (_matrix(proj) @ _matrix(view)).T
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1.0) * 0.5 * w, (1.0 - ndc[:, 1]) * 0.5 * h], axis=1)


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()


def _label(draw: Any, xy: tuple[float, float], text: str, color: Any, font: Any) -> None:
    """Text on a translucent white box."""
    x0, y0, x1, y1 = draw.textbbox(xy, text, font=font)
    draw.rectangle((x0 - 2, y0 - 2, x1 + 2, y1 + 2), fill=TEXT_BOX)
    draw.text(xy, text, fill=color, font=font)


def _arrow(draw: Any, tail: np.ndarray, head: np.ndarray, color: tuple[int, int, int]) -> None:
    """A thick arrow with a dark outline, from ``tail`` to ``head`` [px]."""
    d = head - tail
    n = float(np.linalg.norm(d))
    if n < 1e-6:
        return
    d = d / n
    side = np.array([-d[1], d[0]])
    size = min(12.0, 0.5 * n)
    base = head - size * d
    tip = [tuple(head), tuple(base + 0.5 * size * side), tuple(base - 0.5 * size * side)]
    draw.line([tuple(tail), tuple(base)], fill=(40, 40, 40), width=6)
    draw.line([tuple(tail), tuple(base)], fill=color, width=4)
    draw.polygon(tip, fill=color, outline=(40, 40, 40))


def _smoothed(x: np.ndarray, t: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average of (T, k) samples over ``window`` seconds (edges padded)."""
    if len(t) < 2:
        return x.copy()
    dt = max(float(np.median(np.diff(t))), 1e-9)
    k = max(1, int(round(window / dt)))
    if k < 2:
        return x.copy()
    pad = np.concatenate([np.repeat(x[:1], k, 0), x, np.repeat(x[-1:], k, 0)])
    kernel = np.ones(k) / k
    out = np.stack([np.convolve(pad[:, i], kernel, mode="same") for i in range(x.shape[1])], 1)
    return out[k:-k]


# ------------------------------------------------------------------------------------ render
def render_log(
    path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    fps: float = 15.0,
    size: tuple[int, int] = (320, 240),
    speed: float = 1.0,
    progress: ProgressFn | None = None,
    workers: int | None = None,
) -> RenderResult:
    """Render the log at ``path`` to ``out`` (.gif or .mp4) at ``fps`` frames per second of
    video, ``speed`` seconds of simulation per second of video. The frames are drawn by up to
    ``workers`` processes (default ``os.cpu_count()``; one for short logs, see
    MIN_FRAMES_PER_PROCESS)."""
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise BalancectlError(
            f"{out}: unknown video format {out.suffix or '(none)'!r}; write one of {list(VIDEO_SUFFIXES)}"
        )
    if suffix == ".mp4":
        _check_mp4_writer()
    if not (fps > 0 and speed > 0 and size[0] >= 16 and size[1] >= 16):
        raise BalancectlError(
            f"expected fps > 0, speed > 0 and a size of at least 16x16 px, got fps={fps},"
            f" speed={speed}, size={size[0]}x{size[1]}"
        )
    wall0 = time.perf_counter()
    with RunLog(path) as log:
        if not len(log):
            raise BalancectlError(f"{log.path}: the log has no rows to render")
        n_frames = len(frame_times(np.asarray(log.time, dtype=float), fps, speed))
    n_proc = max(1, min(workers or os.cpu_count() or 1, n_frames // MIN_FRAMES_PER_PROCESS))
    if n_proc == 1:
        with RunLog(path) as log:
            frames, notes, kind = render_frames(log, fps, size, speed, progress)
    else:
        frames, notes, kind = _render_in_pool(Path(path), fps, size, speed, n_proc, progress)
    out.parent.mkdir(parents=True, exist_ok=True)
    hold = max(1, int(round(HOLD_LAST * fps)))
    if suffix == ".gif":
        _write_gif(out, frames, fps, hold)
    else:
        _write_mp4(out, frames, fps, hold)
    return RenderResult(out, len(frames), size, fps, time.perf_counter() - wall0, kind, notes)


def frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """[s] Simulation time of each video frame: t0 + k speed / fps up to the last row."""
    n = int(math.floor((t[-1] - t[0]) * fps / speed + 1e-9)) + 1
    return t[0] + np.arange(n) * (speed / fps)


class _Replay:
    """Draws the frames of one log: the scene, the camera path, the overlays."""

    def __init__(self, log: RunLog, fps: float, size: tuple[int, int], speed: float) -> None:
        self.t = np.asarray(log.time, dtype=float)
        self.p_base = np.asarray(log["state/base_position"], dtype=float)
        self.quat = np.asarray(log["state/base_orientation"], dtype=float)
        self.q_j = np.asarray(log["state/joint_positions"], dtype=float)
        self.name = str(log.attrs.get("scenario_name", "run"))
        self.status, self.reason = log.status, log.reason
        self.t_end = log.t_end if math.isfinite(log.t_end) else float(self.t[-1])
        self.pushes = log.pushes
        self.times = frame_times(self.t, fps, speed)
        self.rows = np.clip(np.searchsorted(self.t, self.times - 1e-9), 0, len(self.t) - 1)
        self.target = _smoothed(self.p_base, self.t, CAMERA_SMOOTHING)
        self.height0 = max(float(self.p_base[0, 2]), 0.2)
        self.size = size
        w, h = size
        self.font, self.small = _font(max(10, h // 20)), _font(max(9, h // 24))
        self.scene = _make_scene(log)
        self.proj = self.scene.projection(fov=45.0, aspect=w / h, near=0.05, far=30.0)

    def __len__(self) -> int:
        return len(self.times)

    def frame(self, k: int) -> Any:
        """Frame ``k`` as a PIL image."""
        from PIL import Image, ImageDraw

        tk, i = float(self.times[k]), int(self.rows[k])
        w, h = self.size
        n = self.q_j.shape[1]
        zeros = np.zeros(3)
        self.scene.pose(
            RobotState(self.p_base[i], self.quat[i], self.q_j[i], zeros, zeros, np.zeros(n))
        )
        view = self.scene.view(
            target=(float(self.target[i, 0]), float(self.target[i, 1]), 0.8 * self.height0),
            distance=4.0 * self.height0,
            yaw=CAMERA_YAW,
            pitch=CAMERA_PITCH,
        )
        rgb = self.scene.image(w, h, view, self.proj)
        frame = Image.fromarray(rgb)
        draw = ImageDraw.Draw(frame, "RGBA")
        for push in self.pushes:
            shown = max(push["duration"], PUSH_ARROW_MIN_SHOWN)
            magnitude = float(np.linalg.norm(push["force"]))
            if not push["t_start"] <= tk < push["t_start"] + shown or magnitude <= 0:
                continue
            pose = self.scene.link_pose(push["link"])
            if pose is None:
                continue
            at = pose[0] + pose[1] @ push["point"]
            length = float(np.clip(PUSH_ARROW_M_PER_N * magnitude, 0.15, 0.5))
            tail3 = at - length * push["force"] / magnitude
            tail, head = project(np.stack([tail3, at]), view, self.proj, self.size)
            _arrow(draw, tail, head, ARROW_COLOR)
            _label(draw, tuple(tail + [0, -16]), f"{magnitude:.0f} N", ARROW_COLOR, self.small)
        _label(draw, (4, 4), f"{self.name}   t = {tk:6.2f} s", (20, 20, 20), self.font)
        ended = tk >= self.t_end - 1e-9 and self.status != "completed"
        line = f"status: {self.status}"
        if self.status != "completed":
            line += f" at {self.t_end:.2f} s"
        if ended and self.reason:
            line += f" ({self.reason[:40]})"
        bottom = h - 8 - draw.textbbox((0, 0), line, font=self.small)[3]
        _label(draw, (4, bottom), line, (200, 20, 20) if ended else (60, 60, 60), self.small)
        return frame

    def close(self) -> None:
        self.scene.close()


def render_frames(
    log: RunLog,
    fps: float = 15.0,
    size: tuple[int, int] = (320, 240),
    speed: float = 1.0,
    progress: ProgressFn | None = None,
) -> tuple[list[Any], list[str], str]:
    """The frames (PIL images) of a replay, in this process; the notes on how it was made; the
    scene kind ("robot" or "log-urdf"). Frame k shows the first log row at or after
    t0 + k speed / fps."""
    replay = _Replay(log, fps, size, speed)
    try:
        frames = []
        for k in range(len(replay)):
            frames.append(replay.frame(k))
            if progress is not None:
                progress(k + 1, len(replay))
        return frames, list(replay.scene.notes), replay.scene.kind
    finally:
        replay.close()


# -- several processes: each worker builds its own scene once, then draws ranges of frames
MIN_FRAMES_PER_PROCESS = 60  # below this a worker's start-up (~2 s: imports, robot) is not worth it
CHUNK = 20  # frames per task (progress granularity)
_worker: dict[str, Any] = {}


def _worker_init(path: str, fps: float, size: tuple[int, int], speed: float) -> None:
    with RunLog(path) as log:  # _Replay reads what it needs at construction
        _worker["replay"] = _Replay(log, fps, size, speed)


def _worker_frames(start: int, stop: int) -> tuple[list[np.ndarray], list[str], str]:
    replay = _worker["replay"]
    frames = [np.asarray(replay.frame(k)) for k in range(start, stop)]
    return frames, list(replay.scene.notes), replay.scene.kind


def _render_in_pool(
    path: Path,
    fps: float,
    size: tuple[int, int],
    speed: float,
    n_proc: int,
    progress: ProgressFn | None,
) -> tuple[list[Any], list[str], str]:
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    from PIL import Image

    with RunLog(path) as log:
        n = len(frame_times(np.asarray(log.time, dtype=float), fps, speed))
    frames: list[Any] = [None] * n
    notes: list[str] = []
    kind = ""
    done = 0
    with ProcessPoolExecutor(
        max_workers=n_proc,
        mp_context=get_context("spawn"),
        initializer=_worker_init,
        initargs=(str(path), fps, size, speed),
    ) as pool:
        futures = {pool.submit(_worker_frames, a, min(a + CHUNK, n)): a for a in range(0, n, CHUNK)}
        for future in as_completed(futures):
            chunk, notes, kind = future.result()
            start = futures[future]
            for j, array in enumerate(chunk):
                frames[start + j] = Image.fromarray(array)
            done += len(chunk)
            if progress is not None:
                progress(done, n)
    return frames, notes, kind


def _write_gif(out: Path, frames: list[Any], fps: float, hold: int) -> None:
    duration = [int(round(1000.0 / fps))] * len(frames)
    duration[-1] = int(round(1000.0 * hold / fps))
    frames[0].save(
        out, save_all=True, append_images=frames[1:], duration=duration, loop=0, optimize=False
    )


def _check_mp4_writer() -> None:
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError as exc:
        raise BalancectlError(
            "writing .mp4 needs imageio and imageio-ffmpeg (pip install 'balancectl[video]');"
            " or write a .gif"
        ) from exc


def _write_mp4(out: Path, frames: list[Any], fps: float, hold: int) -> None:
    import imageio.v2 as imageio

    # libx264 with yuv420p needs even sizes: macro_block_size=2 makes imageio round odd ones.
    writer: Any = imageio.get_writer(
        out, fps=fps, codec="libx264", quality=7, macro_block_size=2, pixelformat="yuv420p"
    )
    with writer:
        for frame in frames:
            writer.append_data(np.asarray(frame))
        for _ in range(hold - 1):
            writer.append_data(np.asarray(frames[-1]))
