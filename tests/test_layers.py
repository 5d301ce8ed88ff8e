"""The package's imports, read with ``ast`` from the source (every import statement, at module level
or inside a function): no module outside ``balancectl/studies/`` and ``balancectl/demo.py`` imports
a study; no import runs up the documented layer order (:data:`LAYERS`, docs/contributing.md) but
the one allowed arrow; no two packages import each other and no package cycle exists;
no module imports another module's private name; and no import circle between modules."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "balancectl"
STUDY_USERS = ("balancectl.studies", "balancectl.demo")  # the only importers of a study


def _modules() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package's __init__)."""
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        mods[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return mods


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(encoding="utf-8")) for name, (path, _) in MODULES.items()}


def _imports(name: str) -> set[tuple[str, str | None]]:
    """(module imported, name taken from it or None) for every import statement of ``name``."""
    is_pkg = MODULES[name][1]
    here = name if is_pkg else name.rsplit(".", 1)[0]
    found: set[tuple[str, str | None]] = set()
    for node in ast.walk(TREES[name]):
        if isinstance(node, ast.Import):
            found |= {(a.name, None) for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = here.split(".")[: len(here.split(".")) - node.level + 1]
                base = ".".join([*up, *([node.module] if node.module else [])])
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.add((sub, None) if sub in MODULES else (base, a.name))
    return {(m, n) for m, n in found if m == "balancectl" or m.startswith("balancectl.")}


def _edges() -> dict[str, set[str]]:
    """Module -> the balancectl modules it imports (not its own ancestor packages, which any
    import of it runs first)."""
    edges = {}
    for name in MODULES:
        targets = {m for m, _ in _imports(name) if m in MODULES}
        edges[name] = {m for m in targets if m != name and not name.startswith(m + ".")}
    return edges


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` (a path that returns to its start), or []."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(node: str, stack: list[str]) -> list[str]:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt, [*stack, nxt])):
                return found
        state[node] = 2
        return []

    for start in sorted(graph):
        if start not in state and (found := visit(start, [start])):
            return found
    return []


def test_the_walk_sees_the_imports_it_checks():
    """The walk finds imports at module level and inside functions (demo -> studies, the CLI's
    lazy imports), so that the checks below cannot pass on an empty graph."""
    edges = _edges()
    assert len(MODULES) > 80
    assert "balancectl.studies.nava2016" in edges["balancectl.demo"]
    assert "balancectl.experiments.compare" in edges["balancectl.cli.analysis"]  # in a function


def test_no_module_outside_the_studies_and_the_demo_imports_a_study():
    bad = [
        f"{name} imports {target}"
        for name, targets in _edges().items()
        for target in targets
        if _layer(target) == "studies" and not name.startswith(STUDY_USERS)
    ]
    assert bad == []


def test_the_packages_form_no_cycle():
    """Layers (scenario, model, controllers, sim, runner, log, analysis, experiments, cli, studies,
    demo, ...) import one way: the package graph has no cycle, so no two packages import each
    other."""
    graph: dict[str, set[str]] = {}
    for name, targets in _edges().items():
        graph.setdefault(_layer(name), set()).update(
            _layer(t) for t in targets if _layer(t) != _layer(name)
        )
    assert _cycle(graph) == []


def test_no_import_circle_between_modules():
    assert _cycle(_edges()) == []


# The documented layer order (docs/contributing.md), lowest first: a module imports only from
# its own package or from a lower layer. Several layers on one line are side by side: none
# imports another.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "fields", "engine_options", "version"),  # vocabulary: no balancectl import
    ("plugins", "stops"),  # the entry-point scan; the runs a signal may stop
    ("paths",),  # the folders, and the robots (plug-ins' too)
    ("outputs", "signals"),  # atomic writes; what a controller declares (fields only)
    ("scenario",),  # YAML -> Scenario
    ("model",),  # the robot: URDF, Pinocchio
    ("controllers",),  # model + state -> command
    ("sim",),  # the plants (engines), the actuator, initial states
    ("log",),  # the HDF5 log: writer, reader, schema
    ("analysis",),  # from logs alone: metrics, figures, linearisation, render
    ("runner",),  # the loop: plant -> controller -> actuation -> log (and its metrics)
    ("experiments",),  # what runs the runner: engine, table, compare, sweep, max-push, cache
    ("report", "viz"),  # the HTML pages; the 3-D replay
    ("cli", "studies"),  # the commands; the papers' studies (neither imports the other)
    ("demo", "api"),  # make demo's driver; the Python API of ``import balancectl``
    ("balancectl",),  # the package's __init__ (the API's names on first use)
)
RANK = {layer: i for i, names in enumerate(LAYERS) for layer in names}


def _allowed_upward(name: str, target: str) -> bool:
    """The documented arrows against the order: the scenario schema's controller block is
    the union of the controllers' settings models, taken from their registry
    (``controllers/__init__.py``) and the light ``*_settings.py`` modules (pydantic models, no
    controller class, no model), so that a controller added to the registry is a scenario
    block without the scenario layer naming it."""
    return name.startswith("balancectl.scenario") and (
        target == "balancectl.controllers"
        or (target.startswith("balancectl.controllers.") and target.endswith("_settings"))
        or target == "balancectl.sim.engines"  # the engines' names (no engine is imported)
    )


def test_every_layer_has_a_place_in_the_order():
    """A new package or top-level module is given its layer here (and in the docs) first."""
    assert {_layer(m) for m in MODULES} - set(RANK) == set()


def test_no_import_runs_up_the_layers():
    """Every import (module level or in a function) is of the module's own package or of a lower
    layer, or is the scenario schema's import of the controllers' registry and settings models."""
    up = sorted(
        f"{name} imports {target}"
        for name, targets in _edges().items()
        for target in targets
        if _layer(target) != _layer(name)
        and RANK[_layer(target)] >= RANK[_layer(name)]
        and not _allowed_upward(name, target)
    )
    assert up == []


def test_the_layer_check_sees_an_upward_import():
    """The check above on made-up edges: a controller importing the runner, the log importing
    an experiment, the CLI importing a study (side by side) are found; the allowed arrow and a
    downward import are not."""
    made_up = {
        ("balancectl.controllers.momentum", "balancectl.runner"): True,
        ("balancectl.log.reader", "balancectl.experiments.cache"): True,
        ("balancectl.cli.main", "balancectl.studies.runs"): True,
        ("balancectl.scenario.schema", "balancectl.controllers.momentum"): True,
        ("balancectl.scenario.schema", "balancectl.controllers.ramv_settings"): False,
        ("balancectl.runner", "balancectl.log.writer"): False,
    }
    for (name, target), upward in made_up.items():
        found = RANK[_layer(target)] >= RANK[_layer(name)] and not _allowed_upward(name, target)
        assert found == upward, (name, target)


# Private names imported across modules before this test, in packages other owners are reworking
# (issue 22's controllers and log items, issue 20's scenario items); nothing may join them.
KNOWN_PRIVATE = {
    "balancectl.controllers.momentum_raw imports balancectl.model.pinocchio_model._LWA",
    "balancectl.controllers.ramv_raw imports balancectl.model.pinocchio_model._LWA",
}


def _compiled(module: str, name: str) -> bool:
    """``module.name`` is a C extension (``_state_kernel``: a module, not a private helper)."""
    folder = PACKAGE.parent.joinpath(*module.split("."))
    return any(folder.glob(f"{name}.*.so")) or (folder / f"{name}.pyi").is_file()


def test_no_module_imports_another_modules_private_name():
    """No ``from x import _name`` across modules (a C extension module is not a private name);
    the experiments (compare, sweep, max-push, the engine, the table) none at all."""
    bad = {
        f"{name} imports {target}.{taken}"
        for name in MODULES
        for target, taken in _imports(name)
        if taken is not None
        and taken.startswith("_")
        and not taken.startswith("__")
        and not _compiled(target, taken)
    }
    assert bad - KNOWN_PRIVATE == set()
    assert not any(".experiments." in b or ".studies." in b for b in bad)


def _defined(name: str) -> list[str]:
    """The modules that define a function or method ``name``."""
    return sorted(
        module
        for module, tree in TREES.items()
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef) and node.name == name
    )


def _calling(name: str, package: str) -> list[str]:
    """The modules of ``package`` that call something named ``name``."""
    found = set()
    for module, tree in TREES.items():
        if not module.startswith(package):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
                if called == name:
                    found.add(module)
    return sorted(found)


def test_one_engine_and_one_table_for_compare_sweep_and_max_push():
    """One definition each: the table outputs (rich, CSV, JSON) live in experiments/table.py only;
    processes and Dask clusters are started in experiments/engine.py only; compare, sweep (its
    points) and max-push all import that engine."""
    for method in ("to_rich", "to_csv_text", "to_json_data"):
        assert _defined(method) == ["balancectl.experiments.table"], method
    for pool in ("ProcessPoolExecutor", "LocalCluster", "Process"):
        assert _calling(pool, "balancectl.experiments") in ([], ["balancectl.experiments.engine"])
    assert _calling("LocalCluster", "balancectl.experiments") == ["balancectl.experiments.engine"]
    edges = _edges()
    for user in ("compare", "points", "maxpush", "sweep"):
        assert "balancectl.experiments.engine" in edges[f"balancectl.experiments.{user}"], user
    assert "balancectl.experiments.engine" in edges["balancectl.studies.runs"]  # the demo's
