"""Claims as data: a paper's claim (:class:`ClaimSpec`: the scenario and variant it is judged on,
the metric measured, the rule that turns it into a verdict, the reading of the paper it names) and
its verdict on a run (:class:`Claim`). The rules are the claims' own words made numeric, fixed
before the runs; nothing here is tuned to a result. Each study holds its specs and rules
(:mod:`balancectl.studies.nava2016.claims`, :mod:`balancectl.studies.kanamiya2018.claims`); the
ensemble rule is shared.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ENSEMBLE_SHARE = 0.8  # a claim on an ensemble of perturbed runs holds if it holds in >= 80% of them


@dataclass(frozen=True)
class ClaimSpec:
    """One claim of a paper, before any run: where it is judged and by which rule."""

    source: str  # paper and figure/equation ("Nava Fig. 2")
    statement: str  # the claim, in the paper's words where possible
    variant: str  # the variant (value of the section's varied key) it is judged on
    metric: str  # what is measured: a name of the study's METRICS
    rule: str  # how the measure becomes a verdict: a name of the study's RULES
    reading: str = ""  # the reading of the paper the verdict names (default: from the variant)


@dataclass(frozen=True)
class Claim:
    """A claim's verdict: what was measured, and whether the rule holds."""

    source: str  # paper and figure/equation
    statement: str  # the claim, in the paper's words where possible
    measured: str  # the figure, with units
    agrees: bool

    @property
    def verdict(self) -> str:
        return "agrees" if self.agrees else "disagrees"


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
