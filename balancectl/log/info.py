"""What one run log holds, as plain data: ``balancectl log info RUN.h5`` (text or ``--json``).

Status, reason and simulated end time (``/status``), rows, the run's identity (robot, controller,
scenario name, engine, rates), the scenario's duration, every time series with its shape, dtype and
units, the ``/metrics`` summary and whether the log's attributes are checksummed (a log closed
before their sha256 existed, or a crash log, says "attributes unchecked"). Read through
:class:`balancectl.log.reader.RunLog`, so a log left by a killed run is repaired first and a
damaged one refused as every command refuses it.
"""

from __future__ import annotations

import os
from typing import Any

import yaml

from balancectl.log import schema
from balancectl.log.reader import RunLog

# Root attributes shown first, in this order, when present.
IDENTITY_ATTRS = (
    "scenario_name",
    "robot",
    "controller",
    "plant_engine",
    "dt_sim",
    "dt_control",
    "seed",
    schema.ATTR_BALANCECTL_VERSION,
    schema.ATTR_GIT_COMMIT,
    schema.ATTR_GIT_DIRTY,
    schema.ATTR_CREATED_UTC,
)


# The checksums line: the series' Fletcher-32 and the static datasets' sha256 are checked as
# every command opens the log; the attributes' sha256 only in a log closed since it existed.
CHECKSUMS = {
    True: "attributes checked (sha256)",
    False: "attributes unchecked (no sha256 of them: closed before balancectl stored one, or a"
    " crash log)",
}


def log_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Everything ``log info`` prints, as JSON-ready data."""
    with RunLog(path) as log:
        attrs = log.attrs
        try:
            duration = float(yaml.safe_load(log.resolved_yaml).get("duration"))
        except (AttributeError, TypeError, ValueError, yaml.YAMLError):
            duration = None
        signals = [
            {
                "path": key,
                "shape": list(log.shape(key)),
                "dtype": log.dtype(key),
                "units": log.units(key),
                "description": log.description(key),
            }
            for key in [schema.TIME, *log.signals()]
        ]
        return {
            "path": str(log.path),
            "status": log.status,
            "reason": log.reason,
            "t_end": log.t_end,
            "duration": duration,
            "rows": len(log),
            "attrs": {k: attrs[k] for k in IDENTITY_ATTRS if k in attrs},
            "feet": log.feet,
            "joints": len(log.joint_names),
            "signals": signals,
            "metrics": log.metrics,
            "attrs_checked": log.attrs_checked,
        }


def format_info(info: dict[str, Any]) -> str:
    """The text of ``log info``: a header, then one line per signal (path, shape, units)."""
    from balancectl.log.metric_units import format_metric

    t_end = info["t_end"]
    lines = [
        f"{info['path']}",
        f"  {'status':<18} {info['status']}" + (f" ({info['reason']})" if info["reason"] else ""),
        f"  {'time':<18} {format_metric('t_end', t_end)} of "
        + (f"{info['duration']:g} s" if info["duration"] is not None else "n/a"),
        f"  {'rows':<18} {info['rows']}",
    ]
    lines += [f"  {k:<18} {v}" for k, v in info["attrs"].items()]
    lines.append(f"  {'feet':<18} {', '.join(info['feet'])}; {info['joints']} joints")
    lines.append(f"  {'checksums':<18} " + CHECKSUMS[bool(info["attrs_checked"])])
    lines.append(f"signals ({len(info['signals'])}):")
    width = max((len(s["path"]) for s in info["signals"]), default=0)
    for s in info["signals"]:
        shape = str(tuple(s["shape"]))
        lines.append(f"  {s['path']:<{width}}  {shape:<12} {s['dtype']:<8} [{s['units']}]")
    if info["metrics"]:
        lines.append("metrics:")
        for k, v in info["metrics"].items():
            lines.append(f"  {k:<28} {format_metric(k, v)}")
    return "\n".join(lines)
