"""``make bench-scorecard``: the wall time of the default suite's scorecard
(``balancectl scorecard scenarios/suites/balance.yaml``) for four controllers, cold (``--fresh``:
every run simulated) and warm (right after: every run from the run cache and every max-push
trial reused), each in its own process as a user meets it; the issue's budget is <= 15 min cold
on a 2-core machine. Printed, and written to results/bench_scorecard.json with the runs (and how
many came from the caches, from scorecard.json), the ``--check`` estimate and the load average
before and after (a shared machine's figures say little: measure on a quiet one).

    .venv/bin/python -m benchmarks.scorecard [--controller NAME ...] [--engine both] [--workers N]

The scorecard is written to results/bench_scorecard/ and its output to
results/bench_scorecard_<cold|warm>.log.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from balancectl.paths import results_dir

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "scenarios" / "suites" / "balance.yaml"
CONTROLLERS = ("classical", "corrected_paper", "corrected_simulink", "ramv")
BUDGET_S = 15 * 60.0  # [s] the budget for the cold scorecard of four controllers
TIMEOUT_S = 3 * 3600.0


def _cmd(controllers: list[str], engine: str, workers: int | None, *extra: str) -> list[str]:
    cmd = [sys.executable, "-m", "balancectl.cli", "scorecard", str(SUITE), "--engine", engine]
    for c in controllers:
        cmd += ["--controller", c]
    if workers:
        cmd += ["--workers", str(workers)]
    return [*cmd, *extra]


def one(cmd: list[str], log: Path, card: Path) -> dict:
    """Run one scorecard in a new process: wall time [s], load averages, runs and cached."""
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with log.open("w") as out:
        code = subprocess.run(
            cmd, stdout=out, stderr=subprocess.STDOUT, timeout=TIMEOUT_S, check=False
        ).returncode
    wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {code}; see {log}")
    data = json.loads((card / "scorecard.json").read_text())
    return {
        "seconds": round(wall, 2),
        "load_average": {"start": load0, "end": os.getloadavg()[0]},
        "runs": data["runs"],
        "cached": data["cached"],
        "log": str(log),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", action="append", help=f"default: {list(CONTROLLERS)}")
    parser.add_argument("--engine", default="pybullet", help="pybullet, mujoco or both")
    parser.add_argument("--workers", type=int, default=None, help="default: one per core")
    args = parser.parse_args(argv)
    controllers = args.controller or list(CONTROLLERS)
    out = results_dir()
    card = out / "bench_scorecard"
    out.mkdir(parents=True, exist_ok=True)
    check = subprocess.run(
        _cmd(controllers, args.engine, args.workers, "--check", "--json"),
        capture_output=True,
        text=True,
        check=True,
    )
    plan = json.loads(check.stdout)
    extra = ("--out", str(card))
    cold = one(
        _cmd(controllers, args.engine, args.workers, *extra, "--fresh"),
        out / "bench_scorecard_cold.log",
        card,
    )
    warm = one(
        _cmd(controllers, args.engine, args.workers, *extra), out / "bench_scorecard_warm.log", card
    )
    figures = {
        "cpu_count": os.cpu_count(),
        "suite": str(SUITE),
        "controllers": controllers,
        "engine": args.engine,
        "workers": plan["workers"],
        "check": plan,
        "budget_s": BUDGET_S,
        "cold": cold,
        "warm": warm,
        "cold_within_budget": cold["seconds"] <= BUDGET_S,
    }
    print(
        f"scorecard of {SUITE.name}, {len(controllers)} controllers ({args.engine}): cold"
        f" {cold['seconds'] / 60:.2f} min, {cold['runs']} runs (estimate"
        f" {plan['estimate_s'] / 60:.1f} min for ~{plan['runs_expected']}; load"
        f" {cold['load_average']['start']:.2f}); warm {warm['seconds']:.1f} s"
        f" ({warm['cached']} of {warm['runs']} from the cache)",
        flush=True,
    )
    (out / "bench_scorecard.json").write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {out / 'bench_scorecard.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
