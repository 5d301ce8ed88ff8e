"""Compare two run logs bit for bit: ``python benchmarks/compare_logs.py OLD.h5 NEW.h5``.

Every dataset (values, dtype, shape and its attributes), every group's attributes and the root
attributes must be equal, bit for bit (NaNs compared by their bytes, so a NaN equals the same NaN).
Left out, because they describe the machine, the code or the wall clock rather than the run:
``/provenance``; the wall-clock signals of ``balancectl.log.schema.WALL_CLOCK_SIGNALS``; the root
attributes of the writer's versions, the creation time, git and the host; the ``/metrics``
attributes ``wall_time`` and ``real_time_factor``; ``/status`` ``attrs_sha256`` (the sha256 of
all attributes, those included). Exit status 0 when equal, 1 otherwise (each
difference printed), 2 on bad arguments.

Used for issue 22's check that a refactoring leaves the logs of the shipped scenarios unchanged:

    for s in nava_two_feet nava_one_foot ramv_rav_modes push_forward ramv_foot_roll stand; do
      balancectl run scenarios/$s.yaml --set duration=3 --out /tmp/new/$s/run.h5
      python benchmarks/compare_logs.py /work/baseline/$s/run.h5 /tmp/new/$s/run.h5
    done
"""

from __future__ import annotations

import sys
from typing import Any

import h5py
import numpy as np

from balancectl.log import schema
from balancectl.log.checksum import ATTRS_SHA256_ATTR

SKIP_GROUPS = (schema.PROVENANCE_GROUP,)
SKIP_DATASETS = tuple(s.strip("/") for s in schema.WALL_CLOCK_SIGNALS)
SKIP_ROOT_ATTRS = (
    *schema.WRITER_ATTRS,
    *schema.PROVENANCE_ATTRS,
    schema.ATTR_GIT_COMMIT,
    schema.ATTR_PINOCCHIO_VERSION,
    schema.ATTR_PYBULLET_VERSION,
    "mujoco_version",
)
# per group: attributes measured with the wall clock, and the sha256 of all attributes (which
# covers the creation time and the wall clock too)
SKIP_ATTRS = {
    schema.METRICS_GROUP: ("wall_time", "real_time_factor"),
    schema.STATUS_GROUP: (ATTRS_SHA256_ATTR,),
}
KEEP_ROOT_ATTRS = (schema.ATTR_FORMAT, schema.ATTR_FORMAT_VERSION)  # part of the layout


def _bytes(value: Any) -> tuple[str, tuple[int, ...], bytes]:
    """(dtype, shape, raw bytes) of a dataset's or an attribute's value."""
    a = np.asarray(value)
    if a.dtype.names is not None:  # a table (/disturbances/pushes): field by field, so that a
        # text field compares by its text, not by the address of its Python object
        fields = b"".join(repr((n, _bytes(a[n]))).encode() for n in a.dtype.names)
        return "V", a.shape, fields
    if a.dtype.kind == "O":  # variable-length strings: compare their text
        return "O", a.shape, repr(a.tolist()).encode()
    return a.dtype.str, a.shape, np.ascontiguousarray(a).tobytes()


def _attrs(obj: h5py.HLObject, skip: tuple[str, ...]) -> dict[str, Any]:
    return {k: _bytes(v) for k, v in obj.attrs.items() if k not in skip}


def _items(f: h5py.File) -> dict[str, h5py.HLObject]:
    out: dict[str, h5py.HLObject] = {}

    def visit(name: str, obj: h5py.HLObject) -> None:
        top = name.split("/", 1)[0]
        if top not in SKIP_GROUPS and name not in SKIP_DATASETS:
            out[name] = obj

    f.visititems(visit)
    return out


def compare(old_path: str, new_path: str) -> list[str]:
    """The differences between the logs at ``old_path`` and ``new_path`` (empty: identical)."""
    diffs: list[str] = []
    with h5py.File(old_path, "r") as old, h5py.File(new_path, "r") as new:
        skip_root = tuple(a for a in SKIP_ROOT_ATTRS if a not in KEEP_ROOT_ATTRS)
        a, b = _attrs(old, skip_root), _attrs(new, skip_root)
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                diffs.append(f"/ attribute {key}: {old.attrs.get(key)!r} != {new.attrs.get(key)!r}")
        items_old, items_new = _items(old), _items(new)
        for name in sorted(set(items_old) ^ set(items_new)):
            diffs.append(f"/{name}: only in {'old' if name in items_old else 'new'}")
        for name in sorted(set(items_old) & set(items_new)):
            o, n = items_old[name], items_new[name]
            if type(o) is not type(n):
                diffs.append(f"/{name}: a {type(o).__name__} in old, a {type(n).__name__} in new")
                continue
            skip = SKIP_ATTRS.get(name, ())
            ao, an = _attrs(o, skip), _attrs(n, skip)
            for key in sorted(set(ao) | set(an)):
                if ao.get(key) != an.get(key):
                    diffs.append(f"/{name} attribute {key}: differs")
            if isinstance(o, h5py.Dataset) and _bytes(o[()]) != _bytes(n[()]):
                diffs.append(f"/{name}: values differ{_where(o[()], n[()])}")
    return diffs


def _where(old: Any, new: Any) -> str:
    """Where two numeric arrays first differ (row and largest difference), if they can say."""
    a, b = np.asarray(old), np.asarray(new)
    if a.shape != b.shape:
        return f" (shape {a.shape} vs {b.shape})"
    if a.dtype.kind != "f" or a.ndim == 0:
        return ""
    bad = ~((a == b) | (np.isnan(a) & np.isnan(b)))
    rows = np.nonzero(bad.reshape(len(a), -1).any(axis=1))[0]
    return f" (first at row {rows[0]} of {len(a)}, max |diff| {np.nanmax(np.abs(a - b)):.3g})"


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.splitlines()[0], file=sys.stderr)
        return 2
    diffs = compare(argv[0], argv[1])
    for line in diffs:
        print(line)
    print(f"{argv[1]}: {'identical' if not diffs else f'{len(diffs)} differences'} to {argv[0]}")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
