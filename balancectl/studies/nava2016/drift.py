"""Fig. 2 of Nava et al. 2016: does the classical loop's |q_j - q_j^d| drift on one welded foot?

The linearisation (eq. 30, :mod:`balancectl.analysis.linearize`) gives the classical loop exactly
three zero eigenvalues (semisimple: the angular integral of eq. 12 is off, so the posture can sit
anywhere along 3 directions at the same momentum) and otherwise a stable spectrum, unless uneven
diagonal gains make its postural block unstable. A linear model therefore predicts no growth from
rest, only a constant offset along the zero modes. Growth under the CoM sinusoid is a nonlinear
effect: J_G^w is not integrable, so a closed cycle at H_w ~ 0 can end displaced along those modes
(a holonomy), once per period. This module measures it: classical, strobed once per period, over
a family of gains (public, the authors' soft MATLAB gains, spread public gains), beside the linear
prediction and the share of logged rows on a joint limit (a limit makes the run inconclusive).

    python -m balancectl.studies.nava2016.drift --duration 60 --out results/fig2
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from balancectl.analysis.linearize import linearize, scenario_setup, spread_gains
from balancectl.paths import scenarios_dir
from balancectl.studies.nava2016 import claims
from balancectl.studies.nava2016.claims import PERIOD


@dataclass(frozen=True)
class GainCase:
    name: str
    scenario: str  # file under scenarios/
    sets: tuple[str, ...]  # --set overrides
    spread: float | None = None  # exponent of spread_gains on kp_postural (None: as set)


CASES = (
    GainCase("public gains, home posture", "nava_one_foot.yaml", ()),
    GainCase("public gains spread x1.5", "nava_one_foot.yaml", (), 1.5),
    GainCase("public gains spread x2", "nava_one_foot.yaml", (), 2.0),
    GainCase("authors' MATLAB gains and posture", "nava_authors_one_foot.yaml", ()),
    GainCase(
        "authors' gains, public postural gains",
        "nava_authors_one_foot.yaml",
        ("controller.gains.kp_postural=null", "controller.gains.kd_postural=null"),
    ),
)


@dataclass
class DriftResult:
    name: str
    spectral_abscissa: float  # [1/s] of the nonzero part (classical, eq. 30)
    zero_eigenvalues: int
    strobe: list[float]  # [rad] |q_j - q_j^d| at t = k T, k >= 1
    slope: float  # [rad/period] least-squares slope of the strobe over the second half
    grows: bool  # claims.grows of the whole strobe
    limit_fraction: float  # share of logged rows with a joint on a limit
    status: str


def _sets(case: GainCase, base: dict[str, Any]) -> list[str]:
    sets = ["controller.variant=classical", *case.sets]
    if case.spread is not None:
        kp = spread_gains(np.asarray(base["kp_postural"], dtype=float), case.spread)
        sets.append("controller.gains.kp_postural=[" + ",".join(f"{v:.6g}" for v in kp) + "]")
    return sets


def measure(case: GainCase, duration: float, out: Path) -> DriftResult:
    """Run ``case`` (classical) for ``duration`` s and linearise it at its q_j^d."""
    from balancectl.log import RunLog
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    path = scenarios_dir() / case.scenario
    base = scenario_setup(load_scenario(path).scenario)[3]
    sets = _sets(case, base)
    loaded = load_scenario(path, [f"duration={duration}", *sets])
    robot, side, q_d, gains, options, _ = scenario_setup(loaded.scenario)
    lin = linearize(robot, "classical", gains, q_d, side, options, cross_check=False, n_modes=0)
    nonzero = [complex(*e) for e in lin["eigenvalues"] if abs(complex(*e)) >= 1e-6]
    result = run(loaded, out / case.name.replace(" ", "_").replace("'", ""), force=True)
    with RunLog(result.path) as log:
        strobe = claims.per_period(log, claims.joint_error(log), PERIOD, PERIOD)
    half = strobe[len(strobe) // 2 :]
    slope = float(np.polyfit(np.arange(len(half)), half, 1)[0]) if len(half) >= 2 else np.nan
    return DriftResult(
        case.name,
        float(max(e.real for e in nonzero)),
        int(lin["zero_eigenvalues"]),
        [float(v) for v in strobe],
        slope,
        claims.grows(strobe),
        float(result.metrics["joint_limit_fraction"]),
        result.status,
    )


def format_results(results: Sequence[DriftResult]) -> str:
    lines = [
        "| gains | abscissa of the nonzero spectrum [1/s] | zero eigenvalues | |q~| per period, "
        "first -> last [rad] | slope, 2nd half [rad/period] | grows | rows on a limit | status |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        first_last = f"{r.strobe[0]:.3f} -> {r.strobe[-1]:.3f}" if r.strobe else "-"
        lines.append(
            f"| {r.name} | {r.spectral_abscissa:+.3f} | {r.zero_eigenvalues} | {first_last} | "
            f"{r.slope:+.4f} | {'yes' if r.grows else 'no'} | {100 * r.limit_fraction:.1f} % | "
            f"{r.status} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--out", type=Path, default=Path("results/fig2"), help="log directory")
    ap.add_argument("--cases", default="", help="comma-separated case indices (default: all)")
    args = ap.parse_args(argv)
    idx = [int(i) for i in args.cases.split(",") if i.strip()] or list(range(len(CASES)))
    results = [measure(CASES[i], args.duration, args.out) for i in idx]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "drift.json").write_text(json.dumps([asdict(r) for r in results], indent=1))
    print(format_results(results))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
