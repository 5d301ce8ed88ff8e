"""``--set KEY=VALUE`` overrides of a scenario's data, applied after ``extends``.

``KEY`` is a dotted path; a part that is a whole number indexes a list, and the index one past the
end appends (``pushes.1.link=torso`` on a one-push scenario). ``VALUE`` is read as YAML, so
``[40,0,0]``, ``true``, ``0.5``, ``1e-6``, ``{link: torso}`` and bare strings all work. The value
replaces what was there (mappings are not merged). Problems are reported as issues located at
``--set KEY`` rather than at a file line.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable
from typing import Any, NamedTuple

from balancectl.scenario.schema import InvalidScenarioError, ScenarioIssue, show
from balancectl.scenario.yaml_reader import parse_yaml

OVERRIDE_FILE = "--set"  # the "file" of an issue found in an override

_PART = re.compile(r"^[^\s.=]+$")
_INDEX = re.compile(r"^[0-9]+$")


class Override(NamedTuple):
    """One parsed ``KEY=VALUE``: the key as written, its parts, and the value read as YAML."""

    key: str
    parts: tuple[str, ...]
    value: Any


def _issue(key: str, message: str) -> InvalidScenarioError:
    return InvalidScenarioError([ScenarioIssue(OVERRIDE_FILE, None, key, message)])


def parse_override(text: str) -> Override:
    """Parse ``KEY=VALUE``. Raises InvalidScenarioError (located at ``--set KEY``) on bad syntax."""
    key, equals, value_text = text.partition("=")
    key = key.strip()
    if not equals:
        raise _issue(key, f"expected KEY=VALUE (e.g. pushes.0.force=[40,0,0]), got {text!r}")
    if not key:
        raise _issue("", f"missing KEY before '=' in {text!r}")
    parts = tuple(key.split("."))
    bad = [part for part in parts if not _PART.match(part)]
    if bad:
        message = f"invalid key part {bad[0]!r}; write dotted keys like controller.gains.kp_com"
        raise _issue(key, message)
    if not value_text.strip():
        raise _issue(key, "missing VALUE after '=' (write null for none, '' for an empty string)")
    return Override(key, parts, _parse_value(key, value_text))


def _parse_value(key: str, text: str) -> Any:
    """``text`` read as one YAML value (the strict reader of scenario files)."""

    try:
        value, _ = parse_yaml(text, OVERRIDE_FILE)
    except InvalidScenarioError as exc:
        detail = "; ".join(issue.message for issue in exc.issues)
        raise _issue(key, f"cannot read value {text!r}: {detail}") from exc
    return value


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    return "null" if value is None else type(value).__name__


def set_path(data: dict[str, Any], override: Override) -> tuple[Any, ...]:
    """Set ``override`` in ``data`` (in place). Missing containers on the way are created (a list
    if the next part is an index, else a mapping). Returns the data path, list indices as ints,
    of what the override supplied: the first container it created, else the key it set.
    Raises InvalidScenarioError."""
    parts = override.parts
    node: Any = data
    path: list[Any] = []
    created: int | None = None  # length of the path of the first container created
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        here = ".".join(map(str, path)) or "the scenario"
        key: Any = part
        if isinstance(node, list):
            if not _INDEX.match(part):
                message = f"{here} is a list, so {part!r} must be an index 0..{len(node)}"
                raise _issue(override.key, message)
            key = int(part)
            if key > len(node):
                raise _issue(
                    override.key,
                    f"index {key} is out of range: {here} has {len(node)} item(s); "
                    f"use 0..{len(node) - 1} to replace or {len(node)} to append",
                )
            if key == len(node):
                node.append(None)
        elif not isinstance(node, dict):
            raise _issue(
                override.key,
                f"cannot set {part!r} inside {here}, which is {_kind(node)} ({show(node)}), "
                "not a mapping or a list",
            )
        path.append(key)
        if last:
            node[key] = override.value
            break
        if (node.get(key) if isinstance(node, dict) else node[key]) is None:
            node[key] = [] if _INDEX.match(parts[depth + 1]) else {}  # absent or null
            created = len(path) if created is None else created
        node = node[key]
    return tuple(path[:created] if created is not None else path)


def apply_overrides(
    data: dict[str, Any], overrides: Iterable[str]
) -> tuple[dict[str, Any], list[tuple[Any, ...]]]:
    """A copy of ``data`` with every ``KEY=VALUE`` applied in order, and the data paths set.
    Raises InvalidScenarioError listing every bad override."""
    data = copy.deepcopy(data)
    paths, issues = [], []
    for text in overrides:
        try:
            paths.append(set_path(data, parse_override(text)))
        except InvalidScenarioError as exc:
            issues.extend(exc.issues)
    if issues:
        raise InvalidScenarioError(issues)
    return data, paths
