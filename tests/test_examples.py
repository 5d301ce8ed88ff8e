"""The scripts of ``examples/`` run as a user would run them, and make what they say."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_compare_gain_example(tmp_path):
    """examples/compare_gain.py: two runs whose kp_com differ by 4x, one figure; the weaker gain
    tracks the CoM no better (a larger RMS error), as the gain's meaning says."""
    out = tmp_path / "ex"
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "compare_gain.py"), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / "com_error.png").stat().st_size > 10_000
    rms = {}
    for line in proc.stdout.splitlines():
        if "CoM error RMS" in line:
            label = line.split(":")[0]
            rms[label] = float(line.rsplit("RMS", 1)[1].split()[0])
    assert set(rms) == {"kp_com as given", "kp_com / 4"}
    assert rms["kp_com / 4"] >= rms["kp_com as given"]
