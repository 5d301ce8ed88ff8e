"""``make bench-engines``: which batch engine is the faster default for a few runs (2-8), the local
worker processes (:class:`~balancectl.experiments.engine.LocalEngine`, the default of compare,
sweep, max-push and the demo) or a local Dask cluster (``--scheduler dask``: TLS, loopback)?

For each number of runs N in RUNS and each engine, the wall time of the whole batch as a command
meets it: start the engine, run N variants of SCENARIO (``seed=0..N-1``, DURATION simulated seconds
each, the same runs for both engines), close it; REPEATS times, the median kept. Printed, and
written to results/bench_engines.json with the load average (a shared machine's figures say
little: measure on a quiet one).

    .venv/bin/python -m benchmarks.engines [--runs 2,4,8] [--repeats 3] [--duration 1.0]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from balancectl.paths import results_dir

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "push_forward.yaml"
RUNS = (2, 4, 6, 8)
REPEATS = 3
DURATION = 1.0  # [s] simulated per run


def batch_seconds(make: Callable[[], object], n: int, duration: float) -> float:
    """Wall time [s] of one batch of ``n`` runs on a fresh engine from ``make``, start to close."""
    from balancectl.experiments.compare import run_variants
    from balancectl.experiments.variants import plan_variants

    with tempfile.TemporaryDirectory(prefix="bench-engines-") as tmp:
        seeds = "seed=" + ",".join(str(i) for i in range(n))
        variants, _ = plan_variants(SCENARIO, [seeds], [f"duration={duration}"], tmp)
        t0 = time.perf_counter()
        with make() as engine:  # type: ignore[attr-defined]
            outcomes = run_variants(SCENARIO, variants, force=True, engine=engine)
        wall = time.perf_counter() - t0
    bad = [o for o in outcomes if o.error or o.status != "completed"]
    if bad:
        raise RuntimeError(f"a benchmark run failed: {bad[0].error or bad[0].status}")
    return wall


def main(argv: list[str] | None = None) -> int:
    from balancectl.experiments.engine import DaskEngine, LocalEngine

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default=",".join(map(str, RUNS)), help="batch sizes, comma separated")
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--duration", type=float, default=DURATION, help="simulated seconds per run")
    args = ap.parse_args(argv)
    cores = os.cpu_count() or 1
    engines = {"local": lambda: LocalEngine(cores), "dask": lambda: DaskEngine(cores)}
    figures: dict = {"cpu_count": cores, "load_average": {"start": os.getloadavg()[0]}}
    figures["batch_seconds"] = {name: {} for name in engines}
    for n in (int(x) for x in args.runs.split(",")):
        for name, make in engines.items():
            times = [batch_seconds(make, n, args.duration) for _ in range(args.repeats)]
            figures["batch_seconds"][name][n] = statistics.median(times)
        local, dask = (figures["batch_seconds"][k][n] for k in ("local", "dask"))
        faster = "local" if local <= dask else "dask"
        print(f"{n} runs: local processes {local:.2f} s, Dask {dask:.2f} s -> {faster} faster")
    figures["load_average"]["end"] = os.getloadavg()[0]
    out = results_dir()
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_engines.json").write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {out / 'bench_engines.json'} (load average {figures['load_average']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
