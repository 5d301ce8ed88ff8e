"""Kill-anywhere stress test of the run log (issue 20, item 1): ``kill -9`` of a log writer at
random moments, then ``repair_log`` on what is left. Not in CI (about a second per kill):

    python -m benchmarks.kill_anywhere --kills 1000 [--seed 0] [--out results/kill_anywhere.json]
    python -m benchmarks.kill_anywhere --mode run --kills 100   # whole `balancectl run`s
    python -m benchmarks.kill_anywhere --mode repair --kills 300  # kills of the repair itself

Each kill starts the writer of ``tests/test_log_crash.py`` (25 realistic datasets, blocks of 50
rows, values a function of the row index) and kills it (SIGKILL) at a random moment: one in
five at a uniform moment of its first second (imports, the header, the datasets' creation), the
others a uniform 0-0.4 s after ``run.h5`` appeared (the first blocks' flushes, where the fault
pass found a superblock whose end of allocation lay behind the file). Then, on what is on disk:

* ``before``: a copy of the bytes, the superblock (flags, end of allocation against the file
  size) and the rows a SWMR read commits (time <= /status t_end), when a SWMR read works;
* ``repair_log``; a log it cannot repair must be byte-identical to ``before``;
* a repaired log must open with plain ``h5py.File(p, "r")``, say ``interrupted``, hold whole
  blocks, exactly the committed rows seen before (when they could be seen), every value as
  written, and have its flags clear and its end of allocation equal to its size.

``--mode run`` kills a whole ``balancectl run scenarios/stand.yaml`` (model loading, PyBullet,
the controller, the runner's log) at a uniform moment of RUN_SECONDS; its values are unknown
in advance, so the repaired log's series must equal, row for row, what a SWMR read of the crash
log committed before the repair.

``--mode repair`` kills the repair itself: a crash log is made once, then each case copies it,
starts ``repair_log`` on the copy in a child and kills the child at a uniform moment of
REPAIR_SPAN times one repair's wall time (timed once, in this process) after its imports; the
log must then be either byte-identical to the crash log or repaired (plain h5py, every
committed row as written), and a second repair must succeed and leave no ``run.h5.repairing``
(the killed repair's copy, removed by it).

Outcomes: ``repaired`` (all of the above), ``clean`` (nothing to repair: killed before the
first row, the header file closed), ``no_log`` (killed before ``run.h5`` existed),
``unrepairable_unchanged``, and ``FAILED`` (a broken promise; the case's files are kept under
``--keep``). Exit 1 if any case FAILED.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from balancectl.errors import BalancectlError
from balancectl.log.reader import repair_log
from balancectl.log.superblock import SuperblockError, read_superblock
from balancectl.paths import REPO_ROOT
from tests.test_log_crash import BLOCK, BOOLS, CHILD, WIDTHS, expected

EARLY_FRACTION = 0.2  # kills at a uniform moment of the child's first EARLY_SECONDS
EARLY_SECONDS = 1.0
AFTER_FILE_SECONDS = 0.4  # the others: a uniform moment this long after run.h5 appeared
RUN_SECONDS = 8.0  # --mode run: a uniform moment of this much wall time after the start
RUN_ARGS = ["run", "scenarios/stand.yaml", "--set", "duration=3"]
REPAIR_SPAN = 1.3  # --mode repair: kills over this many times one repair's wall time
REPAIR_CHILD = """
import sys
from balancectl.log.reader import repair_log
print("ready", flush=True)
repair_log(sys.argv[1])
print("done", flush=True)
"""


def crash_log(path: Path) -> int:
    """A SWMR-flagged crash log of the writer child with at least one block; its committed
    rows."""
    for _ in range(20):
        path.unlink(missing_ok=True)
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(path), str(BLOCK), "plain"],
            stderr=subprocess.DEVNULL,
            cwd=REPO_ROOT,
        )
        deadline = time.monotonic() + 30.0
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.001)
        time.sleep(0.5)
        child.send_signal(signal.SIGKILL)
        child.wait()
        committed = swmr_committed(path) if path.exists() else None
        if committed and read_superblock(path).open_for_write:
            return committed
    raise RuntimeError("no crash log with rows after 20 tries")


def repair_seconds(source: Path, work: Path) -> float:
    """[s] Wall time of one repair of a copy of ``source``."""
    copy = work / "run.h5"
    shutil.copyfile(source, copy)
    t0 = time.perf_counter()
    repair_log(copy)
    return time.perf_counter() - t0


def kill_repair(
    work: Path, source: Path, committed: int, rng: random.Random, span: float
) -> dict[str, Any]:
    path = work / "run.h5"
    shutil.copyfile(source, path)
    before = path.read_bytes()
    delay = rng.uniform(0.0, span)
    child = subprocess.Popen(
        [sys.executable, "-c", REPAIR_CHILD, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        cwd=REPO_ROOT,
        text=True,
    )
    try:
        assert child.stdout is not None
        child.stdout.readline()  # "ready": imports done
        time.sleep(delay)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    case: dict[str, Any] = {"delay": round(delay, 4), "committed": committed}
    if child.returncode != -signal.SIGKILL:
        case["finished_first"] = child.returncode
    case["left_work_file"] = any(p.name.endswith(".repairing") for p in work.iterdir())
    untouched = path.read_bytes() == before
    case["untouched"] = untouched
    if not untouched:
        try:
            why = check_repaired(path, committed)
        except (OSError, RuntimeError, KeyError, ValueError, SuperblockError) as exc:
            why = f"plain h5py: {exc}"
        if why is not None:
            return {**case, "outcome": "FAILED", "why": f"after the killed repair: {why}"}
    try:
        done = repair_log(path)
        why = check_repaired(path, committed)
    except (BalancectlError, OSError, RuntimeError, KeyError, ValueError) as exc:
        why = f"the second repair: {exc}"
    if why is None and any(p.name.endswith(".repairing") for p in work.iterdir()):
        why = "the second repair left the killed repair's run.h5.repairing"
    if why is not None:
        return {**case, "outcome": "FAILED", "why": why}
    return {**case, "rows": done["rows"], "outcome": "untouched" if untouched else "repaired"}


def swmr_rows(path: Path) -> dict[str, np.ndarray] | None:
    """Every series a SWMR reader commits (cut like the reader cuts them); None if unreadable."""
    try:
        with h5py.File(path, "r", swmr=True) as f:
            names: list[str] = []
            f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
            series = [n for n in names if f[n].chunks is not None]
            if "time" not in series:
                return {}
            n = min(f[k].shape[0] for k in series)
            t = f["time"][:n]
            t_end = float(f["status"].attrs["t_end"])
            finite = np.isfinite(t)
            if not finite.all():
                n = int(np.argmin(finite))
            if np.isfinite(t_end):
                n = int(np.searchsorted(t[:n], t_end, side="right"))
            return {k: f[k][:n] for k in series}
    except (OSError, RuntimeError, KeyError, ValueError):
        return None


def swmr_committed(path: Path) -> int | None:
    """Rows a SWMR reader commits (finite times <= /status t_end, common length); None when the
    file cannot be read that way."""
    try:
        with h5py.File(path, "r", swmr=True) as f:
            if "time" not in f:
                return 0
            n = min(f[k].shape[0] for k in (*WIDTHS, *BOOLS, "time"))
            t = f["time"][:n]
            t_end = float(f["status"].attrs["t_end"])
    except (OSError, RuntimeError, KeyError, ValueError):
        return None
    finite = np.isfinite(t)
    if not finite.all():
        n = int(np.argmin(finite))
    return int(np.searchsorted(t[:n], t_end, side="right")) if np.isfinite(t_end) else n


def check_repaired(path: Path, committed: int | None) -> str | None:
    """Why the repaired log breaks a promise; None when it keeps them all."""
    with h5py.File(path, "r") as f:
        if f["status"].attrs["status"] != "interrupted":
            return f"status {f['status'].attrs['status']!r}"
        T = f["time"].shape[0] if "time" in f else 0
        if T % BLOCK:
            return f"{T} rows, not whole blocks"
        if committed is not None and T != committed:
            return f"{T} rows after the repair, {committed} committed before"
        if T:
            if not np.array_equal(f["time"][()], np.arange(T) * 1e-3):
                return "time differs"
            for key in (*WIDTHS, *BOOLS):
                if not np.array_equal(f[key][()], expected(key, T)):
                    return f"{key} differs"
    sb = read_superblock(path)
    if sb.flags or sb.eof_address != path.stat().st_size:
        return f"superblock flags {sb.flags:#x}, end {sb.eof_address}, size {path.stat().st_size}"
    return None


def one_kill(work: Path, rng: random.Random, mode: str) -> dict[str, Any]:
    path = work / "run.h5"
    if mode == "run":
        early, delay = True, rng.uniform(0.0, RUN_SECONDS)
        argv = [sys.executable, "-m", "balancectl.cli", *RUN_ARGS, "--out", str(work)]
    else:
        early = rng.random() < EARLY_FRACTION
        delay = rng.uniform(0.0, EARLY_SECONDS if early else AFTER_FILE_SECONDS)
        argv = [sys.executable, "-c", CHILD, str(path), str(BLOCK), "plain"]
    child = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO_ROOT
    )
    try:
        if not early:
            deadline = time.monotonic() + 30.0
            while not path.exists() and time.monotonic() < deadline and child.poll() is None:
                time.sleep(0.001)
        time.sleep(delay)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    case: dict[str, Any] = {"early": early, "delay": round(delay, 4)}
    if child.returncode != -signal.SIGKILL:
        case["finished_first"] = child.returncode
    if not path.exists():
        return {**case, "outcome": "no_log"}
    before = path.read_bytes()
    size = len(before)
    try:
        sb = read_superblock(path)
        case.update(flags=sb.flags, eoa=sb.eof_address, size=size)
        case["stale_eoa"] = sb.eof_address < size
    except SuperblockError as exc:
        case.update(superblock=str(exc), size=size)
    seen = swmr_rows(path) if mode == "run" else None
    committed = (
        swmr_committed(path)
        if mode != "run"
        else None
        if seen is None
        else len(seen.get("time", []))
    )
    case["committed"] = committed
    try:
        done = repair_log(path)
    except BalancectlError as exc:
        case["error"] = str(exc)
        same = path.read_bytes() == before
        return {**case, "outcome": "unrepairable_unchanged" if same else "FAILED"}
    case["rows"] = done["rows"]
    try:
        why = check_repaired(path, committed) if mode != "run" else check_run(path, seen)
    except (OSError, RuntimeError, KeyError, ValueError, SuperblockError) as exc:
        why = f"plain h5py: {exc}"
    if why is not None:
        return {**case, "outcome": "FAILED", "why": why}
    return {**case, "outcome": "repaired" if done["repaired"] else "clean"}


def check_run(path: Path, seen: dict[str, np.ndarray] | None) -> str | None:
    """Why the repaired log of a killed ``balancectl run`` breaks a promise; None if none."""
    with h5py.File(path, "r") as f:
        if f["status"].attrs["status"] not in ("interrupted", "completed"):
            return f"status {f['status'].attrs['status']!r}"
        if seen is not None:
            for key, values in seen.items():
                if key not in f or not np.array_equal(f[key][()], values, equal_nan=True):
                    return f"{key} differs from the rows committed before the repair"
        if "time" in f and not np.all(np.diff(f["time"][()]) > 0):
            return "time does not increase"
    sb = read_superblock(path)
    if sb.flags or sb.eof_address != path.stat().st_size:
        return f"superblock flags {sb.flags:#x}, end {sb.eof_address}, size {path.stat().st_size}"
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=1000)
    parser.add_argument("--mode", choices=("writer", "run", "repair"), default="writer")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="JSON of every case")
    parser.add_argument("--keep", type=Path, default=None, help="folder for FAILED cases' files")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    cases: list[dict[str, Any]] = []
    counts: Counter[str] = Counter()
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="kill_anywhere_") as tmp:
        if args.mode == "repair":
            source = Path(tmp) / "crash" / "run.h5"
            source.parent.mkdir()
            committed = crash_log(source)
            (Path(tmp) / "timing").mkdir()
            span = REPAIR_SPAN * repair_seconds(source, Path(tmp) / "timing")
            print(f"crash log of {committed} rows; kills over {span:.3f} s of its repair")
        for k in range(args.kills):
            work = Path(tmp) / f"k{k}"
            work.mkdir()
            if args.mode == "repair":
                case = kill_repair(work, source, committed, rng, span)
            else:
                case = one_kill(work, rng, args.mode)
            case["kill"] = k
            cases.append(case)
            counts[case["outcome"]] += 1
            if case["outcome"] == "FAILED" and args.keep is not None:
                shutil.copytree(work, args.keep / f"k{k}", dirs_exist_ok=True)
            if case["outcome"] == "FAILED" or (k + 1) % 50 == 0:
                stale = sum(1 for c in cases if c.get("stale_eoa"))
                failed = case.get("why") or case.get("error") if case["outcome"] == "FAILED" else ""
                print(
                    f"{k + 1}/{args.kills} kills: {dict(counts)}; stale EOA seen {stale}"
                    f" ({time.monotonic() - start:.0f} s) {failed}",
                    flush=True,
                )
            shutil.rmtree(work, ignore_errors=True)
    summary = {
        "kills": args.kills,
        "mode": args.mode,
        "seed": args.seed,
        "outcomes": dict(counts),
        "stale_eoa_seen": sum(1 for c in cases if c.get("stale_eoa")),
        "swmr_unreadable_before_repair": sum(
            1 for c in cases if "committed" in c and c["committed"] is None
        ),
        "seconds": round(time.monotonic() - start, 1),
    }
    print(json.dumps(summary, indent=2))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"summary": summary, "cases": cases}, indent=1) + "\n")
    return 1 if counts["FAILED"] else 0


if __name__ == "__main__":
    sys.exit(main())
