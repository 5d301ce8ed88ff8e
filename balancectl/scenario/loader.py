"""Read scenario files: strict YAML with a line map, ``extends``, ``--set`` overrides, validation.

Every problem becomes a ``ScenarioIssue`` (``file:line key: message``); all problems of a file are
raised together as one ``InvalidScenarioError``. The line map is a dict from a data path
(``("pushes", 0, "force")``) to ``(file, line)``, kept beside the data, never inside it.
"""

from __future__ import annotations

import difflib
import errno
import re
import stat
import types
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from balancectl.errors import BalancectlError, PluginError, shorten
from balancectl.scenario.overrides import OVERRIDE_FILE, apply_overrides
from balancectl.scenario.schema import InvalidScenarioError, Scenario, ScenarioIssue, show
from balancectl.scenario.yaml_reader import (  # noqa: F401  (re-exported)
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_ISSUES,
    MAX_NODES,
    MAX_VALUE_CHARS,
    DataPath,
    LineMap,
    Location,
    StrictLoader,
    display_path,
    dotted,
    expanded_size,
    not_regular,
    parse_yaml,
    read_capped,
    too_large,
)


def _read_mapping(path: Path, chain: tuple[Path, ...]) -> tuple[str, dict[str, Any], LineMap]:
    """Read ``path`` and what it extends: its text, the merged data and its line map."""
    file = display_path(path)
    text = read_capped(path, file)  # a regular file, at most MAX_FILE_BYTES, never blocks
    data, lines = parse_yaml(text, file)
    if not isinstance(data, dict):
        got = "an empty file" if data is None else f"{show(data)}"
        raise InvalidScenarioError(
            [ScenarioIssue(file, lines[()][1], "", f"expected a mapping, got {got}")]
        )
    if "extends" not in data:
        return text, data, lines
    extends = data.pop("extends")
    where = lines.pop(("extends",))
    if not isinstance(extends, str) or not extends:
        message = f"expected the name of a scenario file, got {show(extends)}"
        raise InvalidScenarioError([ScenarioIssue(*where, "extends", message)])
    base_path = (path.parent / extends).resolve()
    if base_path in chain:
        cycle = " -> ".join(display_path(p) for p in (*chain[chain.index(base_path) :], base_path))
        raise InvalidScenarioError([ScenarioIssue(*where, "extends", f"extends cycle: {cycle}")])
    try:
        mode = base_path.stat().st_mode  # (stat does not open: a FIFO cannot block it)
    except OSError as exc:
        why = "no such file" if exc.errno == errno.ENOENT else exc.strerror
        message = f"cannot read {extends!r}: {why} ({display_path(base_path)})"
        raise InvalidScenarioError([ScenarioIssue(*where, "extends", message)]) from exc
    if not stat.S_ISREG(mode):
        message = f"cannot read {extends!r}: {not_regular(display_path(base_path), mode)}"
        raise InvalidScenarioError([ScenarioIssue(*where, "extends", message)])
    _, base, base_lines = _read_mapping(base_path, (*chain, base_path))
    return text, *merge_with_lines(base, base_lines, data, lines)


def deep_merge(base: Any, over: Any) -> Any:
    """``over`` on top of ``base``: mappings merge key by key; anything else (lists) replaces."""
    if not (isinstance(base, dict) and isinstance(over, dict)):
        return over
    merged = dict(base)
    for key, value in over.items():
        merged[key] = deep_merge(merged[key], value) if key in merged else value
    return merged


def _replaced_paths(base: Any, over: Any, path: DataPath = ()) -> list[DataPath]:
    """The paths where ``deep_merge(base, over)`` replaces rather than merges."""
    if not (isinstance(base, dict) and isinstance(over, dict)):
        return [path]
    return [
        p
        for key, value in over.items()
        if key in base
        for p in _replaced_paths(base[key], value, (*path, key))
    ]


def merge_with_lines(
    base: dict[str, Any], base_lines: LineMap, over: dict[str, Any], over_lines: LineMap
) -> tuple[dict[str, Any], LineMap]:
    """``deep_merge`` and the matching line map: each key's line comes from the file that
    supplied it (keys present in both files take the line of ``over``)."""
    replaced = _replaced_paths(base, over)
    lines = {
        p: loc for p, loc in base_lines.items() if not any(p[: len(r)] == r for r in replaced if r)
    }
    lines.update(over_lines)
    return deep_merge(base, over), lines


def locate(lines: LineMap, path: DataPath) -> Location:
    """Where ``path`` was written: its own line, or that of its nearest written parent (so a
    missing key points at the mapping that lacks it)."""
    for end in range(len(path), -1, -1):
        if path[:end] in lines:
            return lines[path[:end]]
    return lines.get((), ("<scenario>", None))


@dataclass(frozen=True)
class LoadedScenario:
    """A validated scenario with what it came from."""

    scenario: Scenario
    source_path: Path  # absolute
    source_yaml: str  # the file text as given (not the files it extends)
    merged: dict[str, Any]  # the data after extends and overrides, before defaults
    overrides: tuple[str, ...] = ()
    lines: LineMap = field(default_factory=dict, compare=False, repr=False)  # where each key is

    def located(self, exc: BalancectlError) -> InvalidScenarioError:
        """``exc``, raised by what the scenario builds (names against the robot: push links,
        posture joints, per-joint gains, ...), as issues at the file and line of the key it
        names: an InvalidScenarioError's keys, or a message's leading ``dotted.key:``."""
        if isinstance(exc, InvalidScenarioError):
            found = [
                (issue.key, issue.message) if issue.file is None else issue for issue in exc.issues
            ]
        else:
            found = [_leading_key(str(exc))]
        issues = []
        for item in found:
            if isinstance(item, ScenarioIssue):
                issues.append(item)
                continue
            key, message = item
            path = tuple(int(p) if p.isdigit() else p for p in key.split(".")) if key else ()
            file, line = (
                locate(self.lines, path)
                if path and path[0] in Scenario.model_fields
                else (None, None)
            )
            issues.append(
                ScenarioIssue(file or display_path(self.source_path), line, key, shorten(message))
            )
        return InvalidScenarioError(issues)

    def resolved_yaml(self) -> str:
        """The validated scenario, defaults included, as YAML (keys in schema order)."""
        data = self.scenario.model_dump(mode="json")
        return yaml.dump(data, Dumper=yaml.SafeDumper, sort_keys=False, default_flow_style=None)


_LEADING_KEY = re.compile(r"^([A-Za-z_]\w*(?:\.\w+)*): (.*)$", re.DOTALL)


def _leading_key(message: str) -> tuple[str, str]:
    """``"pushes.0.link: unknown link ..."`` -> ``("pushes.0.link", "unknown link ...")``; a
    message without a scenario key at its start -> ``("", message)``."""
    match = _LEADING_KEY.match(message)
    if match and match.group(1).split(".")[0] in Scenario.model_fields:
        return match.group(1), match.group(2)
    return "", message


def load_scenario(path: Path | str, overrides: Sequence[str] = ()) -> LoadedScenario:
    """Read, merge (``extends``), override (``--set KEY=VALUE``) and validate a scenario file.
    Raises InvalidScenarioError listing every problem found."""
    path = Path(path)
    text, data, lines = _read_mapping(path.resolve(), (path.resolve(),))
    data, set_paths = apply_overrides(data, overrides)
    for set_path in set_paths:
        lines = {p: loc for p, loc in lines.items() if p[: len(set_path)] != set_path}
        lines[set_path] = (OVERRIDE_FILE, None)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise InvalidScenarioError(issues_from_validation_error(exc, data, lines)) from exc
    return LoadedScenario(scenario, path.resolve(), text, data, tuple(overrides), lines)


def validate_files(
    paths: Iterable[Path | str], check: Callable[[LoadedScenario], None] | None = None
) -> list[ScenarioIssue]:
    """Every issue of every file (empty when all are valid); for ``balancectl validate``.
    ``check``: also what ``run`` refuses before its engine starts (names against the robot's
    model, per-joint gains, the controller's own checks): ``balancectl.runner.check_scenario``,
    passed in by the caller because this layer sits below the runner."""
    issues: list[ScenarioIssue] = []
    for path in paths:
        try:
            loaded = load_scenario(path)
        except InvalidScenarioError as exc:
            issues.extend(exc.issues)
            continue
        if check is None:
            continue
        try:
            check(loaded)
        except InvalidScenarioError as exc:
            issues.extend(exc.issues)
        except PluginError as exc:  # a plug-in's class (balancectl.plugins), at its key
            key = exc.key or "robot"
            file, line = locate(loaded.lines, tuple(key.split(".")))
            issues.append(ScenarioIssue(file, line, key, shorten(exc)))
        except BalancectlError as exc:  # the robot's description itself (models/<robot>.yaml)
            file, line = locate(loaded.lines, ("robot",))
            issues.append(ScenarioIssue(file, line, "robot", shorten(exc)))
    return issues


# --- pydantic errors -> human messages -------------------------------------------------------

_BOUNDS = {
    "greater_than": ">",
    "greater_than_equal": ">=",
    "less_than": "<",
    "less_than_equal": "<=",
}
_BOUND_KEYS = {
    "greater_than": "gt",
    "greater_than_equal": "ge",
    "less_than": "lt",
    "less_than_equal": "le",
}
_KINDS = {
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "dict_type": "a mapping",
    "list_type": "a list",
    "string_type": "a string",
}


def _unwrap(tp: Any) -> Any:
    """Strip ``Annotated`` and ``Optional`` from a type."""
    while True:
        if get_origin(tp) is Annotated:
            tp = get_args(tp)[0]
        elif _is_union(tp) and sum(a is not type(None) for a in get_args(tp)) == 1:
            tp = next(a for a in get_args(tp) if a is not type(None))
        else:
            return tp


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (Union, types.UnionType)


def _tagged_members(tp: Any) -> dict[str, type[BaseModel]]:
    """The members of a discriminated union by their ``type`` value."""
    members = {}
    for member in map(_unwrap, get_args(tp)):
        if isinstance(member, type) and issubclass(member, BaseModel):
            if "type" in member.model_fields:
                members[get_args(member.model_fields["type"].annotation)[0]] = member
    return members


def _tags(tp: Any) -> list[str]:
    """The ``type`` values of a discriminated union, in schema order."""
    return list(_tagged_members(tp))


def _resolve(loc: tuple[Any, ...]) -> tuple[DataPath, Any]:
    """A pydantic error location -> (the data path, the schema type there, or None). Union tags
    (``controller.momentum.gains`` -> ``controller.gains``) and ``[key]`` are not data."""
    tp: Any = Scenario
    path: list[Any] = []
    for part in loc:
        tp = _unwrap(tp)
        if _is_union(tp) and part in _tagged_members(tp):
            tp = _tagged_members(tp)[part]
            continue
        if part == "[key]":
            continue
        path.append(part)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(part)
            tp = field.annotation if field else None
        elif get_origin(tp) in (list, dict):
            tp = get_args(tp)[-1]
        else:
            tp = None
    return tuple(path), _unwrap(tp)


def _value_at(data: Any, path: DataPath) -> Any:
    for part in path:
        data = data[part]
    return data


def _message(error: ErrorDetails, path: DataPath, tp: Any, data: Any) -> tuple[DataPath, str]:
    """The data path and the human message of one pydantic error."""
    kind, ctx = error["type"], error.get("ctx", {})
    try:
        got = show(_value_at(data, path))
    except (KeyError, IndexError, TypeError):
        got = show(error.get("input"))
    if "[key]" in error["loc"]:
        return path, f"expected a string key, got {show(path[-1])}"
    if kind == "scenario":
        key = ctx.get("key")
        if key and key.startswith("/"):  # a key from the root ("/duration")
            return tuple(key[1:].split(".")), ctx["message"]
        return (*path, *key.split(".")) if key else path, ctx["message"]
    if kind == "missing":
        return path, "required key missing"
    if kind == "extra_forbidden":
        parent = _resolve(tuple(error["loc"][:-1]))[1]
        is_model = isinstance(parent, type) and issubclass(parent, BaseModel)
        valid = sorted(parent.model_fields) if is_model else []
        close = difflib.get_close_matches(str(path[-1]), valid, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return path, f"unknown key {path[-1]!r}{hint}; valid keys: {valid}"
    if kind == "literal_error":
        options = (
            ", ".join(map(repr, get_args(tp))) if get_origin(tp) is Literal else ctx["expected"]
        )
        why = _unavailable_plugin(path, error.get("input"))
        return path, f"{why}; expected one of {options}" if why else (
            f"expected one of {options}, got {got}"
        )
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        valid = _tags(tp) if _is_union(tp) else ctx.get("expected_tags", "")
        if kind == "union_tag_not_found":
            return (*path, "type"), f"required key missing; valid types: {valid}"
        why = _unavailable_plugin(path, ctx["tag"])
        if why:
            return (*path, "type"), f"{why}; valid types: {valid}"
        return (*path, "type"), f"unknown type {ctx['tag']!r}; valid types: {valid}"
    if kind in _BOUNDS:
        bound = ctx[_BOUND_KEYS[kind]]
        return path, f"expected a number {_BOUNDS[kind]} {bound:g}, got {got}"
    if kind in _KINDS:
        return path, f"expected {_KINDS[kind]}, got {got}"
    if kind == "string_too_short":
        return path, "expected a non-empty string"
    return path, error["msg"]


# The keys whose value names what a plug-in registers (balancectl.plugins' groups).
_PLUGIN_KEYS = {
    ("controller",): "balancectl.controllers",
    ("plant", "engine"): "balancectl.engines",
}


def _unavailable_plugin(path: DataPath, name: Any) -> str | None:
    """Why the plug-in ``name`` at ``path`` (a controller type, an engine) is unavailable, or
    None when no plug-in of that name failed to load."""
    group = _PLUGIN_KEYS.get(tuple(path))
    if group is None or not isinstance(name, str):
        return None
    from balancectl import plugins

    return plugins.unavailable(group, name)


def issues_from_validation_error(
    exc: ValidationError, data: Any, lines: LineMap
) -> list[ScenarioIssue]:
    """One issue per pydantic error, located through ``lines``, in file and line order."""
    issues = []
    errors = exc.errors()
    for error in errors[:MAX_ISSUES]:
        path, tp = _resolve(tuple(error["loc"]))
        path, message = _message(error, path, tp, data)
        file, line = locate(lines, path)
        issues.append(
            ScenarioIssue(file, line, shorten(dotted(path), MAX_VALUE_CHARS), shorten(message))
        )
    issues.sort(key=lambda i: (i.file == OVERRIDE_FILE, i.file or "", i.line or 0))
    if len(errors) > MAX_ISSUES:
        more = f"... and {len(errors) - MAX_ISSUES} more issues (the first {MAX_ISSUES} shown)"
        issues.append(ScenarioIssue(issues[0].file if issues else None, None, "", more))
    return issues
