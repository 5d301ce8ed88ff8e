"""A controller defined only in this file, added by one registry line (register_controller),
runs, logs, plots and compares through the CLI like the shipped ones: its settings are validated
by its own model and reach it as typed attributes, its declared signals get their units,
descriptions and element names in the log, its declared figure is drawn by ``balancectl plot``
and its declared overlay by ``balancectl compare``."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
import pytest
import yaml
from pydantic import Field
from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.controllers import ControllerType, register_controller, unregister_controller
from balancectl.controllers.base import Command, ControlContext, Controller
from balancectl.fields import Positive
from balancectl.log import RunLog
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.state import RobotState
from balancectl.signals import ControllerSettings, Overlay, Plot, Signal, named

TYPE = "joint_pd_plugin"


def draw_joint_pd(run):  # the declared figure: |q_j^d - q_j| over time
    """The figure the plug-in declares: |q_j^d - q_j| [rad] over time (None without it)."""
    from balancectl.analysis.plots.style import new_figure

    got = run.signal("q_error_norm")
    if got is None:
        return None
    fig = new_figure(8.0, 3.0)
    ax = fig.subplots()
    ax.plot(run.t, got[0][:, 0], label="|q_j^d - q_j|")
    ax.set_ylabel(f"|e| [{got[1]}]")
    fig.suptitle(run.title("joint PD plug-in"))
    return fig


class JointPDSettings(ControllerSettings):
    """Joint PD about the initial posture with gravity compensation."""

    type: Literal["joint_pd_plugin"] = Field(description="The test's joint PD.")
    kp: Positive = Field(default=300.0, description="Stiffness [N m/rad].")
    kd: Positive = Field(default=10.0, description="Damping [N m s/rad].")


JointPDSettings.signals = (
    Signal("q_error", "rad", "q_j^d - q_j", ("n",)),
    Signal("q_error_norm", "rad", "|q_j^d - q_j|", ()),
    Signal(
        "tau_torso", "N m", "torques of the first three joints", (3,), named(("a", "b", "c"), "N m")
    ),
)
JointPDSettings.plots = (Plot("joint_pd", draw_joint_pd, ("q_error_norm",)),)
JointPDSettings.overlays = (
    Overlay("compare_joint_pd", "tau_torso", None, "tau", "N m", "first three joint torques"),
)


class JointPD(Controller):
    """tau = g_j(q) + K_p (q_j^d - q_j) - K_d qdot_j, q_j^d the posture at reset."""

    type_name = TYPE
    settings_model = JointPDSettings
    actuation = "torque"

    def __init__(self, ctx: ControlContext) -> None:
        super().__init__(ctx)
        self.settings: JointPDSettings = ctx.settings  # type: ignore[assignment]
        self.q_d = np.zeros(self.n)

    def reset(self, t: float, state: RobotState, mq: ModelQuantities) -> None:
        self.q_d = state.q_j.copy()

    def step(self, t: float, state: RobotState, mq: ModelQuantities) -> Command:
        s = self.settings
        e = self.q_d - state.q_j
        tau = mq.g[6:] + s.kp * e - s.kd * state.dq_j
        signals = {"q_error": e, "q_error_norm": float(np.linalg.norm(e)), "tau_torso": tau[:3]}
        return Command(
            tau=tau, q_j_desired=self.q_d, com_desired=np.full(3, np.nan), signals=signals
        )


@pytest.fixture
def plugin():
    register_controller(TYPE, ControllerType(JointPDSettings, __name__, "JointPD"))
    yield
    unregister_controller(TYPE)


def _scenario(tmp_path: Path, **controller) -> Path:
    data = {
        "name": "plugin",
        "robot": "icub",
        "duration": 0.1,
        "dt_sim": 0.001,
        "control_rate": 1000,
        "stance": {"feet": "both"},
        "controller": {"type": TYPE, **controller},
        "log": {"rate": 200},
    }
    path = tmp_path / "plugin.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_controller_from_outside_runs_logs_plots_and_compares(plugin, tmp_path):
    """One registry line: run (settings validated, typed), log (declared units, descriptions,
    element names), plot (its declared figure) and compare (its declared overlay)."""
    runner = CliRunner()
    bad = runner.invoke(
        app, ["run", str(_scenario(tmp_path, kp=-1)), "--out", str(tmp_path / "x.h5")]
    )
    assert bad.exit_code == 2 and "controller.kp" in bad.output  # its own model validates
    scenario = _scenario(tmp_path, kp=200.0)
    logs = []
    for kd in (5, 20):
        out = tmp_path / f"kd{kd}" / "run.h5"
        r = runner.invoke(
            app, ["run", str(scenario), "--set", f"controller.kd={kd}", "--out", str(out)]
        )
        assert r.exit_code == 0, r.output
        logs.append(out)
    with RunLog(logs[0]) as log:
        assert log.attrs["controller"] == TYPE
        assert log.units("controller/q_error") == "rad"
        assert log.description("controller/q_error_norm") == "|q_j^d - q_j|"
        assert log.elements("controller/tau_torso") == [("a", "N m"), ("b", "N m"), ("c", "N m")]
        assert log.elements("controller/q_error") == [(j, "rad") for j in log.joint_names]
        q_error = log["controller/q_error"]
        assert np.all(np.isfinite(q_error)) and np.abs(q_error).max() > 0  # it did act
        assert "kp: 200.0" in log.resolved_yaml
    r = runner.invoke(app, ["plot", str(logs[0]), "--out", str(tmp_path / "figs")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "figs" / "joint_pd.png").stat().st_size > 1000
    assert not (tmp_path / "figs" / "ramv.png").exists()
    r = runner.invoke(app, ["compare", *map(str, logs), "--out", str(tmp_path / "cmp")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "cmp" / "compare_joint_pd.png").stat().st_size > 1000
    assert not (tmp_path / "cmp" / "compare_ramv.png").exists()


def test_a_declared_shape_is_checked_when_logging(plugin, tmp_path):
    """A controller signal whose per-tick shape is not the declared one is refused by the log
    writer, with the path and the declared shape in the message."""
    from balancectl.errors import LogFormatError
    from tests.test_log_writer import ATTRS, make_writer, standard_row

    attrs = {**ATTRS, "controller": TYPE}
    with make_writer(tmp_path / "run.h5", attrs=attrs, signal_specs={}) as w:
        row = standard_row(0)
        row["controller/tau_torso"] = np.zeros(4)
        with pytest.raises(LogFormatError, match=r"tau_torso.*declares \(3,\)"):
            w.append(0.0, row)


# A second controller logging signals of the same names, declaring its own figure and overlay.
TWIN = "joint_pd_twin"


def draw_twin(run):
    """The twin's declared figure (drawn from the same signal name as the plug-in's)."""
    from balancectl.analysis.plots.style import new_figure

    got = run.signal("q_error_norm")
    if got is None:
        return None
    fig = new_figure(8.0, 3.0)
    fig.subplots().plot(run.t, got[0][:, 0])
    return fig


class TwinSettings(ControllerSettings):
    """The plug-in's joint PD under another name."""

    type: Literal["joint_pd_twin"] = Field(description="The test's second joint PD.")
    kp: Positive = Field(default=300.0, description="Stiffness [N m/rad].")
    kd: Positive = Field(default=10.0, description="Damping [N m s/rad].")


TwinSettings.signals = JointPDSettings.signals
TwinSettings.plots = (Plot("twin_pd", draw_twin, ("q_error_norm",)),)
TwinSettings.overlays = (
    Overlay("compare_twin_pd", "tau_torso", None, "tau", "N m", "the twin's joint torques"),
)


class TwinPD(JointPD):
    type_name = TWIN
    settings_model = TwinSettings


def test_declared_figures_are_the_logs_controllers_only(plugin, tmp_path):
    """Two controllers log q_error_norm and tau_torso: ``plot`` draws each log's own
    controller's figure only, and ``compare`` each overlay with the runs of the controller
    that declares it only (no figure for another controller's same-named signal)."""
    from balancectl.experiments.compare import overlay_figures

    register_controller(TWIN, ControllerType(TwinSettings, __name__, "TwinPD"))
    try:
        runner = CliRunner()
        logs = {}
        for ctrl in (TYPE, TWIN):
            logs[ctrl] = tmp_path / ctrl / "run.h5"
            scenario = _scenario(tmp_path).read_text().replace(TYPE, ctrl)
            (tmp_path / f"{ctrl}.yaml").write_text(scenario)
            r = runner.invoke(
                app, ["run", str(tmp_path / f"{ctrl}.yaml"), "--out", str(logs[ctrl])]
            )
            assert r.exit_code == 0, r.output
            figs = tmp_path / ctrl / "figs"
            r = runner.invoke(app, ["plot", str(logs[ctrl]), "--out", str(figs), "--format", "png"])
            assert r.exit_code == 0, r.output
            drawn = {p.stem for p in figs.glob("*.png")}
            own, other = ("joint_pd", "twin_pd") if ctrl == TYPE else ("twin_pd", "joint_pd")
            assert own in drawn and other not in drawn, drawn
        figs = overlay_figures([logs[TYPE], logs[TWIN]], ["pd", "twin"])
        for name, label in (("compare_joint_pd", "pd"), ("compare_twin_pd", "twin")):
            ax = figs[name].axes[0]
            assert [t.get_text() for t in ax.get_legend().get_texts()] == [label]
            assert len(ax.get_lines()) == 1  # the declaring controller's run alone
    finally:
        unregister_controller(TWIN)
