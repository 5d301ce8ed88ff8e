"""The strict YAML reader of scenario files: a line map beside the data, duplicate keys found by
their dotted path, and caps that refuse alias bombs and huge files before they expand (file
size, expanded node count, nesting depth; README, "Faults").

Its own module so that both the loader and the ``--set`` overrides read YAML the same way
without importing each other.
"""

from __future__ import annotations

import errno
import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from balancectl.errors import shorten
from balancectl.scenario.schema import InvalidScenarioError, ScenarioIssue

DataPath = tuple[Any, ...]
Location = tuple[str, int | None]
LineMap = dict[DataPath, Location]

_MERGE_TAG = "tag:yaml.org,2002:merge"

# Limits that keep a hostile or mistaken file from taking minutes and gigabytes (README):
MAX_FILE_BYTES = 128 * 1024  # a scenario file (the shipped ones are ~1 kB; PyYAML reads ~50 kB/s)
# YAML nodes after expanding aliases (anchors reused by ``*name``): an "alias bomb" of 9 levels
# of 9 aliases is 9**9 nodes from 100 lines. The shipped scenarios have < 200.
MAX_NODES = 50_000
MAX_ISSUES = 50  # issues reported per file; the rest are counted
# Flow collections ([ and {) nested deeper than this are refused before PyYAML reads them (its
# scanner is quadratic in the nesting: 5000 levels took 3.5 s before failing).
MAX_DEPTH = 64
MAX_VALUE_CHARS = 200  # a value quoted in a message

# YAML 1.1 (PyYAML) reads 1e-6 as a string; YAML 1.2 reads it as a float, which is what people mean.
_FLOAT_WITHOUT_DOT = re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$")


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2 scalars: ``1e-6`` is a float, and only true/false are
    booleans (YAML 1.1 also reads on/off/yes/no as booleans, which turned ``rav: off`` into
    ``False``). Duplicate keys are found by ``parse_yaml``, which knows the dotted path of each key."""


_BOOL = "tag:yaml.org,2002:bool"
StrictLoader.yaml_implicit_resolvers = {  # a copy: SafeLoader is left untouched
    first: [(tag, rx) for tag, rx in resolvers if tag != _BOOL]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
StrictLoader.add_implicit_resolver(
    _BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
StrictLoader.add_implicit_resolver(  # copies the resolver table: SafeLoader is left untouched
    "tag:yaml.org,2002:float", _FLOAT_WITHOUT_DOT, list("-+0123456789")
)


# What a file that is not a regular file is, for the message that refuses it.
_FILE_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def file_kind(mode: int) -> str:
    """What ``st_mode`` describes: ``"a regular file"``, ``"a FIFO (named pipe)"``, ..."""
    if stat.S_ISREG(mode):
        return "a regular file"
    return next((kind for test, kind in _FILE_KINDS if test(mode)), "not a regular file")


def not_regular(file: str, mode: int) -> str:
    """The message refusing a scenario path that is not a regular file."""
    return f"{file} is {file_kind(mode)}, not a regular file (a YAML scenario)"


def read_capped(path: Path, file: str) -> str:
    """The text of the scenario file ``path`` (named ``file`` in messages): a regular file only,
    at most ``MAX_FILE_BYTES`` bytes read whatever the file is. Opened with ``O_NONBLOCK`` (a
    FIFO opens at once instead of waiting for a writer; so do devices) and refused after
    ``fstat`` unless it is a regular file, so ``/dev/zero``, a FIFO or a folder end in one issue
    at once. Raises InvalidScenarioError."""
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        if exc.errno == errno.ENXIO:  # a socket (or a FIFO opened for writing)
            reason = f"{file} is not a regular file (a YAML scenario)"
        raise InvalidScenarioError(
            [ScenarioIssue(file, None, "", f"cannot read: {reason}")]
        ) from exc
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            message = f"cannot read: {not_regular(file, st.st_mode)}"
            raise InvalidScenarioError([ScenarioIssue(file, None, "", message)])
        if st.st_size > MAX_FILE_BYTES:
            raise InvalidScenarioError([too_large(file, st.st_size)])
        chunks: list[bytes] = []
        left = MAX_FILE_BYTES + 1  # one byte more than allowed: a file that grew is seen
        while left > 0:
            chunk = os.read(fd, left)
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        message = f"cannot read: {exc.strerror or exc}"
        raise InvalidScenarioError([ScenarioIssue(file, None, "", message)]) from exc
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > MAX_FILE_BYTES:
        raise InvalidScenarioError([too_large(file, len(data))])
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        message = "cannot read: not UTF-8 text"
        raise InvalidScenarioError([ScenarioIssue(file, None, "", message)]) from exc


def display_path(path: Path | str) -> str:
    """``path`` relative to the working directory when it is inside it, else as given."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def dotted(path: DataPath) -> str:
    """``("pushes", 0, "force")`` -> ``"pushes.0.force"``."""
    return ".".join(str(part) for part in path)


def parse_yaml(text: str, file: str) -> tuple[Any, LineMap]:
    """Parse one YAML document; return the data and the line of every mapping key and sequence
    item. Raises InvalidScenarioError for syntax errors and duplicate keys (all of them)."""
    if len(text) > MAX_FILE_BYTES:
        raise InvalidScenarioError([too_large(file, len(text))])
    depth = _flow_depth(text)
    if depth > MAX_DEPTH:
        message = f"invalid YAML: [ and {{ nested {depth} deep; the limit is {MAX_DEPTH}"
        raise InvalidScenarioError([ScenarioIssue(file, None, "", message)])
    loader = StrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, {(): (file, 1)}
        nodes = expanded_size(node)
        if nodes > MAX_NODES:
            message = (
                f"{nodes} YAML nodes once its aliases are expanded; the limit is {MAX_NODES}"
                " (an alias bomb, or a file far larger than a scenario)"
            )
            raise InvalidScenarioError([ScenarioIssue(file, None, "", message)])
        lines: LineMap = {(): (file, node.start_mark.line + 1)}
        issues: list[ScenarioIssue] = []
        _record(loader, node, (), file, lines, issues, set())
        if issues:
            raise InvalidScenarioError(issues)
        return loader.construct_document(node), lines
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        # An error at the end of the stream is reported on the last line, not one past it.
        line = min(mark.line + 1, len(text.splitlines()) or 1) if mark else None
        detail = "; ".join(str(p) for p in (exc.context, exc.problem) if p)
        raise InvalidScenarioError(
            [ScenarioIssue(file, line, "", f"invalid YAML: {detail}")]
        ) from exc
    except yaml.YAMLError as exc:
        message = f"invalid YAML: {shorten(exc, MAX_VALUE_CHARS)}"
        raise InvalidScenarioError([ScenarioIssue(file, None, "", message)]) from exc
    except RecursionError as exc:
        message = "invalid YAML: nested too deeply"
        raise InvalidScenarioError([ScenarioIssue(file, None, "", message)]) from exc
    finally:
        loader.dispose()


def _flow_depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` (brackets inside quotes are counted too)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return 0
    depth = deepest = 0
    for char in text:
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth = max(depth - 1, 0)
    return deepest


def too_large(file: str, size: int) -> ScenarioIssue:
    return ScenarioIssue(
        file, None, "", f"{size} bytes; a scenario file may have at most {MAX_FILE_BYTES}"
    )


def expanded_size(root: yaml.Node) -> int:
    """The number of nodes of ``root`` with every alias expanded, counted without expanding
    (each distinct node once, memoised; a recursive alias counts 1)."""
    memo: dict[int, int] = {}
    active: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in memo:
            return memo[key]
        if key in active:
            return 1
        active.add(key)
        n = 1
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                n += size(key_node) + size(value_node)
        elif isinstance(node, yaml.SequenceNode):
            for item in node.value:
                n += size(item)
        active.discard(key)
        memo[key] = n
        return n

    return size(root)


def _record(
    loader: StrictLoader,
    node: yaml.Node,
    path: DataPath,
    file: str,
    lines: LineMap,
    issues: list[ScenarioIssue],
    active: set[int],
) -> None:
    """Fill ``lines`` below ``path`` from ``node``; report duplicate keys into ``issues``."""
    if id(node) in active:  # a recursive alias: the constructor reports it if it matters
        return
    active.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first_line: dict[Any, int] = {}
        merged: LineMap = {}
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG:  # "<<: *anchor": its keys yield to the mapping's own
                sources = (
                    value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]
                )
                for source in sources:
                    _record(loader, source, path, file, merged, issues, active)
                continue
            key = loader.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                duplicate = key in first_line
            except TypeError:  # an unhashable key: the constructor reports it
                continue
            if duplicate:
                message = f"duplicate key (first at line {first_line[key]})"
                issues.append(ScenarioIssue(file, line, dotted((*path, key)), message))
                continue
            first_line[key] = line
            key_path = (*path, key)  # (a subscript with * needs Python 3.11)
            lines[key_path] = (file, line)
            _record(loader, value_node, key_path, file, lines, issues, active)
        for sub_path, location in merged.items():
            lines.setdefault(sub_path, location)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            item_path = (*path, index)
            lines[item_path] = (file, item.start_mark.line + 1)
            _record(loader, item, item_path, file, lines, issues, active)
    active.discard(id(node))
