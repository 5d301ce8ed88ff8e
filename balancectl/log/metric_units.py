"""The units of the log's ``/metrics`` summary numbers (``analysis/metrics.py``), and how every table
prints one: the value with its unit, ``n/a`` where the metric does not apply (NaN or missing).

Beside the log schema: whoever reads ``/metrics`` needs them, and ``analysis/metrics.py`` (which
writes them) needs numpy and the robot model, which the command line's tables do not import.
"""

from __future__ import annotations

import math
from typing import Any

# metric -> units ('' = a count, a ratio or a text). The momentum norms mix kg m/s and kg m^2/s:
# the RMS of |H - H^d| over [linear; angular] (Nava et al. 2016, eq. 11a's H~).
METRIC_UNITS: dict[str, str] = {
    "status": "",
    "t_end": "s",
    "fell": "",
    "fall_time": "s",
    "joint_error_norm_end": "rad",
    "joint_error_norm_max": "rad",
    "com_error_rms": "m",
    "com_error_max": "m",
    "settle_time": "s",  # the CoM error within analysis.metrics.SETTLE_BAND from then on
    "momentum_error_rms": "kg m/s; kg m^2/s",
    "momentum_linear_error_rms": "kg m/s",
    "momentum_angular_error_rms": "kg m^2/s",
    "cop_margin_min": "m",
    "joint_limit_fraction": "",
    "joints_at_limit": "",
    "recovery_time": "s",
    "real_time_factor": "",  # simulated s per wall-clock s
    "wall_time": "s",
}


def metric_units(name: str) -> str:
    """The units of a metric ('' when it has none or is unknown)."""
    return METRIC_UNITS.get(name, "")


def not_applicable(value: Any) -> bool:
    """A metric that does not apply to a run: missing, or a NaN float."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def format_metric(name: str, value: Any, digits: int = 4) -> str:
    """``0.01996 m``, ``n/a``, ``completed``, ``yes``: one table cell, units included."""
    if not_applicable(value):
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        units = metric_units(name)
        text = f"{value:.{digits}g}"
        return f"{text} {units}" if units else text
    return str(value) if str(value) else "-"
