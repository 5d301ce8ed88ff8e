"""Tests of balancectl.scenario.loader and .overrides: messages with file, line and key."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
import yaml

from balancectl.errors import ScenarioError
from balancectl.scenario import (
    InvalidScenarioError,
    Scenario,
    apply_overrides,
    load_scenario,
    parse_override,
    parse_yaml,
    validate_files,
)
from balancectl.scenario.loader import display_path

DATA = Path(__file__).parent / "data" / "scenarios"

MINIMAL = """\
name: t
duration: 1
controller:
  type: momentum
"""


@pytest.fixture(autouse=True)
def workdir(tmp_path, monkeypatch):
    """Run in tmp_path (so files show as 'x.yaml') with the robots 'icub' and 'ergocub'."""
    folder = tmp_path / "models"
    folder.mkdir()
    for robot in ("icub", "ergocub"):
        (folder / f"{robot}.yaml").write_text("{}\n")
    monkeypatch.setenv("BALANCECTL_MODELS", str(folder))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write(name: str, text: str) -> Path:
    """Write ``text`` (dedented; its first line is line 1) to ``name`` in the working folder."""
    path = Path(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def errors(path: Path | str, overrides: tuple[str, ...] = ()) -> list[str]:
    """The lines of the ScenarioError that loading ``path`` raises."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, list(overrides))
    return str(info.value).splitlines()


def test_a_valid_file_loads_with_its_source_and_merged_data():
    """load_scenario returns the model, the path, the text as given and the merged data."""
    path = write("ok.yaml", MINIMAL + "seed: 7\n")
    loaded = load_scenario(path)
    assert loaded.scenario.seed == 7 and loaded.scenario.controller.type == "momentum"
    assert loaded.source_path == path.resolve() and loaded.source_yaml == MINIMAL + "seed: 7\n"
    assert loaded.merged == {
        "name": "t",
        "duration": 1,
        "controller": {"type": "momentum"},
        "seed": 7,
    }


def test_resolved_yaml_round_trips_and_keeps_schema_order():
    """resolved_yaml() holds every default, in schema order, and reads back to the same model."""
    loaded = load_scenario(
        write("ok.yaml", MINIMAL),
        ["pushes.0={link: torso, t_start: 1, duration: 0.1, force: [40, 0, 0]}"],
    )
    text = loaded.resolved_yaml()
    assert text.splitlines()[:4] == ["name: t", "description: ''", "robot: icub", "duration: 1.0"]
    assert "regularization: 1.0e-06" in text and "force: [40.0, 0.0, 0.0]" in text
    assert Scenario.model_validate(yaml.safe_load(text)) == loaded.scenario
    assert load_scenario(write("again.yaml", text)).resolved_yaml() == text


def test_the_main_error_example_reads_file_line_key_message():
    """Several errors of one file are all reported, in line order, as 'file:line key: message'."""
    path = write(
        "scenarios/push.yaml",
        """\
        name: push
        duration: 2
        stance:
          feet: middle
        controller:
          type: momentum
          variant: corrected
          gains:
            kp_com: [50, -1]
            kpcom: 3
        pushes:
          - link: torso
            t_start: -1
            force: [40, 0]
        """,
    )
    valid_keys = (
        "['kbar_d', 'kbar_p', 'kd_com', 'kd_postural', 'ki_ang', 'ki_com', 'kp_ang', 'kp_com', "
        "'kp_postural']"
    )
    assert errors(path) == [
        "scenarios/push.yaml:4 stance.feet: expected one of 'both', 'left', 'right', got 'middle'",
        "scenarios/push.yaml:9 controller.gains.kp_com: expected 3 positive numbers, got [50, -1]",
        "scenarios/push.yaml:10 controller.gains.kpcom: unknown key 'kpcom' "
        f"(did you mean 'kp_com'?); valid keys: {valid_keys}",
        "scenarios/push.yaml:12 pushes.0.duration: required key missing",
        "scenarios/push.yaml:13 pushes.0.t_start: expected a number >= 0, got -1",
        "scenarios/push.yaml:14 pushes.0.force: expected 3 finite numbers [x, y, z], got [40, 0]",
    ]


def test_a_missing_key_points_at_its_parent_mapping():
    """A missing top-level key points at the document's first line; a nested one at its parent."""
    path = write(
        "m.yaml",
        """\
        # a comment first
        name: t
        controller:
          type: momentum
        initial_state:
          foot_roll:
            feet: left
            edge: toe
        """,
    )
    assert errors(path) == [
        "m.yaml:2 duration: required key missing",
        "m.yaml:6 initial_state.foot_roll.angle_deg: required key missing",
    ]


def test_a_non_string_mapping_key_is_reported():
    """A joint name written as a number is reported as a bad key, at its line."""
    path = write("k.yaml", MINIMAL + "initial_state:\n  posture:\n    7: 10\n")
    assert errors(path) == ["k.yaml:7 initial_state.posture.7: expected a string key, got 7"]


def test_wrong_types_and_bounds_have_readable_messages():
    """Numbers, booleans, strings, mappings and bounds each get a short message with the value."""
    path = write(
        "w.yaml",
        """\
        name: 5
        duration: abc
        dt_sim: -0.001
        controller:
          type: ramv
          servo: 3
        stop:
          nonfinite: 1
        contact:
          restitution: 2
        """,
    )
    assert errors(path) == [
        "w.yaml:1 name: expected a string, got 5",
        "w.yaml:2 duration: expected a number, got 'abc'",
        "w.yaml:3 dt_sim: expected a number > 0, got -0.001",
        "w.yaml:6 controller.servo: expected a mapping, got 3",
        "w.yaml:8 stop.nonfinite: expected true or false, got 1",
        "w.yaml:10 contact.restitution: expected a number <= 1, got 2",
    ]


def test_unknown_or_missing_controller_type_lists_the_valid_types():
    """A wrong 'type' of a discriminated union names the valid ones, at the line of 'type'."""
    path = write(
        "c.yaml",
        """\
        name: t
        duration: 1
        controller:
          type: mpc
        references:
          com:
            axis: x
        """,
    )
    from balancectl.controllers import CONTROLLERS  # the built-ins first, then any plug-in's

    assert list(CONTROLLERS)[:3] == ["posture_pd", "momentum", "ramv"]
    assert errors(path) == [
        f"c.yaml:4 controller.type: unknown type 'mpc'; valid types: {list(CONTROLLERS)}",
        "c.yaml:6 references.com.type: required key missing; valid types: ['constant', 'sinusoid']",
    ]


def test_errors_inside_a_union_member_use_the_data_path():
    """Errors inside a chosen union member are keyed by the data path, without the tag."""
    path = write(
        "u.yaml",
        """\
        name: t
        duration: 1
        controller:
          type: momentum
          qp_solver: gurobi
        references:
          swing_foot:
            type: lift
            height: 0
            duration: 1
        """,
    )
    assert errors(path) == [
        "u.yaml:5 controller.qp_solver: expected one of 'daqp', 'quadprog', 'clarabel', 'osqp', "
        "'proxqp', got 'gurobi'",
        "u.yaml:9 references.swing_foot.height: expected a number > 0, got 0",
    ]


def test_cross_field_errors_point_at_the_field():
    """Welded-with-two-feet points at stance_contact, a bad log rate at log.rate."""
    path = write(
        "x.yaml",
        MINIMAL
        + textwrap.dedent(
            """\
            stance:
              feet: both
              stance_contact: welded
            log:
              rate: 300
            """
        ),
    )
    assert errors(path) == [
        "x.yaml:7 stance.stance_contact: 'welded' needs one stance foot (feet: left or right), "
        "got feet: both",
        "x.yaml:9 log.rate: the log rate 300 Hz must divide the sim rate 1000 Hz",
    ]


def test_unknown_robot_error_lists_robots_at_the_robot_line(workdir):
    """robot: nao is reported at its line with the available robot names."""
    path = write("r.yaml", MINIMAL + "robot: nao\n")
    assert errors(path) == [
        "r.yaml:5 robot: unknown robot 'nao'. Available robot names: ['ergocub', 'icub'] "
        f"(the *.yaml files in {workdir / 'models'})"
    ]


def test_duplicate_keys_are_errors_with_both_lines():
    """Every duplicate key, at any depth, is reported with the line of its first occurrence."""
    path = write(
        "d.yaml",
        """\
        name: t
        duration: 1
        controller:
          type: momentum
          gains:
            kp_com: 1
            kp_com: 2
        duration: 3
        pushes:
          - {link: a, link: b}
        """,
    )
    assert errors(path) == [
        "d.yaml:7 controller.gains.kp_com: duplicate key (first at line 6)",
        "d.yaml:8 duration: duplicate key (first at line 2)",
        "d.yaml:10 pushes.0.link: duplicate key (first at line 10)",
    ]


def test_yaml_syntax_errors_become_scenario_errors_with_a_line():
    """A YAML syntax error is a ScenarioError with file:line."""
    path = write("s.yaml", "name: t\nduration: [1, 2\ncontroller: {type: momentum}\n")
    [line] = errors(path)
    assert line.startswith("s.yaml:3: invalid YAML: ")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "s.yaml:1: expected a mapping, got an empty file"),
        ("- a\n- b\n", "s.yaml:1: expected a mapping, got ['a', 'b']"),
        ("a: 1\n---\nb: 2\n", "s.yaml:2: invalid YAML: "),
    ],
)
def test_a_file_must_be_one_mapping(text, message):
    """Empty files, top-level lists and multi-document files are rejected."""
    [line] = errors(write("s.yaml", text))
    assert line.startswith(message)


def test_a_syntax_error_at_the_end_of_the_file_is_on_its_last_line():
    """An unclosed bracket is reported on the file's last line, not one past the end."""
    [line] = errors(write("e.yaml", "name: a\nduration: [1\n"))
    assert line.startswith("e.yaml:2: invalid YAML: ") and "expected ',' or ']'" in line


def test_missing_file_is_a_scenario_error():
    """A file that does not exist is reported, not raised as OSError."""
    assert errors("nope.yaml") == ["nope.yaml: cannot read: No such file or directory"]


def test_line_map_covers_every_key_and_item_without_touching_the_data():
    """parse_yaml maps dotted paths to lines; the data is plain dicts, lists and scalars."""
    data, lines = parse_yaml("a:\n  b: [1,\n    2]\n  c:\n    - x: 1\n    - 5\n", "f.yaml")
    assert data == {"a": {"b": [1, 2], "c": [{"x": 1}, 5]}}
    assert lines == {
        (): ("f.yaml", 1),
        ("a",): ("f.yaml", 1),
        ("a", "b"): ("f.yaml", 2),
        ("a", "b", 0): ("f.yaml", 2),
        ("a", "b", 1): ("f.yaml", 3),
        ("a", "c"): ("f.yaml", 4),
        ("a", "c", 0): ("f.yaml", 5),
        ("a", "c", 0, "x"): ("f.yaml", 5),
        ("a", "c", 1): ("f.yaml", 6),
    }


def test_exponent_floats_are_numbers_and_the_global_loader_is_untouched():
    """1e-6 reads as a float with the strict loader; yaml.SafeLoader still reads a string."""
    assert parse_yaml("r: 1e-6\ns: -2E3\n", "f")[0] == {"r": 1e-6, "s": -2000.0}
    assert yaml.safe_load("r: 1e-6") == {"r": "1e-6"}


def test_extends_deep_merges_mappings_and_replaces_lists():
    """A child's mapping keys merge into the base's; its lists replace the base's."""
    write(
        "base.yaml",
        """\
        name: base
        duration: 5
        controller:
          type: momentum
          variant: corrected
          gains: {kp_com: 1, kd_com: 2}
        pushes:
          - {link: torso, t_start: 1, duration: 0.1, force: [1, 0, 0]}
          - {link: torso, t_start: 2, duration: 0.1, force: [2, 0, 0]}
        """,
    )
    child = write(
        "child.yaml",
        """\
        extends: base.yaml
        name: child
        controller:
          gains: {kd_com: 20}
        pushes:
          - {link: l_foot, t_start: 0, duration: 1, force: [0, 0, 5]}
        """,
    )
    s = load_scenario(child).scenario
    assert (s.name, s.duration, s.controller.variant) == ("child", 5, "corrected")
    assert (s.controller.gains.kp_com, s.controller.gains.kd_com) == (1, 20)
    assert [p.link for p in s.pushes] == ["l_foot"]


def test_extends_chain_resolves_relative_to_each_file_and_reports_lines_per_file():
    """Chains resolve paths relative to each file; errors point at the file that wrote the key."""
    write("a/grand.yaml", "name: g\nduration: -1\ncontroller: {type: ramv}\n")
    write("a/b/parent.yaml", "extends: ../grand.yaml\nseed: 1.5\n")
    child = write("child.yaml", "extends: a/b/parent.yaml\n\ncontroller:\n  damping: 0\n")
    assert errors(child) == [
        "a/b/parent.yaml:2 seed: expected an integer, got 1.5",
        "a/grand.yaml:2 duration: expected a number > 0, got -1",
        "child.yaml:4 controller.damping: expected a number > 0, got 0",
    ]


def test_a_replaced_list_takes_its_lines_from_the_child_only():
    """When a child replaces a base list, a key missing in the child's list points at the child's
    item, not at the line where the base file had that key; shared keys take the child's line."""
    write(
        "base.yaml",
        """\
        name: base
        duration: 5
        controller: {type: momentum}
        pushes:
          - link: torso
            t_start: 1
            duration: 0.1
            force: [1, 0, 0]
        """,
    )
    child = write(
        "child.yaml",
        """\
        extends: base.yaml
        pushes:
          - {link: torso, t_start: 1, duration: 0.1}

        duration: -5
        """,
    )
    assert errors(child) == [
        "child.yaml:3 pushes.0.force: required key missing",
        "child.yaml:5 duration: expected a number > 0, got -5",
    ]


def test_extends_cycle_names_the_files():
    """A extends B extends A is an error naming the cycle, at the extends line."""
    write("a.yaml", "name: a\nextends: b.yaml\n")
    write("b.yaml", "\nextends: a.yaml\n")
    assert errors("a.yaml") == ["b.yaml:2 extends: extends cycle: a.yaml -> b.yaml -> a.yaml"]
    write("self.yaml", "extends: self.yaml\n")
    assert errors("self.yaml") == ["self.yaml:1 extends: extends cycle: self.yaml -> self.yaml"]


def test_extends_of_a_missing_file_or_a_non_string():
    """A missing base file or a non-string extends is reported at the extends line."""
    write("m.yaml", "name: a\nextends: gone.yaml\n")
    assert errors("m.yaml") == [
        "m.yaml:2 extends: cannot read 'gone.yaml': no such file (gone.yaml)"
    ]
    write("n.yaml", "extends: [a.yaml]\n")
    assert errors("n.yaml") == [
        "n.yaml:1 extends: expected the name of a scenario file, got ['a.yaml']"
    ]


@pytest.mark.parametrize(
    ("override", "check"),
    [
        ("controller.variant=corrected", lambda s: s.controller.variant == "corrected"),
        ("controller.gains.kp_com=[50,50,10]", lambda s: s.controller.gains.kp_com == [50, 50, 10]),
        ("controller.regularization=1e-8", lambda s: s.controller.regularization == 1e-8),
        ("stop.nonfinite=false", lambda s: s.stop.nonfinite is False),
        ("initial_state.posture.l_knee=30", lambda s: s.initial_state.posture == {"l_knee": 30}),
        ("description=two words", lambda s: s.description == "two words"),
        ("pushes.0.force=[40,0,0]", lambda s: s.pushes[0].force == [40, 0, 0]),
        ("pushes.1.link=torso", lambda s: s.pushes[1].link == "torso"),
    ],
)
def test_set_overrides_scalars_lists_indices_and_new_keys(override, check):
    """--set KEY=VALUE reads VALUE as YAML and sets dotted keys, list indices and new keys."""
    base = MINIMAL + "pushes:\n  - {link: a, t_start: 0, duration: 1, force: [1, 0, 0]}\n"
    extra = (
        []
        if "pushes.1" not in override
        else ["pushes.1.t_start=0", "pushes.1.duration=1", "pushes.1.force=[0,0,1]"]
    )
    loaded = load_scenario(write("o.yaml", base), [override, *extra])
    assert check(loaded.scenario)


def test_set_appends_at_len_and_reports_later_errors_at_the_override():
    """pushes.1.link appends a push; its missing keys are reported at '--set pushes.1'."""
    path = write(
        "o.yaml", MINIMAL + "pushes:\n  - {link: a, t_start: 0, duration: 1, force: [1, 0, 0]}\n"
    )
    assert errors(path, ("pushes.1.link=torso",)) == [
        "--set pushes.1.t_start: required key missing",
        "--set pushes.1.duration: required key missing",
        "--set pushes.1.force: required key missing",
    ]


def test_an_override_error_is_located_at_the_override_not_the_file():
    """A bad value given by --set is reported at '--set KEY'; file errors keep their lines."""
    path = write("o.yaml", MINIMAL + "  gains:\n    kp_com: [1, 2, 3]\nseed: x\n")
    assert errors(path, ("controller.gains.kp_com=[50,-1]",)) == [
        "o.yaml:7 seed: expected an integer, got 'x'",
        "--set controller.gains.kp_com: expected 3 positive numbers, got [50, -1]",
    ]


def test_override_switching_controller_type_points_at_the_now_unknown_file_key():
    """--set controller.type=ramv makes the file's momentum keys unknown, reported at their line."""
    path = write("o.yaml", MINIMAL + "  variant: corrected\n")
    [line] = errors(path, ("controller.type=ramv",))
    assert line.startswith("o.yaml:5 controller.variant: unknown key 'variant'; valid keys: [")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "controller.variant",
            "--set controller.variant: expected KEY=VALUE "
            "(e.g. pushes.0.force=[40,0,0]), got 'controller.variant'",
        ),
        ("=3", "--set: missing KEY before '=' in '=3'"),
        (
            "a..b=3",
            "--set a..b: invalid key part ''; write dotted keys like controller.gains.kp_com",
        ),
        (
            "seed=",
            "--set seed: missing VALUE after '=' (write null for none, '' for an empty string)",
        ),
        ("pushes.0.force=[1,2", "--set pushes.0.force: cannot read value '[1,2': invalid YAML: "),
        (
            "controller.gains={a: 1, a: 2}",
            "--set controller.gains: cannot read value "
            "'{a: 1, a: 2}': duplicate key (first at line 1)",
        ),
    ],
)
def test_bad_override_syntax_is_a_clear_error(override, message):
    """Malformed KEY=VALUE strings raise an issue located at '--set KEY'."""
    with pytest.raises(InvalidScenarioError) as info:
        parse_override(override)
    assert str(info.value).startswith(message)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "controller.type.x=1",
            "--set controller.type.x: cannot set 'x' inside controller.type, "
            "which is a string ('momentum'), not a mapping or a list",
        ),
        (
            "duration.0=1",
            "--set duration.0: cannot set '0' inside duration, which is a number "
            "(1), not a mapping or a list",
        ),
        (
            "pushes.3.link=a",
            "--set pushes.3.link: index 3 is out of range: pushes has 1 item(s); "
            "use 0..0 to replace or 1 to append",
        ),
        (
            "pushes.first=a",
            "--set pushes.first: pushes is a list, so 'first' must be an index 0..1",
        ),
    ],
)
def test_override_paths_into_non_mappings_or_beyond_lists_are_errors(override, message):
    """Setting a key inside a scalar, past the end of a list, or by name in a list is an error."""
    data = {"duration": 1, "controller": {"type": "momentum"}, "pushes": [{}]}
    with pytest.raises(InvalidScenarioError) as info:
        apply_overrides(data, [override])
    assert str(info.value) == message


def test_apply_overrides_collects_all_errors_and_leaves_the_input_alone():
    """Every bad override is reported at once; the input data is not modified."""
    data = {"a": {"b": [1]}}
    with pytest.raises(InvalidScenarioError) as info:
        apply_overrides(data, ["a.b.5=1", "a.c=2", "nope"])
    assert [issue.key for issue in info.value.issues] == ["a.b.5", "nope"]
    new, paths = apply_overrides(data, ["a.b.0=7", "a.b.1=8", "x.y=z"])
    assert new == {"a": {"b": [7, 8]}, "x": {"y": "z"}} and data == {"a": {"b": [1]}}
    assert paths == [("a", "b", 0), ("a", "b", 1), ("x",)]


def test_validate_files_reports_every_file():
    """validate_files returns the issues of all files and nothing for valid ones."""
    good = write("good.yaml", MINIMAL)
    bad = write("bad.yaml", MINIMAL + "seed: x\n")
    # (the fixture's robots are empty files: the schema pass alone)
    issues = validate_files([good, bad, "gone.yaml"], check=None)
    assert [str(issue) for issue in issues] == [
        "bad.yaml:5 seed: expected an integer, got 'x'",
        "gone.yaml: cannot read: No such file or directory",
    ]
    assert (issues[0].file, issues[0].line, issues[0].key) == ("bad.yaml", 5, "seed")
    assert validate_files([good], check=None) == []


def test_shipped_fixture_loads_and_paths_show_relative_to_cwd(monkeypatch):
    """The fixture file loads; paths inside cwd show relative, others absolute."""
    loaded = load_scenario(DATA / "minimal.yaml")
    assert loaded.scenario.name == "minimal"
    assert display_path(DATA / "minimal.yaml") == str(DATA / "minimal.yaml")
    monkeypatch.chdir(DATA.parents[1])
    assert display_path(DATA / "minimal.yaml") == "data/scenarios/minimal.yaml"


def test_off_yes_no_are_strings_not_booleans(tmp_path):
    """YAML 1.2 booleans only: `rav: off` stays the string 'off' (YAML 1.1 would read False), in a
    file and in --set; true/false are still booleans."""
    from balancectl.scenario.loader import parse_yaml
    from balancectl.scenario.overrides import parse_override

    data, _ = parse_yaml("a: off\nb: yes\nc: true\nd: False\n", "x.yaml")
    assert data == {"a": "off", "b": "yes", "c": True, "d": False}
    assert parse_override("controller.rav=off").value == "off"
