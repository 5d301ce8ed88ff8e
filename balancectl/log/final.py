"""How a log is closed (``writer.py``'s ``close``): the final ``/status`` and ``/metrics``
attributes, the sha256 of every attribute last (``checksum.seal_attrs``), and ``metrics.json``
beside the log (status, reason, t_end, rows and ``/metrics``, NaN as null)."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from balancectl.log import schema
from balancectl.log.checksum import seal_attrs


def set_final_attrs(
    status_group: h5py.Group,
    f: h5py.File,
    status: str,
    reason: str,
    t_end: float,
    metrics: Mapping[str, Any],
) -> None:
    """``/metrics``, then ``/status`` t_end, reason and status, then the attributes' seal."""
    m = f[schema.METRICS_GROUP]
    for key, value in metrics.items():
        m.attrs[key] = value
    status_group.attrs[schema.STATUS_ATTR_T_END] = np.float64(t_end)
    status_group.attrs[schema.STATUS_ATTR_REASON] = reason
    status_group.attrs[schema.STATUS_ATTR_STATUS] = status
    seal_attrs(f)
    f.flush()


def metrics_json_path(log_path: str | os.PathLike[str]) -> Path:
    """``metrics.json`` beside ``run.h5``; ``<stem>.metrics.json`` beside any other log name."""
    path = Path(log_path)
    if path.name == "run.h5":
        return path.with_name(schema.METRICS_JSON)
    return path.with_name(f"{path.stem}.{schema.METRICS_JSON}")


def write_metrics_json(target: Path, data: Mapping[str, Any]) -> None:
    """``data`` as JSON at ``target``, through ``<target>.part`` renamed (atomic)."""
    text = json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n"
    tmp = target.with_name(target.name + ".part")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, target)


def json_safe(value: Any) -> Any:
    """Plain JSON values: numpy scalars as Python ones, NaN and infinities as null."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
