"""Plug-ins: controllers, robots and plant engines registered by other installed distributions
through entry points (docs/plugins.md is the reference). Three groups:

* ``balancectl.controllers``: ``<type> = "pkg.module:OBJ"``, OBJ a
  :class:`balancectl.controllers.ControllerType` whose settings model has ``type:
  Literal["<type>"]``; loaded when the controllers registry is imported (the scenario schema's
  union needs the settings models), the controller's own module only when one is built;
* ``balancectl.robots``: ``<robot> = "pkg.module:OBJ"``, OBJ the path of a robot YAML (a ``str``
  or ``Path``, or a callable without arguments returning one), like ``models/icub.yaml``; loaded
  when a robot name is first looked up (:func:`robot_paths`);
* ``balancectl.engines``: ``<engine> = "pkg.module:Class"``, a
  :class:`balancectl.sim.plant.Plant` subclass with ``engine = "<engine>"``; the value is the
  registry's target string (balancectl/sim/engines.py), imported only when a plant is built, as
  the built-in engines are.

The installed distributions are scanned once per process, for the three groups at once
(:func:`entry_points`); only distributions whose ``entry_points.txt`` names a ``balancectl.``
group are parsed. A plug-in that cannot be used (import error, wrong object, name mismatch, a
built-in's name) never stops a command: :func:`warn` prints one line on stderr naming the entry
point, its distribution and the error, and :func:`unavailable` then tells whoever asks for that
name why it is not there. Built-ins win over a plug-in of the same name; of two plug-ins of one
name, the first distribution on ``sys.path`` wins.
"""

from __future__ import annotations

import sys
from collections.abc import Container
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported when a plug-in is found (pydantic may have imported it already)
    from importlib import metadata

CONTROLLERS_GROUP = "balancectl.controllers"
ROBOTS_GROUP = "balancectl.robots"
ENGINES_GROUP = "balancectl.engines"
GROUPS = (CONTROLLERS_GROUP, ROBOTS_GROUP, ENGINES_GROUP)
_KIND = {CONTROLLERS_GROUP: "controller type", ROBOTS_GROUP: "robot", ENGINES_GROUP: "engine"}


@dataclass(frozen=True)
class Origin:
    """Where a registered name comes from: the distribution and its entry point."""

    distribution: str
    version: str
    group: str
    name: str
    value: str  # "pkg.module:OBJ"

    def describe(self) -> str:
        """``entry point balancectl.robots 'r = pkg.m:R' of distribution pkg 1.0``."""
        return (
            f"entry point {self.group} '{self.name} = {self.value}' of distribution "
            f"{self.distribution} {self.version}"
        )


@dataclass(frozen=True)
class Found:
    """One entry point of a ``balancectl.*`` group, with its distribution."""

    entry_point: metadata.EntryPoint
    origin: Origin


# (group, name) -> origin of each name a plug-in registered, and why each refused one is not.
ORIGINS: dict[tuple[str, str], Origin] = {}
UNAVAILABLE: dict[tuple[str, str], str] = {}

_SCANNED: dict[str, list[Found]] | None = None
_WARNED: set[str] = set()


def entry_points(group: str) -> list[Found]:
    """The entry points of ``group`` in every installed distribution (scanned once per process
    for the three groups; a distribution found twice on ``sys.path`` counts once, the first)."""
    global _SCANNED
    if _SCANNED is None:
        _SCANNED = {g: [] for g in GROUPS}
        for dist in _distributions_with_plugins():
            name = dist.metadata["Name"] or "?"
            for ep in dist.entry_points:
                if ep.group in _SCANNED:
                    origin = Origin(name, dist.version, ep.group, ep.name, ep.value)
                    _SCANNED[ep.group].append(Found(ep, origin))
    return list(_SCANNED[group])


def _distributions_with_plugins() -> list[metadata.Distribution]:
    """The installed distributions whose ``entry_points.txt`` names a ``balancectl.`` group, in
    ``sys.path`` order, the first of each name.

    importlib.metadata's own ``entry_points()`` (or ``distributions()``) builds a path object per
    distribution and parses every file; here the folders of ``sys.path`` are listed with
    ``os.scandir`` and each ``*.dist-info``/``*.egg-info`` folder's ``entry_points.txt`` is read
    as bytes and searched, and only those that match become Distribution objects (~150
    distributions: a few ms instead of ~10; ``make bench``, ``plugin_scan_ms``). A distribution
    importlib.metadata finds some other way (in a zip file, by a custom finder) is found by its
    own scan, which runs when this one finds nothing on a path entry that is not a folder."""
    import os

    def distribution(path: Path) -> metadata.Distribution:
        from importlib import metadata

        return metadata.PathDistribution(path)

    seen: set[str] = set()
    found: list[metadata.Distribution] = []
    others = False
    for entry in sys.path:
        folder = entry or "."
        try:
            listing = os.scandir(folder)
        except OSError:  # missing, or a zip file: importlib.metadata's own scan below
            others = others or os.path.isfile(folder)
            continue
        with listing:
            infos = sorted(e.name for e in listing if e.name.endswith((".dist-info", ".egg-info")))
        for info in infos:
            key = _normalized(info.rpartition(".")[0].partition("-")[0])
            if key in seen:
                continue
            seen.add(key)
            try:
                with open(os.path.join(folder, info, "entry_points.txt"), "rb") as f:
                    text = f.read()
            except OSError:
                continue
            if b"[balancectl." in text:
                found.append(distribution(Path(folder, info)))
    if others:
        from importlib import metadata

        for dist in metadata.distributions():
            key = _normalized(dist.metadata["Name"])
            if key not in seen:
                seen.add(key)
                if "[balancectl." in (dist.read_text("entry_points.txt") or ""):
                    found.append(dist)
    return found


def _normalized(name: str | None) -> str:
    return (name or "?").lower().replace("-", "_").replace(".", "_")


def rescan() -> None:
    """Forget the scan (tests that install a plug-in while running)."""
    global _SCANNED
    _SCANNED = None


def warn(origin: Origin, error: str) -> None:
    """One line on stderr, once per process: ``origin`` is not used, and why. Not repeated by
    the spawned worker processes of a run (their parent has said it)."""
    line = f"{_KIND[origin.group]} {origin.name!r} of {origin.describe()}: {error}"
    if line in _WARNED:
        return
    _WARNED.add(line)
    mp = sys.modules.get("multiprocessing")
    if mp is not None and mp.parent_process() is not None:
        return
    print(f"balancectl: warning: plug-in not loaded: {line}", file=sys.stderr, flush=True)


def refuse(origin: Origin, error: str) -> None:
    """Record that plug-in ``origin`` is unavailable and warn."""
    UNAVAILABLE.setdefault((origin.group, origin.name), f"{origin.describe()} {error}")
    warn(origin, error)


def unavailable(group: str, name: str) -> str | None:
    """Why plug-in ``name`` of ``group`` is unavailable (one sentence), or None."""
    why = UNAVAILABLE.get((group, name))
    return f"{_KIND[group]} {name!r} is unavailable: its {why}" if why else None


def describe_error(exc: BaseException) -> str:
    """``ModuleNotFoundError: No module named 'x'``."""
    return f"{type(exc).__name__}: {exc}"


def origin(group: str, name: str) -> Origin:
    """The origin of registered ``name``: its plug-in's, or balancectl's own for a built-in."""
    found = ORIGINS.get((group, name))
    if found is not None:
        return found
    from balancectl.version import __version__

    return Origin("balancectl", __version__, group, name, "")


# -- the three groups -------------------------------------------------------------------------


def type_literal(settings: type) -> tuple[Any, ...]:
    """The values of a settings model's ``type: Literal[...]`` field (() without one)."""
    from typing import Literal, get_args, get_origin

    field = settings.model_fields.get("type")  # type: ignore[attr-defined]
    if field is None or get_origin(field.annotation) is not Literal:
        return ()
    return get_args(field.annotation)


def taken(o: Origin, registered: Container[str], builtin: set[str], what: str) -> bool:
    """Whether plug-in name ``o.name`` is already ``what`` (a built-in's, which wins, or an
    earlier plug-in's on ``sys.path``, which wins too); warns once when it is."""
    if o.name not in registered and o.name not in builtin:
        return False
    owner = "built-ins win" if o.name in builtin else "the first one on sys.path wins"
    warn(o, f"ignored: {o.name!r} is already {what} ({owner})")
    return True


_ROBOTS: dict[str, Path] | None = None


def robot_paths(builtin: set[str]) -> dict[str, Path]:
    """Robot name -> the path of its YAML, for every usable ``balancectl.robots`` entry point
    (loaded on the first call; ``builtin``: the names of ``models/``, which win)."""
    global _ROBOTS
    if _ROBOTS is not None:
        return {k: v for k, v in _ROBOTS.items() if k not in builtin}
    _ROBOTS = {}
    for found in entry_points(ROBOTS_GROUP):
        o = found.origin
        if taken(o, _ROBOTS, builtin, "a robot"):
            continue
        try:
            obj = found.entry_point.load()
            value = obj() if callable(obj) else obj
        except Exception as exc:
            refuse(o, f"failed to load: {describe_error(exc)}")
            continue
        if not isinstance(value, (str, Path)):
            refuse(
                o, f"is a {type(value).__name__}, expected the path of a robot YAML (str or Path)"
            )
            continue
        path = Path(value)
        if path.suffix not in (".yaml", ".yml") or not path.is_file():
            refuse(o, f"gives {str(path)!r}, not an existing robot YAML file (*.yaml)")
            continue
        ORIGINS[(ROBOTS_GROUP, o.name)] = o
        _ROBOTS[o.name] = path
    return dict(_ROBOTS)


def discover_engines(builtin: set[str]) -> dict[str, str]:
    """Engine name -> ``"module:Class"`` of every ``balancectl.engines`` entry point (nothing is
    imported: the class is checked when a plant is built, as the built-ins' are)."""
    engines: dict[str, str] = {}
    for found in entry_points(ENGINES_GROUP):
        o = found.origin
        if taken(o, engines, builtin, "an engine"):
            continue
        ep = found.entry_point
        if not ep.attr or ep.extras:
            refuse(o, f"has the value {ep.value!r}, not 'module:Class' of a Plant subclass")
            continue
        ORIGINS[(ENGINES_GROUP, o.name)] = o
        engines[o.name] = f"{ep.module}:{ep.attr}"
    return engines
