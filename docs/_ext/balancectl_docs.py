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


def demo_claims_path() -> Path:
    """Where ``make demo`` leaves its claims (studies/report.py ``CLAIMS_JSON``)."""
    from balancectl.paths import results_dir
    from balancectl.studies.report import CLAIMS_JSON

    return results_dir() / "demo" / CLAIMS_JSON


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
    return {"parallel_read_safe": True, "parallel_write_safe": True}
