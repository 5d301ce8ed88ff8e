"""The names, units and shapes of the HDF5 run log (``run.h5``), as laid out in DESIGN.md.

One place for every name the writer writes and the reader reads. Signals may be added to the
table; a name is never reused for another meaning. Per-tick shapes use ``"n"`` for the number of
controlled joints (the order of ``models/<robot>.yaml``); ``<foot>`` stands for a contact name.
"""

from __future__ import annotations

import itertools
from enum import Enum
from typing import NamedTuple

from balancectl.signals import MOMENTUM_ELEMENTS, declared, find_signal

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


_MOMENTUM = MOMENTUM_ELEMENTS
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


# The controllers' own signals (``controller/<key>``, from ``Command.signals``) are declared by
# each controller beside its settings model (balancectl/signals.py: units, meaning, elements); the
# log's ``controller`` attribute says whose. A ``signal_specs`` entry given to LogWriter wins.
def _controller_entry(
    path: str, controller: str | None = None
) -> tuple[str, str, tuple[tuple[str, str], ...] | None] | None:
    parts = path.split("/")
    if len(parts) != 2 or parts[0] != "controller":
        return None
    found = find_signal(parts[1], controller)
    return None if found is None else (found.units, found.description, found.elements)


def controller_spec(
    path: str, shape: tuple[int, ...], dtype: str, controller: str | None = None
) -> SignalSpec | None:
    """Units and meaning of a controller's own signal ``controller/<key>`` as ``controller``
    (a controller type; None: any) declares it, or None if none does."""
    entry = _controller_entry(path, controller)
    if entry is None:
        return None
    return SignalSpec(entry[0], shape, entry[1], dtype)


def controller_shape(path: str, controller: str | None, n_joints: int) -> tuple[int, ...] | None:
    """The per-tick shape ``controller`` declares for ``controller/<key>`` (``"n"`` resolved),
    or None when it declares none (or is not a registered controller: another tool's log)."""
    parts = path.split("/")
    if len(parts) != 2 or parts[0] != "controller" or controller not in declared():
        return None
    found = find_signal(parts[1], controller)
    if found is None or found.shape is None:
        return None
    return resolve_shape(found.shape, n_joints)


def signal_elements(
    path: str,
    shape: tuple[int, ...],
    units: str,
    joint_names: list[str],
    controller: str | None = None,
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
        entry = _controller_entry(path, controller)
        known = entry[2] if entry is not None else None
    if known is not None and shape == (len(known),):
        return list(known)
    if shape == ():
        return [(parts[-1], units)]
    if len(shape) == 1 and shape[0] == len(joint_names):
        return [(name, units) for name in joint_names]
    return [("_".join(map(str, index)), units) for index in itertools.product(*map(range, shape))]
