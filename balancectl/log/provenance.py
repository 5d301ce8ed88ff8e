"""What a reviewer needs to reconstruct a run, beyond the scenario: the code, the packages, the host.

Collected by ``LogWriter`` when a log is created and written to the root attributes and the
``/provenance`` group (``schema.PROVENANCE_*``):

* **code**: ``git_commit`` (already a root attribute), ``git_dirty`` (tracked files differ from
  ``HEAD`` or untracked files exist), ``git_diff_sha256`` = sha256 of ``git diff --binary HEAD``
  (so ``git diff --binary HEAD | sha256sum`` in the checkout gives the same hex digest), the diff
  itself (``git apply`` on a checkout of ``git_commit`` restores the tracked files) and the names of
  untracked files. Only when balancectl runs from a git checkout; an installed package has none.
* **packages**: every installed distribution as ``name==version``, the list
  ``pip list --format=freeze`` prints, read with ``importlib.metadata`` (no pip subprocess per run).
* **host**: host name, CPU model, core count, platform, the Python executable and ``sys.argv``.
* **overrides**: the ``--set KEY=VALUE`` texts as given, apart from the resolved scenario.
* **what the run depends on** (``/provenance`` attributes, the run cache's key,
  :mod:`balancectl.experiments.cache`): ``code_sha256``, the digest of the content of every file
  of the balancectl package (Python and C sources, stubs, the built extensions, data; not
  ``__pycache__``) and of the robot models folder (:func:`code_files`), so that a change to
  README, docs/ or tests/ leaves it as it is and any change to the code or the models does not;
  ``python_version``; ``code_environment``, the ``BALANCECTL_*`` environment variables that can
  change a run (:data:`ENVIRONMENT_IGNORED` lists those that only say where files go or act
  through the resolved scenario).

Nothing here raises: a missing git, a read-only checkout or an odd /proc gives empty values.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import platform
import re
import socket
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from balancectl.log import schema
from balancectl.paths import PACKAGE_DIR, REPO_ROOT, models_dir

GIT_TIMEOUT = 10.0  # [s]


@dataclass(frozen=True)
class GitState:
    """The working tree of a git checkout against its ``HEAD``."""

    dirty: bool
    diff: bytes  # ``git diff --binary HEAD``
    untracked: tuple[str, ...]

    @property
    def diff_sha256(self) -> str:
        return hashlib.sha256(self.diff).hexdigest()


@dataclass(frozen=True)
class Provenance:
    """Everything of the module docstring, ready for the writer."""

    overrides: tuple[str, ...]
    pip_freeze: tuple[str, ...]
    hostname: str
    cpu: str
    host_attrs: dict[str, str | int] = field(default_factory=dict)
    git: GitState | None = None

    def root_attrs(self) -> dict[str, str | bool]:
        out: dict[str, str | bool] = {
            schema.ATTR_HOSTNAME: self.hostname,
            schema.ATTR_CPU: self.cpu,
        }
        if self.git is not None:
            out[schema.ATTR_GIT_DIRTY] = self.git.dirty
            out[schema.ATTR_GIT_DIFF_SHA256] = self.git.diff_sha256
        return out


def collect(overrides: Sequence[str] = (), root: Path = REPO_ROOT) -> Provenance:
    """The provenance of a run started now, with the ``--set`` ``overrides`` it was given."""
    git = git_state(root) if (root / ".git").exists() else None
    host_attrs: dict[str, str | int] = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count() or 0,
        "python_executable": sys.executable,
        "argv": json.dumps(sys.argv),
    }
    if git is not None:
        host_attrs["git_diff_bytes"] = len(git.diff)
    host_attrs.update(dependencies())
    return Provenance(
        overrides=tuple(str(o) for o in overrides),
        pip_freeze=installed_distributions(),
        hostname=socket.gethostname(),
        cpu=cpu_model(),
        host_attrs=host_attrs,
        git=git,
    )


def git_state(root: Path) -> GitState | None:
    """Dirty flag, diff against ``HEAD`` and untracked files of the checkout at ``root``, or None
    if git fails there (no git, no commit yet)."""
    diff = _git(root, "diff", "--binary", "--no-color", "--no-ext-diff", "HEAD")
    untracked = _git(root, "ls-files", "--others", "--exclude-standard", "-z")
    if diff is None or untracked is None:
        return None
    names = tuple(sorted(n for n in untracked.decode("utf-8", "replace").split("\0") if n))
    return GitState(dirty=bool(diff) or bool(names), diff=diff, untracked=names)


def _git(root: Path, *args: str) -> bytes | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "-c", "core.quotepath=off", *args],
            capture_output=True,
            timeout=GIT_TIMEOUT,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


@functools.lru_cache(maxsize=1)
def installed_distributions() -> tuple[str, ...]:
    """``name==version`` of every distribution on ``sys.path`` (first one wins, as for imports),
    sorted case-insensitively: the lines of ``pip list --format=freeze``."""
    seen: dict[str, str] = {}
    for dist in importlib.metadata.distributions():
        name = dist.metadata["Name"] if dist.metadata else None
        if not name:
            continue
        seen.setdefault(re.sub(r"[-_.]+", "-", name).lower(), f"{name}=={dist.version}")
    return tuple(sorted(seen.values(), key=str.lower))


@functools.lru_cache(maxsize=1)
def cpu_model() -> str:
    """The CPU model name (Linux: /proc/cpuinfo), else ``platform.processor()``, else ''."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("model name", "Processor", "cpu model") and value.strip():
            return value.strip()
    return platform.processor() or platform.machine()


# BALANCECTL_* variables that cannot change a run: where its files go (results, the prepared-URDF
# cache), and the demo's, which act through the scenarios they set (the resolved scenario is in
# the key). Every other BALANCECTL_* variable is part of what a run depends on.
ENVIRONMENT_IGNORED = ("BALANCECTL_RESULTS", "BALANCECTL_CACHE")
ENVIRONMENT_IGNORED_PREFIXES = ("BALANCECTL_DEMO_",)
SKIPPED_DIRS = ("__pycache__",)
SKIPPED_SUFFIXES = (".pyc", ".pyo")


def plugin_code() -> list[tuple[str, Path]]:
    """(name, folder or file) of every installed plug-in's code: the top-level package (or module)
    of each ``balancectl.*`` entry point's value, located without importing it. A plug-in whose
    package cannot be found is skipped (it cannot run either)."""
    import importlib.util

    from balancectl import plugins

    roots: dict[str, Path] = {}
    for group in plugins.GROUPS:
        for found in plugins.entry_points(group):
            top = found.entry_point.value.split(":")[0].split(".")[0].strip()
            try:
                spec = importlib.util.find_spec(top)
            except (ImportError, ValueError):
                continue
            if spec is None or spec.origin is None and not spec.submodule_search_locations:
                continue
            locations = list(spec.submodule_search_locations or [])
            root = Path(locations[0]) if locations else Path(str(spec.origin))
            roots[f"plugin/{found.origin.distribution}/{top}"] = root
    return sorted(roots.items())


def code_files(
    package: Path = PACKAGE_DIR, models: Path | None = None, plugins: bool = True
) -> list[tuple[str, Path]]:
    """(name, file) of everything a run's code is: every file under ``package`` (sources, C
    sources and headers, stubs, built extensions, data) but byte-code caches, every file under
    ``models`` (default :func:`balancectl.paths.models_dir`), and every file of each installed
    plug-in's package (:func:`plugin_code`: a plug-in controller edited in place, an editable
    install, is new code though its version is not), sorted by name."""
    models = models_dir() if models is None else models
    roots = [("balancectl", package), ("models", models)]
    if plugins:
        roots += plugin_code()
    found: dict[str, Path] = {}
    for prefix, root in roots:
        if root.is_file():
            found[prefix] = root
            continue
        if not root.is_dir():
            continue
        for path in root.rglob("*"):
            rel = path.relative_to(root)
            if (
                path.is_file()
                and not any(part in SKIPPED_DIRS for part in rel.parts)
                and path.suffix not in SKIPPED_SUFFIXES
            ):
                found[f"{prefix}/{rel.as_posix()}"] = path
    return sorted(found.items())


def code_digest(
    package: Path = PACKAGE_DIR, models: Path | None = None, plugins: bool = True
) -> str:
    """sha256 over the names and contents of :func:`code_files` (hex)."""
    h = hashlib.sha256()
    for name, path in code_files(package, models, plugins):
        h.update(name.encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def code_environment(environ: dict[str, str] | None = None) -> str:
    """The ``BALANCECTL_*`` variables a run depends on, as canonical JSON (module docstring)."""
    env = os.environ if environ is None else environ
    kept = {
        k: v
        for k, v in env.items()
        if k.startswith("BALANCECTL_")
        and k not in ENVIRONMENT_IGNORED
        and not k.startswith(ENVIRONMENT_IGNORED_PREFIXES)
    }
    return json.dumps(kept, sort_keys=True)


@functools.lru_cache(maxsize=1)
def dependencies() -> dict[str, str]:
    """What a run depends on beyond its scenario and the installed packages (module docstring),
    computed once per process: code_sha256, python_version, code_environment."""
    try:
        digest = code_digest()
    except OSError:  # a file that cannot be read: no digest, so no log of this code is reused
        digest = ""
    return {
        "code_sha256": digest,
        "python_version": platform.python_version(),
        "code_environment": code_environment(),
    }
