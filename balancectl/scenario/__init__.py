"""Scenario files: the pydantic schema, the strict YAML loader and ``--set`` overrides.

    from balancectl.scenario import load_scenario
    loaded = load_scenario("scenarios/push_forward.yaml", ["pushes.0.force=[60,0,0]"])
    loaded.scenario.controller.type, loaded.scenario.steps_per_control, loaded.resolved_yaml()

Every problem is raised as one ``InvalidScenarioError`` (a ``ScenarioError``) whose ``issues``
read ``file:line key: message``.
"""

from balancectl.scenario.loader import (
    LoadedScenario,
    StrictLoader,
    load_scenario,
    parse_yaml,
    validate_files,
)
from balancectl.scenario.overrides import apply_overrides, parse_override
from balancectl.scenario.schema import (
    InvalidScenarioError,
    Scenario,
    ScenarioIssue,
    check_length,
    json_schema,
)

__all__ = [
    "InvalidScenarioError",
    "LoadedScenario",
    "Scenario",
    "ScenarioIssue",
    "StrictLoader",
    "apply_overrides",
    "check_length",
    "json_schema",
    "load_scenario",
    "parse_override",
    "parse_yaml",
    "validate_files",
]
