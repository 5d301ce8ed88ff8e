"""Kanamiya 2018, *Balance Control With Relative Angular Momentum/Velocity*: the velocity-resolved
RAM/V controller (eq. 15) with its RAV inputs (eqs. 19-22), and the foot-roll recovery of Sec. 7.

* :mod:`.claims`: Secs. 6 and 7 as data (the ensembles, the claims judged on each, their rules);
* :mod:`.sections`: the demo sections (``make demo``) and the replay;
* :mod:`.edge_roll`: the toe-edge roll analysis (``python -m
  balancectl.studies.kanamiya2018.edge_roll``);
* :mod:`.presets`: the controller by name (``max-push``).
"""

from __future__ import annotations

from collections.abc import Callable

from balancectl.studies.runs import CompareSpec, DemoRuns, Section


def demo_builds() -> list[tuple[str, Callable[[DemoRuns], Section]]]:
    """(name, build) of each demo section, in order: ``build(runs)`` makes the section from the
    logs of the compare ``name`` (the demo builds them in worker processes, in parallel)."""
    from balancectl.studies.kanamiya2018.sections import builds

    return builds()


def demo_compares(runs: DemoRuns) -> list[CompareSpec]:
    """The compares the demo sections read (their runs), for the demo's plan."""
    from balancectl.studies.kanamiya2018.sections import compares

    return compares(runs)
