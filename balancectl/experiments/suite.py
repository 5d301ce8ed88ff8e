"""Suite files of ``balancectl scorecard``: the base scenario of each stance, the controllers'
named presets and the trials, every run of the scorecard resolved from them.

    from balancectl.experiments.suite import load_suite
    suite = load_suite("scenarios/suites/balance.yaml")    # SuiteError: file:line key: message
    presets = suite.controllers_named(["classical", "ramv"])
    runs = suite.resolve(presets, engines=["pybullet"])   # every trial's scenario, validated

A suite file (YAML; every path relative to the file)::

    name: balance
    stances:                          # the base scenario of each stance, with overrides
      two_feet: {scenario: ../stand.yaml, set: {stop.max_joint_error: 3.0}}
    controllers:                      # name -> scenario overrides (KEY: YAML value)
      classical: {controller: {type: momentum, variant: classical}}
    trials:                           # name -> a trial
      stand: {stance: two_feet, duration: 3.0}
      push_forward:
        stance: two_feet
        duration: 3.0
        max_push: {link: torso, direction: x, duration: 0.1, t_start: 1.0, high: 160, tol: 5}
      roll_toe:
        stance: two_feet
        duration: 3.0
        set: {initial_state.foot_roll: {feet: both, edge: toe, angle_deg: 3, rate_deg_s: 10}}
        ensemble: 3                   # seeds 0..2, each with its perturbation of q_j(0)
        perturbation: 1.0e-3

Every override is ``KEY: value`` with ``KEY`` a dotted scenario key (``--set``'s), its value any
YAML value (a mapping replaces the key's whole block, as ``--set 'controller={...}'`` does). A
trial's scenario is its stance's file with, in order, the stance's ``set``, the trial's
``duration`` and ``set``, the controller's preset, the plant engine (``plant.engine``) and, for an
ensemble member, ``seed`` and ``initial_state.perturbation``. A ``max_push`` trial is a search of
:func:`balancectl.experiments.maxpush.max_push` on that scenario (its pushes replaced by the
search's). ``--controller NAME`` is a preset of the suite or a registered controller type (its
defaults: ``controller: {type: NAME}``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, model_validator

from balancectl.errors import ScenarioError
from balancectl.experiments.grid import value_text
from balancectl.fields import Integer, Number, SettingsModel
from balancectl.scenario.schema import InvalidScenarioError, ScenarioIssue

ENGINES = ("pybullet", "mujoco")
Overrides = dict[str, Any]  # dotted scenario key -> YAML value


class SuiteError(InvalidScenarioError):
    """A suite file (or a controller named for it) is unusable; every issue with file:line key."""


class StanceSpec(SettingsModel):
    """The base scenario of a stance."""

    scenario: str = Field(min_length=1, description="Scenario file (relative to the suite file).")
    set: Overrides = Field(default_factory=dict, description="Overrides KEY: value.")
    description: str = Field(default="", description="Free text.")


class MaxPushSpec(SettingsModel):
    """A max-push search (balancectl/experiments/maxpush.py): the largest push survived."""

    link: str = Field(default="torso", min_length=1, description="Link pushed.")
    direction: str = Field(default="x", description="x, -x, y, -y, ... or a,b,c (world axes).")
    duration: Number = Field(default=0.1, gt=0, description="Push duration [s].")
    t_start: Number = Field(default=1.0, ge=0, description="Push start [s].")
    low: Number = Field(default=0.0, ge=0, description="Lowest force tried [N].")
    high: Number = Field(default=400.0, gt=0, description="First upper force tried [N].")
    tol: Number = Field(default=2.0, gt=0, description="Bracket width to stop at [N].")
    max_force: Number = Field(default=3200.0, gt=0, description="Largest force tried [N].")
    verify: Integer = Field(default=3, ge=0, description="Trials above the bound (5 % apart).")

    @model_validator(mode="after")
    def _bounds(self) -> MaxPushSpec:
        if not self.low < self.high <= self.max_force:
            raise ValueError(
                f"need low < high <= max_force, got low {self.low:g}, high {self.high:g},"
                f" max_force {self.max_force:g}"
            )
        return self


class TrialSpec(SettingsModel):
    """One trial: a stance's scenario with overrides, run once, as an ensemble, or searched."""

    stance: str = Field(min_length=1, description="A stance of the suite's 'stances'.")
    duration: Number = Field(gt=0, description="Simulated time [s].")
    description: str = Field(default="", description="What the trial tests.")
    set: Overrides = Field(default_factory=dict, description="Overrides KEY: value.")
    ensemble: Integer = Field(default=1, ge=1, description="Seeded runs (seeds 0..N-1).")
    perturbation: Number = Field(
        default=0.0, ge=0, description="Ensemble: std dev of the q_j(0) perturbation [rad]."
    )
    max_push: MaxPushSpec | None = Field(
        default=None, description="Search the largest push survived (replaces the pushes)."
    )

    @model_validator(mode="after")
    def _ensemble_needs_perturbation(self) -> TrialSpec:
        if self.ensemble > 1 and not self.perturbation > 0:
            raise ValueError(
                f"ensemble {self.ensemble} needs perturbation > 0 [rad] (else the runs are"
                " identical)"
            )
        if self.ensemble > 1 and self.max_push is not None:
            raise ValueError("a max_push trial is one search, not an ensemble (ensemble: 1)")
        return self


class SuiteSpec(SettingsModel):
    """A suite file (module docstring)."""

    name: str = Field(min_length=1, description="Suite name (results/scorecard/<name>).")
    description: str = Field(default="", description="Free text.")
    stances: dict[str, StanceSpec] = Field(min_length=1, description="Stance -> base scenario.")
    controllers: dict[str, Overrides] = Field(
        default_factory=dict, description="Preset name -> scenario overrides."
    )
    trials: dict[str, TrialSpec] = Field(min_length=1, description="Trial name -> trial.")


def overrides_text(overrides: Mapping[str, Any]) -> list[str]:
    """``{KEY: value}`` -> ``["KEY=<value as JSON>", ...]`` (``--set`` strings, in order)."""
    return [f"{k}={value_text(v)}" for k, v in overrides.items()]


@dataclass(frozen=True)
class ControllerChoice:
    """A controller of the scorecard: its name, its overrides and where they come from."""

    name: str
    overrides: tuple[str, ...]
    type: str
    source: str  # "preset" or "type"


@dataclass(frozen=True)
class TrialRun:
    """One trial of one controller on one engine: the scenario file and the overrides of each
    member (one unless an ensemble), and the max-push search's parameters if any."""

    trial: str
    controller: str
    engine: str
    scenario: Path
    members: tuple[tuple[str, ...], ...]  # overrides of each run (an ensemble: one per seed)
    max_push: MaxPushSpec | None


@dataclass
class Suite:
    path: Path
    spec: SuiteSpec
    lines: dict[tuple[Any, ...], tuple[str, int | None]]

    @property
    def file(self) -> str:
        from balancectl.scenario.loader import display_path

        return display_path(self.path)

    def issue(self, path: tuple[Any, ...], message: str) -> ScenarioIssue:
        from balancectl.scenario.loader import dotted, locate

        file, line = locate(self.lines, path)
        return ScenarioIssue(file, line, dotted(path), message)

    def scenario_path(self, stance: str) -> Path:
        return Path(os.path.normpath(self.path.parent / self.spec.stances[stance].scenario))

    def controllers_named(self, names: Sequence[str]) -> list[ControllerChoice]:
        """The controllers ``--controller`` names: presets of the suite or registered controller
        types. Raises SuiteError (before anything runs) for an unknown name, a name given twice,
        or a preset whose controller type is not installed."""
        from balancectl.controllers import CONTROLLERS

        known = f"{sorted(self.spec.controllers)} or a registered controller type"
        known += f" {sorted(CONTROLLERS)}"
        if not names:
            why = f"name at least one --controller: a preset of the suite {known}"
            raise SuiteError([ScenarioIssue(self.file, None, "", why)])
        out: list[ControllerChoice] = []
        issues: list[ScenarioIssue] = []
        for name in names:
            if name in [c.name for c in out]:
                issues.append(ScenarioIssue(self.file, None, "", f"--controller {name!r} twice"))
                continue
            if name in self.spec.controllers:
                choice = self._preset(name, CONTROLLERS)
            elif name in CONTROLLERS:
                choice = ControllerChoice(
                    name, (f"controller={value_text({'type': name})}",), name, "type"
                )
            else:
                choice = ScenarioIssue(
                    self.file,
                    None,
                    "",
                    f"--controller {name!r}: unknown; a preset of {self.file} {known}",
                )
            if isinstance(choice, ControllerChoice):
                out.append(choice)
            else:
                issues.append(choice)
        if issues:
            raise SuiteError(issues)
        return out

    def _preset(self, name: str, registered: Any) -> ControllerChoice | ScenarioIssue:
        """The suite's preset ``name``, or the issue with it (no controller type, or one not
        among the ``registered`` types)."""
        preset = self.spec.controllers[name]
        ctype = _controller_type(preset)
        if ctype is None:
            return self.issue(
                ("controllers", name),
                "expected a controller block with its type (controller: {type: ...}"
                " or controller.type: ...)",
            )
        if ctype not in registered:
            return self.issue(
                ("controllers", name),
                f"controller type {ctype!r} is not installed (registered types:"
                f" {sorted(registered)}); install the package that provides it"
                " (e.g. plugins/balancectl-tsid for 'tsid') or leave this preset out",
            )
        return ControllerChoice(name, tuple(overrides_text(preset)), ctype, "preset")

    def resolve(
        self, controllers: Sequence[ControllerChoice], engines: Sequence[str]
    ) -> list[TrialRun]:
        """Every trial x controller x engine, each member's scenario loaded (validated). Raises
        SuiteError naming the trial (its line in the suite file) and the scenario's issues."""
        from balancectl.scenario import load_scenario

        runs, issues = [], []
        for tname, trial in self.spec.trials.items():
            stance = self.spec.stances[trial.stance]
            base = [*overrides_text(stance.set), f"duration={trial.duration!r}"]
            base += overrides_text(trial.set)
            for c in controllers:
                for engine in engines:
                    common = [*base, *c.overrides, f"plant.engine={engine}"]
                    if trial.ensemble > 1:
                        members = [
                            (
                                *common,
                                f"seed={i}",
                                f"initial_state.perturbation={trial.perturbation!r}",
                            )
                            for i in range(trial.ensemble)
                        ]
                    else:
                        members = [tuple(common)]
                    scenario = self.scenario_path(trial.stance)
                    try:
                        for m in members[:1]:  # the members differ by their seed only
                            load_scenario(scenario, list(m))
                    except ScenarioError as exc:
                        why = "; ".join(str(exc).splitlines())
                        issues.append(
                            self.issue(
                                ("trials", tname),
                                f"with controller {c.name!r} on {engine}: {why}",
                            )
                        )
                        continue
                    runs.append(
                        TrialRun(tname, c.name, engine, scenario, tuple(members), trial.max_push)
                    )
        if issues:
            raise SuiteError(issues)
        return runs


def _controller_type(preset: Mapping[str, Any]) -> str | None:
    block = preset.get("controller")
    if isinstance(block, Mapping) and isinstance(block.get("type"), str):
        return block["type"]
    t = preset.get("controller.type")
    return t if isinstance(t, str) else None


def load_suite(path: str | os.PathLike[str]) -> Suite:
    """Read and check a suite file (module docstring). Raises SuiteError with every issue as
    file:line key: message: the schema, an unknown stance, a stance's scenario that is missing
    or invalid (with its own file:line), a trial's push search on a run too short for it."""
    path = Path(path)
    spec, lines = _read_spec(path)
    suite = Suite(path.resolve(), spec, lines)
    issues = [*_stance_issues(suite), *_trial_issues(suite)]
    for pname, preset in spec.controllers.items():
        if not preset:
            issues.append(suite.issue(("controllers", pname), "expected overrides KEY: value"))
    if issues:
        raise SuiteError(issues)
    return suite


def _read_spec(path: Path) -> tuple[SuiteSpec, dict[tuple[Any, ...], tuple[str, int | None]]]:
    """The suite file's schema-checked spec and its lines; SuiteError for the schema's issues."""
    from balancectl.scenario import parse_yaml
    from balancectl.scenario.loader import display_path, dotted, locate
    from balancectl.scenario.yaml_reader import read_capped

    file = display_path(path)
    text = read_capped(path, file)
    data, lines = parse_yaml(text, file)
    if not isinstance(data, dict):
        got = "an empty file" if data is None else type(data).__name__
        raise SuiteError(
            [ScenarioIssue(file, lines[()][1], "", f"expected a mapping (a suite), got {got}")]
        )
    try:
        return SuiteSpec.model_validate(data), lines
    except ValidationError as exc:
        issues = []
        for error in exc.errors():
            loc = tuple(p for p in error["loc"] if p != "[key]")
            where = locate(lines, loc)
            issues.append(ScenarioIssue(*where, dotted(loc), _message(error, loc)))
        issues.sort(key=lambda i: i.line or 0)
        raise SuiteError(issues) from exc


def _stance_issues(suite: Suite) -> list[ScenarioIssue]:
    """A stance whose scenario file is missing, or invalid with the stance's overrides."""
    from balancectl.scenario import load_scenario
    from balancectl.scenario.loader import display_path

    issues = []
    for sname, stance in suite.spec.stances.items():
        scenario = suite.scenario_path(sname)
        if not scenario.is_file():
            issues.append(
                suite.issue(
                    ("stances", sname, "scenario"),
                    f"no such scenario file {display_path(scenario)} (relative to the suite file)",
                )
            )
            continue
        try:
            load_scenario(scenario, overrides_text(stance.set))
        except ScenarioError as exc:
            why = "; ".join(str(exc).splitlines())
            issues.append(suite.issue(("stances", sname), f"invalid base scenario: {why}"))
    return issues


def _trial_issues(suite: Suite) -> list[ScenarioIssue]:
    """A trial of an unknown stance, or whose push search ends after the run or has a bad
    direction."""
    from balancectl.experiments.maxpush import parse_direction

    spec, issues = suite.spec, []
    for tname, trial in spec.trials.items():
        if trial.stance not in spec.stances:
            issues.append(
                suite.issue(
                    ("trials", tname, "stance"),
                    f"unknown stance {trial.stance!r}; the suite's stances: {sorted(spec.stances)}",
                )
            )
        mp = trial.max_push
        if mp is None:
            continue
        if mp.t_start + mp.duration > trial.duration:
            issues.append(
                suite.issue(
                    ("trials", tname, "max_push"),
                    f"the push ({mp.duration:g} s at t = {mp.t_start:g} s) ends after the run"
                    f" (duration {trial.duration:g} s)",
                )
            )
        try:
            parse_direction(mp.direction)
        except ScenarioError as exc:
            issues.append(suite.issue(("trials", tname, "max_push", "direction"), str(exc)))
    return issues


def _message(error: Any, loc: tuple[Any, ...]) -> str:
    kind = error["type"]
    if kind == "missing":
        return "required key missing"
    if kind == "extra_forbidden":
        valid = _valid_keys(loc[:-1])
        return f"unknown key {loc[-1]!r}" + (f"; valid keys: {valid}" if valid else "")
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping, got {type(error.get('input')).__name__}"
    msg = str(error["msg"])
    return msg.removeprefix("Value error, ")


def _valid_keys(parent: tuple[Any, ...]) -> list[str]:
    """The keys of the model at ``parent`` (a path into a suite file), [] if not a model."""
    from typing import get_args, get_origin

    tp: Any = SuiteSpec
    expect_key = False
    for part in parent:
        if expect_key:  # the name of a stance, trial or preset
            expect_key = False
            continue
        if (
            not (isinstance(tp, type) and issubclass(tp, SettingsModel))
            or part not in tp.model_fields
        ):
            return []
        tp = tp.model_fields[part].annotation
        args = [a for a in get_args(tp) if a is not type(None)]
        if get_origin(tp) is dict:
            tp, expect_key = get_args(tp)[1], True
        elif args and get_origin(tp) is not dict and len(args) == 1:
            tp = args[0]
    if isinstance(tp, type) and issubclass(tp, SettingsModel) and not expect_key:
        return list(tp.model_fields)
    return []
