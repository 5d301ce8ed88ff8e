"""Sphinx extension of balancectl's docs: the reference pages generated from the code.

At ``builder-inited`` it writes, into ``docs/_generated/`` (never committed):

* ``scenario_keys.md`` -- every key of the scenario schema (``balancectl schema``, the pydantic
  models of ``balancectl/scenario/schema.py`` and the controllers' settings modules): dotted key,
  type, default, units (the ``[...]`` of its description) and description;
* ``log_layout.md`` -- the HDF5 run-log layout from ``balancectl/log/schema.py``: root attributes,
  static datasets, time series with units and shapes, the controllers' own signals;

* ``cli.md`` -- every command, argument and option of the Typer app (``balancectl/cli/main.py``),
  walked as the Click command tree Typer builds (sphinx-click does not know Typer's own Click).

Nothing in these pages is written by hand, so none of it can drift.

The study prose reads its figures at build time too, from the outputs of ``make demo`` (the folder
``BALANCECTL_DEMO_RESULTS``, else ``<results>/demo``) and ``make bench``
(``BALANCECTL_BENCH_JSON``, else ``<results>/bench.json``), and its inputs from the scenario files:

* ``{demo}`FILE:KEY;FORMAT``` -- a value of a JSON file of the demo folder, e.g.
  ``{demo}`nava_one_foot/compare.json:runs[variant=classical].metrics.momentum_error_rms;.3g```
  (``;``, not ``|``, before the format: a role sits in table cells).
  KEY is dotted; ``[N]`` indexes a list, ``[TEXT]`` picks the list item whose ``label`` (or
  ``source``) is TEXT, or the dict key TEXT (keys with dots); a final ``#N`` / ``#min`` / ``#max``
  takes the N-th / least / largest number written in a text value (a claim's ``measured``), in
  its first ``;``-separated clause that has numbers (``#C:N``: in clause C); exponents (``m^2``)
  and digits inside names (``q_1``) are not numbers.
  FORMAT is a Python format spec (default ``.3g``; ``%`` for fractions); an ensemble's
  ``{median, min, max}`` renders as median [min, max], a status count ``{"fell": 3}`` as 3 fell;
* ``{bench}`KEY;FORMAT``` -- a value of ``bench.json``;
* ``{scenario}`NAME:KEY;FORMAT``` -- a key of ``scenarios/NAME.yaml`` as validated (defaults and
  ``extends`` included);
* the ``demo-source`` / ``bench-source`` directives: once at the top of a page, which run (commit,
  date) its figures come from, or that there was none;
* the ``demo-figure`` directive: a figure ``make demo`` wrote (copied into the build), or a note
  saying which command writes it when the demo folder does not have it.

Without the outputs (CI, a fresh checkout) a value renders as "(run make demo)"; a FILE that is
there without the KEY is a build warning (an error under ``-W``): the page asks for something the
demo no longer writes.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

_UNITS = re.compile(r"\[([^\[\]]+)\]")


# --- the scenario schema -------------------------------------------------------------------------


def _resolve(schema: dict[str, Any], node: dict[str, Any]) -> dict[str, Any]:
    """Follow a ``$ref`` into ``$defs`` (once per level; pydantic nests no ref chains)."""
    while "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[-1]
        extra = {k: v for k, v in node.items() if k != "$ref"}
        node = {**schema["$defs"][name], **extra}
    return node


def _type_text(schema: dict[str, Any], node: dict[str, Any]) -> str:
    """A short type for one schema node: ``number``, ``list of number (3)``, ``'a' | 'b'``, ..."""
    node = _resolve(schema, node)
    if "enum" in node:
        return " \\| ".join(f"`{v!r}`" for v in node["enum"])
    if "const" in node:
        return f"`{node['const']!r}`"
    for union in ("anyOf", "oneOf"):
        if union in node:
            return " \\| ".join(_type_text(schema, alt) for alt in node[union])
    kind = node.get("type")
    if kind == "array":
        inner = _type_text(schema, node.get("items", {}))
        n = node.get("minItems")
        size = f" ({n})" if n is not None and n == node.get("maxItems") else ""
        return f"list of {inner}{size}"
    if kind == "object" and "properties" not in node:
        value = node.get("additionalProperties")
        return f"map of {_type_text(schema, value)}" if isinstance(value, dict) else "map"
    if kind == "object" or "properties" in node:
        return node.get("title", "object")
    return str(kind or "any")


def _bounds(node: dict[str, Any]) -> str:
    marks = (
        ("minimum", "≥"),
        ("exclusiveMinimum", ">"),
        ("maximum", "≤"),
        ("exclusiveMaximum", "<"),
    )
    return ", ".join(f"{sym} {node[k]}" for k, sym in marks if k in node)


def _alternatives(schema: dict[str, Any], node: dict[str, Any]) -> list[tuple[str, dict]]:
    """The object alternatives of a node, through nested unions and list items:
    [(label, object node)], the label being the alternative's ``type`` tag (or its title)."""
    node = _resolve(schema, node)
    if "properties" in node:
        tag = node["properties"].get("type", {})
        label = tag.get("const") or (tag.get("enum") or [None])[0] or node.get("title", "")
        return [(str(label), node)]
    if node.get("type") == "array" and "items" in node:
        return _alternatives(schema, node["items"])
    out: list[tuple[str, dict]] = []
    for union in ("oneOf", "anyOf"):
        for alt in node.get(union, []):
            out += _alternatives(schema, alt)
    return out


def scenario_rows(schema: dict[str, Any]) -> list[dict[str, str]]:
    """One row per key of the scenario schema, depth first, in the schema's order.

    A discriminated union (``controller``, ``references.*``) lists each alternative's keys under
    ``key[type=NAME]``; a list of objects (``pushes``) its items' keys under ``key[i]``."""
    rows: list[dict[str, str]] = []

    def walk(node: dict[str, Any], prefix: str) -> None:
        required = set(node.get("required", ()))
        for name, prop in node.get("properties", {}).items():
            key = f"{prefix}{name}"
            full = _resolve(schema, prop)
            desc = prop.get("description") or full.get("description") or ""
            units = ", ".join(_UNITS.findall(desc))
            if "default" in prop:
                default = f"`{json.dumps(prop['default'])}`"
            else:
                default = "*required*" if name in required else ""
            rows.append(
                {
                    "key": key,
                    "type": _type_text(schema, prop),
                    "default": default,
                    "units": units,
                    "bounds": _bounds(full),
                    "description": " ".join(desc.split()),
                }
            )
            alternatives = _alternatives(schema, prop)
            is_list = full.get("type") == "array"
            for label, sub in alternatives:
                if is_list:
                    sub_prefix = f"{key}[i]."
                elif label and len(alternatives) > 1:
                    sub_prefix = f"{key}[type={label}]."
                else:
                    sub_prefix = f"{key}."
                walk(sub, sub_prefix)

    walk(schema, "")
    return rows


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ") if "\\|" not in text else text


def scenario_markdown(schema: dict[str, Any]) -> str:
    lines = [
        "| key | type | default | units | bounds | description |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in scenario_rows(schema):
        cells = [
            f"`{r['key']}`",
            r["type"],
            r["default"],
            r["units"],
            r["bounds"],
            r["description"],
        ]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


# --- the log layout ------------------------------------------------------------------------------


def _shape(shape: tuple) -> str:
    return "(T, " + ", ".join(str(d) for d in shape) + ")" if shape else "(T,)"


def log_markdown() -> str:
    from balancectl.log import schema as S
    from balancectl.log.checksum import ATTRS_SHA256_ATTR, SHA256_ATTR

    out = [
        f"A run log is one HDF5 file (format `{S.FORMAT}`, version {S.FORMAT_VERSION}). "
        "`T` is the number of log rows, `n` the number of controlled joints (the order of "
        "`model/joint_names`), `<foot>` a contact name of `model/foot_names`.",
        "",
        "## Root attributes",
        "",
        "Written by the log writer: " + ", ".join(f"`{a}`" for a in S.WRITER_ATTRS) + ".",
        "",
        "Written from the run: " + ", ".join(f"`{a}`" for a in S.RUN_ATTRS) + ".",
        "",
        "## `/status`",
        "",
        f"Attributes `{S.STATUS_ATTR_STATUS}` (one of "
        + ", ".join(f"`{s}`" for s in S.STATUSES)
        + f"), `{S.STATUS_ATTR_REASON}`, `{S.STATUS_ATTR_T_END}` [s]. Until the run closes the "
        f"log it reads *interrupted*: \u201c{S.REASON_NO_FINAL_STATUS}\u201d. "
        f"Written last when the run closes the log: `{ATTRS_SHA256_ATTR}`, the sha256 of every "
        "object's attributes (`balancectl/log/checksum.py`, `attrs_sha256`), checked as every "
        f"command opens the log; each static dataset carries the sha256 of its content "
        f"(`{SHA256_ATTR}`), each time series HDF5's Fletcher-32 filter.",
        "",
        "## Datasets written once",
        "",
        "| dataset | units | shape | dtype | meaning |",
        "| --- | --- | --- | --- | --- |",
    ]
    for path, spec in S.STATIC_SPECS.items():
        shape = "(" + ", ".join(str(d) for d in spec.shape) + ")" if spec.shape else "scalar"
        out.append(f"| `{path}` | {spec.units} | {shape} | {spec.dtype} | {spec.description} |")
    out += [
        "",
        "## Time series",
        "",
        "Every time series has one row per log row; the shape below is the whole dataset's.",
        "",
        "| dataset | units | shape | dtype | meaning |",
        "| --- | --- | --- | --- | --- |",
        f"| `{S.TIME}` | {S.TIME_SPEC.units} | (T,) | float64 | {S.TIME_SPEC.description} |",
    ]
    for path, spec in S.SIGNAL_SPECS.items():
        out.append(
            f"| `{path}` | {spec.units} | {_shape(spec.shape)} | {spec.dtype} | {spec.description} |"
        )
    out += ["", "## The controllers' own signals (`controller/<key>`)", ""]
    out += _controller_signal_lines(S)
    out += [
        "",
        "## Beside the log",
        "",
        f"`{S.METRICS_JSON}`: the status, reason, end time and `/metrics` as JSON (non-finite "
        "numbers as `null`), written when the log is closed.",
        "",
    ]
    return "\n".join(out)


def _controller_signal_lines(S: Any) -> list[str]:
    """Every registered controller's declared signals (balancectl/signals.py), a table each."""
    import balancectl.controllers  # noqa: F401  (fills the declarations: the registry)
    from balancectl.signals import declared

    lines: list[str] = []
    for controller, settings in sorted(declared().items()):
        lines += [
            f"### `{controller}`",
            "",
            "| dataset | units | shape | meaning |",
            "| --- | --- | --- | --- |",
        ]
        for sig in getattr(settings, "signals", ()):
            shape = "(T, " + ", ".join(map(str, sig.shape)) + ")" if sig.shape else "(T, ...)"
            if sig.shape == ():
                shape = "(T,)"
            name = sig.name.replace("<", "&lt;").replace(">", "&gt;")
            lines.append(
                f"| `controller/{name}` | {sig.units} | {shape} | {_cell(sig.description)} |"
            )
        lines.append("")
    return lines


# --- the command line ---------------------------------------------------------------------------


def _param_row(param: Any, ctx: Any) -> str:
    names = ", ".join(f"`{o}`" for o in [*param.opts, *param.secondary_opts])
    kind = "argument" if param.param_type_name == "argument" else "option"
    type_name = param.display_type(ctx).strip("<>") if hasattr(param, "display_type") else ""
    if getattr(param, "is_flag", False):
        type_name = "flag"
    default = param.default
    if callable(default) or default in (None, (), []) or kind == "argument":
        default_text = "*required*" if param.required else ""
    else:
        default_text = f"`{default}`"
    help_text = " ".join((getattr(param, "help", None) or "").split())
    if getattr(param, "multiple", False) and "repeatable" not in help_text:
        help_text += " (repeatable)"
    return f"| {names} | {kind} | {type_name} | {default_text} | {_cell(help_text)} |"


def cli_markdown() -> str:
    """The command tree of ``balancectl``, one section per command, depth first."""
    import typer

    from balancectl.cli.main import app

    root = typer.main.get_command(app)
    ctx = root.make_context("balancectl", [], resilient_parsing=True)
    out: list[str] = []

    def walk(cmd: Any, path: list[str], level: int) -> None:
        name = " ".join(path)
        out.append(f"{'#' * level} `{name}`")
        out.append("")
        text = (cmd.help or "").strip()
        if text:
            out.append(text)
            out.append("")
        params = [p for p in cmd.params if not getattr(p, "hidden", False)]
        if params:
            out.append("| name | kind | type | default | help |")
            out.append("| --- | --- | --- | --- | --- |")
            out.extend(_param_row(p, ctx) for p in params)
            out.append("")
        for sub_name, sub in sorted(getattr(cmd, "commands", {}).items()):
            if not getattr(sub, "hidden", False):
                walk(sub, [*path, sub_name], min(level + 1, 6))

    walk(root, ["balancectl"], 2)
    return "\n".join(out) + "\n"


# --- the demo's verdicts ----------------------------------------------------------------------

# Which claims belong to which paper page: the claim's source starts with one of these.
PAPER_SOURCES = {
    "nava2016": ("Nava", "README (explanation)"),
    "kanamiya2018": ("Kanamiya",),
}


DEMO_ENV = "BALANCECTL_DEMO_RESULTS"
BENCH_ENV = "BALANCECTL_BENCH_JSON"


def demo_dir() -> Path:
    """The folder of ``make demo``'s outputs the pages read: ``BALANCECTL_DEMO_RESULTS``, else
    ``<results>/demo`` (``BALANCECTL_RESULTS`` or the checkout's ``results/``)."""
    import os

    from balancectl.paths import results_dir

    env = os.environ.get(DEMO_ENV)
    return Path(env) if env else results_dir() / "demo"


def bench_json_path() -> Path:
    """``make bench``'s figures: ``BALANCECTL_BENCH_JSON``, else ``<results>/bench.json``."""
    import os

    from balancectl.paths import results_dir

    env = os.environ.get(BENCH_ENV)
    return Path(env) if env else results_dir() / "bench.json"


def demo_claims_path() -> Path:
    """Where ``make demo`` leaves its claims (studies/report.py ``CLAIMS_JSON``)."""
    from balancectl.studies.report import CLAIMS_JSON

    return demo_dir() / CLAIMS_JSON


def claims_markdown(paper: str, path: Path) -> str:
    """The verdicts of ``paper``'s claims from the last ``make demo`` (a row per claim and plant,
    a verdict per engine), or how to make them when there is no demo output."""
    import json

    if not path.is_file():
        return (
            "*No `make demo` output was found when these pages were built: `make demo` runs every "
            "claim and rebuilds this site with its verdicts.*\n"
        )
    data = json.loads(path.read_text())
    engines = data["engines"]
    head = ["source", "claim", "plant", *(f"{e}: measured" for e in engines)]
    head += [f"{e}: verdict" for e in engines] + ["engines agree"]
    lines = [
        f"From the last `make demo` ({data['wall_time_min']:g} min; `results/demo/claims.json`):",
        "",
        "| " + " | ".join(head) + " |",
        "|" + " --- |" * len(head),
    ]
    for row in data["claims"]:
        if not row["source"].startswith(PAPER_SOURCES[paper]):
            continue
        by = row["engines"]
        cells = [row["source"], row["claim"], row["plant"]]
        cells += [by[e]["measured"] if e in by else "not run" for e in engines]
        cells += [f"**{by[e]['verdict']}**" if e in by else "—" for e in engines]
        cells.append(row["engines_agree"])
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


# --- figures read at build time: the {demo}, {bench} and {scenario} roles ------------------------

MISSING_DEMO = "(run make demo)"
MISSING_BENCH = "(run make bench)"
NOT_IN_RUN = "(not in this make demo run)"
_SEGMENT = re.compile(r"\[([^\]]*)\]|([^.\[\]]+)")
_NUMBER = re.compile(r"(?<![\w^.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
_NUMBER_PICK = re.compile(r"#(?:(\d+):)?(-?\d+|min|max)$")


class SpecError(ValueError):
    """A role's text that names nothing in an output that is there (the build warns)."""


def split_spec(text: str) -> tuple[str, str, str]:
    """``"FILE:KEY;FMT"`` -> (FILE, KEY, FMT); FMT defaults to ``.3g``."""
    body, _, fmt = text.strip().partition(";")
    file, sep, key = body.partition(":")
    if not sep:
        file, key = "", body
    return file.strip(), key.strip(), fmt.strip() or ".3g"


def walk_key(data: Any, key: str) -> Any:
    """The value at a dotted KEY (see the module docstring) of parsed JSON/YAML data."""
    pick = _NUMBER_PICK.search(key)
    if pick:
        key = key[: pick.start()]
    value = data
    for match in _SEGMENT.finditer(key):
        bracket, plain = match.groups()
        part = plain if plain is not None else bracket
        if isinstance(value, list):
            if part.lstrip("-").isdigit():
                try:
                    value = value[int(part)]
                except IndexError:
                    raise SpecError(f"no item {part} in a list of {len(value)}") from None
                continue
            found = [
                item
                for item in value
                if isinstance(item, dict) and part in (item.get("label"), item.get("source"))
            ]
            if not found:
                raise SpecError(f"no list item labelled {part!r}")
            value = found[0]
        elif isinstance(value, dict):
            if part not in value:
                raise SpecError(f"no key {part!r} (there are: {', '.join(map(str, value))})")
            value = value[part]
        else:
            raise SpecError(f"{part!r} asked of a {type(value).__name__}")
    if pick:
        clauses = [[float(n) for n in _NUMBER.findall(c)] for c in str(value).split(";")]
        if pick.group(1) is not None:
            numbers = clauses[int(pick.group(1))] if int(pick.group(1)) < len(clauses) else []
        else:
            numbers = next((c for c in clauses if c), [])
        if not numbers:
            raise SpecError(f"no number in {value!r}")
        which = pick.group(2)
        if which in ("min", "max"):
            return min(numbers) if which == "min" else max(numbers)
        try:
            return numbers[int(which)]
        except IndexError:
            raise SpecError(f"no number #{which} in {value!r}") from None
    return value


def format_value(value: Any, fmt: str) -> str:
    """A value as the page shows it: numbers by the format spec (lists item by item), text as is,
    null (a metric that does not apply) as n/a."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if fmt.endswith("%"):
            return format(value, fmt)
        text = format(value, fmt)
        return text.replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")
    if isinstance(value, list):
        return ", ".join(format_value(v, fmt) for v in value)
    if isinstance(value, dict) and {"median", "min", "max"} <= value.keys():  # an ensemble
        if value["median"] is None:
            return "n/a"
        lo, mid, hi = (format_value(value[k], fmt) for k in ("min", "median", "max"))
        return mid if lo == hi else f"{mid} [{lo}, {hi}]"
    if isinstance(value, dict) and all(isinstance(v, int) for v in value.values()):  # statuses
        return ", ".join(f"{v} {k}" for k, v in value.items())
    if isinstance(value, dict):
        return ", ".join(f"{k} {format_value(v, fmt)}" for k, v in value.items())
    return str(value)


def _load_json(path: Path) -> Any:
    return json.loads(path.read_text())


def demo_value(text: str, root: Path | None = None) -> tuple[str, Path | None]:
    """What ``{demo}`text``` renders, and the file it read (None: no demo output at all)."""
    root = demo_dir() if root is None else root
    file, key, fmt = split_spec(text)
    if not file.endswith(".json"):
        raise SpecError(f"{text!r}: FILE:KEY with FILE a .json of the demo folder")
    path = root / file
    if not path.is_file():
        # a partial demo (one engine, BALANCECTL_DEMO_ENGINES) leaves some sections out
        return (NOT_IN_RUN if (root / "claims.json").is_file() else MISSING_DEMO), None
    return format_value(walk_key(_load_json(path), key), fmt), path


def bench_value(text: str, path: Path | None = None) -> tuple[str, Path | None]:
    path = bench_json_path() if path is None else path
    _, key, fmt = split_spec(text)
    if not path.is_file():
        return MISSING_BENCH, None
    return format_value(walk_key(_load_json(path), key), fmt), path


def scenario_value(text: str) -> tuple[str, Path]:
    from balancectl.paths import scenarios_dir
    from balancectl.scenario import load_scenario

    name, key, fmt = split_spec(text)
    path = scenarios_dir() / f"{name.removesuffix('.yaml')}.yaml"
    if not path.is_file():
        raise SpecError(f"{text!r}: no scenario {path}")
    data = load_scenario(path).scenario.model_dump(mode="json")
    return format_value(walk_key(data, key), fmt), path


def provenance(root: Path | None = None) -> str:
    """One sentence: which ``make demo`` run the page's figures come from (commit, date, time)."""
    root = demo_dir() if root is None else root
    claims = root / "claims.json"
    if not claims.is_file():
        return (
            "No `make demo` output was found when this page was built: every figure read from it "
            f"shows {MISSING_DEMO}. `make demo` runs every study and rebuilds the site with them."
        )
    data = _load_json(claims)
    commit, when, dirty = "unknown", "", ""
    from balancectl.paths import REPO_ROOT

    shown = root.resolve()
    shown = shown.relative_to(REPO_ROOT) if shown.is_relative_to(REPO_ROOT) else shown
    logs = sorted(root.glob("*/*/run.h5")) + sorted(root.glob("*/*/*/run.h5"))
    logs += sorted(set(root.rglob("run.h5")) - set(logs))  # every other depth (engines, seeds)
    if logs:
        try:
            import h5py

            with h5py.File(logs[0], "r") as f:
                commit = str(f.attrs.get("git_commit", "unknown"))[:12]
                when = str(f.attrs.get("created_utc", ""))
                dirty = (
                    " (with uncommitted changes)" if str(f.attrs.get("git_dirty")) == "True" else ""
                )
        except (OSError, ImportError):
            pass
    engines = ", ".join(data.get("engines", []))
    return (
        f"The figures on this page are read, when the site is built, from the `make demo` run in "
        f"`{shown}` (commit `{commit}`{dirty}{', runs from ' + when if when else ''}; engines "
        f"{engines}; the last pass took {data.get('wall_time_min', 0):g} min, cached runs "
        "included). Inputs (rates, gains, pushes) are read from the scenario files."
        + _staleness(logs)
    )


def _staleness(logs: list[Path]) -> str:
    """A sentence when some of the demo's logs were made by other code than this checkout's (their
    /provenance code_sha256, the run cache's code digest, differs from this code's): the run
    cache keeps logs across commits of the same code, so the commit above says not all."""
    if not logs:
        return ""
    try:
        import h5py

        from balancectl.log import schema
        from balancectl.log.provenance import code_digest

        now = code_digest()
        other = 0
        for path in logs:
            with h5py.File(path, "r") as f:
                group = f.get(schema.PROVENANCE_GROUP)
                made = group.attrs.get("code_sha256") if group is not None else None
                other += str(made) != now
    except (OSError, ImportError):
        return ""
    if not other:
        return " Every log was made by this checkout's code."
    return (
        f" {other} of its {len(logs)} logs were made by other code than this checkout's (their"
        " code digest differs): `make demo` runs those again."
    )


def bench_provenance(path: Path | None = None) -> str:
    path = bench_json_path() if path is None else path
    if not path.is_file():
        return (
            "No `make bench` output (`results/bench.json`) was found when this page was built: "
            f"every figure read from it shows {MISSING_BENCH}. Measure on a quiet machine."
        )
    data = _load_json(path)
    load = data.get("load_average", {})
    return (
        f"The timings on this page are read from `{path}` (`make bench`, "
        f"{data.get('cpu_count', '?')} core(s), load average {load.get('start', '?')} at the "
        f"start, {load.get('end', '?')} at the end)."
    )


def outputs_signature() -> str:
    """Which outputs a page read: the demo folder and bench file, and when each was last written
    (a page read under another signature is read again: a demo run, or a build without it)."""

    def stamp(path: Path) -> str:
        return f"{path}@{path.stat().st_mtime_ns}" if path.is_file() else f"{path}@absent"

    return stamp(demo_claims_path()) + "|" + stamp(bench_json_path())


def _note_outputs(env: Any) -> None:
    if not hasattr(env, "balancectl_outputs"):
        env.balancectl_outputs = {}
    env.balancectl_outputs[env.docname] = outputs_signature()


def _outdated(app: Any, env: Any, added: Any, changed: Any, removed: Any) -> list[str]:
    now = outputs_signature()
    seen = getattr(env, "balancectl_outputs", {})
    return [doc for doc, sig in seen.items() if sig != now and doc in env.found_docs]


def _purge(app: Any, env: Any, docname: str) -> None:
    getattr(env, "balancectl_outputs", {}).pop(docname, None)


def _merge(app: Any, env: Any, docnames: Any, other: Any) -> None:
    if not hasattr(env, "balancectl_outputs"):
        env.balancectl_outputs = {}
    env.balancectl_outputs.update(getattr(other, "balancectl_outputs", {}))


def _make_role(getter: Any) -> Any:
    from docutils import nodes

    def role(name, rawtext, text, lineno, inliner, options=None, content=None):  # noqa: ANN001
        env = inliner.document.settings.env
        _note_outputs(env)
        try:
            value, path = getter(text)
        except SpecError as exc:
            msg = inliner.reporter.warning(f"{{{name}}}`{text}`: {exc}", line=lineno)
            return [inliner.problematic(rawtext, rawtext, msg)], [msg]
        if path is not None:
            env.note_dependency(str(path))
        else:
            env.note_dependency(str(demo_claims_path()))  # re-read once the demo has run
        node = nodes.inline(value, value, classes=["demo-value", f"demo-{name}"])
        if value in (MISSING_DEMO, MISSING_BENCH, NOT_IN_RUN):
            node["classes"].append("demo-missing")
        return [node], []

    return role


def _paper_role(name, rawtext, text, lineno, inliner, options=None, content=None):  # noqa: ANN001
    """``{paper}`K_oF = 10``` -- a value as the paper prints it (cited, not measured)."""
    from docutils import nodes

    return [nodes.inline(text, text, classes=["paper-value"])], []


def _directives() -> dict[str, Any]:
    import shutil

    from docutils import nodes
    from docutils.parsers.rst import Directive, directives

    class DemoSource(Directive):
        """A paragraph naming the run the page's figures come from."""

        def run(self):  # noqa: ANN202
            env = self.state.document.settings.env
            env.note_dependency(str(demo_claims_path()))
            _note_outputs(env)
            text = provenance()
            return [nodes.note("", *self._parse(text))]

        def _parse(self, text: str) -> list:
            from docutils.statemachine import StringList

            box = nodes.container()
            self.state.nested_parse(StringList([text]), self.content_offset, box)
            return list(box.children)

    class BenchSource(DemoSource):
        def run(self):  # noqa: ANN202
            self.state.document.settings.env.note_dependency(str(bench_json_path()))
            _note_outputs(self.state.document.settings.env)
            return [nodes.note("", *self._parse(bench_provenance()))]

    class DemoFigure(DemoSource):
        """``demo-figure`` PATH (relative to the demo folder), the caption as content."""

        required_arguments = 1
        has_content = True
        option_spec = {"width": directives.unchanged}

        def run(self):  # noqa: ANN202
            env = self.state.document.settings.env
            rel = self.arguments[0]
            src = demo_dir() / rel
            _note_outputs(env)
            env.note_dependency(str(src if src.is_file() else demo_claims_path()))
            caption = " ".join(self.content) or rel
            if not src.is_file():
                text = (
                    f"*Figure `results/demo/{rel}` ({caption.rstrip('.')}): written by "
                    "`make demo`, not present when this site was built.*"
                )
                return self._parse(text)
            dest = Path(env.srcdir) / "_generated" / "demo" / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            if not dest.is_file() or dest.read_bytes() != src.read_bytes():
                shutil.copyfile(src, dest)
            image = nodes.image(uri=f"/_generated/demo/{rel}", alt=caption)
            if "width" in self.options:
                image["width"] = self.options["width"]
            figure = nodes.figure("", image)
            cap = self._parse(caption + f" (`results/demo/{rel}`)")
            if cap and isinstance(cap[0], nodes.paragraph):
                figure += nodes.caption("", "", *cap[0].children)
            return [figure]

    return {"demo-source": DemoSource, "bench-source": BenchSource, "demo-figure": DemoFigure}


# --- Sphinx hook ---------------------------------------------------------------------------------


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:  # unchanged files keep Sphinx's cache valid
        path.write_text(text)


def generate(out_dir: Path) -> list[Path]:
    """Write the generated pages into ``out_dir``; return their paths."""
    from balancectl.scenario import json_schema

    out_dir.mkdir(parents=True, exist_ok=True)
    pages = {
        "scenario_keys.md": scenario_markdown(json_schema()),
        "log_layout.md": log_markdown(),
        "cli.md": cli_markdown(),
        **{
            f"claims_{paper}.md": claims_markdown(paper, demo_claims_path())
            for paper in PAPER_SOURCES
        },
    }
    paths = []
    for name, text in pages.items():
        _write(out_dir / name, text)
        paths.append(out_dir / name)
    return paths


def _on_builder_inited(app: Any) -> None:
    generate(Path(app.srcdir) / "_generated")


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _on_builder_inited)
    app.connect("env-get-outdated", _outdated)
    app.connect("env-purge-doc", _purge)
    app.connect("env-merge-info", _merge)
    app.add_role("demo", _make_role(demo_value))
    app.add_role("bench", _make_role(bench_value))
    app.add_role("scenario", _make_role(scenario_value))
    app.add_role("paper", _paper_role)
    for name, directive in _directives().items():
        app.add_directive(name, directive)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
