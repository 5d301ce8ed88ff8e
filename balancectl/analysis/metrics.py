"""The summary numbers of a run's ``/metrics``, from its logged signals alone (DESIGN.md).

The runner calls :func:`run_metrics` once, at the end of a run, on the rows it wrote (read back
from the log), so the loop itself pays nothing per row; any log can be summarised again the same
way. Norms are Euclidean over the signal's components, RMS values over the rows where the signal
and its reference are finite.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from balancectl.model.robot import Robot

# A joint within this distance of its URDF limit counts as on the limit (the engines enforce the
# limits as constraints; the controllers' models do not know them) [rad].
JOINT_LIMIT_MARGIN = 1e-3
# "Settled": the CoM error |x_com - x_com^d| within this band [m] from a row to the end of the run
# (the scorecard's time to settle, balancectl/experiments/scorecard.py).
SETTLE_BAND = 0.005

Series = Callable[[str], np.ndarray]  # signal path -> (T, ...) rows


def _row_norms(x: np.ndarray) -> np.ndarray:
    """|x_i| of each row as sqrt(x_i . x_i) (the bits of np.linalg.norm of one row)."""
    return np.array([math.sqrt(r.dot(r)) for r in x])


def _finite_rows(x: np.ndarray) -> np.ndarray:
    return np.all(np.isfinite(x), axis=1)


def settle_time(t: np.ndarray, error: np.ndarray, band: float = SETTLE_BAND) -> float:
    """[s] the first logged time from which ``error`` (T,) stays <= ``band`` to the last row, over
    the rows where it is finite: the time of the row after the last one outside the band (the
    first row's time when none is); NaN when the last finite row is outside (not settled by the
    end) or no row is finite (no reference logged)."""
    ok = np.isfinite(error)
    t, e = np.asarray(t, float)[ok], np.asarray(error, float)[ok]
    if not len(e) or e[-1] > band:
        return float("nan")
    outside = np.nonzero(e > band)[0]
    return float(t[0] if not len(outside) else t[outside[-1] + 1])


def run_metrics(
    robot: Robot, series: Series, status: str, t_end: float, wall: float
) -> dict[str, Any]:
    """``/metrics`` of a run: joint error |q_j - q_j^d| at the end and its maximum, CoM and
    centroidal momentum error RMS (and CoM max), the CoM error's settle time (:func:`settle_time`,
    a completed run only), the smallest CoP margin to the support rectangle
    over the rows in contact, the fraction of rows with a joint on its URDF limit (and which
    joints), fall time, real-time factor. ``series(key)`` gives the logged rows of a signal."""
    q = np.asarray(series("state/joint_positions"), dtype=float)
    rows = len(q)
    if rows:
        q_d = np.asarray(series("control/joint_positions_desired"), dtype=float)
        je = _row_norms(q - q_d)
        dc = np.asarray(series("com/position"), float) - np.asarray(
            series("com/position_desired"), float
        )
        ce = _row_norms(dc[_finite_rows(dc)])
        settle = float("nan")
        if status == "completed":
            dc_all = np.full(rows, np.nan)
            dc_all[_finite_rows(dc)] = ce
            settle = settle_time(np.asarray(series("time"), float), dc_all)
        dH = np.asarray(series("momentum/centroidal"), float) - np.asarray(
            series("momentum/desired"), float
        )
        me = dH[_finite_rows(dH)]
        m = robot.model.model
        lo = m.lowerPositionLimit[robot.model.idx_q]
        hi = m.upperPositionLimit[robot.model.idx_q]
        at = (q <= lo + JOINT_LIMIT_MARGIN) | (q >= hi - JOINT_LIMIT_MARGIN)
        rows_at_limit = int(np.count_nonzero(at.any(axis=1)))
        joints_at_limit = [robot.config.joints[i] for i in np.nonzero(at.any(axis=0))[0]]
        cop_margin = np.inf
        for side, foot in robot.config.feet.items():
            cop = np.asarray(series(f"contacts/{side}/cop"), float)
            on = np.asarray(series(f"contacts/{side}/in_contact"), bool) & _finite_rows(cop)
            if on.any():
                x, y = cop[on, 0], cop[on, 1]
                r = foot.rectangle
                cop_margin = min(
                    cop_margin,
                    float(
                        np.min(
                            np.minimum.reduce([x - r.x_min, r.x_max - x, y - r.y_min, r.y_max - y])
                        )
                    ),
                )
    else:
        je = np.array([np.nan])
        ce = me = np.empty((0,))
        rows_at_limit, joints_at_limit, cop_margin = 0, [], np.inf
        settle = float("nan")
    ce = ce if len(ce) else np.array([np.nan])
    me = me if len(me) else np.full((1, 6), np.nan)
    return {
        "status": status,
        "t_end": float(t_end),
        "fell": status == "fell",
        "fall_time": float(t_end) if status == "fell" else float("nan"),
        "joint_error_norm_end": float(je[-1]),
        "joint_error_norm_max": float(np.max(je)),
        "com_error_rms": float(np.sqrt(np.mean(ce**2))),
        "com_error_max": float(np.max(ce)),
        "settle_time": settle,
        "momentum_error_rms": float(np.sqrt(np.mean(np.sum(me**2, axis=1)))),
        "momentum_linear_error_rms": float(np.sqrt(np.mean(np.sum(me[:, :3] ** 2, axis=1)))),
        "momentum_angular_error_rms": float(np.sqrt(np.mean(np.sum(me[:, 3:] ** 2, axis=1)))),
        "cop_margin_min": float(cop_margin) if np.isfinite(cop_margin) else float("nan"),
        "joint_limit_fraction": rows_at_limit / max(rows, 1),
        "joints_at_limit": ",".join(sorted(joints_at_limit)),
        "real_time_factor": float(t_end / wall) if wall > 0 else float("nan"),
        "wall_time": float(wall),
    }
