"""Ctrl-C and SIGTERM at random moments of balancectl commands (issue 20, item 4); not in CI.

    python benchmarks/stress_signals.py N [OUT_FOLDER]

makes a 2 s log, then N times starts one of ``plot``, ``export --format csv``, ``export
--format rlv``, ``run`` (1 s) or ``validate``, sends SIGINT or SIGTERM after a uniform random
delay (0 to 4 s; validate 0 to 0.8 s) and classifies the ending:

* ``ok``: the signal's code (130 / 143, or killed by SIGINT: CPython does that after an interrupt
  passed through a string ``eval``, and a shell shows 130) with exactly one stderr line, or a
  command that had finished (exit 0) before the signal came;
* ``python-start``: the signal came before the interpreter had imported ``balancectl.cli``
  (Python's own handling: a traceback for SIGINT, death by SIGTERM);
* ``python-exit``: killed by the signal with the work done and stdout written (the interpreter
  was shutting down);
* ``bad``: anything else, or a ``.part`` or empty file left, or a traceback. Printed in full.

Prints one line per non-``ok`` ending and the counts at the end.
"""

from __future__ import annotations

import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAND = REPO / "scenarios" / "stand.yaml"
CLI = [sys.executable, "-m", "balancectl.cli"]


def commands(log: Path, out: Path) -> dict[str, list[str]]:
    return {
        "plot": ["plot", str(log), "--out", str(out / "plots")],
        "csv": ["export", str(log), "--format", "csv", "--out", str(out / "z.csv")],
        "rlv": ["export", str(log), "--format", "rlv", "--out", str(out / "z.mat")],
        "run": ["run", str(STAND), "--set", "duration=1", "--out", str(out / "run")],
        "validate": ["validate", str(STAND)],
    }


def classify(name: str, sig: int, code: int, out: str, err: str, left: list[str]) -> str:
    lines = [
        line
        for line in err.splitlines()
        if line and ": t = " not in line and not line.startswith("left out")
    ]
    want = (143,) if sig == signal.SIGTERM else (130, -signal.SIGINT)
    if left or ("Traceback" in err and "<frozen" not in err):
        return "bad"
    if code == 0:
        return "ok"
    if code in want and len(lines) == 1:
        return "ok"
    if code == -sig and not lines and out:
        return "python-exit"
    if code in (-sig, 1) and ("<frozen" in err or not lines):
        return "python-start"
    return "bad"


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    root = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(tempfile.mkdtemp(prefix="sigstress"))
    log = root / "log" / "run.h5"
    if not log.exists():
        subprocess.run(
            [*CLI, "run", str(STAND), "--set", "duration=2", "--out", str(log.parent)],
            check=True,
            capture_output=True,
            cwd=REPO,
        )
    rng = random.Random(1)
    counts: Counter[str] = Counter()
    for _ in range(n):
        out = root / "out"
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir()
        name = rng.choice(list(commands(log, out)))
        sig = rng.choice([signal.SIGINT, signal.SIGTERM])
        delay = rng.uniform(0, 0.8 if name == "validate" else 4.0)
        proc = subprocess.Popen(
            [*CLI, *commands(log, out)[name]],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
        )
        time.sleep(delay)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
        left = [
            str(p)
            for p in out.rglob("*")
            if p.is_file() and (p.name.endswith(".part") or p.stat().st_size == 0)
        ]
        kind = classify(name, sig, proc.returncode, stdout, stderr, left)
        counts[kind] += 1
        if kind != "ok":
            detail = stderr.strip().splitlines()[-3:] if kind == "bad" else []
            print(
                f"{kind}: {name} {sig.name} at {delay:.2f} s: exit {proc.returncode} {left}"
                f" {detail}",
                flush=True,
            )
    print(f"{n} signals: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


if __name__ == "__main__":
    main()
