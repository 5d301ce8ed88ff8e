"""The standard figures of one run, built from its HDF5 log alone (``balancectl plot``).

    from balancectl.analysis.plots import figures, plot_log
    with RunLog("run.h5") as log:
        figs = figures(log)             # {"summary": Figure, "momentum_error": Figure, ...}
    plot_log("run.h5", "plots/", ["png", "pdf"])   # -> [Path, ...]

Figures (the file stems) and their panels:

* ``summary``: the key panels on one sheet: |q_j - q_j^d|, momentum error norms, CoM error,
  vertical contact forces, the top view of CoPs and ZMP, and the ``/metrics`` numbers.
* ``momentum_error``: H - H^d, linear [kg m/s] and angular [kg m^2/s] per axis (Nava et al. 2016,
  Fig. 1). A log without H^d (posture baseline) shows H itself, and says so.
* ``joint_error``: |q_j - q_j^d| (Nava et al. 2016, Figs. 2-5), and the same norm per limb (the
  limbs: the robot YAML's ``limbs:`` map).
* ``com``: CoM desired vs actual per axis, and the error x_G - x_G^d (Nava et al. 2016, Fig. 7).
* ``contact_wrenches``: per foot, force and moment at the sole origin (world axes), measured
  (solid) vs desired (dashed).
* ``cop_zmp``: top view of the support polygon with each foot's CoP and the ZMP (measured, and
  desired from the desired wrenches) in the world, and their x and y over time.
* ``joint_torques``: the applied torques, one panel per limb.
* ``ramv`` (only when RAM/V signals exist, Kanamiya's relative angular momentum/velocity
  controller): the angular momentum split into its CRB and coupling parts, Delta-omega vs its
  reference, omega_C vs omega_B, foot tilt.
* ``foot_tilt`` (runs without RAM/V signals whose soles tilt more than 1 deg): sole roll, pitch
  and tilt from ``contacts/<foot>/sole_pose``.

Every figure has units on its axes, the scenario name, controller and status in its title, push
windows shaded and a fall (or divergence) marked by a red line at the end. Figures are
``matplotlib.figure.Figure`` objects on an Agg canvas, never pyplot: no global state, no display,
and a test can inspect the axes and lines.

Reading the log alone: the scenario comes from ``/scenario/resolved_yaml``; the foot rectangles
from ``models/<robot>.yaml`` when that file exists where the log is plotted. Without it the
support polygon is the convex hull of the logged CoPs, and the panel says so, and the per-limb
panels show all joints as one group.

RAM/V signals are looked up under ``/controller/`` through :data:`RAMV_SIGNALS`: a canonical name
and the spellings accepted for it, compared case-insensitively with ``_``, ``-`` and ``/``
ignored, against the dataset's last path component (``controller/ramv/omega_C`` matches
``omega_C``).
"""

from __future__ import annotations

import math
import os
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
from matplotlib.ticker import MaxNLocator

from balancectl.errors import BalancectlError
from balancectl.log.reader import RunLog

FORMATS = ("png", "pdf", "svg")
DPI = 120
AXIS_NAMES = ("x", "y", "z")
AXIS_COLORS = ("tab:blue", "tab:orange", "tab:green")
FOOT_COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple")
PUSH_COLOR = "tab:orange"
FALL_COLOR = "tab:red"
ENDINGS_MARKED = ("fell", "diverged", "error", "interrupted")
# Measured: a thick pale line; desired: a thin dashed line on top, so both show where they agree.
MEASURED: dict[str, Any] = {"lw": 2.2, "alpha": 0.55}
DESIRED: dict[str, Any] = {"lw": 1.0, "ls": "--"}

# Canonical RAM/V signal -> accepted spellings (see the module docstring). Units are used when the
# log's own ``units`` attribute is missing.
RAMV_SIGNALS: dict[str, tuple[str, ...]] = {
    "omega_C": ("omega_C", "omega_sys", "system_angular_velocity", "omega_system"),
    "omega_B": ("omega_B", "omega_base", "base_angular_velocity"),
    "delta_omega": ("delta_omega", "domega", "d_omega", "rav", "relative_angular_velocity"),
    "delta_omega_ref": (
        "delta_omega_ref",
        "delta_omega_des",
        "delta_omega_desired",
        "delta_omega_d",
        "domega_ref",
        "rav_ref",
        "rav_desired",
    ),
    "L_crb": ("L_crb", "l_CRB", "crb_angular_momentum", "angular_momentum_crb", "L_C_crb"),
    "L_coupling": (
        "L_coupling",
        "L_coupl",
        "coupling_angular_momentum",
        "angular_momentum_coupling",
        "L_C_coupling",
    ),
    "foot_tilt": ("foot_tilt", "sole_tilt", "foot_roll", "tilt"),
}
RAMV_UNITS = {
    "omega_C": "rad/s",
    "omega_B": "rad/s",
    "delta_omega": "rad/s",
    "delta_omega_ref": "rad/s",
    "L_crb": "kg m^2/s",
    "L_coupling": "kg m^2/s",
    "foot_tilt": "rad",
}
TILT_FIGURE_MIN_DEG = 1.0  # [deg] a run whose soles tilt less than this gets no foot_tilt figure
COM_MIN_SPAN = 0.01  # [m] CoM and CoP panels span at least 1 cm (micrometre wiggles stay flat)
TOP_VIEW_REACH = 0.15  # [m] the top view shows data up to this far outside the support polygon
TILT_MIN_SPAN_DEG = 2.0  # [deg] tilt panels span at least this: contact jitter stays flat


def _norm_name(name: str) -> str:
    return "".join(ch for ch in name.lower() if ch.isalnum())


_RAMV_LOOKUP = {_norm_name(a): canon for canon, aliases in RAMV_SIGNALS.items() for a in aliases}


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
    def ramv_keys(self) -> dict[str, str]:
        """Canonical RAM/V name -> dataset path, for the ones this log has."""
        found: dict[str, str] = {}
        for key in self.log.signals():
            if not key.startswith("controller/"):
                continue
            canon = _RAMV_LOOKUP.get(_norm_name(key.rsplit("/", 1)[-1]))
            if canon is not None and canon not in found and self.get(key) is not None:
                found[canon] = key
        return found

    def ramv(self, canon: str) -> tuple[np.ndarray, str] | None:
        """A RAM/V signal as (T, k) and its units, or None."""
        key = self.ramv_keys.get(canon)
        if key is None:
            return None
        data = self.get(key)
        if data is None:
            return None
        return data.reshape(len(data), -1), self.units(key, RAMV_UNITS[canon])

    @property
    def has_ramv(self) -> bool:
        return any(k != "foot_tilt" for k in self.ramv_keys)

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
def new_figure(width: float, height: float) -> Figure:
    """A Figure on an Agg canvas with constrained layout (no overlapping labels)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def pretty_units(units: str) -> str:
    return units.replace("^2", "²").replace("^3", "³")


def split_units(units: str) -> tuple[str, str]:
    """``"N; N m"`` -> ("N", "N m") (the linear and angular parts of a 6-vector's units)."""
    parts = [u.strip() for u in units.split(";")]
    return (parts[0], parts[1]) if len(parts) == 2 else (units, units)


def mark_events(ax: Axes, run: RunData, color: str | None = None) -> None:
    """Shade the push windows and mark a fall/divergence by a vertical line at its time."""
    for t0, t1, _, _ in run.push_windows:
        ax.axvspan(t0, t1, color=PUSH_COLOR, alpha=0.18, lw=0, zorder=0)
    if run.ended_badly:
        ax.axvline(run.end_time, color=color or FALL_COLOR, ls="--", lw=1.2, zorder=3)


def event_handles(run: RunData) -> list[Any]:
    """Legend entries for what :func:`mark_events` draws."""
    handles: list[Any] = []
    for i, (t0, t1, force, link) in enumerate(run.push_windows):
        label = f"push {np.linalg.norm(force):.0f} N on {link}, {t0:g}-{t1:g} s"
        handles.append(Patch(color=PUSH_COLOR, alpha=0.3, label=label if i < 2 else None))
    if run.ended_badly:
        handles.append(
            Line2D([], [], color=FALL_COLOR, ls="--", label=f"{run.status} at {run.end_time:.2f} s")
        )
    return [h for h in handles if h.get_label() and not h.get_label().startswith("_")]


def time_axis(ax: Axes, run: RunData, ylabel: str, last: bool = True) -> None:
    mark_events(ax, run)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.ticklabel_format(axis="y", useOffset=False)
    if run.t.size:
        span = max(run.t_last - float(run.t[0]), 1e-9)
        ax.set_xlim(float(run.t[0]), run.t_last + 0.01 * span)
    if last:
        ax.set_xlabel("time [s]")


def min_span(ax: Axes, span: float) -> None:
    """Widen the y range about its centre to at least ``span`` (flat signals stay flat)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def legend(ax: Axes, extra: Sequence[Any] = (), outside: bool = False, **kw: Any) -> None:
    handles, _ = ax.get_legend_handles_labels()
    handles = [*handles, *extra]
    if not handles:
        return
    if outside:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), **kw)
    else:
        ax.legend(handles=handles, loc="best", framealpha=0.8, **kw)


def note(ax: Axes, text: str) -> None:
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize=9,
        color="0.35",
        wrap=True,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"},
    )


# --------------------------------------------------------------------------------- figures
def momentum_error_figure(run: RunData) -> Figure:
    """H - H^d, linear and angular parts per axis (Nava et al. 2016, Fig. 1)."""
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    got = momentum_error(run)
    lin_u, ang_u = split_units(run.units("momentum/centroidal", "kg m/s; kg m^2/s"))
    is_error = bool(got and got[1])
    sym = "H̃" if is_error else "H"
    for k, (ax, part, units) in enumerate(
        zip(axes, ("linear", "angular"), (lin_u, ang_u), strict=True)
    ):
        sub = "L" if k == 0 else "ω"
        if got is not None:
            for i in range(3):
                ax.plot(
                    run.t,
                    got[0][:, 3 * k + i],
                    color=AXIS_COLORS[i],
                    label=f"{sym}_{sub} {AXIS_NAMES[i]}",
                )
        time_axis(ax, run, f"{part} {sym}_{sub} [{pretty_units(units)}]", last=k == 1)
        legend(ax, event_handles(run) if k == 0 else (), outside=True)
    if got is None:
        note(axes[0], "no momentum/centroidal in this log")
    what = "Momentum error H − H^d" if is_error else "Centroidal momentum H (no H^d in this log)"
    fig.suptitle(run.title(what))
    return fig


def joint_error_figure(run: RunData) -> Figure:
    """|q_j - q_j^d| and its part in each limb (Nava et al. 2016, Figs. 2-5)."""
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    err = joint_error_norm(run)
    units = run.units("state/joint_positions", "rad")
    q = run.get("state/joint_positions")
    q_d = run.get("control/joint_positions_desired")
    if err is None or q is None or q_d is None:
        note(axes[0], "no control/joint_positions_desired in this log")
    else:
        axes[0].plot(run.t, err, color="k", label="|q_j − q_j^d|")
        for i, (group, idx) in enumerate(joint_groups(run.joint_names, run.limbs).items()):
            e = np.linalg.norm(q[:, idx] - q_d[:, idx], axis=1)
            axes[1].plot(run.t, e, color=f"C{i}", label=f"{group} ({len(idx)})")
    time_axis(axes[0], run, f"|q_j − q_j^d| [{units}]", last=False)
    time_axis(axes[1], run, f"per limb [{units}]")
    legend(axes[0], event_handles(run), outside=True)
    legend(axes[1], outside=True)
    fig.suptitle(run.title("Joint position error norm |q_j − q_j^d|"))
    return fig


def com_figure(run: RunData) -> Figure:
    """CoM desired vs actual per axis, and the error (Nava et al. 2016, Fig. 7)."""
    x, x_d = run.get("com/position"), run.get("com/position_desired")
    units = run.units("com/position", "m")
    rows = 4 if x_d is not None else 3
    fig = new_figure(9.0, 2.0 * rows + 1.0)
    axes = fig.subplots(rows, 1, sharex=True)
    for i in range(3):
        ax = axes[i]
        if x is not None:
            ax.plot(run.t, x[:, i], color=AXIS_COLORS[i], label=f"x_G {AXIS_NAMES[i]}")
        if x_d is not None:
            ax.plot(run.t, x_d[:, i], color="k", ls="--", lw=1.0, label="desired x_G^d")
        time_axis(ax, run, f"CoM {AXIS_NAMES[i]} [{units}]", last=i == rows - 1)
        min_span(ax, COM_MIN_SPAN if units == "m" else 0.0)
        legend(ax, event_handles(run) if i == 0 else (), outside=True)
    if x is None:
        note(axes[0], "no com/position in this log")
    if x_d is not None and x is not None:
        scale, err_units = (1e3, "mm") if units == "m" else (1.0, units)
        for i in range(3):
            axes[3].plot(
                run.t, scale * (x[:, i] - x_d[:, i]), color=AXIS_COLORS[i], label=AXIS_NAMES[i]
            )
        time_axis(axes[3], run, f"x̃_G = x_G − x_G^d [{err_units}]")
        legend(axes[3], outside=True)
        fig.suptitle(run.title("Centre of mass: desired vs actual, and error"))
    else:
        fig.suptitle(run.title("Centre of mass (no desired CoM in this log)"))
    return fig


def contact_wrench_figure(run: RunData) -> Figure:
    """Per foot: force and moment at the sole origin, world axes, measured vs desired."""
    feet = run.feet or ["(none)"]
    fig = new_figure(5.0 * len(feet) + 1.5, 6.5)
    axes = np.asarray(fig.subplots(2, len(feet), sharex=True, squeeze=False))
    for j, foot in enumerate(feet):
        w = run.get(f"contacts/{foot}/wrench")
        w_d = run.get(f"contacts/{foot}/wrench_desired")
        f_u, m_u = split_units(run.units(f"contacts/{foot}/wrench", "N; N m"))
        for k, (label, units) in enumerate((("f", f_u), ("m", m_u))):
            ax = axes[k, j]
            for i in range(3):
                if w is not None:
                    ax.plot(run.t, w[:, 3 * k + i], color=AXIS_COLORS[i], **MEASURED)
                if w_d is not None:
                    ax.plot(run.t, w_d[:, 3 * k + i], color=AXIS_COLORS[i], **DESIRED)
            part = "force" if k == 0 else "moment"
            time_axis(ax, run, f"{part} {label} [{pretty_units(units)}]", last=k == 1)
        notes = []
        if foot in run.welded_feet:
            notes.append("welded to the world: the weld's reaction is not a contact, measured = 0")
        contact = run.get(f"contacts/{foot}/in_contact")
        if contact is not None and not contact.any():
            notes.append("never in contact")
        if w_d is None:
            notes.append("no desired wrench")
        axes[0, j].set_title(f"{foot} foot" + (f"\n({'; '.join(notes)})" if notes else ""))
    handles = [
        Line2D([], [], color=AXIS_COLORS[i], label=f"{AXIS_NAMES[i]} component") for i in range(3)
    ]
    handles += [
        Line2D([], [], color="0.3", label="measured", **MEASURED),
        Line2D([], [], color="0.3", label="desired", **DESIRED),
    ]
    axes[0, -1].legend(
        handles=[*handles, *event_handles(run)], loc="upper left", bbox_to_anchor=(1.01, 1)
    )
    fig.suptitle(
        run.title("Contact wrenches at the sole origins (world axes): measured vs desired")
    )
    return fig


def draw_top_view(ax: Axes, run: RunData, compact: bool = False) -> None:
    """The support polygon, each foot's CoP and the ZMP in the world x-y plane."""
    poly = support_polygon(run)
    pts: list[np.ndarray] = []
    for foot, rect in poly.feet.items():
        color = FOOT_COLORS[run.feet.index(foot) % len(FOOT_COLORS)] if foot in run.feet else "0.5"
        ax.add_patch(Polygon(rect, closed=True, fc=color, alpha=0.08, ec=color, lw=0.8))
        pts.append(rect)
    if poly.hull is not None and len(poly.hull) >= 3:
        label = "support polygon" if poly.feet else "CoP hull"
        ls = "-" if poly.feet else ":"
        ax.add_patch(
            Polygon(poly.hull, closed=True, fill=False, ec="k", lw=1.2, ls=ls, label=label)
        )
        pts.append(poly.hull)
    for j, foot in enumerate(run.feet):
        c = cop_world(run, foot)
        if c is not None and np.isfinite(c).any():
            color = FOOT_COLORS[j % len(FOOT_COLORS)]
            ax.plot(c[:, 0], c[:, 1], color=color, lw=1.0, label=f"CoP {foot}")
    com = run.get("com/position")
    if com is not None:
        ax.plot(com[:, 0], com[:, 1], color="tab:purple", lw=1.0, alpha=0.8, label="CoM (ground)")
        _endpoints(ax, com[:, :2], "tab:purple")
    z = zmp(run)
    if z is not None:
        ax.plot(z[:, 0], z[:, 1], color="k", lw=1.4, label="ZMP")
        _endpoints(ax, z, "k")
    z_d = zmp(run, desired=True)
    if z_d is not None:
        ax.plot(z_d[:, 0], z_d[:, 1], color="0.45", lw=1.0, ls="--", label="ZMP desired")
    ax.set_aspect("equal", adjustable="box")
    if pts:  # frame the polygon and the data near it (points far off, as in a fall, leave it)
        poly_pts = np.concatenate(pts)
        near_lo = poly_pts.min(axis=0) - TOP_VIEW_REACH
        near_hi = poly_pts.max(axis=0) + TOP_VIEW_REACH
        data = [poly_pts]
        for line in ax.get_lines():
            xy = np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float)
            keep = np.isfinite(xy).all(axis=1) & (xy >= near_lo).all(axis=1)
            keep &= (xy <= near_hi).all(axis=1)
            data.append(xy[keep])
        allp = np.concatenate(data)
        lo, hi = allp.min(axis=0) - 0.02, allp.max(axis=0) + 0.02
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.grid(True, alpha=0.3)
    notes = [poly.note]
    if z is None:
        notes.append("no measured ZMP" + (" (welded foot)" if run.welded_feet else ""))
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.yaxis.set_major_locator(MaxNLocator(6))
    title = "top view" if compact else "top view\n" + textwrap.fill("; ".join(notes), 60)
    ax.set_title(title, fontsize=9)


def _endpoints(ax: Axes, xy: np.ndarray, color: str) -> None:
    ok = np.flatnonzero(np.isfinite(xy).all(axis=1))
    if ok.size:
        ax.plot(*xy[ok[0]], marker="o", color=color, ms=4, ls="none")
        ax.plot(*xy[ok[-1]], marker="x", color=color, ms=6, ls="none")


def cop_zmp_figure(run: RunData) -> Figure:
    """Top view of CoPs and ZMP in the support polygon, and their x and y over time."""
    fig = new_figure(12.0, 6.5)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
    top = fig.add_subplot(grid[:, 0])
    draw_top_view(top, run)
    ax_x = fig.add_subplot(grid[0, 1])
    ax_y = fig.add_subplot(grid[1, 1], sharex=ax_x)
    series: list[tuple[str, np.ndarray, dict[str, Any]]] = []
    for j, foot in enumerate(run.feet):
        c = cop_world(run, foot)
        if c is not None:
            series.append((f"CoP {foot}", c, {"color": FOOT_COLORS[j % len(FOOT_COLORS)]}))
    z = zmp(run)
    if z is not None:
        series.append(("ZMP", z, {"color": "k", "lw": 1.4}))
    z_d = zmp(run, desired=True)
    if z_d is not None:
        series.append(("ZMP desired", z_d, {"color": "0.45", "ls": "--"}))
    com = run.get("com/position")
    if com is not None:
        series.append(("CoM (ground)", com, {"color": "tab:purple", "alpha": 0.8}))
    for k, ax in enumerate((ax_x, ax_y)):
        for label, data, style in series:
            ax.plot(run.t, data[:, k], label=label, **{"lw": 1.0, **style})
        time_axis(ax, run, f"world {AXIS_NAMES[k]} [m]", last=k == 1)
        min_span(ax, COM_MIN_SPAN)
    polygon = [h for h in top.get_legend_handles_labels()[0] if isinstance(h, Polygon)]
    legend(ax_x, [*polygon, *event_handles(run)], outside=True, fontsize=8)
    fig.suptitle(run.title("Centres of pressure and ZMP"))
    return fig


def joint_torque_figure(run: RunData) -> Figure:
    """Applied joint torques, one panel per limb."""
    groups = joint_groups(run.joint_names, run.limbs)
    tau = run.get("control/joint_torques")
    units = run.units("control/joint_torques", "N m")
    fig = new_figure(10.0, max(4.0, 1.9 * len(groups) + 1.0))  # one group: all joints
    axes = np.atleast_1d(fig.subplots(len(groups), 1, sharex=True))
    for k, (ax, (group, idx)) in enumerate(zip(axes, groups.items(), strict=True)):
        for n, i in enumerate(idx):
            if tau is not None:
                ax.plot(run.t, tau[:, i], color=f"C{n}", lw=1.0, label=run.joint_names[i])
        time_axis(ax, run, f"{group} [{units}]", last=k == len(groups) - 1)
        legend(ax, event_handles(run) if k == 0 else (), outside=True, fontsize=7)
    if tau is None:
        note(axes[0], "no control/joint_torques in this log")
    fig.suptitle(run.title("Applied joint torques"))
    return fig


def support_feet(run: RunData) -> list[str]:
    """The feet that touch the ground at some time, or are welded (a swing foot's tilt is
    not a foot tilt)."""
    out = []
    for foot in run.feet:
        contact = run.get(f"contacts/{foot}/in_contact")
        if foot in run.welded_feet or (contact is not None and contact.any()):
            out.append(foot)
    return out


def _tilt_row(axes: Sequence[Axes], run: RunData, last: bool) -> None:
    names = ("roll", "pitch", "tilt")
    for k, ax in enumerate(axes):
        for j, foot in enumerate(run.feet):
            if foot not in support_feet(run):
                continue
            tilt = sole_tilt(run, foot)
            if tilt is not None:
                ax.plot(run.t, np.degrees(tilt[:, k]), color=FOOT_COLORS[j % 4], label=foot)
        signal = run.ramv("foot_tilt")
        if signal is not None and k < signal[0].shape[1]:
            scale = 180.0 / math.pi if signal[1] == "rad" else 1.0
            ax.plot(run.t, scale * signal[0][:, k], color="k", ls=":", label="controller")
        time_axis(ax, run, f"sole {names[k]} [deg]", last=last)
        min_span(ax, TILT_MIN_SPAN_DEG)
    legend(axes[-1], outside=True, fontsize=8)


def ramv_figure(run: RunData) -> Figure | None:
    """RAM/V runs: angular momentum split l_C = L_CRB + L_coupling, Delta-omega vs its reference,
    omega_C vs omega_B (Kanamiya, RAM/V), and the foot tilt. None without RAM/V signals."""
    if not run.has_ramv:
        return None
    rows: list[str] = []
    if run.ramv("L_crb") or run.ramv("L_coupling"):
        rows.append("split")
    if run.ramv("delta_omega") or run.ramv("delta_omega_ref"):
        rows.append("delta")
    if run.ramv("omega_C") or run.ramv("omega_B"):
        rows.append("omega")
    rows.append("tilt")
    fig = new_figure(13.0, 2.4 * len(rows) + 1.0)
    axes = np.asarray(fig.subplots(len(rows), 3, sharex=True, squeeze=False))
    H = run.get("momentum/centroidal")
    for r, row in enumerate(rows):
        last = r == len(rows) - 1
        if row == "tilt":
            _tilt_row(axes[r], run, last)
            continue
        if row == "split":
            entries = [("L_CRB", run.ramv("L_crb"), "tab:blue", "-"),
                       ("L_coupling", run.ramv("L_coupling"), "tab:orange", "-")]  # fmt: skip
            if H is not None:
                entries.insert(0, ("l_C (momentum/centroidal)", (H[:, 3:], "kg m^2/s"), "k", "-"))
            sym = "angular momentum"
        elif row == "delta":
            entries = [("Δω", run.ramv("delta_omega"), "tab:blue", "-"),
                       ("Δω^ref", run.ramv("delta_omega_ref"), "k", "--")]  # fmt: skip
            sym = "Δω"
        else:
            entries = [("ω_C", run.ramv("omega_C"), "tab:blue", "-"),
                       ("ω_B", run.ramv("omega_B"), "tab:green", "-")]  # fmt: skip
            sym = "ω"
        units = next((e[1][1] for e in entries if e[1] is not None), "-")
        for k, ax in enumerate(axes[r]):
            for label, got, color, ls in entries:
                if got is not None and k < got[0].shape[1]:
                    ax.plot(run.t, got[0][:, k], color=color, ls=ls, lw=1.1, label=label)
            time_axis(ax, run, f"{sym} {AXIS_NAMES[k]} [{pretty_units(units)}]", last=last)
        legend(axes[r][-1], event_handles(run) if r == 0 else (), outside=True, fontsize=8)
    fig.suptitle(run.title("RAM/V: angular momentum split, relative angular velocity, foot tilt"))
    return fig


def foot_tilt_figure(run: RunData) -> Figure | None:
    """Sole roll, pitch and tilt of each foot; None when no sole tilts beyond 1 deg."""
    tilts = [t for f in support_feet(run) if (t := sole_tilt(run, f)) is not None]
    if not tilts or max(np.nanmax(np.abs(t[:, 2])) for t in tilts) < math.radians(
        TILT_FIGURE_MIN_DEG
    ):
        return None
    fig = new_figure(13.0, 3.6)
    axes = fig.subplots(1, 3, sharex=True)
    _tilt_row(axes, run, last=True)
    fig.suptitle(run.title("Foot tilt (from contacts/<foot>/sole_pose)"))
    return fig


METRIC_TEXT_CHARS = 34  # a longer text metric would run off the summary sheet


def _metrics_text(run: RunData) -> str:
    metrics = run.log.metrics
    if not metrics:
        return "no /metrics in this log"
    lines = []
    for key in sorted(metrics):
        value = metrics[key]
        if isinstance(value, float):
            text = f"{value:.4g}"
        else:
            text = str(value)
            if len(text) > METRIC_TEXT_CHARS:  # e.g. the list of joints that met a limit
                text = text[: METRIC_TEXT_CHARS - 3] + "..."
        lines.append(f"{key:<27}{text}")
    return "\n".join(lines)


def summary_figure(run: RunData) -> Figure:
    """The key panels on one sheet."""
    fig = new_figure(14.0, 11.0)
    grid = fig.add_gridspec(3, 2)
    ax_q = fig.add_subplot(grid[0, 0])
    ax_h = fig.add_subplot(grid[0, 1], sharex=ax_q)
    ax_c = fig.add_subplot(grid[1, 0], sharex=ax_q)
    ax_f = fig.add_subplot(grid[1, 1], sharex=ax_q)
    ax_top = fig.add_subplot(grid[2, 0])
    ax_m = fig.add_subplot(grid[2, 1])

    err = joint_error_norm(run)
    if err is not None:
        ax_q.plot(run.t, err, color="k", label="|q_j − q_j^d|")
    time_axis(ax_q, run, f"|q_j − q_j^d| [{run.units('state/joint_positions', 'rad')}]")
    ax_q.set_title("joint error norm")
    legend(ax_q, event_handles(run))

    got = momentum_error(run)
    lin_u, ang_u = split_units(run.units("momentum/centroidal", "kg m/s; kg m^2/s"))
    sym = "H̃" if got and got[1] else "H"
    ax_h2 = ax_h.twinx()
    if got is not None:
        ax_h.plot(
            run.t, np.linalg.norm(got[0][:, :3], axis=1), color="tab:blue", label=f"|{sym}_L|"
        )
        ax_h2.plot(
            run.t, np.linalg.norm(got[0][:, 3:], axis=1), color="tab:red", label=f"|{sym}_ω|"
        )
    time_axis(ax_h, run, f"|{sym}_L| [{pretty_units(lin_u)}]")
    ax_h.yaxis.label.set_color("tab:blue")
    ax_h2.set_ylabel(f"|{sym}_ω| [{pretty_units(ang_u)}]", color="tab:red")
    ax_h.set_title("momentum error norms" if sym == "H̃" else "momentum norms (no H^d logged)")
    for ax in (ax_h, ax_h2):  # headroom for the legend above the curves of both y axes
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + 0.25 * (hi - lo))
    ax_h.legend(
        handles=[*ax_h.get_legend_handles_labels()[0], *ax_h2.get_legend_handles_labels()[0]],
        loc="upper center",
        ncol=2,
        framealpha=0.8,
    )

    x, x_d = run.get("com/position"), run.get("com/position_desired")
    if x is not None and x_d is not None:
        for i in range(3):
            ax_c.plot(run.t, 1e3 * (x[:, i] - x_d[:, i]), color=AXIS_COLORS[i], label=AXIS_NAMES[i])
        time_axis(ax_c, run, "x_G − x_G^d [mm]")
        ax_c.set_title("CoM error")
    elif x is not None:
        for i in range(3):
            ax_c.plot(run.t, 1e3 * (x[:, i] - x[0, i]), color=AXIS_COLORS[i], label=AXIS_NAMES[i])
        time_axis(ax_c, run, "x_G − x_G(0) [mm]")
        ax_c.set_title("CoM displacement (no desired CoM logged)")
    legend(ax_c)

    f_u = split_units(run.units("contacts/left/wrench", "N; N m"))[0] if run.feet else "N"
    for j, foot in enumerate(run.feet):
        color = FOOT_COLORS[j % len(FOOT_COLORS)]
        w = run.get(f"contacts/{foot}/wrench")
        w_d = run.get(f"contacts/{foot}/wrench_desired")
        if w is not None:
            ax_f.plot(run.t, w[:, 2], color=color, label=f"{foot} measured", **MEASURED)
        if w_d is not None:
            ax_f.plot(run.t, w_d[:, 2], color=color, label=f"{foot} desired", **DESIRED)
    time_axis(ax_f, run, f"f_z [{f_u}]")
    welded = (
        f" ({', '.join(sorted(run.welded_feet))} welded: measured = 0)" if run.welded_feet else ""
    )
    ax_f.set_title("vertical contact forces" + welded)
    legend(ax_f, fontsize=8)

    draw_top_view(ax_top, run, compact=True)
    legend(ax_top, outside=True, fontsize=8)

    ax_m.axis("off")
    ax_m.text(0.0, 1.0, _metrics_text(run), family="monospace", fontsize=8.5, va="top",
              transform=ax_m.transAxes)  # fmt: skip
    ax_m.set_title("/metrics", loc="left")
    fig.suptitle(run.title("Summary"))
    return fig


FIGURES = (
    ("summary", summary_figure),
    ("momentum_error", momentum_error_figure),
    ("joint_error", joint_error_figure),
    ("com", com_figure),
    ("contact_wrenches", contact_wrench_figure),
    ("cop_zmp", cop_zmp_figure),
    ("joint_torques", joint_torque_figure),
    ("ramv", ramv_figure),
    ("foot_tilt", lambda run: None if run.has_ramv else foot_tilt_figure(run)),
)


def figures(log: RunLog, only: Iterable[str] | None = None) -> dict[str, Figure]:
    """The standard figures of one log, by file stem (see the module docstring)."""
    if not len(log):
        raise BalancectlError(f"{log.path}: the log has no rows to plot")
    wanted = set(only) if only is not None else None
    run = RunData(log)
    out: dict[str, Figure] = {}
    for name, build in FIGURES:
        if wanted is not None and name not in wanted:
            continue
        fig = build(run)
        if fig is not None:
            out[name] = fig
    return out


def parse_formats(formats: str | Iterable[str]) -> list[str]:
    """``"png,pdf"`` or ``["png"]`` -> ["png", "pdf"]; raises on an unknown format."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out = [f.strip().lower().lstrip(".") for f in items if f.strip()]
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise BalancectlError(
            f"unknown figure format(s) {bad or formats!r}; available formats: {list(FORMATS)}"
        )
    return list(dict.fromkeys(out))


def save_figures(
    figs: dict[str, Figure], out_dir: str | os.PathLike[str], formats: Iterable[str]
) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fig in figs.items():
        for fmt in formats:
            path = out / f"{name}.{fmt}"
            fig.savefig(path, dpi=DPI)
            written.append(path)
    return written


def default_plot_dir(path: str | os.PathLike[str]) -> Path:
    """``<log folder>/plots``."""
    return Path(path).parent / "plots"


def plot_log(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    formats: str | Iterable[str] = ("png",),
) -> list[Path]:
    """Write the standard figures of the log at ``path`` into ``out_dir`` (default
    ``<log folder>/plots``) in each format; return the files written."""
    fmts = parse_formats(formats)
    with RunLog(path) as log:
        figs = figures(log)
        return save_figures(figs, out_dir or default_plot_dir(path), fmts)
