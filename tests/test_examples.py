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


def _python_blocks(page: Path) -> list[str]:
    import re

    return re.findall(r"```python\n(.*?)```", page.read_text(), re.S)


def test_the_python_snippets_of_the_readme_and_getting_started_run(tmp_path):
    """Each ```python block of README.md and docs/getting-started.md runs as written (from a
    folder holding the shipped scenarios, as a checkout does)."""
    root = EXAMPLES.parent
    (tmp_path / "scenarios").symlink_to(root / "scenarios")
    blocks = [
        *_python_blocks(root / "README.md"),
        *_python_blocks(root / "docs" / "getting-started.md"),
    ]
    assert len(blocks) >= 2
    for code in blocks:
        proc = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path
        )
        assert proc.returncode == 0, code + proc.stderr[-2000:]
        assert "completed" in proc.stdout
