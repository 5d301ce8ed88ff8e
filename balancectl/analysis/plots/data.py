"""What the figures read from one log (:class:`RunData`, read lazily and once) and the
quantities derived from it: joint and momentum errors, CoPs and ZMP in the world, sole tilt, the
support polygon, limb groups, and the controllers' declared signals under any accepted spelling."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import yaml

import balancectl.controllers  # noqa: F401  (the registry: fills the declarations' table)
from balancectl.errors import BalancectlError
from balancectl.log.reader import RunLog
from balancectl.signals import Overlay, Plot, declarations_for

ENDINGS_MARKED = ("fell", "diverged", "error", "interrupted")  # statuses a figure marks

# Other spellings of a foot tilt that a log of another tool may carry (drawn, dotted, over the
# sole tilts). The controllers' own signals and their spellings are their declarations
# (balancectl/signals.py, each controller's settings module).
FOOT_TILT = "foot_tilt"
FOOT_TILT_ALIASES = ("foot_tilt", "sole_tilt", "foot_roll", "tilt")


def _norm_name(name: str) -> str:
    return "".join(ch for ch in name.lower() if ch.isalnum())


def declared_spellings(controller: str | None = None) -> dict[str, tuple[str, str]]:
    """Normalised spelling -> (declared signal name, its units), over the signals and aliases
    of the declarations that apply to a log of ``controller`` (:func:`balancectl.signals.
    declarations_for`: its own when it is registered; the first declaration of a spelling wins)."""
    table: dict[str, tuple[str, str]] = {}
    for settings in declarations_for(controller):
        for sig in settings.signals:
            for spelling in (sig.name, *sig.aliases):
                table.setdefault(_norm_name(spelling), (sig.name, sig.units))
    for spelling in FOOT_TILT_ALIASES:
        table.setdefault(_norm_name(spelling), (FOOT_TILT, "rad"))
    return table


# ------------------------------------------------------------------------------ data of a run
@dataclass
class SupportPolygon:
    """Support polygon in the world x-y plane, with the foot outlines it was made of."""

    hull: np.ndarray | None  # (K, 2) [m] counter-clockwise, or None
    feet: dict[str, np.ndarray]  # foot -> (4, 2) [m] rectangle in the world at t0
    note: str  # how it was made (shown in the panel)


class RunData:
    """What the figures need from one log, read lazily and once."""

    def __init__(self, log: RunLog, label: str | None = None) -> None:
        self.log = log
        self.label = label or log.path.parent.name
        self.t = np.asarray(log.time, dtype=float)
        self.status = log.status
        self.reason = log.reason
        self._cache: dict[str, np.ndarray | None] = {}

    # -- run description
    @cached_property
    def attrs(self) -> dict[str, Any]:
        return self.log.attrs

    @cached_property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario as data ({} when the text is missing or unreadable)."""
        try:
            data = yaml.safe_load(self.log.resolved_yaml)
        except (BalancectlError, yaml.YAMLError):
            return {}
        return data if isinstance(data, dict) else {}

    @property
    def name(self) -> str:
        return str(self.attrs.get("scenario_name") or self.scenario.get("name") or "run")

    @property
    def controller_type(self) -> str | None:
        """The log's ``controller`` attribute (a registry name), None when it has none."""
        ctrl = self.attrs.get("controller")
        return None if ctrl is None else str(ctrl)

    @property
    def controller(self) -> str:
        ctrl = str(self.attrs.get("controller", "?"))
        variant = (self.scenario.get("controller") or {}).get("variant")
        return f"{ctrl}/{variant}" if variant else ctrl

    @property
    def ended_badly(self) -> bool:
        return self.status in ENDINGS_MARKED

    @property
    def t_last(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    @property
    def end_time(self) -> float:
        t_end = self.log.t_end
        return float(t_end) if math.isfinite(t_end) else self.t_last

    def status_text(self) -> str:
        if self.status == "completed":
            return "completed"
        text = f"{self.status} at t = {self.end_time:.2f} s"
        if self.reason:
            reason = self.reason if len(self.reason) <= 60 else self.reason[:57] + "..."
            text += f" ({reason})"
        return text

    def title(self, what: str) -> str:
        return f"{what}\n{self.name} [{self.controller}]: {self.status_text()}"

    @cached_property
    def push_windows(self) -> list[tuple[float, float, np.ndarray, str]]:
        """(t_start, t_end, force, link) of every push."""
        try:
            pushes = self.log.pushes
        except (KeyError, BalancectlError):
            return []
        return [
            (p["t_start"], p["t_start"] + p["duration"], np.asarray(p["force"]), p["link"])
            for p in pushes
        ]

    @cached_property
    def welded_feet(self) -> set[str]:
        stance = self.scenario.get("stance") or {}
        if stance.get("stance_contact") == "welded" and stance.get("feet") not in (None, "both"):
            return {str(stance["feet"])}
        return set()

    @property
    def feet(self) -> list[str]:
        return self.log.feet

    @property
    def joint_names(self) -> list[str]:
        return self.log.joint_names

    # -- signals
    def get(self, key: str) -> np.ndarray | None:
        """A signal as float, or None when it is not in the log or has no finite value."""
        if key not in self._cache:
            value = None
            if key in self.log:
                data = np.asarray(self.log[key], dtype=float)
                if data.size and np.isfinite(data).any():
                    value = data
            self._cache[key] = value
        return self._cache[key]

    def units(self, key: str, default: str = "-") -> str:
        try:
            units = self.log.units(key)
        except BalancectlError:
            return default
        return default if units in ("unspecified", "") else units

    @cached_property
    def controller_keys(self) -> dict[str, str]:
        """Declared controller signal name (or ``foot_tilt``) -> dataset path, for the ones this
        log has under ``/controller`` in any spelling its controller accepts
        (:func:`declared_spellings`)."""
        spellings = declared_spellings(self.controller_type)
        found: dict[str, str] = {}
        for key in self.log.signals():
            if not key.startswith("controller/"):
                continue
            entry = spellings.get(_norm_name(key.rsplit("/", 1)[-1]))
            if entry is not None and entry[0] not in found and self.get(key) is not None:
                found[entry[0]] = key
        return found

    def signal(self, name: str) -> tuple[np.ndarray, str] | None:
        """A declared controller signal (by its declared name) as (T, k) and its units, or None."""
        key = self.controller_keys.get(name)
        if key is None:
            return None
        data = self.get(key)
        if data is None:
            return None
        spelling = declared_spellings(self.controller_type).get(_norm_name(name))
        default = spelling[1] if spelling is not None else "-"
        return data.reshape(len(data), -1), self.units(key, default)

    def controller_plots(self) -> list[Plot]:
        """The figures the log's controller declares whose signals this log has (another
        controller's figure is not drawn, even for a signal of the same name)."""
        have = set(self.controller_keys)
        plots = [p for s in declarations_for(self.controller_type) for p in s.plots]
        return [p for p in plots if have & set(p.signals)]

    def controller_overlays(self) -> list[Overlay]:
        """The ``compare`` overlays the log's controller declares whose signal this log has."""
        overlays = [o for s in declarations_for(self.controller_type) for o in s.overlays]
        return [o for o in overlays if o.signal in self.controller_keys]

    @property
    def limbs(self) -> dict[str, list[str]]:
        """The robot YAML's ``limbs:`` (limb -> joint names), empty without the YAML."""
        cfg = self.robot_config
        return dict(cfg.limbs) if cfg is not None else {}

    @cached_property
    def robot_config(self) -> Any | None:
        """``models/<robot>.yaml`` if it can be read here, else None (the log still plots)."""
        name = self.attrs.get("robot") or self.scenario.get("robot")
        if not name:
            return None
        try:
            from balancectl.model.config import load_robot_config

            return load_robot_config(str(name))
        except (BalancectlError, OSError, ValueError):
            return None


# ------------------------------------------------------------------------ derived quantities
def joint_error_norm(run: RunData) -> np.ndarray | None:
    """(T,) [rad] |q_j - q_j^d| from ``state/joint_positions`` and
    ``control/joint_positions_desired``."""
    q, q_d = run.get("state/joint_positions"), run.get("control/joint_positions_desired")
    if q is None or q_d is None:
        return None
    return np.linalg.norm(q - q_d, axis=1)


def momentum_error(run: RunData) -> tuple[np.ndarray, bool] | None:
    """(T, 6) H - H^d, and True; or H itself and False when the log has no H^d."""
    H, H_d = run.get("momentum/centroidal"), run.get("momentum/desired")
    if H is None:
        return None
    if H_d is None:
        return H, False
    return H - H_d, True


def quat_to_matrices(quat_xyzw: np.ndarray) -> np.ndarray:
    """(T, 4) xyzw unit quaternions -> (T, 3, 3) rotation matrices."""
    q = np.asarray(quat_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def cop_world(run: RunData, foot: str) -> np.ndarray | None:
    """(T, 3) [m] a foot's CoP in the world: p_sole + R_world_sole [cop_x, cop_y, 0]."""
    cop, pose = run.get(f"contacts/{foot}/cop"), run.get(f"contacts/{foot}/sole_pose")
    if cop is None or pose is None:
        return None
    R = quat_to_matrices(pose[:, 3:7])
    local = np.concatenate([cop, np.zeros((len(cop), 1))], axis=1)
    return pose[:, :3] + np.einsum("tij,tj->ti", R, local)


ZMP_MIN_FZ = 1.0  # [N] below this total normal force the ZMP is undefined (NaN)


def zmp(run: RunData, desired: bool = False) -> np.ndarray | None:
    """(T, 2) [m] the ZMP in the world: the point of the ground where the horizontal moment of
    the total contact wrench vanishes. The feet's wrenches are at their sole origins, world axes
    (DESIGN.md); the ground height is the mean height of the soles. With ``desired``, from the
    desired wrenches (a foot without one contributes nothing)."""
    name = "wrench_desired" if desired else "wrench"
    f = np.zeros((len(run.t), 3))
    m = np.zeros((len(run.t), 3))
    heights = []
    found = False
    for foot in run.feet:
        w, pose = run.get(f"contacts/{foot}/{name}"), run.get(f"contacts/{foot}/sole_pose")
        if w is None or pose is None:
            continue
        found = True
        w = np.nan_to_num(w)
        p = pose[:, :3]
        f += w[:, :3]
        m += w[:, 3:] + np.cross(p, w[:, :3])
        heights.append(p[:, 2])
    if not found:
        return None
    z0 = np.mean(heights, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (z0 * f[:, 0] - m[:, 1]) / f[:, 2]
        y = (m[:, 0] + z0 * f[:, 1]) / f[:, 2]
    out = np.stack([x, y], axis=1)
    out[f[:, 2] < ZMP_MIN_FZ] = np.nan
    return out if np.isfinite(out).any() else None


def sole_tilt(run: RunData, foot: str) -> np.ndarray | None:
    """(T, 3) [rad] roll, pitch and total tilt of a sole, from its normal n = R_world_sole e_z:
    roll = atan2(-n_y, |(n_x, n_z)|) (about world x), pitch = atan2(n_x, n_z) (about world y),
    tilt = arccos(n_z). Unlike Euler angles these stay continuous past 90 deg of pitch (a foot
    rolled onto its toes in a fall)."""
    pose = run.get(f"contacts/{foot}/sole_pose")
    if pose is None:
        return None
    n = quat_to_matrices(pose[:, 3:7])[:, :, 2]
    roll = np.arctan2(-n[:, 1], np.hypot(n[:, 0], n[:, 2]))
    pitch = np.arctan2(n[:, 0], n[:, 2])
    tilt = np.arccos(np.clip(n[:, 2], -1.0, 1.0))
    return np.stack([roll, pitch, tilt], axis=1)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(K, 2) counter-clockwise convex hull of (N, 2) points (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0:
                    break
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(run: RunData) -> SupportPolygon:
    """The feet in contact at the first row, as rectangles in the world (from the robot YAML),
    and their hull; without the robot YAML, the hull of the logged CoPs."""
    cfg = run.robot_config
    feet: dict[str, np.ndarray] = {}
    if cfg is not None:
        for foot in run.feet:
            pose = run.get(f"contacts/{foot}/sole_pose")
            if pose is None or foot not in cfg.feet:
                continue
            contact = run.get(f"contacts/{foot}/in_contact")
            if contact is not None and not contact[0] and foot not in run.welded_feet:
                continue
            R = quat_to_matrices(pose[0, 3:7])
            corners = cfg.feet[foot].rectangle.corners
            local = np.concatenate([corners, np.zeros((4, 1))], axis=1)
            feet[foot] = (pose[0, :3] + local @ R.T)[:, :2]
        if feet:
            hull = convex_hull(np.concatenate(list(feet.values())))
            return SupportPolygon(hull, feet, "feet in contact at t = 0 (robot YAML rectangles)")
    points = [c[:, :2] for f in run.feet if (c := cop_world(run, f)) is not None]
    finite = np.concatenate(points) if points else np.zeros((0, 2))
    finite = finite[np.isfinite(finite).all(axis=1)]
    why = f"models/{run.attrs.get('robot', '?')}.yaml not found" if cfg is None else "no sole pose"
    if len(finite) >= 3:
        return SupportPolygon(convex_hull(finite), {}, f"hull of the logged CoPs ({why})")
    return SupportPolygon(None, {}, f"no support polygon ({why}, too few CoPs)")


def joint_groups(
    names: Sequence[str], limbs: Mapping[str, Sequence[str]] | None = None
) -> dict[str, list[int]]:
    """Indices into ``names`` (the log's joints) by limb, from the robot YAML's ``limbs:`` map
    (limb -> joint names), in its order; the joints of no limb form "other". Without a map (no
    ``limbs:``, or the YAML is not found where the log is plotted) one group, "joints"."""
    position = {name: i for i, name in enumerate(names)}
    groups: dict[str, list[int]] = {}
    for limb, joints in (limbs or {}).items():
        idx = [position[j] for j in joints if j in position]
        if idx:
            groups[limb] = idx
    grouped = {i for idx in groups.values() for i in idx}
    rest = [i for i in range(len(names)) if i not in grouped]
    if rest:
        groups["other" if groups else "joints"] = rest
    return groups


# ------------------------------------------------------------------------------ decoration
