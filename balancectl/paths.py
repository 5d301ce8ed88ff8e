"""Where balancectl finds its robot descriptions and scenarios.

One source of truth, two places it is read from:

* a source checkout (the Makefile installs it in editable mode): ``models/`` and ``scenarios/``
  beside the package; runs go to the checkout's ``results/`` when started inside the checkout,
  and to ``./results`` of the working folder when started anywhere else (never silently into a
  checkout the user is not in);
* an installed wheel: setup.py's ``build_py`` copies those two folders into the package, as
  ``balancectl/models`` and ``balancectl/scenarios`` (they exist nowhere else), and runs go to
  ``./results`` of the working folder (site-packages is no place for them).

``BALANCECTL_MODELS`` overrides the models folder, ``BALANCECTL_RESULTS`` the default results
folder (the tests point it into their ``tmp_path``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent


def installed() -> bool:
    """True when running from a built wheel (the data folders were copied into the package)."""
    return (PACKAGE_DIR / "models").is_dir()


def _data_dir(name: str) -> Path:
    return PACKAGE_DIR / name if installed() else REPO_ROOT / name


def models_dir() -> Path:
    """The folder of ``<robot>.yaml`` files."""
    env = os.environ.get("BALANCECTL_MODELS")
    return Path(env) if env else _data_dir("models")


def scenarios_dir() -> Path:
    """The folder of the shipped scenarios."""
    return _data_dir("scenarios")


def results_dir() -> Path:
    """Where runs go by default: ``BALANCECTL_RESULTS`` where set; else ``results/`` of the
    checkout for a command started inside the checkout; else ``./results`` of the working folder
    (an installed wheel, or a checkout's balancectl run from another folder)."""
    env = os.environ.get("BALANCECTL_RESULTS")
    if env:
        return Path(env)
    cwd = Path.cwd().resolve()
    if not installed() and cwd.is_relative_to(REPO_ROOT):
        return REPO_ROOT / "results"
    return cwd / "results"


# A scenario's ``name:`` becomes a folder below the results folder (results/<name>/...): one
# path component, never ``.``/``..``, ``/`` or absolute (README, "Faults").
NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")
MAX_NAME_CHARS = 128


def is_plain_name(name: str) -> bool:
    """Letters, digits, ``-``, ``_`` and ``.``, no ``..``, at most MAX_NAME_CHARS: a folder name
    that stays inside the folder it is joined to."""
    return bool(NAME_PATTERN.fullmatch(name)) and ".." not in name and len(name) <= MAX_NAME_CHARS


def available_robots() -> list[str]:
    """Robot names: the stems of the YAML files in ``models_dir()``, and the robots of the
    installed plug-ins (``balancectl.robots`` entry points, balancectl/plugins.py)."""
    return sorted({*_builtin_robots(), *plugin_robots()})


def robot_file(robot: str) -> Path | None:
    """The YAML of robot ``robot``: ``models_dir()/<robot>.yaml``, else a plug-in's; None when
    there is none (:func:`robot_unavailable` says why a plug-in's is not there)."""
    own = models_dir() / f"{robot}.yaml"
    if own.is_file():
        return own
    return plugin_robots().get(robot)


def robot_unavailable(robot: str) -> str:
    """Why a plug-in robot ``robot`` could not be loaded ("" when no plug-in names it)."""
    from balancectl import plugins

    return plugins.unavailable(plugins.ROBOTS_GROUP, robot) or ""


def _builtin_robots() -> set[str]:
    return {p.stem for p in models_dir().glob("*.yaml")}


def plugin_robots() -> dict[str, Path]:
    """Robot name -> YAML of the installed plug-ins' robots (not the built-ins' names)."""
    from balancectl import plugins

    return plugins.robot_paths(_builtin_robots())


def shipped_scenarios() -> dict[str, Path]:
    """The shipped scenarios by name (their path below ``scenarios_dir()`` without ``.yaml``:
    ``stand``, ``sweeps/sweep_push``), sorted."""
    root = scenarios_dir()
    return {
        p.relative_to(root).with_suffix("").as_posix(): p
        for p in sorted(root.rglob("*.yaml"))
        if p.is_file()
    }
