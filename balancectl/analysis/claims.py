"""The papers' claims as measurements on logs, each with a stated rule that turns the figure into a
verdict (``agrees`` / ``disagrees``). ``make demo`` prints and writes them; nothing here is tuned to
a result: the rules are the claims' own words made numeric, fixed before the runs.

Nava et al. 2016: Figs. 1-5 (momentum error to zero; classical |q_j - q_j^d| grows while corrected
settles). Kanamiya 2018: Sec. 6 (eq. 19 conserves the centroidal angular momentum, eq. 20 the
coupling one) and Sec. 7 (foot-roll recovery with the RAV input).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from balancectl.log import RunLog
from balancectl.model.rotations import quat_to_matrix

# Rules (fixed before looking at results):
GROWTH_RATIO = 1.5  # "keeps growing": last per-period sample >= 1.5x the first one, slope > 0
SETTLED_SPREAD = 0.1  # "settles": the last 5 per-period samples within 10% of their mean ...
SETTLED_BOUND = 0.5  # ... and below 0.5 rad
MOMENTUM_ZERO = 0.05  # "goes to zero": RMS |H~| over the last third < 5% of max |H^d|
FACTOR = 20.0  # RAV modes: each beats the other on its own quantity by >= 20x (RMS after 1 s)
FLAT_DEG = 0.5  # a sole is "flat" below 0.5 deg of tilt
ENSEMBLE_SHARE = 0.8  # a claim on an ensemble of perturbed runs holds if it holds in >= 80% of them


@dataclass(frozen=True)
class Claim:
    source: str  # paper and figure/equation
    statement: str  # the claim, in the paper's words where possible
    measured: str  # the figure, with units
    agrees: bool

    @property
    def verdict(self) -> str:
        return "agrees" if self.agrees else "disagrees"


def joint_error(log: RunLog) -> np.ndarray:
    return np.linalg.norm(
        log["state/joint_positions"] - log["control/joint_positions_desired"], axis=1
    )


def per_period(log: RunLog, values: np.ndarray, period: float, t_from: float = 0.0) -> np.ndarray:
    """``values`` sampled once per period (at t = k period >= t_from), as the paper's forcing repeats."""
    t = log.time
    ks = np.arange(np.ceil(t_from / period), np.floor(t[-1] / period) + 1)
    idx = np.clip(np.searchsorted(t, ks * period - 1e-9), 0, len(t) - 1)
    return values[idx]


def grows(samples: np.ndarray) -> bool:
    if len(samples) < 3:
        return False
    slope = np.polyfit(np.arange(len(samples)), samples, 1)[0]
    return bool(slope > 0 and samples[-1] >= GROWTH_RATIO * samples[0])


def settles(samples: np.ndarray) -> bool:
    if len(samples) < 5:
        return False
    last = samples[-5:]
    mean = float(np.mean(last))
    return bool(
        np.max(np.abs(last - mean)) <= SETTLED_SPREAD * max(mean, 1e-3)
        and np.max(last) < SETTLED_BOUND
    )


def momentum_to_zero(log: RunLog) -> tuple[bool, float, float]:
    """(claim holds, RMS |H~| over the last third, max |H^d|)."""
    t = log.time
    H, Hd = log["momentum/centroidal"], log["momentum/desired"]
    late = t >= t[-1] * 2.0 / 3.0
    rms = float(np.sqrt(np.mean(np.sum((H - Hd)[late] ** 2, axis=1))))
    scale = float(np.max(np.linalg.norm(Hd, axis=1)))
    return rms < MOMENTUM_ZERO * scale, rms, scale


def rms_after(log: RunLog, values: np.ndarray, t0: float = 1.0) -> float:
    """RMS of the norm of ``values`` (T, k) over t >= t0 (the whole run if it is shorter)."""
    keep = log.time >= min(t0, float(log.time[-1]) / 2.0)
    return float(np.sqrt(np.mean(np.sum(np.atleast_2d(values.T).T[keep] ** 2, axis=-1))))


def sole_tilt_deg(log: RunLog, side: str) -> np.ndarray:
    """Angle between each sole's z axis and the world z axis [deg], per logged row."""
    quats = log[f"contacts/{side}/sole_pose"][:, 3:]
    return np.degrees([np.arccos(np.clip(quat_to_matrix(q)[2, 2], -1.0, 1.0)) for q in quats])


def lift_offs(log: RunLog, side: str) -> int:
    """Times the foot went from in contact to out of contact."""
    c = log[f"contacts/{side}/in_contact"].astype(int)
    return int(np.sum(np.diff(c) == -1))


def time_to_flat(log: RunLog, sides: list[str]) -> float:
    """First time [s] from which every sole stays flat (< FLAT_DEG) to the end; nan if never."""
    tilt = np.max([sole_tilt_deg(log, s) for s in sides], axis=0)
    bad = np.nonzero(tilt >= FLAT_DEG)[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] == len(tilt) - 1:
        return float("nan")
    return float(log.time[bad[-1] + 1])


def share(flags: list[bool]) -> float:
    """The fraction of an ensemble's runs for which a claim holds (nan for no runs)."""
    return float(np.mean(flags)) if flags else float("nan")


def holds_in_ensemble(flags: list[bool]) -> bool:
    """A claim judged on an ensemble: it holds in at least ENSEMBLE_SHARE of the runs."""
    return bool(flags) and share(flags) >= ENSEMBLE_SHARE


def median_range(values: list[float], fmt: str = ".3g") -> str:
    """``"median [min, max]"`` of the finite values (``"nan"`` when none is)."""
    x = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if x.size == 0:
        return "nan"
    return f"{np.median(x):{fmt}} [{x.min():{fmt}}, {x.max():{fmt}}]"
