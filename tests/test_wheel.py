"""A built wheel works on its own (issue 16, item 4): the robot YAMLs and the paper scenarios are
package data, found from any folder.

The wheel is built from a copy of the sources in tmp_path (a build writes build/ and *.egg-info
next to the sources: never into the repository), without build isolation (offline), and installed
with --no-deps into a fresh venv that sees this venv's site-packages through a .pth file (the
dependencies are not reinstalled). The installed balancectl must be the wheel's, not this
checkout's editable one: the test checks where it was imported from.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from balancectl.paths import REPO_ROOT, shipped_scenarios

SOURCES = (
    "balancectl",
    "models",
    "scenarios",
    "pyproject.toml",
    "setup.py",
    "MANIFEST.in",
    "README.md",
)


def _run(args: list[str | Path], cwd: Path, env: dict[str, str]) -> str:
    done = subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, f"{args}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path, dict[str, str]]:
    """(the fresh venv's bin folder, a folder far from any checkout, the environment)."""
    if not (REPO_ROOT / "pyproject.toml").exists():
        pytest.skip("balancectl is not run from a source checkout: no sources to build")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.so", "*.egg-info", "build")
    for name in SOURCES:
        path = REPO_ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "BALANCECTL_MODELS")}
    env["BALANCECTL_CACHE"] = str(tmp / "cache")  # the prepared URDFs: under tmp_path too
    env["PIP_NO_INDEX"] = "1"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    _run(
        [*pip, "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", tmp / "dist", src],
        src,
        env,
    )
    (wheel,) = (tmp / "dist").glob("balancectl-*.whl")

    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], tmp, env)
    bin_dir = venv / "bin"
    new_site = Path(
        _run(
            [bin_dir / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            tmp,
            env,
        ).strip()
    )
    # This venv's packages (pinocchio, pybullet, ...) after the new venv's own; addsitedir so that
    # their .pth files run (cmeel's puts pinocchio on sys.path).
    ours = sysconfig.get_paths()["purelib"]
    (new_site / "zz_balancectl_test_deps.pth").write_text(
        f"import site; site.addsitedir({ours!r})\n"
    )
    _run([*pip, "--python", bin_dir / "python", "install", "-q", "--no-deps", wheel], tmp, env)
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return bin_dir, elsewhere, env


def test_the_wheel_is_imported_not_the_checkout(installed):
    """The venv imports the wheel's balancectl, which holds the models and scenarios it uses."""
    bin_dir, elsewhere, env = installed
    out = _run(
        [
            bin_dir / "python",
            "-c",
            "import balancectl.paths as p; print(p.PACKAGE_DIR); print(p.installed());"
            "print(p.models_dir()); print(p.scenarios_dir())",
        ],
        elsewhere,
        env,
    ).split()
    package, installed_flag, models, scenarios = (Path(out[0]), out[1], Path(out[2]), Path(out[3]))
    assert bin_dir.parent in package.parents
    assert installed_flag == "True"
    assert models == package / "models" and scenarios == package / "scenarios"
    assert sorted(p.name for p in models.glob("*.yaml")) == sorted(
        p.name for p in (REPO_ROOT / "models").glob("*.yaml")
    )


def test_model_info_icub_from_another_folder(installed):
    """The failure of issue 16: 'unknown robot icub. Available robot names: []'."""
    bin_dir, elsewhere, env = installed
    out = _run([bin_dir / "balancectl", "model", "info", "icub", "--states", "1"], elsewhere, env)
    assert "robot icub" in out
    assert "total mass 33.0617 kg" in out


def test_scenarios_list_and_copy_from_another_folder(installed):
    """Every shipped scenario is listed; a copied one (with the file it extends) validates."""
    bin_dir, elsewhere, env = installed
    out = _run([bin_dir / "balancectl", "scenarios", "list"], elsewhere, env)
    listed = [line.split()[0] for line in out.splitlines()[1:]]
    assert listed == list(shipped_scenarios())
    assert "talos_nava_two_feet" in listed
    written = _run(
        [bin_dir / "balancectl", "scenarios", "copy", "push_forward", "mine"], elsewhere, env
    ).split()
    assert sorted(Path(w).name for w in written) == ["push_forward.yaml", "stand.yaml"]
    out = _run([bin_dir / "balancectl", "validate", "mine/push_forward.yaml"], elsewhere, env)
    assert "1 file(s) valid" in out
