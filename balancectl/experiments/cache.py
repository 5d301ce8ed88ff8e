"""The run cache: a planned run whose log, already at its path, was made by the same run is not run
again (``compare --reuse``, ``make demo``).

    from balancectl.experiments.cache import planned_key, reusable
    key = planned_key(loaded)              # the resolved scenario and the code running now
    hit = reusable(log_path, key)          # Reuse(ok, why): ok -> the log stands for the run

A run is the same run when its **key** is the same: the resolved scenario (every default and
override filled in, the plant engine ``plant.engine`` among them, compared as data, not as text),
the code (``git_commit``, the sha256 of ``git diff --binary HEAD`` and the untracked file names,
as :mod:`balancectl.log.provenance` records them) and the installed versions of
:data:`CODE_PACKAGES` (Pinocchio, the plant engines, the robot models, balancectl). The planned
key is computed from the scenario and this checkout; the log's key from what the log itself
records (``/scenario/resolved_yaml``, the root attributes, ``/provenance/pip_freeze``), never from
its file name.

A log is reused only when it opens as a valid log (:class:`balancectl.log.reader.RunLog` reads
and checks every dataset: a damaged one is refused, a crash log is repaired and then reads
``interrupted``), its status is one of :data:`REUSABLE_STATUSES` (the run ended by itself: not
``interrupted`` or ``error``), its ``/metrics`` are there, and its key equals the planned one. A
checkout without a git commit (an installed package) cannot tell its code apart, so nothing is
reused there. Untracked files count by name only (their content is not in the key).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from balancectl.errors import BalancectlError
from balancectl.log import schema

# The distributions whose version is part of a run's key (normalised names, as in pip).
CODE_PACKAGES = ("balancectl", "pin", "pybullet", "mujoco", "icub-models", "example-robot-data")
# The statuses of a run that ended by itself; any other (interrupted, error) is run again.
REUSABLE_STATUSES = (
    schema.RunStatus.COMPLETED.value,
    schema.RunStatus.FELL.value,
    schema.RunStatus.DIVERGED.value,
)


@dataclass(frozen=True)
class RunKey:
    """What makes two runs the same run (module docstring)."""

    scenario: str  # the resolved scenario as canonical JSON
    git_commit: str | None
    git_diff_sha256: str | None
    git_untracked: tuple[str, ...]
    versions: tuple[tuple[str, str | None], ...]  # (package, version or None) of CODE_PACKAGES

    @property
    def digest(self) -> str:
        """sha256 of the whole key (hex)."""
        text = json.dumps(
            [
                self.scenario,
                self.git_commit,
                self.git_diff_sha256,
                self.git_untracked,
                self.versions,
            ]
        )
        return hashlib.sha256(text.encode()).hexdigest()

    def differences(self, other: RunKey) -> list[str]:
        """The parts of the key that differ from ``other``'s, by name."""
        names = ("scenario", "git_commit", "git_diff_sha256", "git_untracked", "versions")
        out = [n for n in names if getattr(self, n) != getattr(other, n)]
        if "scenario" in out:
            a, b = json.loads(self.scenario), json.loads(other.scenario)
            keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            out[out.index("scenario")] = "scenario (" + ", ".join(keys) + ")"
        return out


@dataclass(frozen=True)
class Reuse:
    """Whether a log stands for a planned run, and why (or why not)."""

    ok: bool
    why: str
    status: str | None = None  # the log's status, when it opened


def canonical_scenario(resolved_yaml: str) -> str:
    """The resolved scenario as canonical JSON (sorted keys): the same data, the same text."""
    return json.dumps(yaml.safe_load(resolved_yaml), sort_keys=True, separators=(",", ":"))


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _versions(freeze: list[str] | tuple[str, ...]) -> tuple[tuple[str, str | None], ...]:
    found: dict[str, str] = {}
    for line in freeze:
        name, sep, version = line.partition("==")
        if sep:
            found.setdefault(_norm(name), version.strip())
    return tuple((p, found.get(p)) for p in CODE_PACKAGES)


@functools.lru_cache(maxsize=1)
def current_code() -> tuple[str | None, str | None, tuple[str, ...], tuple]:
    """(git commit, diff sha256, untracked names, versions) of the code running now, as the log
    writer records them (the same functions); computed once per process."""
    from balancectl.log.provenance import git_state, installed_distributions
    from balancectl.log.writer import git_commit
    from balancectl.paths import REPO_ROOT

    commit = git_commit()
    git = git_state(REPO_ROOT) if commit is not None else None
    diff = git.diff_sha256 if git is not None else None
    untracked = git.untracked if git is not None else ()
    return commit, diff, tuple(untracked), _versions(installed_distributions())


def planned_key(loaded: Any) -> RunKey:
    """The key of a run of ``loaded`` (a :class:`balancectl.scenario.LoadedScenario`) by this
    checkout's code."""
    commit, diff, untracked, versions = current_code()
    return RunKey(canonical_scenario(loaded.resolved_yaml()), commit, diff, untracked, versions)


def logged_key(log: Any) -> RunKey:
    """The key of the run a :class:`balancectl.log.reader.RunLog` records."""
    prov = log.provenance
    attrs = log.attrs
    commit = attrs.get(schema.ATTR_GIT_COMMIT)
    diff = prov.get(schema.ATTR_GIT_DIFF_SHA256)
    return RunKey(
        canonical_scenario(log.resolved_yaml),
        str(commit) if commit is not None else None,
        str(diff) if diff is not None else None,
        tuple(sorted(prov.get("git_untracked", ()))),
        _versions(prov.get("pip_freeze", ())),
    )


# Verdicts already reached in this process: (path, inode, mtime_ns, size, key digest) -> Reuse.
# The demo checks a log when it plans its runs and again when a section reads them.
_SEEN: dict[tuple, Reuse] = {}


def reusable(log_path: str | os.PathLike[str], key: RunKey) -> Reuse:
    """Whether the log at ``log_path`` stands for the run of ``key`` (module docstring)."""
    from balancectl.log.reader import RunLog

    path = Path(log_path)
    if key.git_commit is None:
        return Reuse(False, "no git commit: this code cannot be told apart from another")
    try:
        st = path.stat()
    except OSError:
        return Reuse(False, "no log")
    seen = (str(path.resolve()), st.st_ino, st.st_mtime_ns, st.st_size, key.digest)
    if seen in _SEEN:
        return _SEEN[seen]
    try:
        with RunLog(path) as log:
            verdict = _judge(log, key)
    except BalancectlError as exc:  # damaged, not a log, unreadable
        verdict = Reuse(False, f"unreadable: {exc}")
    except OSError as exc:
        verdict = Reuse(False, f"unreadable: {exc}")
    try:
        st = path.stat()  # opening a crash log repairs it (a new file): key the verdict on that
    except OSError:
        return verdict
    _SEEN[(seen[0], st.st_ino, st.st_mtime_ns, st.st_size, key.digest)] = verdict
    return verdict


def _judge(log: Any, key: RunKey) -> Reuse:
    status = log.status
    if status not in REUSABLE_STATUSES:
        return Reuse(False, f"status {status}", status)
    if log.repair_error is not None:
        return Reuse(False, f"a crash log that could not be repaired ({log.repair_error})", status)
    if not log.metrics:
        return Reuse(False, "no /metrics", status)
    differ = logged_key(log).differences(key)
    if differ:
        return Reuse(False, "a different run: " + ", ".join(differ) + " differ", status)
    return Reuse(True, f"same run, status {status}", status)
