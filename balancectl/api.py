"""The Python API: four names that cover what the command line does::

    from balancectl import load_scenario, run, compare, RunLog

    loaded = load_scenario("scenarios/nava_two_feet.yaml",
                           ["duration=2", "controller.gains.kp_com=[40,40,10]"])
    result = run(loaded, out="results/mine/run.h5")      # RunResult: status, path, metrics
    with RunLog(result.path) as log:                      # read any signal back
        H = log["momentum/centroidal"]                    # (T, 6) array
    cmp = compare("scenarios/nava_two_feet.yaml", ["controller.variant=classical,corrected"],
                  overrides=["duration=2"], out="results/mine_cmp")
    cmp.runs.table().to_json_data()                       # every metric of both runs

Everything here is the library the command line calls (``balancectl run`` is :func:`run`,
``balancectl compare`` is :func:`compare`); errors are :class:`balancectl.errors.BalancectlError`
subclasses with the file, the key and what was expected in their message.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from balancectl.log.reader import RunLog
from balancectl.scenario.loader import LoadedScenario, load_scenario

if TYPE_CHECKING:
    from balancectl.experiments.compare import CompareResult
    from balancectl.runner import RunResult

__all__ = ["RunLog", "compare", "load_scenario", "run"]

PathLike = str | os.PathLike[str]


def run(
    scenario: LoadedScenario | PathLike,
    out: PathLike | None = None,
    *,
    overrides: Sequence[str] = (),
    force: bool = False,
) -> RunResult:
    """Simulate one scenario and write its HDF5 log (``balancectl run``).

    ``scenario`` is a loaded scenario (:func:`load_scenario`) or the path of a scenario file,
    then loaded with ``overrides`` (``KEY=VALUE`` strings, as ``--set``). ``out`` is a folder or
    an ``.h5`` path (default ``results/<name>/<stamp>/run.h5``). A fall or a divergence is a
    result (``RunResult.status``), not an error; an existing log raises unless ``force``."""
    from balancectl.runner import run as _run

    if isinstance(scenario, LoadedScenario):
        if overrides:
            raise TypeError("overrides apply to a scenario path; pass them to load_scenario")
        loaded = scenario
    else:
        loaded = load_scenario(Path(scenario), overrides)
    return _run(loaded, Path(out) if out is not None else None, force=force)


def compare(
    scenario: PathLike,
    vary: Sequence[str],
    *,
    overrides: Sequence[str] = (),
    out: PathLike | None = None,
    workers: int | None = None,
    ensemble: int = 1,
    force: bool = False,
    figures: bool = True,
) -> CompareResult:
    """Run the variants of a scenario in parallel and tabulate their metrics
    (``balancectl compare``).

    Each ``vary`` item is ``KEY=v1,v2,...`` (as ``--vary``); several make their Cartesian product.
    ``ensemble`` N > 1 runs N seeded members per variant. Returns the result whose ``table`` holds
    every metric read back from the logs' ``/metrics``."""
    from balancectl.experiments.compare import compare_scenario

    return compare_scenario(
        scenario,
        list(vary),
        sets=list(overrides),
        out_dir=out,
        workers=workers,
        force=force,
        figures=figures,
        ensemble=ensemble,
    )
