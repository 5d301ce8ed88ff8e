"""The names, units and shapes of the HDF5 run log (``run.h5``), as laid out in DESIGN.md.

One place for every name the writer writes and the reader reads. Signals may be added to the
table; a name is never reused for another meaning. Per-tick shapes use ``"n"`` for the number of
controlled joints (the order of ``models/<robot>.yaml``); ``<foot>`` stands for a contact name.
"""

from __future__ import annotations

import itertools
from enum import Enum
from typing import NamedTuple

FORMAT = "balancectl-log"
FORMAT_VERSION = 1


class RunStatus(str, Enum):
    """How a run ended: the value of the ``status`` attribute of ``/status``."""

    COMPLETED = "completed"
    FELL = "fell"
    DIVERGED = "diverged"
    INTERRUPTED = "interrupted"
    ERROR = "error"


STATUSES: tuple[str, ...] = tuple(s.value for s in RunStatus)

# What ``/status`` says from the moment the file exists until ``LogWriter.close`` overwrites it.
REASON_NO_FINAL_STATUS = "the run ended without writing a final status (killed or crashed)"
REASON_CTRL_C = "interrupted by the user (Ctrl-C)"

# Root attributes the writer fills in itself.
ATTR_FORMAT = "format"
ATTR_FORMAT_VERSION = "format_version"
ATTR_CREATED_UTC = "created_utc"
ATTR_BALANCECTL_VERSION = "balancectl_version"
ATTR_GIT_COMMIT = "git_commit"  # only when the package sits in a git checkout with a commit
ATTR_PYTHON_VERSION = "python_version"
ATTR_NUMPY_VERSION = "numpy_version"
ATTR_H5PY_VERSION = "h5py_version"
ATTR_HDF5_VERSION = "hdf5_version"
WRITER_ATTRS: tuple[str, ...] = (
    ATTR_FORMAT,
    ATTR_FORMAT_VERSION,
    ATTR_CREATED_UTC,
    ATTR_BALANCECTL_VERSION,
    ATTR_PYTHON_VERSION,
    ATTR_NUMPY_VERSION,
    ATTR_H5PY_VERSION,
    ATTR_HDF5_VERSION,
)

# Root attributes the caller passes in ``attrs`` (the writer never imports pinocchio or pybullet).
ATTR_PINOCCHIO_VERSION = "pinocchio_version"
ATTR_PYBULLET_VERSION = "pybullet_version"
RUN_ATTRS: tuple[str, ...] = (
    "robot",
    "controller",
    "scenario_name",
    "dt_sim",
    "dt_control",
    "seed",
)

# ``/status`` attributes.
STATUS_GROUP = "status"
STATUS_ATTR_STATUS = "status"
STATUS_ATTR_REASON = "reason"
STATUS_ATTR_T_END = "t_end"  # [s] time of the last row known to be on disk

METRICS_GROUP = "metrics"
CONTACTS_GROUP = "contacts"

# Datasets written once, when the file is created.
SCENARIO_RESOLVED_YAML = "scenario/resolved_yaml"
SCENARIO_SOURCE_YAML = "scenario/source_yaml"
MODEL_URDF = "model/urdf"
MODEL_JOINT_NAMES = "model/joint_names"
MODEL_FOOT_NAMES = "model/foot_names"  # added to DESIGN.md's layout: the contact names, in order
DISTURBANCES_PUSHES = "disturbances/pushes"
TIME = "time"

# Provenance (added in format_version 1 without a bump: readers of older logs find none of it).
# Root attributes the writer fills in itself, beside ``git_commit``; the git ones only when the
# package sits in a git checkout.
ATTR_GIT_DIRTY = "git_dirty"  # bool: tracked files differ from HEAD, or untracked files exist
ATTR_GIT_DIFF_SHA256 = "git_diff_sha256"  # sha256 of ``git diff --binary HEAD`` (tracked changes)
ATTR_HOSTNAME = "hostname"
ATTR_CPU = "cpu"  # the CPU model, as /proc/cpuinfo (or platform.processor()) names it
PROVENANCE_ATTRS: tuple[str, ...] = (
    ATTR_GIT_DIRTY,
    ATTR_GIT_DIFF_SHA256,
    ATTR_HOSTNAME,
    ATTR_CPU,
)
PROVENANCE_GROUP = "provenance"
PROVENANCE_OVERRIDES = "provenance/overrides"  # the ``--set KEY=VALUE`` texts, as given, in order
PROVENANCE_PIP_FREEZE = "provenance/pip_freeze"  # installed distributions, ``name==version`` lines
PROVENANCE_GIT_DIFF = "provenance/git_diff"  # the diff itself (empty past GIT_DIFF_MAX_BYTES)
PROVENANCE_GIT_UNTRACKED = "provenance/git_untracked"  # untracked, not ignored, file names
GIT_DIFF_MAX_BYTES = 1 << 20
# ``/provenance`` attributes: platform, machine, cpu_count, python_executable, argv (JSON list),
# git_diff_bytes (the diff's size, also when it was too large to store).

# Written beside ``run.h5`` by ``LogWriter.close``: status, reason, t_end and ``/metrics`` as JSON
# (non-finite numbers as null). A log named ``x.h5`` other than ``run.h5`` gets ``x.metrics.json``.
METRICS_JSON = "metrics.json"

# Groups whose datasets are not time series.
STATIC_GROUPS: tuple[str, ...] = (
    "scenario",
    "model",
    "disturbances",
    STATUS_GROUP,
    METRICS_GROUP,
    PROVENANCE_GROUP,
)

# Signals measured with the wall clock: they differ between two otherwise identical runs.
WALL_CLOCK_SIGNALS: tuple[str, ...] = (
    "control/solve_time",
    "controller/qp_solve_time",  # the momentum controller's wrench QP (controllers/momentum.py)
)

# Fields of the ``/disturbances/pushes`` table: (name, units).
PUSH_FIELDS: tuple[tuple[str, str], ...] = (
    ("link", "-"),
    ("t_start", "s"),
    ("duration", "s"),
    ("force", "N"),
    ("point", "m"),
)


class SignalSpec(NamedTuple):
    """What one dataset holds: units, per-tick shape (``"n"`` = joints), dtype and meaning."""

    units: str
    shape: tuple[int | str, ...]
    description: str
    dtype: str = "float64"


STATIC_SPECS: dict[str, SignalSpec] = {
    SCENARIO_RESOLVED_YAML: SignalSpec(
        "-", (), "the full scenario after defaults and overrides (YAML text)", "str"
    ),
    SCENARIO_SOURCE_YAML: SignalSpec("-", (), "the scenario file as given (YAML text)", "str"),
    MODEL_URDF: SignalSpec("-", (), "the exact URDF text both engines loaded", "str"),
    MODEL_JOINT_NAMES: SignalSpec(
        "-", ("n",), "controlled joints, in the order of every (T, n) signal", "str"
    ),
    MODEL_FOOT_NAMES: SignalSpec("-", ("feet",), "contact names, the groups of /contacts", "str"),
    DISTURBANCES_PUSHES: SignalSpec(
        "; ".join(f"{name}: {units}" for name, units in PUSH_FIELDS),
        ("pushes",),
        "external pushes: link, t_start, duration, force (3,), point (3,)",
        "compound",
    ),
    PROVENANCE_OVERRIDES: SignalSpec(
        "-",
        ("overrides",),
        "the --set KEY=VALUE overrides as given, apart from the scenario",
        "str",
    ),
    PROVENANCE_PIP_FREEZE: SignalSpec(
        "-", (), "installed Python distributions, one name==version a line (pip freeze)", "str"
    ),
    PROVENANCE_GIT_DIFF: SignalSpec(
        "-",
        ("bytes",),
        "git diff --binary HEAD of the checkout holding balancectl, its bytes (a diff may hold"
        " any byte, HDF5 text may not)",
        "uint8",
    ),
    PROVENANCE_GIT_UNTRACKED: SignalSpec(
        "-", ("files",), "untracked files of that checkout that .gitignore does not hide", "str"
    ),
}

TIME_SPEC = SignalSpec("s", (), "simulation time of each log row")

# Time series: the per-tick part of the shape; every dataset is (T, *shape).
SIGNAL_SPECS: dict[str, SignalSpec] = {
    "state/base_position": SignalSpec("m", (3,), "base frame origin, world"),
    "state/base_orientation": SignalSpec("-", (4,), "quaternion xyzw, world <- base"),
    "state/base_linear_velocity": SignalSpec(
        "m/s", (3,), "mixed: world velocity of the base frame origin"
    ),
    "state/base_angular_velocity": SignalSpec("rad/s", (3,), "base angular velocity, world"),
    "state/joint_positions": SignalSpec("rad", ("n",), "joint positions"),
    "state/joint_velocities": SignalSpec("rad/s", ("n",), "joint velocities"),
    "com/position": SignalSpec("m", (3,), "centre of mass, world"),
    "com/position_desired": SignalSpec("m", (3,), "desired centre of mass, world"),
    "momentum/centroidal": SignalSpec(
        "kg m/s; kg m^2/s", (6,), "centroidal momentum [linear; angular] about the CoM, world axes"
    ),
    "momentum/desired": SignalSpec(
        "kg m/s; kg m^2/s", (6,), "desired centroidal momentum [linear; angular], world axes"
    ),
    "control/joint_torques": SignalSpec("N m", ("n",), "joint torques applied"),
    "control/joint_positions_desired": SignalSpec(
        "rad", ("n",), "desired joint positions (posture reference)"
    ),
    "control/solve_time": SignalSpec("s", (), "controller wall time per tick (wall clock)"),
    "contacts/<foot>/wrench": SignalSpec(
        "N; N m",
        (6,),
        "[force; moment] exerted by the ground, measured in simulation, at the sole origin,"
        " world axes",
    ),
    "contacts/<foot>/wrench_desired": SignalSpec(
        "N; N m", (6,), "desired [force; moment] at the sole origin, world axes"
    ),
    "contacts/<foot>/cop": SignalSpec("m", (2,), "centre of pressure in the sole frame"),
    "contacts/<foot>/in_contact": SignalSpec("-", (), "the foot touches the ground", "bool"),
    "contacts/<foot>/sole_pose": SignalSpec(
        "m; -", (7,), "sole frame position and xyzw orientation, world"
    ),
}

UNSPECIFIED_UNITS = "unspecified"


def signal_spec(path: str) -> SignalSpec | None:
    """The standard spec of a time series ``path`` (a contact path matches any foot), or None."""
    spec = SIGNAL_SPECS.get(path)
    if spec is not None:
        return spec
    parts = path.split("/")
    if len(parts) == 3 and parts[0] == CONTACTS_GROUP:
        return SIGNAL_SPECS.get(f"{CONTACTS_GROUP}/<foot>/{parts[2]}")
    return None


def resolve_shape(shape: tuple[int | str, ...], n_joints: int) -> tuple[int, ...]:
    """A spec shape with ``"n"`` replaced by the number of joints."""
    return tuple(n_joints if dim == "n" else int(dim) for dim in shape)


# Element names and units of each standard time series, for exports and data frames: one
# (name, units) per element of the per-tick shape. Joint-shaped signals take the joint names.
_XYZ = ("x", "y", "z")
_QUAT = ("qx", "qy", "qz", "qw")  # xyzw, as every quaternion of the log


def _named(names: tuple[str, ...], units: str) -> tuple[tuple[str, str], ...]:
    return tuple((name, units) for name in names)


_MOMENTUM = _named(tuple(f"linear_{a}" for a in _XYZ), "kg m/s") + _named(
    tuple(f"angular_{a}" for a in _XYZ), "kg m^2/s"
)
_WRENCH = _named(("fx", "fy", "fz"), "N") + _named(("mx", "my", "mz"), "N m")
SIGNAL_ELEMENTS: dict[str, tuple[tuple[str, str], ...]] = {
    "state/base_position": _named(_XYZ, "m"),
    "state/base_orientation": _named(_QUAT, "-"),
    "state/base_linear_velocity": _named(_XYZ, "m/s"),
    "state/base_angular_velocity": _named(_XYZ, "rad/s"),
    "com/position": _named(_XYZ, "m"),
    "com/position_desired": _named(_XYZ, "m"),
    "momentum/centroidal": _MOMENTUM,
    "momentum/desired": _MOMENTUM,
    "contacts/<foot>/wrench": _WRENCH,
    "contacts/<foot>/wrench_desired": _WRENCH,
    "contacts/<foot>/cop": _named(("x", "y"), "m"),
    "contacts/<foot>/sole_pose": _named(_XYZ, "m") + _named(_QUAT, "-"),
}


# The controllers' own signals (``controller/<key>``, from ``Command.signals``): units, meaning and,
# for vectors of a fixed layout, their elements. A ``signal_specs`` entry given to LogWriter wins.
_LIN_ANG = tuple(f"linear_{a}" for a in _XYZ), tuple(f"angular_{a}" for a in _XYZ)
_TWIST = tuple(f"v_{a}" for a in _XYZ), tuple(f"omega_{a}" for a in _XYZ)
_CONTROLLER_SIGNALS: dict[str, tuple[str, str, tuple[tuple[str, str], ...] | None]] = {
    # momentum-based controller (controllers/momentum.py), Nava et al. 2016
    "H_tilde": ("kg m/s; kg m^2/s", "H~ = H - H^d, eq. (11a)", _MOMENTUM),
    "I_H": (
        "kg m; kg m^2",
        "I_H~ = [m (x_com - x_com^d); I_omega], eqs. (11a), (22)",
        _named(_LIN_ANG[0], "kg m") + _named(_LIN_ANG[1], "kg m^2"),
    ),
    "Hdot_star": (
        "N; N m",
        "Hdot* = Hdot^d - K_p H~ - K_i I_H~, eq. (11a)",
        _named(_LIN_ANG[0], "N") + _named(_LIN_ANG[1], "N m"),
    ),
    "Hdot_residual": (
        "N; N m",
        "G f - m g e_3 - Hdot*: what the QP's eq. (16c) misses",
        _named(_LIN_ANG[0], "N") + _named(_LIN_ANG[1], "N m"),
    ),
    "tau_0": ("N m", "tau_0 = h_bar_j - J_bar_j^T f - u_0, eq. (15c)", None),
    "qp_status": ("-", "status of the wrench QP (0: solved)", None),
    "qp_solve_time": ("s", "wall time of the wrench QP (wall clock)", None),
    "tau_saturated": ("-", "number of joints whose |tau| exceeds its limit", None),
    # RAM/V controller (controllers/ramv.py), Kanamiya 2018
    "V_M": (
        "m/s; rad/s",
        "measured CRB twist [v_C; omega_B], eq. (11)",
        _named(_TWIST[0], "m/s") + _named(_TWIST[1], "rad/s"),
    ),
    "V_M_ref": (
        "m/s; rad/s",
        "CRB twist reference [v_C^ref; omega_B^ref], eqs. (11)-(12)",
        _named(_TWIST[0], "m/s") + _named(_TWIST[1], "rad/s"),
    ),
    "omega_C": ("rad/s", "measured CRB angular velocity omega_C", None),
    "omega_B": ("rad/s", "base angular velocity omega_B", None),
    "delta_omega": ("rad/s", "Delta omega = omega_C - omega_B, Sec. 6", None),
    "delta_omega_ref": ("rad/s", "the RAV input Delta omega^ref, eqs. (19)-(21)", None),
    "l_crb": ("kg m^2/s", "I_C omega_B, the CRB part of the angular momentum, eq. (2)", None),
    "l_coupling": ("kg m^2/s", "H_C theta_dot, the coupling angular momentum, eq. (2)", None),
    "theta_dot_c": ("rad/s", "theta_dot^c = -J_c^+ C_c^T V_M^ref, eq. (15)", None),
    "theta_dot_m": ("rad/s", "theta_dot^m, the CRB-motion term of eq. (15)", None),
    "theta_dot_am": ("rad/s", "theta_dot^am, the RAV term of eq. (15)", None),
    "theta_dot_n": ("rad/s", "theta_dot^n, the null-space term of eq. (15)", None),
    "theta_dot": ("rad/s", "joint rates commanded, eq. (15)", None),
    "q_ref": ("rad", "joint position reference of the servo (after the anti-windup clamp)", None),
    "dq_ref": (
        "rad/s",
        "servo velocity reference: eq. (15)'s rates, 0 where q_ref is at its range",
        None,
    ),
    "q_ref_clamped": ("-", "per joint: 1 where the anti-windup clamp held q_ref this tick", None),
    "e_pC": ("m", "e_pC = r_C^des - r_C, eq. (12)", None),
    "e_oB": ("rad", "e_oB = log(R_B^des R_B^T), eq. (12)", None),
    "e_oF": ("rad", "tilt of the mean stance sole (eq. 22's e_oF)", None),
    "E_SW": (
        "m; rad",
        "swing-foot error [p^des - p; log(R^des R^T)]",
        _named(tuple(f"p_{a}" for a in _XYZ), "m") + _named(tuple(f"o_{a}" for a in _XYZ), "rad"),
    ),
    "V_SW_ref": (
        "m/s; rad/s",
        "swing-foot twist reference V_SW^ref",
        _named(_TWIST[0], "m/s") + _named(_TWIST[1], "rad/s"),
    ),
    "omega_tilde": ("rad/s", "omega~ = J_omega (theta_dot^c + theta_dot^m), eq. (15)", None),
    "contact_residual": ("m/s, rad/s", "max |C_c^T V_M^ref + J_c theta_dot|", None),
    "Jc_filtered": ("-", "the filter of J_c^+ acted (a near-singular stance)", None),
}


def controller_signal_table() -> dict[str, tuple[str, str, tuple[tuple[str, str], ...] | None]]:
    """Every controller signal the schema knows: key -> (units, meaning, elements or None)."""
    return dict(_CONTROLLER_SIGNALS)


def _controller_entry(path: str) -> tuple[str, str, tuple[tuple[str, str], ...] | None] | None:
    parts = path.split("/")
    if len(parts) != 2 or parts[0] != "controller":
        return None
    key = parts[1]
    if key.startswith("e_oF_") and key != "e_oF_":  # one per foot: e_oF_<foot>
        return ("rad", f"tilt of the sole {key[5:]}", None)
    return _CONTROLLER_SIGNALS.get(key)


def controller_spec(path: str, shape: tuple[int, ...], dtype: str) -> SignalSpec | None:
    """Units and meaning of a controller's own signal ``controller/<key>``, or None if unknown."""
    entry = _controller_entry(path)
    if entry is None:
        return None
    return SignalSpec(entry[0], shape, entry[1], dtype)


def signal_elements(
    path: str, shape: tuple[int, ...], units: str, joint_names: list[str]
) -> list[tuple[str, str]]:
    """(name, units) of every element of a time series ``path`` of per-tick ``shape``, in C order.

    Standard vectors name their components (``x``, ``qw``, ``fx``, ``linear_x``, ...); a signal
    with one value per joint (standard or a controller's) takes the joint names; a scalar takes
    the last part of its path; anything else is indexed (``2`` or ``1_0``). ``units`` (the
    dataset's attribute) applies to every element not in :data:`SIGNAL_ELEMENTS`.
    """
    parts = path.split("/")
    key = path
    if len(parts) == 3 and parts[0] == CONTACTS_GROUP:
        key = f"{CONTACTS_GROUP}/<foot>/{parts[2]}"
    known = SIGNAL_ELEMENTS.get(key)
    if known is None:
        entry = _controller_entry(path)
        known = entry[2] if entry is not None else None
    if known is not None and shape == (len(known),):
        return list(known)
    if shape == ():
        return [(parts[-1], units)]
    if len(shape) == 1 and shape[0] == len(joint_names):
        return [(name, units) for name in joint_names]
    return [("_".join(map(str, index)), units) for index in itertools.product(*map(range, shape))]
