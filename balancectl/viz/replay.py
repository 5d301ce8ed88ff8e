"""``balancectl replay RUN.h5``: the robot moving along its log in a browser (viser), on 127.0.0.1.

    from balancectl.viz.replay import load_track, Replay
    replay = Replay([load_track("run.h5")], port=8080)   # serves http://127.0.0.1:8080
    replay.save("run.viser")                            # a recording viser's static client plays

What is drawn, from the log alone (``log/schema.py``):

* the robot's visual meshes (the logged URDF, ``robot_mesh.py``) at ``state/base_position``,
  ``state/base_orientation`` and ``state/joint_positions``;
* CoM (``com/position``, yellow sphere, with a line and a disc at its ground projection) and its
  reference (``com/position_desired``, green sphere and disc); a "robot opacity" slider lets them
  show through the robot;
* per foot: the CoP (``contacts/<foot>/cop`` in the sole frame ``sole_pose``, orange sphere, while
  the foot is in contact), the support rectangle (``models/<robot>.yaml`` ``feet.<foot>.rectangle``),
  the contact force (the force part of ``contacts/<foot>/wrench``: a blue arrow from below the
  ground to the CoP, pushing on the sole, 0.8 x the initial CoM height for the robot's weight) and
  the sole frame's axes;
* each push of ``/disturbances/pushes`` while it acts (magenta arrow ending at its point, 1 cm/N).

A log that lacks a signal gets that overlay off, with a one-line note (``Track.notes``), not an
error. Several logs are shown side by side (each shifted along y) or ghosted (the same place, the
later ones translucent). The server binds 127.0.0.1 only.
"""

from __future__ import annotations

import contextlib
import io
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from balancectl.errors import BalancectlError

HOST = "127.0.0.1"  # never 0.0.0.0: the viewer is for this machine only
GRAVITY = 9.81  # [m/s^2]
PUSH_ARROW_SCALE = 0.01  # [m/N] length of a push arrow per newton
SPEEDS = ("0.1", "0.25", "0.5", "1", "2")

# Overlay name -> colour (RGB 0-255); the colours are also what the browser test looks for.
COLORS = {
    "com": (255, 225, 0),
    "com_ref": (20, 200, 40),
    "cop": (255, 140, 0),
    "support": (40, 40, 40),
    "forces": (20, 90, 255),
    "pushes": (230, 0, 230),
}
OVERLAYS = ("com", "com_ref", "cop", "support", "forces", "pushes", "soles")
OVERLAY_LABELS = {
    "com": "CoM (yellow)",
    "com_ref": "CoM reference (green)",
    "cop": "CoP (orange)",
    "support": "support rectangles",
    "forces": "contact forces (blue)",
    "pushes": "pushes (magenta)",
    "soles": "sole frames",
}


@dataclass
class FootTrack:
    """One foot's logged contact signals (None: not in the log)."""

    name: str
    sole_pose: np.ndarray | None  # (T, 7) position, xyzw, world
    cop: np.ndarray | None  # (T, 2) [m] sole frame
    wrench: np.ndarray | None  # (T, 6) [N; N m] world axes
    in_contact: np.ndarray | None  # (T,) bool
    corners: np.ndarray | None  # (4, 2) [m] support rectangle, sole frame


@dataclass
class Track:
    """What the replay draws of one log: plain arrays read once, and notes on what is missing."""

    path: Path
    label: str
    robot: str
    engine: str
    urdf: str
    t: np.ndarray  # (T,) [s]
    joint_names: list[str]
    p_base: np.ndarray  # (T, 3)
    quat_base: np.ndarray  # (T, 4) xyzw
    q_j: np.ndarray  # (T, n)
    com: np.ndarray | None
    com_ref: np.ndarray | None
    feet: list[FootTrack]
    pushes: list[dict[str, Any]]
    notes: list[str] = field(default_factory=list)

    def available(self) -> set[str]:
        """The overlays this log has the signals for."""
        have = {"pushes"} if self.pushes else set()
        if self.com is not None:
            have.add("com")
        if self.com_ref is not None:
            have.add("com_ref")
        if any(f.sole_pose is not None and f.cop is not None for f in self.feet):
            have.add("cop")
        if any(f.sole_pose is not None and f.corners is not None for f in self.feet):
            have.add("support")
        if any(f.wrench is not None for f in self.feet):
            have.add("forces")
        if any(f.sole_pose is not None for f in self.feet):
            have.add("soles")
        return have

    def row(self, t: float) -> int:
        """The last row at or before ``t`` (the first row before the log starts)."""
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))


def load_track(path: str | os.PathLike[str], label: str | None = None) -> Track:
    """Read what the replay needs from a log; a missing signal is a note, missing state an error."""
    from balancectl.log.reader import RunLog

    with RunLog(path) as log:
        signals = set(log.signals())
        attrs = log.attrs
        notes: list[str] = []
        needed = ("state/base_position", "state/base_orientation", "state/joint_positions")
        lacking = [k for k in needed if k not in signals]
        if lacking or not len(log.time):
            raise BalancectlError(
                f"{log.path}: cannot replay: no rows of {', '.join(lacking or needed)}"
            )

        def get(key: str, what: str) -> np.ndarray | None:
            if key in signals:
                return np.asarray(log[key])
            notes.append(f"{what} off: the log has no {key}")
            return None

        robot = str(attrs.get("robot", ""))
        config = _robot_config(robot, notes)
        corners = (
            {f: config.feet[f].rectangle.corners for f in log.feet if f in config.feet}
            if config is not None
            else {}
        )
        aliases = dict(config.link_aliases) if config is not None else {}
        # a push names a link or its short name (models/<robot>.yaml link_aliases)
        pushes = [{**p, "link": aliases.get(p["link"], p["link"])} for p in log.pushes]
        feet = []
        for foot in log.feet:
            g = f"contacts/{foot}"
            feet.append(
                FootTrack(
                    foot,
                    get(f"{g}/sole_pose", f"{foot} CoP, support rectangle and sole frame"),
                    get(f"{g}/cop", f"{foot} CoP"),
                    get(f"{g}/wrench", f"{foot} contact force"),
                    np.asarray(log[f"{g}/in_contact"]).astype(bool)
                    if f"{g}/in_contact" in signals
                    else None,
                    corners.get(foot),
                )
            )
        if not log.feet:
            notes.append("CoP, support, forces and soles off: the log names no feet")
        track = Track(
            path=log.path,
            label=label or f"{log.path.parent.name}/{log.path.name}",
            robot=robot,
            engine=str(attrs.get("plant_engine", "pybullet")),
            urdf=log.urdf,
            t=np.asarray(log.time, dtype=np.float64),
            joint_names=log.joint_names,
            p_base=np.asarray(log["state/base_position"]),
            quat_base=np.asarray(log["state/base_orientation"]),
            q_j=np.asarray(log["state/joint_positions"]),
            com=get("com/position", "CoM"),
            com_ref=get("com/position_desired", "CoM reference"),
            feet=feet,
            pushes=pushes,
            notes=notes,
        )
    if not track.pushes:
        track.notes.append("pushes off: the log has no push")
    return track


def _robot_config(robot: str, notes: list[str]) -> Any:
    """``models/<robot>.yaml`` (support rectangles, link aliases), or None with a note."""
    try:
        from balancectl.model.config import load_robot_config

        return load_robot_config(robot)
    except BalancectlError as exc:
        notes.append(f"support rectangles off: robot {robot!r}: {exc}")
        return None


def _urdf_for(track: Track) -> str:
    """The logged URDF, or the robot's freshly prepared one when its meshes moved."""
    from balancectl.viz.robot_mesh import missing_meshes

    missing = missing_meshes(track.urdf)
    if not missing:
        return track.urdf
    try:
        from balancectl.model.config import load_robot_config
        from balancectl.model.urdf import packaged_urdf, prepare_urdf_text

        config = load_robot_config(track.robot)
        text = prepare_urdf_text(config, packaged_urdf(config))[0]
    except BalancectlError as exc:
        track.notes.append(f"{len(missing)} mesh file(s) of the logged URDF missing ({exc})")
        return track.urdf
    track.notes.append(
        f"{len(missing)} mesh file(s) of the logged URDF moved: meshes of the installed {track.robot}"
    )
    return text


def _wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z), viser's convention."""
    import pinocchio as pin

    q = pin.Quaternion(R)  # stored xyzw
    return np.array([q.w, q.x, q.y, q.z])


def _xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.array([q[3], q[0], q[1], q[2]])


def _quat_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    q = np.asarray(q_xyzw, dtype=np.float64)
    return pin.Quaternion(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix()


class _RunScene:
    """The scene nodes of one track under ``/run<i>`` and how to put them at a time."""

    def __init__(
        self,
        server: Any,
        track: Track,
        i: int,
        offset: np.ndarray,
        ghost: bool,
        cell: float,
        named: bool = False,
    ) -> None:
        from balancectl.viz.robot_mesh import LinkKinematics, load_visual_meshes

        self.track = track
        self.root = f"/run{i}"
        sc = server.scene
        sc.add_frame(self.root, show_axes=False, position=tuple(offset))
        meshes, notes = load_visual_meshes(_urdf_for(track), cell)
        track.notes.extend(notes)
        links = sorted({m.link for m in meshes} | {p["link"] for p in track.pushes})
        self.kin = LinkKinematics(track.urdf, track.joint_names, links)
        pushes = [p for p in track.pushes if p["link"] in self.kin._frames]
        if len(pushes) < len(track.pushes):
            track.notes.append("a pushed link is not in the URDF: its push arrow is off")
        track.pushes = pushes
        self.link_nodes: dict[str, Any] = {}
        self.meshes: list[tuple[Any, float]] = []  # (handle, its own opacity)
        for k, m in enumerate(meshes):
            if m.link not in self.link_nodes:
                self.link_nodes[m.link] = sc.add_frame(
                    f"{self.root}/robot/{m.link}", show_axes=False
                )
            rgb = tuple(int(255 * c) for c in m.rgba[:3])
            handle = sc.add_mesh_simple(
                f"{self.root}/robot/{m.link}/visual{k}",
                m.vertices,
                m.faces,
                color=(150, 170, 255) if ghost else rgb,
                opacity=0.35 if ghost else (m.rgba[3] if m.rgba[3] < 1.0 else None),
            )
            self.meshes.append((handle, 0.35 if ghost else m.rgba[3]))
        import pinocchio as pin

        self.weight = pin.computeTotalMass(self.kin.model) * GRAVITY  # [N]
        z0 = float(track.com[0, 2]) if track.com is not None else 0.5
        self.force_scale = 0.8 * z0 / self.weight  # [m/N]
        self.have = track.available()
        if named:  # several runs: each one's name above its head
            top = (float(track.p_base[0, 0]), float(track.p_base[0, 1]), 2.2 * z0)
            sc.add_label(f"{self.root}/label", track.label, position=top)
        self.nodes: dict[str, list[Any]] = {name: [] for name in OVERLAYS}
        r_marker = 0.02 * max(z0 / 0.5, 1.0)  # [m] iCub's CoM is at ~0.5 m
        if "com" in self.have:
            self.com = sc.add_icosphere(f"{self.root}/com", r_marker, color=COLORS["com"])
            self.com_line = sc.add_line_segments(
                f"{self.root}/com_ground",
                np.zeros((1, 2, 3)),
                COLORS["com"],
                line_width=3.0,
            )
            # the CoM's ground projection: a flat disc, seen beside the CoP and support rectangles
            self.com_ground = sc.add_cylinder(
                f"{self.root}/com_ground_disc",
                radius=2.0 * r_marker,
                height=0.002,
                color=COLORS["com"],
            )
            self.nodes["com"] += [self.com, self.com_line, self.com_ground]
        if "com_ref" in self.have:
            self.com_ref = sc.add_icosphere(
                f"{self.root}/com_ref", 0.8 * r_marker, color=COLORS["com_ref"], opacity=0.8
            )
            self.com_ref_ground = sc.add_cylinder(
                f"{self.root}/com_ref_ground_disc",
                radius=1.4 * r_marker,
                height=0.001,
                color=COLORS["com_ref"],
                opacity=0.7,
            )
            self.nodes["com_ref"] += [self.com_ref, self.com_ref_ground]
        self.feet: list[tuple[FootTrack, dict[str, Any]]] = []
        for foot in track.feet:
            h: dict[str, Any] = {}
            base = f"{self.root}/feet/{foot.name}"
            if foot.sole_pose is not None:
                # the support rectangle and the CoP are children of the sole frame, in its
                # coordinates; the sole-frame overlay is a child drawing only the axes
                h["sole"] = sc.add_frame(f"{base}/sole", show_axes=False)
                h["axes"] = sc.add_frame(
                    f"{base}/sole/axes",
                    show_axes=True,
                    axes_length=3 * r_marker,
                    axes_radius=0.15 * r_marker,
                )
                self.nodes["soles"].append(h["axes"])
                if foot.corners is not None:
                    c = np.c_[foot.corners, np.full(4, 0.002)]
                    segs = np.stack([c, np.roll(c, -1, axis=0)], axis=1)
                    h["support"] = sc.add_line_segments(
                        f"{base}/sole/support", segs, COLORS["support"], line_width=3.0
                    )
                    self.nodes["support"].append(h["support"])
                if foot.cop is not None:
                    h["cop"] = sc.add_icosphere(
                        f"{base}/sole/cop", 0.7 * r_marker, color=COLORS["cop"]
                    )
                    self.nodes["cop"].append(h["cop"])
            if foot.wrench is not None:
                h["force"] = sc.add_arrows(
                    f"{base}/force",
                    np.zeros((1, 2, 3)),
                    COLORS["forces"],
                    shaft_radius=0.4 * r_marker,
                    head_radius=r_marker,
                    head_length=2.5 * r_marker,
                )
                self.nodes["forces"].append(h["force"])
            self.feet.append((foot, h))
        self.push_nodes = []
        for k, _ in enumerate(track.pushes):
            node = sc.add_arrows(
                f"{self.root}/push{k}",
                np.zeros((1, 2, 3)),
                COLORS["pushes"],
                shaft_radius=0.4 * r_marker,
                head_radius=r_marker,
                head_length=2.5 * r_marker,
                visible=False,
            )
            self.push_nodes.append(node)
            self.nodes["pushes"].append(node)

    def show(self, t: float, shown: dict[str, bool]) -> None:
        """Put every node of the run at time ``t`` [s]; overlays as ``shown`` says."""
        tr = self.track
        k = tr.row(t)
        poses = self.kin.poses(tr.p_base[k], tr.quat_base[k], tr.q_j[k])
        for link, node in self.link_nodes.items():
            if link in poses:
                p, R = poses[link]
                node.position = p
                node.wxyz = _wxyz(R)
        if "com" in self.have:
            x = tr.com[k]  # type: ignore[index]
            self.com.position = x
            self.com_line.points = np.array([[x, [x[0], x[1], 0.0]]])
            self.com_ground.position = np.array([x[0], x[1], 0.001])
        if "com_ref" in self.have:
            x_d = tr.com_ref[k]  # type: ignore[index]
            self.com_ref.position = x_d
            self.com_ref_ground.position = np.array([x_d[0], x_d[1], 0.0005])
        for foot, h in self.feet:
            contact = True if foot.in_contact is None else bool(foot.in_contact[k])
            p_cop = None
            if foot.sole_pose is not None:
                p_sole, q_sole = foot.sole_pose[k, :3], foot.sole_pose[k, 3:]
                R = _quat_matrix(q_sole)
                h["sole"].position = p_sole
                h["sole"].wxyz = _xyzw_to_wxyz(q_sole / np.linalg.norm(q_sole))
                if foot.cop is not None and np.all(np.isfinite(foot.cop[k])):
                    p_cop = p_sole + R @ np.array([foot.cop[k, 0], foot.cop[k, 1], 0.0])
                if "cop" in h:
                    if p_cop is not None and foot.cop is not None:
                        h["cop"].position = np.array([foot.cop[k, 0], foot.cop[k, 1], 0.004])
                    h["cop"].visible = shown["cop"] and contact and p_cop is not None
            if "force" in h:
                f = foot.wrench[k, :3]  # type: ignore[index]
                start = (
                    p_cop
                    if p_cop is not None
                    else (foot.sole_pose[k, :3] if foot.sole_pose is not None else np.zeros(3))
                )
                visible = shown["forces"] and np.all(np.isfinite(f)) and np.linalg.norm(f) > 1e-6
                if visible:  # the force on the foot, drawn from below the ground to the CoP
                    h["force"].points = np.array([[start - self.force_scale * f, start]])
                h["force"].visible = bool(visible)
        for node, push in zip(self.push_nodes, tr.pushes, strict=True):
            acting = push["t_start"] <= t < push["t_start"] + push["duration"]
            if acting and shown["pushes"] and push["link"] in poses:
                p, R = poses[push["link"]]
                end = p + R @ push["point"]
                node.points = np.array([[end - PUSH_ARROW_SCALE * push["force"], end]])
                node.visible = True
            else:
                node.visible = False
        for name in ("com", "com_ref", "support", "soles"):
            for node in self.nodes[name]:
                node.visible = shown[name] and name in self.have


class Replay:
    """A viser server on 127.0.0.1 showing tracks (side by side or ghosted), with a time slider,
    play/pause, speed and overlay toggles."""

    def __init__(
        self,
        tracks: list[Track],
        port: int = 8080,
        layout: str = "side",
        verbose: bool = False,
        mesh_cell: float = 0.004,
    ) -> None:
        import viser

        if not tracks:
            raise BalancectlError("replay needs at least one log")
        if layout not in ("side", "ghost"):
            raise BalancectlError(f"replay layout: expected 'side' or 'ghost', got {layout!r}")
        self.tracks = tracks
        self._stopped = threading.Event()
        if verbose:
            self.server = viser.ViserServer(host=HOST, port=port, verbose=True)
        else:  # viser prints its address panel whatever ``verbose`` says; the CLI prints its own
            with contextlib.redirect_stdout(io.StringIO()):
                self.server = viser.ViserServer(host=HOST, port=port, verbose=False)
        try:
            self._build(tracks, layout, mesh_cell)
        except BaseException:  # the server's threads would keep the process alive
            self.stop()
            raise

    def _build(self, tracks: list[Track], layout: str, mesh_cell: float) -> None:
        # no share button: viser's share link tunnels the scene to a public relay, and this
        # viewer is for this machine only
        self.server.gui.configure_theme(show_share_button=False)
        sc = self.server.scene
        sc.set_up_direction("+z")
        # plain lights, no image-based lighting: the default environment map washes the robot's
        # colours out, and software WebGL draws faster without it
        sc.configure_environment_map(hdri=None)
        sc.configure_default_lights(enabled=True, cast_shadow=False)
        z0 = max(float(tr.com[0, 2]) if tr.com is not None else 0.5 for tr in tracks)
        spacing = 1.6 * z0 if layout == "side" else 0.0  # [m] along y between runs
        sc.add_grid(
            "/ground",
            width=4 * z0 + spacing * len(tracks),
            height=4 * z0,
            cell_size=0.1,
            position=(0.0, 0.0, 0.0),
        )
        self.runs = [
            _RunScene(
                self.server,
                tr,
                i,
                np.array([0.0, -spacing * i, 0.0]),
                ghost=layout == "ghost" and i > 0,
                cell=mesh_cell,
                named=len(tracks) > 1,
            )
            for i, tr in enumerate(tracks)
        ]
        have = set().union(*(r.have for r in self.runs))
        self.shown = {name: name in have for name in OVERLAYS}
        self.t_end = max(float(tr.t[-1]) for tr in tracks)
        self.dt = min(float(np.median(np.diff(tr.t))) if len(tr.t) > 1 else 0.01 for tr in tracks)
        # the camera looks at the first robot's CoM (the middle of the row when side by side)
        center = np.array([0.0, -0.5 * spacing * (len(tracks) - 1), 0.9 * z0])
        if tracks[0].com is not None:
            center[:2] += tracks[0].com[0, :2]
        d = 2.6 * z0 + 0.8 * spacing * (len(tracks) - 1)
        self.camera_look_at = center
        self.camera_position = center + d * np.array([0.45, -0.85, 0.3])
        self.server.initial_camera.position = tuple(self.camera_position)
        self.server.initial_camera.look_at = tuple(self.camera_look_at)
        self.t = 0.0
        self._lock = threading.Lock()
        self._playing = False
        self._speed = 1.0
        self._build_gui(have)
        self.show(0.0)

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server.get_port()}"

    def camera_query(self) -> str:
        """URL parameters that give a client this replay's camera (``?`` not included)."""
        fmt = ",".join
        return (
            f"initialCameraPosition={fmt(f'{v:.3f}' for v in self.camera_position)}"
            f"&initialCameraLookAt={fmt(f'{v:.3f}' for v in self.camera_look_at)}"
            "&initialCameraUp=0,0,1"
        )

    def notes(self) -> list[str]:
        prefix = len(self.tracks) > 1
        return [f"{tr.label}: {n}" if prefix else n for tr in self.tracks for n in tr.notes]

    def _build_gui(self, have: set[str]) -> None:
        gui = self.server.gui
        labels = " | ".join(f"{tr.label} ({tr.robot}, {tr.engine})" for tr in self.tracks)
        gui.add_markdown(f"**{labels}**")
        self.slider = gui.add_slider(
            "time [s]", min=0.0, max=self.t_end, step=self.dt, initial_value=0.0
        )
        self.play = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1")
        # below 1 the CoM and its reference show through the robot
        self.opacity = gui.add_slider(
            "robot opacity", min=0.1, max=1.0, step=0.05, initial_value=1.0
        )

        @self.slider.on_update
        def _(_: Any) -> None:
            self.show(float(self.slider.value))

        @self.play.on_update
        def _(_: Any) -> None:
            self._playing = bool(self.play.value)

        @self.speed.on_update
        def _(_: Any) -> None:
            self._speed = float(self.speed.value)

        @self.opacity.on_update
        def _(_: Any) -> None:
            alpha = float(self.opacity.value)
            with self.server.atomic():
                for run in self.runs:
                    for handle, own in run.meshes:
                        handle.opacity = None if alpha * own >= 1.0 else alpha * own

        self.overlay_boxes: dict[str, Any] = {}
        with gui.add_folder("overlays"):
            for name in OVERLAYS:
                box = gui.add_checkbox(
                    OVERLAY_LABELS[name], initial_value=name in have, disabled=name not in have
                )

                def toggle(_: Any, name: str = name, box: Any = box) -> None:
                    self.shown[name] = bool(box.value)
                    self.show(self.t)

                box.on_update(toggle)
                self.overlay_boxes[name] = box
        notes = self.notes()
        if notes:
            gui.add_markdown("\n".join(f"- {n}" for n in notes))

    def show(self, t: float) -> None:
        """Every run at time ``t`` [s]."""
        with self._lock:
            self.t = t
            with self.server.atomic():
                for run in self.runs:
                    run.show(t, self.shown)

    def seek(self, t: float) -> None:
        """Move the time slider (every client follows) and the scene to ``t`` [s]."""
        t = float(np.clip(t, 0.0, self.t_end))
        self.slider.value = t  # type: ignore[misc]  # a setter at run time; fires show(t)
        self.show(t)  # now, not when the callback thread gets to it

    def save(self, path: str | os.PathLike[str], fps: float = 30.0, speed: float = 1.0) -> Path:
        """Write a ``.viser`` recording of the whole replay (every overlay the logs have), ``fps``
        frames per second of playback, ``speed`` simulated seconds per second."""
        if not fps > 0 or not speed > 0:
            raise BalancectlError(f"replay --save: fps and speed must be > 0 (got {fps}, {speed})")
        self.show(0.0)
        serializer = self.server.get_scene_serializer()
        n = max(1, int(np.floor(self.t_end * fps / speed)) + 1)
        for i in range(n):
            self.show(min(i * speed / fps, self.t_end))
            serializer.insert_sleep(1.0 / fps)
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(serializer.serialize())
        return out

    def run_forever(self, poll: float = 1.0 / 30.0) -> None:
        """Advance the time while ``play`` is on (``speed`` simulated seconds per second, looping
        at the end), until interrupted or :meth:`stop`."""
        last = time.monotonic()
        while not self._stopped.wait(poll):
            now = time.monotonic()
            if self._playing:
                t = self.t + (now - last) * self._speed
                if t > self.t_end:
                    t = 0.0
                self.t = t
                self.slider.value = t  # type: ignore[misc]  # fires show(t)
            last = now

    def stop(self) -> None:
        self._stopped.set()
        with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
            self.server.stop()


def client_dir() -> Path:
    """The static client bundled with viser (``index.html``), which plays a ``.viser`` file:
    serve the folder holding both and open ``index.html?playbackPath=<file>.viser``."""
    import viser

    path = Path(viser.__file__).parent / "client" / "build"
    if not (path / "index.html").is_file():
        raise BalancectlError(f"viser's static client is missing: no {path / 'index.html'}")
    return path


def save_replays(logs: list[Path], fps: float = 30.0) -> list[Path]:
    """``run.viser`` beside each log (``compare --replay``): one viewer at a time, on a free
    127.0.0.1 port, each stopped once its recording is written."""
    import socket

    written = []
    for log in logs:
        with socket.socket() as s:
            s.bind((HOST, 0))
            port = int(s.getsockname()[1])
        replay = Replay([load_track(log)], port=port)
        try:
            written.append(replay.save(Path(log).parent / f"{Path(log).stem}.viser", fps=fps))
        finally:
            replay.stop()
    return written


RECORDING_NAME = "recording.viser"


def serve_recording(path: str | os.PathLike[str], port: int = 8080) -> Any:
    """Serve viser's static client and one ``.viser`` recording on 127.0.0.1 (a thread); the
    recording plays at ``http://127.0.0.1:<port>/?playbackPath=recording.viser``. Returns the
    ``ThreadingHTTPServer`` (``.shutdown()`` ends it). No websocket, no Python scene: what a
    static host (any folder holding both files) would show."""
    import functools
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    recording = Path(path)
    if not recording.is_file():
        raise BalancectlError(f"{recording}: no such recording")
    client = client_dir()

    class Handler(SimpleHTTPRequestHandler):
        def translate_path(self, url_path: str) -> str:
            name = url_path.split("?", 1)[0].split("#", 1)[0].lstrip("/")
            if name == RECORDING_NAME:
                return str(recording)
            if name in ("", "index.html"):
                return str(client / "index.html")
            target = (client / name).resolve()
            # nothing outside the client's folder ("../" in a URL): a path that does not exist
            inside = target.is_relative_to(client.resolve())
            return str(target) if inside else str(client / "__outside__")

        def log_message(self, *args: Any) -> None:  # quiet
            pass

    httpd = ThreadingHTTPServer((HOST, port), functools.partial(Handler, directory=str(client)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd


def recording_url(httpd: Any, query: str = "") -> str:
    port = httpd.server_address[1]
    return f"http://{HOST}:{port}/?playbackPath={RECORDING_NAME}" + (f"&{query}" if query else "")
