"""What a log holds and how it is laid out when it is created (``writer.py`` writes it): the
static content (root attributes, ``/scenario``, ``/model``, ``/disturbances``, ``/status``,
``/metrics``, ``/provenance``) checked once and written to a file (:class:`StaticContent`),
each time series' per-tick shape, dtype and units checked against DESIGN.md
(:func:`series_layout`) and its chunked, compressed, checksummed dataset created
(:func:`create_series`). Nothing here writes a row."""

from __future__ import annotations

import functools
import platform
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from balancectl.errors import LogFormatError, UnknownNameError
from balancectl.log import provenance as provenance_module
from balancectl.log import schema
from balancectl.log.checksum import seal_static
from balancectl.log.provenance import Provenance
from balancectl.log.schema import SignalSpec
from balancectl.paths import REPO_ROOT
from balancectl.version import __version__

# SWMR needs the HDF5 1.10 file format at least; a low bound of v110 keeps files readable by
# HDF5 1.10 and later instead of requiring the newest library.
LIBVER = ("v110", "latest")
COMPRESSIONS = ("lzf", "gzip")
GZIP_LEVEL = 1

AttrValue = str | int | float | bool | np.generic
# (key, per-tick shape, dtype, units and description) of one time series
SeriesLayout = tuple[str, tuple[int, ...], type, SignalSpec]


@dataclass(frozen=True)
class StaticContent:
    """The part of a log fixed before its first row, checked (:meth:`build`)."""

    root_attrs: dict[str, AttrValue]
    texts: dict[str, str]  # dataset path -> text (the scenario's YAML, the URDF)
    joint_names: list[str]
    foot_names: list[str]
    pushes: np.ndarray
    provenance: Provenance
    extra_specs: dict[str, SignalSpec]  # units and meaning of signals outside SIGNAL_SPECS

    @classmethod
    def build(
        cls,
        *,
        attrs: Mapping[str, AttrValue],
        joint_names: Sequence[str],
        foot_names: Sequence[str],
        scenario_resolved_yaml: str,
        scenario_source_yaml: str,
        urdf: str,
        pushes: Sequence[Mapping[str, Any]],
        signal_specs: Mapping[str, SignalSpec] | None,
        overrides: Sequence[str],
        provenance: Provenance | None,
    ) -> StaticContent:
        """Check every argument of ``LogWriter`` that describes the run (LogFormatError)."""
        joints = check_names("joint_names", joint_names)
        feet = check_names("foot_names", foot_names)
        texts = {
            schema.SCENARIO_RESOLVED_YAML: check_text(
                "scenario_resolved_yaml", scenario_resolved_yaml
            ),
            schema.SCENARIO_SOURCE_YAML: check_text("scenario_source_yaml", scenario_source_yaml),
            schema.MODEL_URDF: check_text("urdf", urdf),
        }
        table = pushes_table(pushes)
        root = root_attrs(attrs)
        prov = provenance or provenance_module.collect(overrides)
        for key, value in prov.root_attrs().items():
            root[key] = attr_value("provenance", key, value)
        return cls(root, texts, joints, feet, table, prov, dict(signal_specs or {}))

    def write(
        self,
        f: h5py.File,
        status: str,
        reason: str,
        t_end: float,
        metrics: Mapping[str, AttrValue] | None = None,
    ) -> None:
        """The static content into the new file ``f``, each dataset sealed (``seal_static``)."""
        for key, value in self.root_attrs.items():
            f.attrs[key] = value
        g = f.create_group(schema.STATUS_GROUP)
        g.attrs[schema.STATUS_ATTR_STATUS] = status
        g.attrs[schema.STATUS_ATTR_REASON] = reason
        g.attrs[schema.STATUS_ATTR_T_END] = np.float64(t_end)
        m = f.create_group(schema.METRICS_GROUP)
        for key, value in (metrics or {}).items():
            m.attrs[key] = value
        str_dt = h5py.string_dtype()
        for path, text in self.texts.items():
            describe(f.create_dataset(path, data=text, dtype=str_dt), schema.STATIC_SPECS[path])
        for path, names in (
            (schema.MODEL_JOINT_NAMES, self.joint_names),
            (schema.MODEL_FOOT_NAMES, self.foot_names),
        ):
            ds = f.create_dataset(path, data=np.array(names, dtype=object), dtype=str_dt)
            describe(ds, schema.STATIC_SPECS[path])
        ds = f.create_dataset(schema.DISTURBANCES_PUSHES, data=self.pushes)
        describe(ds, schema.STATIC_SPECS[schema.DISTURBANCES_PUSHES])
        write_provenance(f, self.provenance)
        seal_static(f)

    def text_bytes(self) -> int:
        """[byte] The texts' size (the room the static file needs, roughly)."""
        return sum(len(t.encode()) for t in self.texts.values())


def memory_file(name: str | Path) -> h5py.File:
    """An HDF5 file in memory (the core driver without backing store)."""
    return h5py.File(f"{name}", "w", driver="core", backing_store=False, libver=LIBVER)


_LIBVER_BOUNDS = {"v110": h5py.h5f.LIBVER_V110, "latest": h5py.h5f.LIBVER_LATEST}


def memory_file_from(name: str | Path, image: bytes) -> h5py.File:
    """:func:`memory_file` holding a copy of the file image ``image`` (``get_file_image`` of
    one), open for writing: what was written into that file, without writing it again."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(*(_LIBVER_BOUNDS[v] for v in LIBVER))  # as memory_file's
    fapl.set_fapl_core(backing_store=False)
    fapl.set_file_image(image)
    return h5py.File(h5py.h5f.open(f"{name}".encode(), h5py.h5f.ACC_RDWR, fapl=fapl))


def series_filters(compression: str, fletcher32: bool) -> dict[str, Any]:
    """The filters of every time series: shuffle, ``compression``, then Fletcher-32 (HDF5 checks
    each chunk's stored bytes when it reads the chunk, so a changed byte is an error ("damaged
    log"), never a wrong number)."""
    filters: dict[str, Any] = {
        "compression": compression,
        "shuffle": True,
        "fletcher32": fletcher32,
    }
    if compression == "gzip":
        filters["compression_opts"] = GZIP_LEVEL
    return filters


def create_series(
    f: h5py.File, layout: Sequence[SeriesLayout], block_rows: int, filters: Mapping[str, Any]
) -> None:
    """Every time series of ``layout``, then ``/time``, empty (0 rows), chunked by block."""
    for key, shape, dtype, spec in [*layout, (schema.TIME, (), np.float64, schema.TIME_SPEC)]:
        ds = f.create_dataset(
            key,
            shape=(0, *shape),
            maxshape=(None, *shape),
            chunks=(block_rows, *shape),
            dtype=dtype,
            fillvalue=False if dtype is np.bool_ else np.nan,
            track_times=False,
            **filters,
        )
        describe(ds, spec)


def series_layout(path: Path, static: StaticContent, key: str, value: Any) -> SeriesLayout:
    """The layout of signal ``key`` from its first value, checked against DESIGN.md (a standard
    signal), the controller's declared signals or ``static.extra_specs``."""
    where = f"{path}: signal {key!r}"
    parts = key.split("/")
    if not key or key.startswith("/") or "" in parts:
        raise LogFormatError(f"{where}: a signal is a relative dataset path like 'state/x'")
    if key == schema.TIME or parts[0] in schema.STATIC_GROUPS:
        raise LogFormatError(
            f"{where}: the name is reserved (time, and the groups {list(schema.STATIC_GROUPS)})"
        )
    if parts[0] == schema.CONTACTS_GROUP and len(parts) == 3:
        if parts[1] not in static.foot_names:
            raise UnknownNameError("foot", parts[1], static.foot_names, where=where)
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        dtype: type = np.bool_
    elif arr.dtype.kind in "iuf":
        dtype = np.float64
    else:
        raise LogFormatError(f"{where}: value of dtype {arr.dtype} is not a number or a bool")
    if 0 in arr.shape:
        raise LogFormatError(f"{where}: value has an empty shape {arr.shape}")
    spec = schema.signal_spec(key)
    if spec is not None:
        _check_standard(where, spec, arr, dtype, len(static.joint_names))
    else:
        spec = _controller_spec(where, static, key, arr)
    return key, arr.shape, dtype, spec


def _check_standard(where: str, spec: SignalSpec, arr: np.ndarray, dtype: type, n: int) -> None:
    """A signal of ``schema.SIGNAL_SPECS``: its documented shape and dtype."""
    expected = schema.resolve_shape(spec.shape, n)
    if arr.shape != expected:
        raise LogFormatError(
            f"{where}: per-tick shape {arr.shape}, but DESIGN.md says {expected} [{spec.units}]"
        )
    expected_dtype = np.bool_ if spec.dtype == "bool" else np.float64
    if dtype is not expected_dtype:
        raise LogFormatError(f"{where}: value of dtype {arr.dtype}, expected {spec.dtype}")


def _controller_spec(where: str, static: StaticContent, key: str, arr: np.ndarray) -> SignalSpec:
    """A controller's signal: the shape its settings model declares, its units and meaning."""
    controller = static.root_attrs.get("controller")
    controller = controller if isinstance(controller, str) else None
    extra = static.extra_specs.get(key)
    n = len(static.joint_names)
    declared = (
        schema.controller_shape(key, controller, n)
        if extra is None
        else schema.resolve_shape(extra.shape, n)
    )
    if declared is not None and arr.shape != declared:
        raise LogFormatError(
            f"{where}: per-tick shape {arr.shape}, but controller {controller} declares "
            f"{declared} (its settings model's signals)"
        )
    return (
        static.extra_specs.get(key)
        or schema.controller_spec(key, arr.shape, arr.dtype.name, controller)
        or SignalSpec(schema.UNSPECIFIED_UNITS, arr.shape, "", arr.dtype.name)
    )


def describe(ds: h5py.Dataset, spec: SignalSpec) -> None:
    ds.attrs["units"] = spec.units
    ds.attrs["description"] = spec.description


def check_names(what: str, names: Sequence[str]) -> list[str]:
    names = list(names)
    bad = [n for n in names if not isinstance(n, str) or not n or "/" in n]
    if bad:
        raise LogFormatError(f"{what}: names must be non-empty strings without '/', got {bad}")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise LogFormatError(f"{what}: duplicate names {dupes}")
    return names


def check_text(what: str, text: str) -> str:
    if not isinstance(text, str):
        raise LogFormatError(f"{what}: expected text (str), got {type(text).__name__}")
    return text


PUSH_DTYPE = np.dtype(
    [
        ("link", h5py.string_dtype()),
        ("t_start", np.float64),
        ("duration", np.float64),
        ("force", np.float64, (3,)),
        ("point", np.float64, (3,)),
    ]
)


def pushes_table(pushes: Sequence[Mapping[str, Any]]) -> np.ndarray:
    table = np.zeros(len(pushes), dtype=PUSH_DTYPE)
    fields = [name for name, _ in schema.PUSH_FIELDS]
    for i, push in enumerate(pushes):
        missing = [k for k in fields if k not in push]
        unexpected = [k for k in push if k not in fields]
        if missing or unexpected:
            raise LogFormatError(
                f"pushes[{i}]: missing keys {missing}, unexpected keys {unexpected}"
            )
        if not isinstance(push["link"], str):
            raise LogFormatError(f"pushes[{i}].link: expected a link name, got {push['link']!r}")
        table[i]["link"] = push["link"]
        for key in ("t_start", "duration"):
            table[i][key] = float(push[key])
        for key in ("force", "point"):
            vec = np.asarray(push[key], dtype=np.float64)
            if vec.shape != (3,):
                raise LogFormatError(
                    f"pushes[{i}].{key}: expected 3 numbers, got shape {vec.shape}"
                )
            table[i][key] = vec
    return table


def attr_value(where: str, key: str, value: Any) -> AttrValue:
    """An attribute value as stored: text as variable-length UTF-8, numbers as 64-bit."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, (int, np.integer)):
        return np.int64(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    raise LogFormatError(
        f"{where}[{key!r}] = {value!r}: an attribute must be a str, float, int or bool"
    )


def root_attrs(attrs: Mapping[str, AttrValue]) -> dict[str, AttrValue]:
    owned = [
        k
        for k in attrs
        if k in (*schema.WRITER_ATTRS, schema.ATTR_GIT_COMMIT, *schema.PROVENANCE_ATTRS)
    ]
    if owned:
        raise LogFormatError(f"attrs: {owned} are written by LogWriter itself; do not pass them")
    missing = [k for k in schema.RUN_ATTRS if k not in attrs]
    if missing:
        raise LogFormatError(f"attrs: missing the run attributes {missing} (DESIGN.md)")
    out: dict[str, AttrValue] = {
        schema.ATTR_FORMAT: schema.FORMAT,
        schema.ATTR_FORMAT_VERSION: np.int64(schema.FORMAT_VERSION),
        schema.ATTR_CREATED_UTC: datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        schema.ATTR_BALANCECTL_VERSION: __version__,
        schema.ATTR_PYTHON_VERSION: platform.python_version(),
        schema.ATTR_NUMPY_VERSION: np.__version__,
        schema.ATTR_H5PY_VERSION: h5py.__version__,
        schema.ATTR_HDF5_VERSION: h5py.version.hdf5_version,
    }
    commit = git_commit()
    if commit is not None:
        out[schema.ATTR_GIT_COMMIT] = commit
    for key, value in attrs.items():
        out[key] = attr_value("attrs", key, value)
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """``git rev-parse HEAD`` of the checkout holding balancectl, or None; never fails."""
    if not (REPO_ROOT / ".git").exists():  # an installed package: not our repository
        return None
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "--verify", "--quiet", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    commit = out.stdout.strip()
    return commit if out.returncode == 0 and commit else None


def write_provenance(f: h5py.File, prov: Provenance) -> None:
    """The ``/provenance`` group (see ``provenance.py``)."""
    g = f.create_group(schema.PROVENANCE_GROUP)
    for key, value in prov.host_attrs.items():
        g.attrs[key] = attr_value("provenance", key, value)
    str_dt = h5py.string_dtype()
    path = schema.PROVENANCE_OVERRIDES
    ds = f.create_dataset(path, data=np.array(prov.overrides, dtype=object), dtype=str_dt)
    describe(ds, schema.STATIC_SPECS[path])
    path = schema.PROVENANCE_PIP_FREEZE
    ds = f.create_dataset(path, data="\n".join(prov.pip_freeze) + "\n", dtype=str_dt)
    describe(ds, schema.STATIC_SPECS[path])
    if prov.git is None:
        return
    diff = prov.git.diff if len(prov.git.diff) <= schema.GIT_DIFF_MAX_BYTES else b""
    path = schema.PROVENANCE_GIT_DIFF
    ds = f.create_dataset(path, data=np.frombuffer(diff, dtype=np.uint8), dtype=np.uint8)
    describe(ds, schema.STATIC_SPECS[path])
    path = schema.PROVENANCE_GIT_UNTRACKED
    ds = f.create_dataset(path, data=np.array(prov.git.untracked, dtype=object), dtype=str_dt)
    describe(ds, schema.STATIC_SPECS[path])
