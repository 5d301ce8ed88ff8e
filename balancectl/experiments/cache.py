"""The run cache: a planned run whose log, already at its path, was made by the same run is not run
again (``compare --reuse``, ``make demo``, ``scorecard``; and the points of ``sweep`` and
``max-push``, :func:`balancectl.experiments.points.log_is_complete`: one reuse rule for all).

    from balancectl.experiments.cache import planned_key, reusable
    key = planned_key(loaded)              # the resolved scenario and the code running now
    key = resolved_key(resolved_yaml)      # the same, from the resolved scenario's text
    hit = reusable(log_path, key)          # Reuse(ok, why): ok -> the log stands for the run

A run is the same run when its **key** is the same: the resolved scenario (every default and
override filled in, the plant engine ``plant.engine`` among them, compared as data, not as text),
the content of what the run's code is (``code_sha256``: every file of the balancectl package --
Python and C sources, stubs, the built extensions, data -- and the robot models folder;
:func:`balancectl.log.provenance.code_files`), the Python version, the ``BALANCECTL_*``
environment variables that can change a run, and the version of every installed distribution
(``pip freeze``: Pinocchio, the plant engines, the robot models, numpy, ...). Not the git commit:
a commit or an edit that changes only README, docs/ or tests/ keeps every run; one that changes
a file of the package or of models/ (or a rebuilt extension) re-runs them all. The planned key is
computed from the scenario and the code running now; the log's key from what the log itself
records (``/scenario/resolved_yaml``, the ``/provenance`` attributes and ``pip_freeze``), never
from its file name.

A log is reused only when it opens as a valid log (:class:`balancectl.log.reader.RunLog` reads
and checks every dataset: a damaged one is refused, a crash log is repaired and then reads
``interrupted``), its status is one of :data:`REUSABLE_STATUSES` (the run ended by itself: not
``interrupted`` or ``error``), its ``/metrics`` are there, and its key equals the planned one. A
log without a code digest (from before it was recorded) or a code digest that could not be
computed is never reused.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from balancectl.errors import BalancectlError
from balancectl.log import schema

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
    code_sha256: str | None  # provenance.code_digest(): the package's and models' files
    python_version: str | None
    environment: str | None  # provenance.code_environment(): the BALANCECTL_* variables
    versions: tuple[str, ...]  # every installed distribution, name==version (pip freeze)

    @property
    def digest(self) -> str:
        """sha256 of the whole key (hex)."""
        text = json.dumps(
            [self.scenario, self.code_sha256, self.python_version, self.environment, self.versions]
        )
        return hashlib.sha256(text.encode()).hexdigest()

    def differences(self, other: RunKey) -> list[str]:
        """The parts of the key that differ from ``other``'s, by name."""
        names = ("scenario", "code_sha256", "python_version", "environment", "versions")
        out = [n for n in names if getattr(self, n) != getattr(other, n)]
        if "scenario" in out:
            a, b = json.loads(self.scenario), json.loads(other.scenario)
            keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            out[out.index("scenario")] = "scenario (" + ", ".join(keys) + ")"
        if "versions" in out:
            changed = sorted(set(self.versions) ^ set(other.versions))
            names_changed = sorted({line.partition("==")[0] for line in changed})
            out[out.index("versions")] = "versions (" + ", ".join(names_changed) + ")"
        return out


@dataclass(frozen=True)
class Reuse:
    """Whether a log stands for a planned run, and why (or why not)."""

    ok: bool
    why: str
    status: str | None = None  # the log's status, when it opened


# LibYAML's parser where PyYAML has it (the same safe constructors and resolvers, ~10x faster:
# a warm demo reads 2 x 98 resolved scenarios); both sides of a key are read by the same one.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def canonical_scenario(resolved_yaml: str) -> str:
    """The resolved scenario as canonical JSON (sorted keys): the same data, the same text."""
    data = yaml.load(resolved_yaml, Loader=_SAFE_LOADER)  # noqa: S506 (a safe loader)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


@functools.lru_cache(maxsize=1)
def current_code() -> tuple[str, str, str, tuple[str, ...]]:
    """(code sha256, Python version, environment, installed distributions) of the code running
    now, as the log writer records them (the same functions); computed once per process."""
    from balancectl.log.provenance import dependencies, installed_distributions

    deps = dependencies()
    return (
        deps["code_sha256"],
        deps["python_version"],
        deps["code_environment"],
        tuple(installed_distributions()),
    )


def planned_key(loaded: Any) -> RunKey:
    """The key of a run of ``loaded`` (a :class:`balancectl.scenario.LoadedScenario`) by the code
    running now."""
    return resolved_key(loaded.resolved_yaml())


def resolved_key(resolved_yaml: str) -> RunKey:
    """The key of a run of the resolved scenario ``resolved_yaml``
    (``LoadedScenario.resolved_yaml()``) by the code running now."""
    code, python, environment, versions = current_code()
    return RunKey(canonical_scenario(resolved_yaml), code, python, environment, versions)


def logged_key(log: Any) -> RunKey:
    """The key of the run a :class:`balancectl.log.reader.RunLog` records."""
    prov = log.provenance

    def text(name: str) -> str | None:
        value = prov.get(name)
        return None if value is None else str(value)

    return RunKey(
        canonical_scenario(log.resolved_yaml),
        text("code_sha256"),
        text("python_version"),
        text("code_environment"),
        tuple(prov.get("pip_freeze", ())),
    )


# Verdicts already reached in this process: (path, key digest) -> (the log's file identity,
# Reuse), kept by the reader's rule for a file unchanged since it was judged
# (:func:`balancectl.log.reader.settled`). The demo checks a log when it plans its runs and again
# when a section reads them.
_SEEN: dict[tuple[str, str], tuple[tuple[int, ...], Reuse]] = {}


def reusable(log_path: str | os.PathLike[str], key: RunKey) -> Reuse:
    """Whether the log at ``log_path`` stands for the run of ``key`` (module docstring)."""
    import time

    from balancectl.log.reader import RunLog, file_identity, settled

    path = Path(log_path)
    if not key.code_sha256:
        return Reuse(False, "no code digest: this code cannot be told apart from another")
    started = time.time_ns()
    try:
        identity = file_identity(path)
    except OSError:
        return Reuse(False, "no log")
    seen = (str(path.resolve()), key.digest)
    kept = _SEEN.get(seen)
    if kept is not None and kept[0] == identity:
        return kept[1]
    try:
        with RunLog(path) as log:
            verdict = _judge(log, key)
    except BalancectlError as exc:  # damaged, not a log, unreadable
        verdict = Reuse(False, f"unreadable: {exc}")
    except OSError as exc:
        verdict = Reuse(False, f"unreadable: {exc}")
    try:
        identity = file_identity(path)  # opening a crash log repairs it (a new file)
    except OSError:
        return verdict
    if settled(identity, started):
        _SEEN[seen] = (identity, verdict)
    return verdict


def _judge(log: Any, key: RunKey) -> Reuse:
    status = log.status
    if status not in REUSABLE_STATUSES:
        return Reuse(False, f"status {status}", status)
    if log.repair_error is not None:
        return Reuse(False, f"a crash log that could not be repaired ({log.repair_error})", status)
    if not log.metrics:
        return Reuse(False, "no /metrics", status)
    logged = logged_key(log)
    if not logged.code_sha256:
        return Reuse(False, "the log records no code digest", status)
    differ = logged.differences(key)
    if differ:
        return Reuse(False, "a different run: " + ", ".join(differ) + " differ", status)
    return Reuse(True, f"same run, status {status}", status)
