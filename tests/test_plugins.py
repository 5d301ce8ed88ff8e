"""Plug-ins through entry points (balancectl/plugins.py, docs/plugins.md): a package written and
installed here (with pip, offline, into a folder of tmp_path) registers a controller, a robot and
a plant engine; every command then knows them as it knows the built-ins, in fresh processes and
in the batch engine's spawned workers, and balancectl's own checkout is left as it was. A broken
plug-in warns one line and the rest works."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import typing
from pathlib import Path

import h5py
import pytest
import yaml

from balancectl.paths import REPO_ROOT, models_dir

LIMIT = 120  # [s] per subprocess (a command here takes a few seconds)
DIST, VERSION = "balancectl-jointpd-demo", "0.3.1"
TYPE = "joint_pd_demo"

PYPROJECT = f"""\
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "{DIST}"
version = "{VERSION}"

[project.entry-points."balancectl.controllers"]
{TYPE} = "jointpd_demo.settings:CONTROLLER"

[project.entry-points."balancectl.robots"]
icub_demo = "jointpd_demo.robots:icub_demo"

[project.entry-points."balancectl.engines"]
mock_demo = "jointpd_demo.plant:DemoPlant"

[tool.setuptools]
packages = ["jointpd_demo"]

[tool.setuptools.package-data]
jointpd_demo = ["*.yaml"]
"""

SETTINGS = f'''\
"""The settings of the demo controller: light, no numpy (what the entry point imports)."""

from typing import Literal

from pydantic import Field

from balancectl.controllers import ControllerType
from balancectl.fields import Positive
from balancectl.signals import ControllerSettings, Plot, Signal


class JointPDSettings(ControllerSettings):
    """Joint PD about the initial posture with gravity compensation (a plug-in).

    tau = g_j(q) + K_p (q_j^d - q_j) - K_d qdot_j.
    """

    type: Literal["{TYPE}"] = Field(description="The demo plug-in's joint PD.")
    kp: Positive = Field(default=300.0, description="Stiffness [N m/rad].")
    kd: Positive = Field(default=10.0, description="Damping [N m s/rad].")


JointPDSettings.signals = (
    Signal("q_error", "rad", "q_j^d - q_j", ("n",)),
    Signal("q_error_norm", "rad", "|q_j^d - q_j|", ()),
)
JointPDSettings.plots = (
    Plot("joint_pd_demo", "jointpd_demo.figures:draw", ("q_error_norm",)),
)

CONTROLLER = ControllerType(JointPDSettings, "jointpd_demo.controller", "JointPD")
'''

CONTROLLER = f'''\
import numpy as np

from balancectl.controllers.base import Command, Controller

from jointpd_demo.settings import JointPDSettings


class JointPD(Controller):
    """tau = g_j(q) + K_p (q_j^d - q_j) - K_d qdot_j, q_j^d the posture at reset."""

    type_name = "{TYPE}"
    settings_model = JointPDSettings
    actuation = "torque"

    def __init__(self, ctx):
        super().__init__(ctx)
        self.settings = ctx.settings
        self.q_d = np.zeros(self.n)

    def reset(self, t, state, mq):
        self.q_d = state.q_j.copy()

    def step(self, t, state, mq):
        s = self.settings
        e = self.q_d - state.q_j
        tau = mq.g[6:] + s.kp * e - s.kd * state.dq_j
        signals = {{"q_error": e, "q_error_norm": float(np.linalg.norm(e))}}
        return Command(
            tau=tau, q_j_desired=self.q_d, com_desired=np.full(3, np.nan), signals=signals
        )
'''

FIGURES = '''\
def draw(run):
    """|q_j^d - q_j| [rad] over time."""
    from balancectl.analysis.plots.style import new_figure

    got = run.signal("q_error_norm")
    if got is None:
        return None
    fig = new_figure(8.0, 3.0)
    ax = fig.subplots()
    ax.plot(run.t, got[0][:, 0])
    ax.set_ylabel(f"|e| [{got[1]}]")
    return fig
'''

ROBOTS = """\
from pathlib import Path


def icub_demo():
    return Path(__file__).with_name("icub_demo.yaml")
"""

PLANT = '''\
from balancectl.sim.mock_plant import MockPlant


class DemoPlant(MockPlant):
    """The mock plant under another name: a plug-in's engine."""

    engine = "mock_demo"
'''

# A second distribution whose every entry point is wrong in its own way.
BROKEN_DIST = "balancectl-broken-demo"
BROKEN_PYPROJECT = f"""\
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "{BROKEN_DIST}"
version = "0.0.1"

[project.entry-points."balancectl.controllers"]
missing_module = "broken_demo.nowhere:CONTROLLER"
not_a_type = "broken_demo.objects:NOT_A_TYPE"
renamed = "broken_demo.objects:MISMATCH"
momentum = "broken_demo.objects:MISMATCH"
no_class = "broken_demo.objects:NO_CLASS"

[project.entry-points."balancectl.robots"]
no_file = "broken_demo.objects:NO_FILE"
icub = "broken_demo.objects:NO_FILE"

[project.entry-points."balancectl.engines"]
mock = "broken_demo.objects:NOT_A_TYPE"
bad_value = "broken_demo.objects"

[tool.setuptools]
packages = ["broken_demo"]
"""

BROKEN_OBJECTS = '''\
from typing import Literal

from balancectl.controllers import ControllerType
from balancectl.signals import ControllerSettings

NOT_A_TYPE = {"settings": None}
NO_FILE = "/nonexistent/robot.yaml"


class Other(ControllerSettings):
    """Named 'other', registered as 'renamed'."""

    type: Literal["other"]


MISMATCH = ControllerType(Other, "broken_demo.objects", "Other")


class NoClass(ControllerSettings):
    """Settings whose controller class is in a module that does not exist."""

    type: Literal["no_class"]


NO_CLASS = ControllerType(NoClass, "broken_demo.gone", "Controller")
'''


def _write_package(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def _pip_install(package: Path, site: Path) -> None:
    """``pip install --target site package``, offline, with the venv's setuptools."""
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"]
        + ["--no-index", "--disable-pip-version-check", "--target", str(site), str(package)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        cwd=package.parent,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def sites(tmp_path_factory) -> dict[str, Path]:
    """The demo plug-in installed into ``good/``, the broken one into ``broken/``."""
    root = tmp_path_factory.mktemp("plugins")
    icub = (models_dir() / "icub.yaml").read_text()
    assert "\nname: icub\n" in icub
    good = _write_package(
        root / "jointpd-demo",
        {
            "pyproject.toml": PYPROJECT,
            "jointpd_demo/__init__.py": "",
            "jointpd_demo/settings.py": SETTINGS,
            "jointpd_demo/controller.py": CONTROLLER,
            "jointpd_demo/figures.py": FIGURES,
            "jointpd_demo/robots.py": ROBOTS,
            "jointpd_demo/plant.py": PLANT,
            "jointpd_demo/icub_demo.yaml": icub.replace("\nname: icub\n", "\nname: icub_demo\n"),
        },
    )
    broken = _write_package(
        root / "broken-demo",
        {
            "pyproject.toml": BROKEN_PYPROJECT,
            "broken_demo/__init__.py": "",
            "broken_demo/objects.py": BROKEN_OBJECTS,
        },
    )
    out = {"good": root / "site-good", "broken": root / "site-broken"}
    _pip_install(good, out["good"])
    _pip_install(broken, out["broken"])
    return out


def _git_status() -> str:
    return subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=LIMIT,
        check=True,
    ).stdout


def _cli(tmp_path: Path, sites: list[Path], *args: str) -> subprocess.CompletedProcess[str]:
    """``balancectl ARGS`` in a fresh process that sees this checkout and the plug-in folders."""
    env = {
        **os.environ,
        "BALANCECTL_RESULTS": str(tmp_path / "results"),
        "BALANCECTL_CACHE": str(tmp_path / "cache"),  # the prepared URDFs
    }
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *map(str, sites)])
    return subprocess.run(
        [sys.executable, "-m", "balancectl.cli", *args],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        cwd=tmp_path,
        env=env,
    )


def _scenario(path: Path, **over: typing.Any) -> Path:
    data = {
        "name": "plugin",
        "robot": "icub",
        "duration": 0.2,
        "stance": {"feet": "both"},
        "controller": {"type": TYPE, "kp": 200.0},
        "plant": {"engine": "mock"},
        "log": {"rate": 200},
        **over,
    }
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_plugin_controller_robot_and_engine_work_like_the_builtins(sites, tmp_path):
    """Installed in another folder, the demo package's controller is listed with its package
    and version, validated by its own settings model (a bad key named), in the schema; it runs
    (on the plug-in's robot and engine) into a log whose declared signals carry units, its
    declared figure is drawn, and ``compare`` runs it in spawned workers and writes the report
    (a broken plug-in beside it warns once, in the parent only); nothing in the checkout
    changes."""
    before = _git_status()
    site = [sites["good"]]

    r = _cli(tmp_path, site, "controllers", "list", "--json")
    assert r.returncode == 0, r.stderr
    rows = {row["type"]: row for row in json.loads(r.stdout)["controllers"]}
    assert rows[TYPE]["distribution"] == DIST and rows[TYPE]["version"] == VERSION
    assert rows[TYPE]["actuation"] == "torque"
    assert rows[TYPE]["description"].startswith("Joint PD about the initial posture")
    assert rows["momentum"]["distribution"] == "balancectl"
    assert r.stderr == ""  # a good plug-in warns nothing

    good = _scenario(tmp_path / "good.yaml", robot="icub_demo", plant={"engine": "mock_demo"})
    bad = _scenario(tmp_path / "bad.yaml", controller={"type": TYPE, "kd": -1})
    r = _cli(tmp_path, site, "validate", "--json", str(good), str(bad))
    assert r.returncode == 2
    issues = json.loads(r.stdout)["issues"]
    assert [(Path(i["file"]).name, i["key"]) for i in issues] == [("bad.yaml", "controller.kd")]
    assert issues[0]["message"] == "expected a number > 0, got -1"

    r = _cli(tmp_path, site, "schema")
    assert r.returncode == 0, r.stderr
    schema = json.loads(r.stdout)
    types = [
        d["properties"]["type"].get("const")
        for d in schema["$defs"].values()
        if "type" in d.get("properties", {})
    ]
    assert TYPE in types
    assert "mock_demo" in schema["$defs"]["Plant"]["properties"]["engine"]["enum"]

    log = tmp_path / "run" / "run.h5"
    r = _cli(tmp_path, site, "run", str(good), "--out", str(log))
    assert r.returncode == 0, r.stdout + r.stderr
    with h5py.File(log, "r") as f:
        assert f.attrs["controller"] == TYPE and f.attrs["robot"] == "icub_demo"
        assert f["controller/q_error"].attrs["units"] == "rad"
        assert f["controller/q_error_norm"].attrs["units"] == "rad"
        assert f["controller/q_error_norm"][-1] > 0  # it did act on something

    r = _cli(tmp_path, site, "plot", str(log), "--out", str(tmp_path / "figs"), "--format", "png")
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "figs" / "joint_pd_demo.png").stat().st_size > 1000

    cmp = tmp_path / "cmp"
    args = (
        "compare",
        str(good),
        "--vary",
        "controller.kd=5,20",
        "--workers",
        "2",
        "--format",
        "png",
    )
    # with the broken package installed too: its warnings once, not again by the 2 workers
    r = _cli(tmp_path, [*site, sites["broken"]], *args, "--out", str(cmp))
    assert r.returncode == 0, r.stdout + r.stderr
    warned = [w for w in r.stderr.splitlines() if w.startswith("balancectl: warning:")]
    assert all(BROKEN_DIST in w for w in warned), r.stderr
    assert len(warned) == len(set(warned)) == 8, r.stderr  # 4 controllers, 2 robots, 2 engines
    assert (cmp / "report.html").stat().st_size > 1000
    table = json.loads((cmp / "compare.json").read_text())
    assert len(table["runs"]) == 2, table

    assert _git_status() == before


def test_a_broken_plugin_warns_and_the_rest_works(sites, tmp_path):
    """Each wrong entry point of the broken package gives one warning line naming it, its
    distribution and the error; the built-ins win over it; the good plug-in still works; and
    using a broken one's name says why it is unavailable."""
    both = [sites["good"], sites["broken"]]
    r = _cli(tmp_path, both, "controllers", "list")
    assert r.returncode == 0, r.stderr
    warnings = r.stderr.splitlines()
    assert all(w.startswith("balancectl: warning: plug-in not loaded: ") for w in warnings)
    expect = {
        "missing_module": "ModuleNotFoundError: No module named 'broken_demo.nowhere'",
        "not_a_type": "expected a balancectl.controllers.ControllerType",
        "renamed": "with Literal['other']; the entry point's name must be its type",
        "momentum": "ignored: 'momentum' is already a registered controller type (built-ins win)",
    }
    for name, error in expect.items():
        line = [w for w in warnings if f"'{name} = broken_demo." in w]
        assert len(line) == 1 and error in line[0] and f"{BROKEN_DIST} 0.0.1" in line[0], (
            name,
            warnings,
        )
    listed = r.stdout.splitlines()
    assert any(line.split()[:3] == [TYPE, DIST, VERSION] for line in listed), r.stdout
    assert any(line.split()[:2] == ["momentum", "balancectl"] for line in listed), r.stdout
    assert "unavailable: controller type 'missing_module' is unavailable" in r.stdout
    # registered (its settings are fine), its class module missing: listed, and said so
    no_class = [line for line in listed if line.startswith("no_class ")]
    assert len(no_class) == 1 and BROKEN_DIST in no_class[0], r.stdout
    assert "unavailable: ModuleNotFoundError: No module named 'broken_demo.gone'" in no_class[0]

    broken = _scenario(tmp_path / "broken.yaml", controller={"type": "missing_module"})
    no_robot = _scenario(tmp_path / "no_robot.yaml", robot="no_file")
    no_class = _scenario(tmp_path / "no_class.yaml", controller={"type": "no_class"})
    no_engine = _scenario(tmp_path / "no_engine.yaml", plant={"engine": "bad_value"})
    good = _scenario(tmp_path / "good.yaml")
    files = (broken, no_robot, no_class, no_engine, good)
    r = _cli(tmp_path, both, "validate", *map(str, files))
    assert r.returncode == 2
    out = r.stdout.splitlines()
    assert len(out) == 4 and "broken.yaml:" in out[0] and "controller.type" in out[0], r.stdout
    assert "controller type 'missing_module' is unavailable" in out[0]
    assert "No module named 'broken_demo.nowhere'" in out[0] and BROKEN_DIST in out[0]
    assert "no_robot.yaml:" in out[1] and " robot: robot 'no_file' is unavailable" in out[1]
    assert "gives '/nonexistent/robot.yaml', not an existing robot YAML file" in out[1]
    assert out[2].startswith("no_class.yaml:2 controller.type: controller type 'no_class' of ")
    assert "cannot import its class broken_demo.gone.Controller: ModuleNotFoundError" in out[2]
    assert out[3].startswith("no_engine.yaml:9 plant.engine: engine 'bad_value' is unavailable")
    assert "has the value 'broken_demo.objects', not 'module:Class'" in out[3]
    assert "expected one of 'pybullet', 'mujoco', 'mock', 'mock_demo'" in out[3]
    # stderr: each wrong entry point once, the robots' and engines' too (found when the
    # scenario schema reads them)
    lines = r.stderr.splitlines()
    assert set(warnings) <= set(lines) and len(lines) == len(set(lines)) == 8, r.stderr
    for kind, name, error in (
        ("robot", "no_file", "gives '/nonexistent/robot.yaml', not an existing robot YAML"),
        ("robot", "icub", "ignored: 'icub' is already a robot (built-ins win)"),
        ("engine", "mock", "ignored: 'mock' is already an engine (built-ins win)"),
        ("engine", "bad_value", "has the value 'broken_demo.objects', not 'module:Class'"),
    ):
        line = [w for w in lines if f"{kind} {name!r} of entry point balancectl.{kind}s" in w]
        assert len(line) == 1 and error in line[0], (name, lines)

    # the good plug-in's robot, beside the broken one, for `model info` (Pinocchio and PyBullet)
    r = _cli(tmp_path, both, "model", "info", "icub_demo", "--states", "1", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["robot"] == "icub_demo" and 30.0 < report["mass"] < 36.0  # iCub's ~33 kg


def test_an_engine_that_is_not_a_plant_is_refused_when_built():
    """An engine's target is imported when a plant is built; one that is not a Plant subclass
    with its name as ``engine`` is a PlantError naming the target."""
    from balancectl.sim.engines import register_engine, unregister_engine
    from balancectl.sim.plant import PlantError, plant_class

    register_engine("not_a_plant", "balancectl.sim.plant:PlantOptions")
    register_engine("misnamed", "balancectl.sim.mock_plant:MockPlant")
    try:
        with pytest.raises(PlantError, match=r"PlantOptions is not a .*Plant subclass with engine"):
            plant_class("not_a_plant")
        with pytest.raises(PlantError, match=r"engine = 'misnamed' \(got engine 'mock'\)"):
            plant_class("misnamed")
    finally:
        unregister_engine("not_a_plant")
        unregister_engine("misnamed")


def test_the_schema_lists_a_registered_engine_and_forgets_an_unregistered_one():
    """plant.engine's Literal follows the engines' registry (register_engine)."""
    from balancectl.scenario import schema
    from balancectl.sim.engines import ENGINES, register_engine, unregister_engine

    register_engine("mock_again", "balancectl.sim.mock_plant:MockPlant")
    try:
        assert set(typing.get_args(schema.PlantEngine)) == set(ENGINES) >= {"mock_again"}
        plant = schema.Plant.model_validate({"engine": "mock_again"})
        assert plant.engine == "mock_again"
    finally:
        unregister_engine("mock_again")
    assert "mock_again" not in typing.get_args(schema.PlantEngine)
    with pytest.raises(ValueError, match="mock_again"):
        schema.Plant.model_validate({"engine": "mock_again"})


def test_help_and_the_package_import_do_not_scan_for_plugins(sites, tmp_path):
    """``import balancectl`` and the CLI's module (what ``balancectl --help`` loads) neither
    scan the installed distributions nor import a plug-in, even with one installed; the
    registry's import does both."""
    code = (
        "import sys, balancectl, balancectl.cli.main; "
        "print(sorted(m for m in ('balancectl.plugins', 'importlib.metadata', "
        "'balancectl.controllers', 'jointpd_demo') if m in sys.modules)); "
        "import balancectl.controllers; print('jointpd_demo.settings' in sys.modules, "
        "'jointpd_demo.controller' in sys.modules)"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), str(sites["good"])])}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=LIMIT, env=env
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["[]", "True False"]  # settings only, not the class


def _dist_info(files: dict[str, str], name: str, version: str) -> None:
    info = f"{name.replace('-', '_')}-{version}.dist-info"
    files[f"{info}/METADATA"] = f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n"
    files[f"{info}/entry_points.txt"] = f"[balancectl.robots]\nr_{version[0]} = m:R\n"


def test_the_scan_takes_the_first_of_a_name_on_sys_path_and_reads_zips(tmp_path, monkeypatch):
    """The fast scan (folders listed, entry_points.txt searched) keeps sys.path's order and the
    first distribution of a name, and a zip on sys.path is read by importlib.metadata's scan."""
    import zipfile

    from balancectl import plugins

    first: dict[str, str] = {}
    second: dict[str, str] = {}
    zipped: dict[str, str] = {}
    _dist_info(first, "demo-x", "1.0")
    _dist_info(second, "demo-x", "2.0")  # the same name later on sys.path: not taken
    _dist_info(zipped, "demo-z", "3.0")
    _write_package(tmp_path / "a", first)
    _write_package(tmp_path / "b", second)
    with zipfile.ZipFile(tmp_path / "c.zip", "w") as z:
        for name, text in zipped.items():
            z.writestr(name, text)
    paths = [str(tmp_path / "a"), str(tmp_path / "b"), str(tmp_path / "c.zip")]
    monkeypatch.setattr(sys, "path", paths)
    found = [(d.metadata["Name"], d.version) for d in plugins._distributions_with_plugins()]
    assert found == [("demo-x", "1.0"), ("demo-z", "3.0")]
    monkeypatch.setattr(sys, "path", paths[:2])
    assert [d.version for d in plugins._distributions_with_plugins()] == ["1.0"]
