"""Nava et al. 2016, *Stability analysis and design of momentum-based controllers for humanoid
robots*: the classical momentum-based torque controller (eq. 15, K_i as eq. 12) against the
integral-corrected one (Lemma 2, eqs. 22-23), on one foot (eq. 13) and two feet (QP 16-19).

* :mod:`.claims`: Figs. 1-5 as data (the sections, the claims judged on each, their rules);
* :mod:`.sections`: the demo sections (``make demo``);
* :mod:`.drift`: the Fig. 2 study (``python -m balancectl.studies.nava2016.drift``);
* :mod:`.presets`: the controller variants by name (``max-push``).
"""

from __future__ import annotations

from collections.abc import Callable

from balancectl.studies.runs import CompareSpec, DemoRuns, Section


def demo_builds() -> list[tuple[str, Callable[[DemoRuns], Section]]]:
    """(name, build) of each demo section, in order: ``build(runs)`` makes the section from the
    logs of the compare ``name`` (the demo builds them in worker processes, in parallel)."""
    from balancectl.studies.nava2016.sections import builds

    return builds()


def demo_compares(runs: DemoRuns) -> list[CompareSpec]:
    """The compares the demo sections read (their runs), for the demo's plan."""
    from balancectl.studies.nava2016.sections import compares

    return compares(runs)
