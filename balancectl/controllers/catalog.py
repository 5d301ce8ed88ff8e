"""What ``balancectl controllers list|show`` prints: every registered controller (built-in or a
plug-in's, balancectl/plugins.py) with where it comes from, and one controller's settings keys,
declared signals and figures, all read from the registry and the settings models (nothing here
names a controller)."""

from __future__ import annotations

from typing import Any

from balancectl import plugins, signals
from balancectl.controllers import CONTROLLERS, controller_class, unknown_controller
from balancectl.errors import PluginError


def _first_line(doc: str | None) -> str:
    lines = [line.strip() for line in (doc or "").strip().splitlines()]
    return lines[0] if lines else ""


def controller_rows() -> dict[str, Any]:
    """``controllers``: one row per registered type (type, distribution, version, actuation
    (the class's, its module imported now; ``unavailable: <error>`` when that fails), settings
    model and the first line of its docstring); ``unavailable``: the plug-ins that could not
    be loaded, with why."""
    rows = []
    for type_name, entry in CONTROLLERS.items():
        origin = plugins.origin(plugins.CONTROLLERS_GROUP, type_name)
        try:
            actuation = str(controller_class(type_name).actuation)
        except Exception as exc:  # a plug-in's class module may fail in any way
            cause = exc.__cause__ if isinstance(exc, PluginError) and exc.__cause__ else exc
            actuation = f"unavailable: {plugins.describe_error(cause)}"
        rows.append(
            {
                "type": type_name,
                "distribution": origin.distribution,
                "version": origin.version,
                "entry_point": f"{origin.name} = {origin.value}" if origin.value else None,
                "actuation": actuation,
                "settings": f"{entry.settings.__module__}.{entry.settings.__qualname__}",
                "class": f"{entry.module}.{entry.class_name}",
                "description": _first_line(entry.settings.__doc__),
            }
        )
    broken = [
        {"type": name, "reason": plugins.unavailable(group, name)}
        for (group, name) in plugins.UNAVAILABLE
        if group == plugins.CONTROLLERS_GROUP
    ]
    return {"controllers": rows, "unavailable": broken}


def format_rows(data: dict[str, Any]) -> str:
    """The text table of :func:`controller_rows`."""
    head = ("TYPE", "PACKAGE", "VERSION", "ACTUATION", "DESCRIPTION")
    table = [head] + [
        (r["type"], r["distribution"], r["version"], r["actuation"], r["description"])
        for r in data["controllers"]
    ]
    widths = [max(len(row[k]) for row in table) for k in range(len(head) - 1)]
    lines = [
        "  ".join(f"{cell:<{w}}" for cell, w in zip(row[:-1], widths, strict=True)) + "  " + row[-1]
        for row in table
    ]
    lines += [f"unavailable: {b['reason']}" for b in data["unavailable"]]
    return "\n".join(line.rstrip() for line in lines)


def controller_detail(type_name: str) -> dict[str, Any]:
    """One controller: its row of :func:`controller_rows`, its settings keys (dotted key, type,
    default, description, from the settings model's JSON schema), its declared signals (name,
    units, shape, description), figures and compare overlays."""
    if type_name not in CONTROLLERS:
        raise unknown_controller(type_name)
    row = next(r for r in controller_rows()["controllers"] if r["type"] == type_name)
    settings = CONTROLLERS[type_name].settings
    declared = signals.declared().get(type_name)
    return {
        **row,
        "settings_doc": (settings.__doc__ or "").strip(),
        "keys": settings_keys(settings.model_json_schema()),
        "signals": [
            {
                "name": s.name,
                "units": s.units,
                "shape": list(s.shape) if s.shape is not None else None,
                "description": s.description,
            }
            for s in (declared.signals if declared else ())
        ],
        "plots": [
            {"name": p.name, "signals": list(p.signals)}
            for p in (declared.plots if declared else ())
        ],
        "overlays": [
            {"name": o.name, "signal": o.signal, "units": o.units, "title": o.title}
            for o in (declared.overlays if declared else ())
        ],
    }


def settings_keys(schema: dict[str, Any]) -> list[dict[str, Any]]:
    """Dotted key, type, default and description of every key of a settings model's JSON
    schema, nested models walked into (their own key listed too)."""
    defs = schema.get("$defs", {})

    def resolve(node: dict[str, Any]) -> dict[str, Any]:
        while "$ref" in node:
            extra = {k: v for k, v in node.items() if k != "$ref"}
            node = {**defs[node["$ref"].rsplit("/", 1)[-1]], **extra}
        return node

    def type_text(node: dict[str, Any]) -> str:
        node = resolve(node)
        if "const" in node:
            return repr(node["const"])
        if "enum" in node:
            return " | ".join(map(repr, node["enum"]))
        for union in ("anyOf", "oneOf"):
            if union in node:
                return " | ".join(type_text(alt) for alt in node[union])
        if node.get("type") == "array":
            items = node.get("items")
            n = node.get("minItems") if node.get("minItems") == node.get("maxItems") else None
            inner = type_text(items) if isinstance(items, dict) else "any"
            return f"list of {inner}" + (f" ({n})" if n is not None else "")
        if "properties" in node:
            return "mapping"
        return str(node.get("type", "any"))

    rows: list[dict[str, Any]] = []

    def walk(node: dict[str, Any], prefix: str) -> None:
        for key, prop in node.get("properties", {}).items():
            resolved = resolve(prop)
            alternatives = [resolve(a) for a in resolved.get("anyOf", [])]
            nested = [a for a in [resolved, *alternatives] if "properties" in a]
            rows.append(
                {
                    "key": prefix + key,
                    "type": type_text(prop),
                    "default": resolved.get("default"),
                    "required": key in node.get("required", []),
                    "description": prop.get("description") or resolved.get("description", ""),
                }
            )
            for sub in nested[:1]:
                walk(sub, f"{prefix}{key}.")

    walk(schema, "")
    return rows


def format_detail(d: dict[str, Any]) -> str:
    """The text of :func:`controller_detail`."""
    out = [
        f"{d['type']}: {d['description']}",
        f"  from {d['distribution']} {d['version']}"
        + (f" (entry point {d['entry_point']})" if d["entry_point"] else ""),
        f"  actuation: {d['actuation']}",
        f"  settings model: {d['settings']}; class: {d['class']}",
        "",
        "settings keys (controller.<key>):",
    ]
    for k in d["keys"]:
        default = "required" if k["required"] else f"default {k['default']!r}"
        out.append(f"  {k['key']}  [{k['type']}; {default}]  {k['description']}")
    out += ["", "signals (/controller/<name> in the log):"]
    out += [
        f"  {s['name']} [{s['units']}]"
        + (f" shape {tuple(s['shape'])}" if s["shape"] is not None else "")
        + f"  {s['description']}"
        for s in d["signals"]
    ] or ["  (none declared)"]
    out += ["", "plots (balancectl plot):"]
    out += [f"  {p['name']}: draws {', '.join(p['signals'])}" for p in d["plots"]] or [
        "  (none declared)"
    ]
    out += ["", "compare overlays (balancectl compare):"]
    out += [f"  {o['name']}: {o['signal']} [{o['units']}] {o['title']}" for o in d["overlays"]] or [
        "  (none declared)"
    ]
    return "\n".join(out)
