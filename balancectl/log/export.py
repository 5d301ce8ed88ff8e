"""Exports of a run log: robot-log-visualizer's ``.mat`` layout (``rlv``) and tidy CSV (``csv``).

``rlv``: the layout of bipedal-locomotion-framework's YarpRobotLoggerDevice, which
robot-log-visualizer 0.14.1 opens (``signal_provider/matfile_signal_provider.py``, h5py only):

* a MAT v7.3 file, i.e. HDF5 behind a 512-byte MATLAB user block, every variable tagged with a
  ``MATLAB_class`` attribute (``struct`` groups with ``MATLAB_fields``, ``double`` data, ``char``
  text as uint16 with ``MATLAB_int_decode = 2``, ``cell`` arrays of object references into
  ``/#refs#``), the conventions of MATLAB's own v7.3 files (checked here with mat73, a reader
  that follows them; no MATLAB was at hand);
* the top-level struct ``robot_logger_device`` (0.14.1 hard-codes the name) and the char
  ``version`` (``0.1.0``, BLF's format version), no other top-level group (the GUI takes the first
  group as the root);
* in ``robot_logger_device``: ``description_list`` (cell of the joint names; the 3-D view loads
  these joints of the model), ``yarp_robot_name`` (char: a folder on ``GAZEBO_MODEL_PATH``,
  ``GZ_SIM_RESOURCE_PATH``, ``ROS_PACKAGE_PATH`` or ``AMENT_PREFIX_PATH``/share holding the URDF;
  for iCub the icub-models model name, e.g. ``iCubGazeboV2_5``) and one struct per channel;
* a channel is a struct holding ``data`` (MATLAB n x 1 x N doubles: h5py shape (N, 1, n)),
  ``timestamps`` (MATLAB 1 x N: h5py (N, 1)), ``elements_names`` (MATLAB n x 1 cell: h5py (1, n), each
  a char (len, 1)), plus balancectl's ``units`` (cell like ``elements_names``) and
  ``description`` (char), which the visualizer ignores.

Channels: ``joints_state/positions``, ``velocities``, ``torques`` (the 3-D view uses
``joints_state/positions``), ``base/position``, ``base/orientation`` (xyzw: pick it with
``base/position`` in the GUI), ``base/linear_velocity``, ``base/angular_velocity``, and every other
time series of the log under its own path (``com/position``, ``momentum/centroidal``,
``contacts/<foot>/wrench``, ``control/...``, ``controller/...``). Booleans become 0/1 doubles; a
signal that is NaN throughout (a reference the controller does not have) is left out and reported.

``csv``: one row per log row, the first column ``time [s]``, then one column per element named
``<signal>/<element> [<units>]`` (``com/position/x [m]``, ``state/joint_positions/l_knee [rad]``).
"""

from __future__ import annotations

import csv
import fnmatch
import os
import platform
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from balancectl.errors import BalancectlError, LogFormatError, UnknownNameError
from balancectl.log.reader import RunLog
from balancectl.outputs import atomic_output, check_writable, write_atomic
from balancectl.version import __version__

FORMATS = ("rlv", "csv")
SUFFIXES = {"rlv": ".mat", "csv": ".csv"}

RLV_ROOT = "robot_logger_device"
RLV_VERSION = "0.1.0"  # the top-level ``version`` of BLF's logger format
MAT_USERBLOCK = 512
MAT_COMPRESSION_LEVEL = 4  # deflate: the one filter MATLAB reads

# balancectl signal -> robot-log-visualizer channel; every other signal keeps its own path.
RLV_CHANNELS: dict[str, str] = {
    "state/joint_positions": "joints_state/positions",
    "state/joint_velocities": "joints_state/velocities",
    "control/joint_torques": "joints_state/torques",
    "state/base_position": "base/position",
    "state/base_orientation": "base/orientation",
    "state/base_linear_velocity": "base/linear_velocity",
    "state/base_angular_velocity": "base/angular_velocity",
}

# What ``--format csv`` writes without ``--signals``: the state, CoM, momentum and the measured
# contact wrenches with their references.
DEFAULT_CSV_SIGNALS: tuple[str, ...] = (
    "state/base_position",
    "state/base_orientation",
    "state/joint_positions",
    "com/position",
    "com/position_desired",
    "momentum/centroidal",
    "momentum/desired",
    "control/joint_torques",
    "contacts/*/wrench",
    "contacts/*/wrench_desired",
)


@dataclass
class ExportResult:
    """What an export wrote: the file, the signals exported (with their target names) and those
    left out, each with the reason."""

    path: Path
    exported: dict[str, str] = field(default_factory=dict)  # log signal -> channel or column stem
    skipped: dict[str, str] = field(default_factory=dict)  # log signal -> why


def default_out(log_path: str | os.PathLike[str], fmt: str) -> Path:
    """``run.h5`` -> ``run.mat`` (rlv) or ``run.csv`` (csv), beside the log."""
    return Path(log_path).with_suffix(SUFFIXES[_check_format(fmt)])


def export_log(
    log_path: str | os.PathLike[str],
    fmt: str,
    out: str | os.PathLike[str] | None = None,
    *,
    signals: Sequence[str] | None = None,
    robot_name: str | None = None,
) -> ExportResult:
    """Export ``log_path`` as ``fmt`` (``rlv`` or ``csv``) to ``out`` (default: beside the log)."""
    fmt = _check_format(fmt)
    target = Path(out) if out is not None else default_out(log_path, fmt)
    if target.resolve() == Path(log_path).resolve():
        raise BalancectlError(f"{target}: the export would overwrite the log itself")
    if fmt == "rlv":
        if signals:
            raise BalancectlError("--signals applies to --format csv; rlv exports every signal")
        return export_rlv(log_path, target, robot_name=robot_name)
    if robot_name is not None:
        raise BalancectlError("--robot-name applies to --format rlv")
    return export_csv(log_path, target, signals=signals)


# ---------------------------------------------------------------------------------------- csv
def select_signals(log: RunLog, patterns: Sequence[str] | None) -> list[str]:
    """Signals of ``log`` matching ``patterns`` (names or shell globs, ``all`` for every one), in
    the order of the patterns; the defaults (:data:`DEFAULT_CSV_SIGNALS`) keep only those the log
    has. A given pattern that matches nothing is an error naming the available signals."""
    available = log.signals()
    given = bool(patterns)
    chosen: list[str] = []
    for pattern in patterns if patterns else DEFAULT_CSV_SIGNALS:
        pattern = pattern.strip().strip("/")
        if pattern == "all":
            matches = available
        else:
            matches = [s for s in available if fnmatch.fnmatchcase(s, pattern)]
        if not matches and given:
            raise UnknownNameError("signal", pattern, available, where=str(log.path))
        chosen.extend(m for m in matches if m not in chosen)
    if not chosen:
        raise LogFormatError(f"{log.path}: none of the signals {list(DEFAULT_CSV_SIGNALS)}")
    return chosen


def export_csv(
    log_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    signals: Sequence[str] | None = None,
) -> ExportResult:
    """Tidy CSV: ``time [s]`` and one column per element of each chosen signal (module docstring).
    Numbers are written with Python's shortest round-trip repr (``float(text)`` gives the bits)."""
    out = Path(out)
    result = ExportResult(out)
    with RunLog(log_path) as log:
        check_writable(out.parent)  # before the work: one line naming the folder
        chosen = select_signals(log, signals)
        header = ["time [s]"]
        blocks = [log.time.reshape(-1, 1)]
        for key in chosen:
            header.extend(f"{key}/{name} [{units}]" for name, units in log.elements(key))
            blocks.append(_flat(log, key))
            result.exported[key] = key
        table = np.hstack(blocks)
    # <out>.part renamed once whole: a full disk, a read-only folder, Ctrl-C or SIGTERM leave
    # nothing (OutputLocationError naming the file; balancectl/outputs.py)
    with atomic_output(out, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(table.tolist())
    return result


def _flat(log: RunLog, key: str) -> np.ndarray:
    """(T, k) float64 of a time series (booleans as 0/1), elements in C order."""
    data = log[key]
    k = int(np.prod(data.shape[1:], dtype=np.int64))
    return np.asarray(data, dtype=np.float64).reshape(len(log), k)


# ---------------------------------------------------------------------------------------- rlv
def rlv_channel(signal: str) -> str:
    """The robot-log-visualizer channel path (under ``robot_logger_device``) of a log signal, each
    part a MATLAB field name (letters, digits, ``_``, a letter first, at most 63 characters)."""
    path = RLV_CHANNELS.get(signal, signal)
    return "/".join(matlab_name(part) for part in path.split("/"))


def matlab_name(name: str) -> str:
    """``name`` as a valid MATLAB identifier: other characters become ``_``; ``x`` leads a name
    that does not start with a letter; cut to 63 characters."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not out[:1].isalpha() or not out[:1].isascii():
        out = "x" + out
    return out[:63]


def default_robot_name(robot: str) -> str:
    """The ``yarp_robot_name`` of a balancectl robot: the model name its YAML passes to the URDF
    package (icub: ``iCubGazeboV2_5``, the folder of icub-models' ``share/iCub/robots`` holding
    ``model.urdf``), else the robot name itself."""
    try:
        from balancectl.model.config import load_robot_config

        name = getattr(load_robot_config(robot).urdf, "model", None)
    except BalancectlError:
        name = None
    return str(name) if name else robot


def export_rlv(
    log_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    robot_name: str | None = None,
) -> ExportResult:
    """Write the robot-log-visualizer ``.mat`` of a log (module docstring); atomically."""
    out = Path(out)
    result = ExportResult(out)
    with RunLog(log_path) as log:
        check_writable(out.parent)  # before the work: one line naming the folder
        if len(log) == 0:
            raise LogFormatError(f"{log.path}: the log has no rows; nothing to export")
        joints = log.joint_names
        yarp_name = robot_name or default_robot_name(str(log.attrs.get("robot", "")))
        timestamps = np.asarray(log.time, dtype=np.float64).reshape(-1, 1)
        # Built in memory (HDF5's core driver, no backing store) and written by plain Python
        # I/O: HDF5 meeting a full disk itself cannot recover (HDF5 2.0 segfaulted in
        # H5Fclose after ENOSPC, exit 139), where a Python write fails with a clean OSError.
        with h5py.File(
            f"{out}.memory",
            "w",
            driver="core",
            backing_store=False,
            userblock_size=MAT_USERBLOCK,
            libver="earliest",
        ) as f:
            mat = _MatFile(f)
            root = mat.struct(f, RLV_ROOT)
            mat.cell_of_text(root, "description_list", joints)
            mat.char(root, "yarp_robot_name", yarp_name)
            for key in log.signals():
                values = _flat(log, key)
                if np.isnan(values).all():
                    result.skipped[key] = "NaN throughout"
                    continue
                channel = rlv_channel(key)
                clash = [k for k, c in result.exported.items() if c == channel]
                if clash:
                    raise LogFormatError(
                        f"{log.path}: signals {clash[0]!r} and {key!r} would both be the channel"
                        f" {channel!r} of the .mat file"
                    )
                group = root
                for part in channel.split("/"):
                    group = group[part] if part in group else mat.struct(group, part)
                elements = log.elements(key)
                mat.double(group, "data", values[:, None, :])
                mat.double(group, "timestamps", timestamps)
                mat.cell_of_text(group, "elements_names", [name for name, _ in elements])
                mat.cell_of_text(group, "units", [units for _, units in elements])
                description = log.description(key) or key
                mat.char(group, "description", f"{key}: {description}")
                result.exported[key] = channel
            mat.char(f, "version", RLV_VERSION)
            mat.finish()
            f.attrs["balancectl_version"] = __version__
            f.attrs["balancectl_source_log"] = str(Path(log_path).resolve())
            f.attrs["balancectl_status"] = log.status
            f.flush()
            image = f.id.get_file_image()  # the file after its user block
    write_atomic(out, _mat_header(), image)  # <out>.part renamed once whole
    return result


class _MatFile:
    """The MATLAB v7.3 conventions on an h5py file (the ones MATLAB's ``load`` needs)."""

    def __init__(self, f: h5py.File) -> None:
        self.f = f
        self._refs: h5py.Group | None = None
        self._n_refs = 0
        self._structs: list[h5py.Group] = []

    def struct(self, parent: h5py.Group, name: str) -> h5py.Group:
        g = parent.create_group(name)
        g.attrs.create("MATLAB_class", np.bytes_("struct"))
        self._structs.append(g)
        return g

    def double(self, parent: h5py.Group, name: str, values: np.ndarray) -> None:
        values = np.ascontiguousarray(values, dtype=np.float64)
        chunks = (min(values.shape[0], 4096), *values.shape[1:]) if values.ndim > 1 else None
        ds = parent.create_dataset(
            name,
            data=values,
            chunks=chunks,
            compression="gzip" if chunks else None,
            compression_opts=MAT_COMPRESSION_LEVEL if chunks else None,
        )
        ds.attrs.create("MATLAB_class", np.bytes_("double"))

    def char(self, parent: h5py.Group, name: str, text: str) -> h5py.Dataset:
        """A MATLAB 1 x len char row: uint16 code units, h5py shape (len, 1)."""
        units = np.frombuffer(text.encode("utf-16-le"), dtype="<u2")
        if units.size == 0:  # MATLAB's empty: its dimensions as data, flagged
            ds = parent.create_dataset(name, data=np.zeros(2, dtype=np.uint64))
            ds.attrs.create("MATLAB_empty", np.uint8(1))
        else:
            ds = parent.create_dataset(name, data=units.reshape(-1, 1).astype(np.uint16))
        ds.attrs.create("MATLAB_class", np.bytes_("char"))
        ds.attrs.create("MATLAB_int_decode", np.int32(2))
        return ds

    def cell_of_text(self, parent: h5py.Group, name: str, texts: Sequence[str]) -> None:
        """A MATLAB n x 1 cell of chars: object references into ``/#refs#``, h5py shape (1, n)."""
        if self._refs is None:
            self._refs = self.f.create_group("#refs#")
        refs = np.empty((1, len(texts)), dtype=h5py.ref_dtype)
        for i, text in enumerate(texts):
            refs[0, i] = self.char(self._refs, f"r{self._n_refs}", text).ref
            self._n_refs += 1
        ds = parent.create_dataset(name, data=refs, dtype=h5py.ref_dtype)
        ds.attrs.create("MATLAB_class", np.bytes_("cell"))

    def finish(self) -> None:
        """``MATLAB_fields`` (the field names, each a vlen of 1-byte chars) on every struct."""
        vlen = h5py.vlen_dtype(np.dtype("S1"))
        for g in self._structs:
            names = list(g.keys())
            fields = np.empty(len(names), dtype=object)
            for i, name in enumerate(names):
                fields[i] = np.array(list(name.encode("ascii")), dtype=np.uint8).view("S1")
            g.attrs.create("MATLAB_fields", fields, dtype=vlen)


def _mat_header() -> bytes:
    """The user block: the 128-byte MAT-file header (text, no subsystem data, version 0x0200,
    endian indicator ``IM``), zeros to ``MAT_USERBLOCK`` bytes."""
    stamp = time.strftime("%a %b %d %H:%M:%S %Y", time.gmtime())
    text = (
        f"MATLAB 7.3 MAT-file, Platform: {platform.system()}, Created on: {stamp}"
        f" HDF5 schema 1.00 . balancectl {__version__}"
    ).encode("ascii", "replace")[:116]
    header = text.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM"
    return header.ljust(MAT_USERBLOCK, b"\x00")


def _check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise UnknownNameError("export format", fmt, FORMATS)
    return fmt
