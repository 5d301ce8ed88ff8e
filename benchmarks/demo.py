"""``make bench-demo``: the wall time of ``make demo`` (the demo, ``python -m balancectl.demo``,
then the docs site it feeds) cold (``BALANCECTL_DEMO_FRESH=1``: every run simulated again) and
warm (right after: every run from the run cache), on both engines and on PyBullet alone
(``BALANCECTL_DEMO_ENGINES``), each ``make demo`` in its own process as a user meets it. For each:
the seconds (and the demo's own part, from its last line), the runs from the cache (index.md's "N
of M runs from the cache") and whether the warm demo's claims table (every verdict and measured
figure) is the cold one's. Printed, and written to results/bench_demo.json with the commit, the
load average before and after each demo (a shared machine's figures say little: measure on a
quiet one) and the machine's core count; README's demo-time table is read from it
(``tests/test_docs.py``).

    .venv/bin/python -m benchmarks.demo [--engines pybullet,mujoco --engines pybullet] [--scale 1]

The demos write where ``make demo`` writes (results/demo/); their output goes to
results/bench_demo_<engines>_<cold|warm>.log.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from balancectl.paths import results_dir

ROOT = Path(__file__).resolve().parents[1]
ENGINE_SETS = ("pybullet,mujoco", "pybullet")
TIMEOUT_S = 3 * 3600.0  # [s] per demo


def claims_rows(index_md: Path) -> list[str]:
    """The rows of index.md's claims table (source, claim, plant, measured and verdict per
    engine, engines agree)."""
    lines = index_md.read_text().splitlines()
    start = lines.index("## Claims")
    rows = []
    for line in lines[start + 1 :]:
        if line.startswith("## "):
            break
        if line.startswith("| ") and not line.startswith("| source"):
            rows.append(line)
    return rows


def from_cache(index_md: Path) -> str:
    """index.md's ``N of M runs from the cache`` for the whole demo ('' if it says none)."""
    found = re.search(r"\((\d+ of \d+ runs from the cache)\)", index_md.read_text())
    return found.group(1) if found else ""


def one_demo(engines: str, scale: float, fresh: bool, log: Path) -> dict:
    """Run ``make demo`` in a new process; its wall time [s] (and the demo's part), load
    averages, what index.md says."""
    env = {**os.environ, "BALANCECTL_DEMO_ENGINES": engines, "BALANCECTL_DEMO_SCALE": f"{scale:g}"}
    env.pop("BALANCECTL_DEMO_FRESH", None)
    if fresh:
        env["BALANCECTL_DEMO_FRESH"] = "1"
    cmd = ["make", "--no-print-directory", "demo"]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with log.open("w") as out:
        code = subprocess.run(
            cmd,
            cwd=ROOT,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            timeout=TIMEOUT_S,
            check=False,
        ).returncode
    wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"{' '.join(cmd)} (engines {engines}) exited {code}; see {log}")
    index = results_dir() / "demo" / "index.md"
    found = re.search(r"index\.html in ([\d.]+) min", log.read_text())
    return {
        "seconds": round(wall, 2),
        "demo_seconds": round(60 * float(found.group(1)), 1) if found else None,
        "load_average": {"start": load0, "end": os.getloadavg()[0]},
        "from_cache": from_cache(index),
        "claims": claims_rows(index),
        "log": str(log),
    }


def _duration(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 90 else f"{seconds:.0f} s"


def readme_table(figures: dict) -> str:
    """README's demo-time table from ``bench_demo.json``'s figures (what the bench prints last;
    tests/test_docs.py holds README to it)."""
    rows = [
        f"Measured by `make bench-demo` at commit {figures['commit']}"
        + (" (with uncommitted changes)" if figures["dirty"] else "")
        + f", {figures['cpu_count']} cores, full scale:",
        "",
        "| `make demo` | engines | wall time | runs from the cache | claims as cold |"
        " load average (1 min) at start, end |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for engines, demo in figures["demo"].items():
        for kind in ("cold", "warm"):
            d = demo[kind]
            same = "—" if kind == "cold" else ("yes" if demo["warm_claims_identical"] else "**no**")
            load = d["load_average"]
            rows.append(
                f"| {kind} | {engines.replace(',', ', ')} | {_duration(d['seconds'])} |"
                f" {d['from_cache'] or 'none'} | {same} | {load['start']:.2f}, {load['end']:.2f} |"
            )
    return "\n".join(rows)


def _git(*args: str) -> str:
    done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False)
    return done.stdout.strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--engines", action="append", help="engine sets (default: both, pybullet)")
    parser.add_argument(
        "--scale",
        type=float,
        default=float(os.environ.get("BALANCECTL_DEMO_SCALE", "1")),
        help="BALANCECTL_DEMO_SCALE of the demos (default: that variable, else 1)",
    )
    args = parser.parse_args(argv)
    out = results_dir()
    out.mkdir(parents=True, exist_ok=True)
    figures: dict = {
        "commit": _git("rev-parse", "--short", "HEAD"),
        "dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
        "cpu_count": os.cpu_count(),
        "scale": args.scale,
        "demo": {},
    }
    for engines in args.engines or ENGINE_SETS:
        stem = engines.replace(",", "+")
        cold = one_demo(engines, args.scale, True, out / f"bench_demo_{stem}_cold.log")
        warm = one_demo(engines, args.scale, False, out / f"bench_demo_{stem}_warm.log")
        same = cold.pop("claims") == warm.pop("claims")
        figures["demo"][engines] = {"cold": cold, "warm": warm, "warm_claims_identical": same}
        print(
            f"make demo, engines {engines}, scale {args.scale:g}: cold (fresh) "
            f"{cold['seconds'] / 60:.2f} min (load {cold['load_average']['start']:.2f}), warm "
            f"{warm['seconds']:.1f} s ({warm['from_cache']}), claims identical: {same}",
            flush=True,
        )
    (out / "bench_demo.json").write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {out / 'bench_demo.json'}; README's demo-time table:\n")
    print(readme_table(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
