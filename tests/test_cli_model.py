"""The command line: start-up stays light, ``model info`` reports the model."""

from __future__ import annotations

import json
import subprocess
import sys

from typer.testing import CliRunner

from balancectl.cli import app


def test_help_does_not_import_heavy_modules():
    """`balancectl --help` imports neither pybullet, pinocchio nor matplotlib (fast start-up)."""
    code = (
        "import sys\n"
        "from balancectl.cli import app\n"
        "from typer.testing import CliRunner\n"
        "r = CliRunner().invoke(app, ['--help'])\n"
        "assert r.exit_code == 0, r.output\n"
        "heavy = [m for m in ('pybullet', 'pinocchio', 'matplotlib') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_model_info_reports_joints_mass_and_agreement():
    """`balancectl model info --json` lists the 23 joints, 33.06 kg and agreement figures."""
    r = CliRunner().invoke(app, ["model", "info", "icub", "--states", "2", "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert len(data["joints"]) == 23 and data["joints"][0] == "torso_pitch"
    assert abs(data["mass"] - 33.0617) < 1e-3
    assert data["agreement"]["pybullet"]["joint_mass_matrix_rel_error_max"] < 1e-6
    assert set(data["feet"]) == {"left", "right"}


def test_model_info_unknown_robot_lists_the_valid_ones():
    """An unknown robot name exits 2 and names the available robots."""
    r = CliRunner().invoke(app, ["model", "info", "nao"])
    assert r.exit_code == 2
    assert "unknown robot 'nao'" in r.output and "icub" in r.output
