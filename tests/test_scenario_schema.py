"""Tests of balancectl.scenario.schema: defaults, cross-field checks, gains, JSON schema."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pydantic import BaseModel, ValidationError

from balancectl.errors import ScenarioError
from balancectl.scenario import schema
from balancectl.scenario.schema import (
    InvalidScenarioError,
    MomentumSettings,
    RamvSettings,
    Scenario,
    ScenarioIssue,
    check_length,
    json_schema,
)


@pytest.fixture(autouse=True)
def models(tmp_path, monkeypatch):
    """A models folder holding the robots 'icub' and 'ergocub' (a robot is just a YAML file)."""
    folder = tmp_path / "models"
    folder.mkdir()
    for robot in ("icub", "ergocub"):
        (folder / f"{robot}.yaml").write_text("{}\n")
    monkeypatch.setenv("BALANCECTL_MODELS", str(folder))
    return folder


def scenario(**fields: Any) -> dict[str, Any]:
    """The smallest valid scenario data, with ``fields`` on top."""
    return {"name": "t", "duration": 1.0, "controller": {"type": "posture_pd"}, **fields}


def messages(data: dict[str, Any]) -> list[tuple[tuple[Any, ...], str]]:
    """(location, message) of every validation error of ``data``."""
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    return [(e["loc"], e["msg"]) for e in info.value.errors()]


def test_minimal_scenario_gets_the_documented_defaults():
    """A scenario with only name, duration and controller type gets every documented default."""
    s = Scenario.model_validate(scenario())
    assert (s.robot, s.description, s.dt_sim, s.control_rate, s.seed) == (
        "icub",
        "",
        0.001,
        1000,
        0,
    )
    assert (s.stance.feet, s.stance.stance_contact, s.stance.swing_clearance) == (
        "both",
        "ground",
        0.05,
    )
    assert s.initial_state.posture == {} and s.initial_state.base_offset == [0, 0, 0]
    assert s.initial_state.foot_roll is None and s.initial_state.recentre_com is False
    assert s.references.com.type == "constant" and s.references.base_orientation.type == "constant"
    assert s.references.swing_foot is None
    assert s.controller.gains.kp is None and s.pushes == []
    assert (s.contact.mu, s.contact.restitution, s.contact.contact_stiffness) == (1.0, 0.0, None)
    assert (s.stop.min_base_height, s.stop.max_joint_error, s.stop.nonfinite) == (0.3, 1.5, True)
    assert (s.log.rate, s.log.path) == (1000.0, None)


def test_controller_type_selects_the_model_and_its_defaults():
    """'type' picks the controller model; momentum and ramv get their documented defaults."""
    momentum = Scenario.model_validate(scenario(controller={"type": "momentum"})).controller
    assert isinstance(momentum, MomentumSettings)
    assert (momentum.variant, momentum.qp_solver, momentum.regularization) == (
        "classical",
        "daqp",
        1e-6,
    )
    assert math.isclose(momentum.friction.mu, 1 / 3) and momentum.friction.f_min == 10.0
    assert math.isclose(momentum.friction.torsional_mu, 1 / 75)
    ramv = Scenario.model_validate(scenario(controller={"type": "ramv"})).controller
    assert isinstance(ramv, RamvSettings)
    assert (ramv.rav, ramv.damping, ramv.servo.kp, ramv.servo.kd) == (
        "reaction_null_space",
        1e-4,
        0.5,
        1.0,
    )


def test_every_model_forbids_unknown_keys():
    """Every pydantic model of the schema is declared with extra='forbid'."""
    models = [
        obj
        for obj in vars(schema).values()
        if isinstance(obj, type) and issubclass(obj, BaseModel) and obj is not BaseModel
    ]
    assert len(models) > 20
    assert all(m.model_config.get("extra") == "forbid" for m in models)


@pytest.mark.parametrize(
    ("dt_sim", "control_rate", "steps"),
    [(0.001, 1000, 1), (0.001, 500, 2), (0.0005, 1000, 2), (0.001, 100, 10), (0.002, 250, 2)],
)
def test_steps_per_control_is_the_whole_number_of_physics_steps(dt_sim, control_rate, steps):
    """steps_per_control = 1/(control_rate dt_sim), as an int; dt_control = steps * dt_sim."""
    s = Scenario.model_validate(scenario(dt_sim=dt_sim, control_rate=control_rate))
    assert s.steps_per_control == steps and isinstance(s.steps_per_control, int)
    assert math.isclose(s.dt_control, steps * dt_sim)


@pytest.mark.parametrize(
    ("control_rate", "ratio"), [(300, "3.33333"), (2000, "0.5"), (999, "1.001")]
)
def test_control_rate_that_does_not_divide_the_sim_rate_is_an_error(control_rate, ratio):
    """A control rate giving a fractional (or < 1) number of physics steps is rejected."""
    assert messages(scenario(control_rate=control_rate)) == [
        (
            ("control_rate",),
            f"{control_rate} Hz with dt_sim = 0.001 s gives 1/(control_rate dt_sim) = {ratio} "
            "physics steps per control tick; it must be a whole number >= 1",
        )
    ]


def test_log_rate_must_divide_the_sim_rate():
    """log.rate 300 Hz with a 1 kHz simulation is an error on log.rate; 250 Hz is fine."""
    (loc, message), *_ = messages(scenario(log={"rate": 300}))
    assert loc == ("log",) and message == "the log rate 300 Hz must divide the sim rate 1000 Hz"
    assert Scenario.model_validate(scenario(log={"rate": 250})).steps_per_log == 4


def test_welded_contact_needs_exactly_one_foot():
    """stance_contact 'welded' with feet 'both' is rejected; with one foot it is accepted."""
    assert messages(scenario(stance={"feet": "both", "stance_contact": "welded"})) == [
        (("stance",), "'welded' needs one stance foot (feet: left or right), got feet: both")
    ]
    s = Scenario.model_validate(scenario(stance={"feet": "left", "stance_contact": "welded"}))
    assert s.stance.stance_contact == "welded"


def test_unknown_robot_lists_the_available_robots(models):
    """A robot without models/<robot>.yaml is rejected with the list of valid names."""
    assert messages(scenario(robot="nao")) == [
        (
            ("robot",),
            "unknown robot 'nao'. Available robot names: ['ergocub', 'icub'] "
            f"(the *.yaml files in {models})",
        )
    ]
    assert Scenario.model_validate(scenario(robot="ergocub")).robot == "ergocub"


def test_default_robot_is_checked_too(models):
    """The default robot 'icub' is validated as well: without icub.yaml it is an error."""
    (models / "icub.yaml").unlink()
    (loc, message), *_ = messages(scenario())
    assert loc == ("robot",) and message.startswith("unknown robot 'icub'")


def momentum_gains(**gains: Any) -> dict[str, Any]:
    return scenario(controller={"type": "momentum", "gains": gains})


@pytest.mark.parametrize(
    ("gains", "expected"),
    [
        ({"kp_com": 50}, {"kp_com": 50.0}),
        ({"kp_com": [50, 50, 10]}, {"kp_com": [50.0, 50.0, 10.0]}),
        ({"ki_ang": 0}, {"ki_ang": 0.0}),
        ({"ki_ang": [0, 0, 0.5]}, {"ki_ang": [0.0, 0.0, 0.5]}),
        ({"kp_postural": [1, 2, 3, 4, 5]}, {"kp_postural": [1.0, 2.0, 3.0, 4.0, 5.0]}),
        ({"kbar_p": {"l_knee": 10, "r_knee": 12.5}}, {"kbar_p": {"l_knee": 10.0, "r_knee": 12.5}}),
    ],
)
def test_valid_gains_are_kept_as_numbers(gains, expected):
    """Scalars, 3-lists, zero integral gains, per-joint lists and joint mappings are accepted."""
    s = Scenario.model_validate(momentum_gains(**gains))
    dumped = s.controller.gains.model_dump(exclude_none=True)
    assert dumped == expected


@pytest.mark.parametrize(
    ("gains", "message"),
    [
        ({"kp_com": [50, -1]}, "expected 3 positive numbers, got [50, -1]"),
        ({"kp_com": [50, 50, -1]}, "expected 3 positive numbers, got [50, 50, -1]"),
        ({"kp_com": [1, 2, 3, 4]}, "expected 3 positive numbers, got [1, 2, 3, 4]"),
        ({"kp_com": [1, math.inf, 1]}, "expected 3 positive numbers, got [1, .inf, 1]"),
        ({"kp_com": 0}, "expected a positive number, got 0"),
        (
            {"kd_com": math.nan},
            "expected a positive number or a list of 3 positive numbers, got .nan",
        ),
        (
            {"kp_com": "abc"},
            "expected a positive number or a list of 3 positive numbers, got 'abc'",
        ),
        ({"kp_ang": True}, "expected a positive number or a list of 3 positive numbers, got true"),
        ({"ki_ang": -1}, "expected a nonnegative number, got -1"),
        ({"ki_ang": [0, -1, 0]}, "expected 3 nonnegative numbers, got [0, -1, 0]"),
        ({"kp_postural": []}, "expected a non-empty list of positive numbers, got []"),
        ({"kd_postural": [1, 0]}, "expected a list of positive numbers, got [1, 0]"),
        ({"kbar_d": {"l_knee": -2}}, "joint 'l_knee': expected a positive number, got -2"),
    ],
)
def test_invalid_gains_are_rejected_with_what_was_expected(gains, message):
    """A gain of the wrong length, sign, finiteness or type names the expected shape and value."""
    [(loc, text)] = messages(momentum_gains(**gains))
    assert loc == ("controller", "momentum", "gains", next(iter(gains)))
    assert text == message


def test_ramv_gains_have_their_own_lengths():
    """k_sw takes 6 numbers, k_pc 3; k_limits is a positive scalar."""
    ok = scenario(controller={"type": "ramv", "gains": {"k_sw": [1] * 6, "k_pc": [1, 2, 3]}})
    assert Scenario.model_validate(ok).controller.gains.k_sw == [1.0] * 6
    bad = scenario(controller={"type": "ramv", "gains": {"k_sw": [1, 2, 3], "k_limits": -1}})
    assert [m for _, m in messages(bad)] == [
        "expected 6 positive numbers, got [1, 2, 3]",
        "Input should be greater than 0",
    ]


def test_check_length_accepts_broadcasts_and_matching_lists():
    """check_length passes scalars, None, n-lists and mappings of known joints."""
    for value in (None, 3.0, [1.0, 2.0], {"a": 1.0}):
        check_length("controller.gains.kp_postural", value, 2, joint_names=["a", "b"])


def test_check_length_reports_the_wrong_length_and_unknown_joints():
    """A list of the wrong length, or an unknown joint name, raises an issue naming the key."""
    with pytest.raises(InvalidScenarioError) as info:
        check_length("controller.gains.kp_postural", [1.0, 2.0, 3.0], 2)
    assert str(info.value) == (
        "controller.gains.kp_postural: expected 2 numbers, one per controlled joint, "
        "got 3: [1.0, 2.0, 3.0]"
    )
    with pytest.raises(ScenarioError) as info:
        check_length("controller.gains.kbar_p", {"l_kne": 1.0}, 2, joint_names=["l_knee", "r"])
    assert str(info.value) == (
        "controller.gains.kbar_p: unknown joint 'l_kne'. Available joint names: ['l_knee', 'r']"
    )


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("duration", 0, "Input should be greater than 0"),
        ("duration", "abc", "expected a number, got 'abc'"),
        ("duration", True, "expected a number, got true"),
        ("seed", 1.5, "expected an integer, got 1.5"),
        ("name", "", "String should have at least 1 character"),
    ],
)
def test_top_level_numbers_are_strict(field, value, message):
    """Numbers reject strings and booleans (no silent coercion); bounds are enforced."""
    assert messages(scenario(**{field: value})) == [((field,), message)]


def test_foot_roll_angle_is_in_zero_to_thirty_degrees():
    """foot_roll.angle_deg accepts (0, 30] and rejects 0 and 31."""
    roll = {"feet": "left", "edge": "toe"}
    s = Scenario.model_validate(scenario(initial_state={"foot_roll": {**roll, "angle_deg": 30}}))
    assert s.initial_state.foot_roll.angle_deg == 30
    for angle in (0, 31):
        [(loc, _)] = messages(scenario(initial_state={"foot_roll": {**roll, "angle_deg": angle}}))
        assert loc == ("initial_state", "foot_roll", "angle_deg")


def test_issue_str_has_the_documented_form():
    """ScenarioIssue prints 'file:line key: message', '--set key: message' without a line."""
    assert str(ScenarioIssue("a.yaml", 3, "stop.rate", "bad")) == "a.yaml:3 stop.rate: bad"
    assert str(ScenarioIssue("--set", None, "seed", "bad")) == "--set seed: bad"
    assert str(ScenarioIssue("a.yaml", 1, "", "bad")) == "a.yaml:1: bad"
    error = InvalidScenarioError([ScenarioIssue("a", 1, "x", "m"), ScenarioIssue("a", 2, "y", "n")])
    assert isinstance(error, ScenarioError) and str(error) == "a:1 x: m\na:2 y: n"


def _properties(node: Any, where: str = "") -> list[tuple[str, dict[str, Any]]]:
    """Every (path, property schema) of a JSON schema."""
    found = []
    for name, prop in node.get("properties", {}).items():
        found.append((f"{where}.{name}", prop))
    for name, sub in node.get("$defs", {}).items():
        found.extend(_properties(sub, name))
    return found


def test_json_schema_describes_every_field_with_units():
    """json_schema() gives every property of every model a description; units are in brackets."""
    props = _properties(json_schema())
    assert len(props) > 80
    undocumented = [path for path, prop in props if not prop.get("description")]
    assert undocumented == []
    by_path = dict(props)
    assert "[s]" in by_path[".duration"]["description"]
    assert "[Hz]" in by_path[".control_rate"]["description"]
    assert "[N]" in by_path["Push.force"]["description"]
    assert json_schema()["properties"]["controller"]["discriminator"]["propertyName"] == "type"


def test_the_controller_block_is_the_registrys_union():
    """One registry: the scenario's controller union is CONTROLLERS' settings models, in order,
    each the settings_model of the class controller_class imports for it; a class that does not
    match its entry is refused by name."""
    import typing

    from balancectl.controllers import CONTROLLERS, ControllerType, controller_class

    field = Scenario.model_fields["controller"]
    members = typing.get_args(field.annotation)
    assert members == tuple(entry.settings for entry in CONTROLLERS.values())
    for type_name, entry in CONTROLLERS.items():
        cls = controller_class(type_name)
        assert cls.type_name == type_name and cls.settings_model is entry.settings
        assert entry.settings.model_fields["type"].annotation == typing.Literal[type_name]
    # the static union mypy reads (under TYPE_CHECKING, never run) names the same models
    import inspect
    import re

    static = re.search(
        r"if TYPE_CHECKING:\n\s+ControllerSettings = ([^\n]+)", inspect.getsource(schema)
    )
    assert static is not None
    names = [name.strip() for name in static.group(1).split("|")]
    # (the built-ins: an installed plug-in's model is in the registry, not in the static union)
    from balancectl.controllers import BUILTIN_CONTROLLERS

    assert names == [CONTROLLERS[name].settings.__name__ for name in BUILTIN_CONTROLLERS]
    wrong = ControllerType(RamvSettings, "balancectl.controllers.momentum", "MomentumController")
    CONTROLLERS["wrong"] = wrong
    try:
        with pytest.raises(TypeError, match="do not match the registry"):
            controller_class("wrong")
    finally:
        del CONTROLLERS["wrong"]
    from balancectl.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="controller type"):
        controller_class("no_such_controller")
