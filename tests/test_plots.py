"""`balancectl plot`: the standard figures of real (short) runs, inspected as matplotlib figures."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from matplotlib.patches import Rectangle
from PIL import Image
from typer.testing import CliRunner

from balancectl.analysis import plots
from balancectl.cli import app
from balancectl.errors import BalancectlError
from balancectl.log import RunLog
from balancectl.log.checksum import seal_attrs
from balancectl.runner import run
from balancectl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PUSH = "pushes.0={link: torso, t_start: 0.2, duration: 0.1, force: [30, 0, 0], point: [0, 0, 0]}"
STANDARD = {
    "summary",
    "momentum_error",
    "joint_error",
    "com",
    "contact_wrenches",
    "cop_zmp",
    "joint_torques",
}


@pytest.fixture(scope="module")
def two_feet(tmp_path_factory) -> Path:
    """The momentum controller on two feet (desired momentum, CoM and wrenches), pushed at
    0.2-0.3 s; its scenario file was a copy, deleted after the run."""
    folder = tmp_path_factory.mktemp("two_feet")
    scenario = folder / "two.yaml"
    shutil.copy(SCENARIOS / "nava_two_feet.yaml", scenario)
    result = run(load_scenario(scenario, ["duration=0.6", PUSH]), folder / "run")
    scenario.unlink()
    assert result.status == "completed", result.reason
    return result.path


@pytest.fixture(scope="module")
def fall(tmp_path_factory) -> Path:
    """The posture baseline pushed hard enough to fall (at about 0.8 s)."""
    overrides = [
        "duration=1.5",
        "pushes.0.t_start=0.3",
        "pushes.0.duration=0.15",
        "pushes.0.force=[300,0,0]",
    ]
    out = tmp_path_factory.mktemp("fall") / "run"
    result = run(load_scenario(SCENARIOS / "push_forward.yaml", overrides), out)
    assert result.status == "fell", result.status
    return result.path


def _figures(path: Path) -> dict:
    with RunLog(path) as log:
        return plots.figures(log)


@pytest.fixture(scope="module")
def two_figs(two_feet):
    return _figures(two_feet)


def test_a_momentum_run_gets_the_standard_figures_and_no_ramv(two_figs):
    """A momentum-controller log gives the seven standard figures; no RAM/V figure without
    RAM/V signals, no foot-tilt figure while the soles stay flat."""
    assert set(two_figs) == STANDARD


def test_titles_name_the_scenario_controller_and_status(two_figs):
    """Every title carries the scenario name, the controller and the status."""
    for name, fig in two_figs.items():
        title = fig.get_suptitle()
        assert "nava_two_feet" in title and "momentum/classical" in title, name
        assert "completed" in title, name


def test_momentum_error_panels_plot_H_minus_Hd_with_units(two_feet, two_figs):
    """Fig. 1 of Nava et al.: two panels, linear [kg m/s] and angular [kg m²/s], whose x/y/z
    lines are H - H^d read from the log."""
    fig = two_figs["momentum_error"]
    lin, ang = fig.axes[:2]
    assert "[kg m/s]" in lin.get_ylabel() and "[kg m²/s]" in ang.get_ylabel()
    with RunLog(two_feet) as log:
        err = log["momentum/centroidal"] - log["momentum/desired"]
    for k, ax in enumerate((lin, ang)):
        lines = {line.get_label(): line for line in ax.get_lines()}
        for i, axis in enumerate("xyz"):
            label = next(lbl for lbl in lines if lbl.endswith(f" {axis}"))
            np.testing.assert_allclose(lines[label].get_ydata(), err[:, 3 * k + i])
        assert ax.get_legend() is not None


def test_joint_error_line_is_the_norm_of_the_logged_error(two_feet, two_figs):
    """The |q_j - q_j^d| line equals the norm of state/joint_positions minus
    control/joint_positions_desired; the per-limb panel has one line per limb, labelled."""
    top, limbs = two_figs["joint_error"].axes[:2]
    with RunLog(two_feet) as log:
        expected = np.linalg.norm(
            log["state/joint_positions"] - log["control/joint_positions_desired"], axis=1
        )
    np.testing.assert_allclose(top.get_lines()[0].get_ydata(), expected)
    assert top.get_ylabel() == "|q_j − q_j^d| [rad]"
    labels = [line.get_label() for line in limbs.get_lines()]
    assert labels == ["torso (3)", "left arm (4)", "right arm (4)", "left leg (6)", "right leg (6)"]


def test_limbs_come_from_the_robot_yaml_not_the_joint_names():
    """Talos's joints (leg_left_4_joint, ...) say nothing an iCub-name rule could read: the groups
    are models/talos.yaml's limbs, indexed into the log's joint order; a joint of no limb is
    "other"; without a limbs map, one group."""
    from balancectl.model.config import load_robot_config

    cfg = load_robot_config("talos")
    names = list(reversed(cfg.joints))  # a log whose order differs from the YAML's
    groups = plots.joint_groups(names, cfg.limbs)
    assert list(groups) == ["torso", "left arm", "right arm", "left leg", "right leg"]
    assert [names[i] for i in groups["left leg"]] == [f"leg_left_{k}_joint" for k in range(1, 7)]
    assert sorted(i for idx in groups.values() for i in idx) == list(range(len(names)))
    assert plots.joint_groups([*names, "extra"], cfg.limbs)["other"] == [len(names)]
    assert plots.joint_groups(names, {}) == {"joints": list(range(len(names)))}


def test_com_figure_has_desired_and_actual_per_axis_and_the_error(two_figs):
    """Fig. 7 of Nava et al.: x, y, z panels each with x_G and x_G^d, then an error panel in mm."""
    axes = two_figs["com"].axes
    assert [ax.get_ylabel() for ax in axes[:3]] == ["CoM x [m]", "CoM y [m]", "CoM z [m]"]
    for ax in axes[:3]:
        assert {line.get_label() for line in ax.get_lines()} >= {"desired x_G^d"}
        assert len(ax.get_lines()) >= 2
    assert "[mm]" in axes[3].get_ylabel()
    assert [line.get_label() for line in axes[3].get_lines()] == ["x", "y", "z"]


def test_push_window_is_shaded_on_every_time_axis(two_figs):
    """The push (0.2-0.3 s) is a shaded span on every time-series panel of every figure."""
    for name, fig in two_figs.items():
        for ax in fig.axes:
            if ax.get_xlabel() != "time [s]":
                continue
            spans = [p for p in ax.patches if isinstance(p, Rectangle)]
            assert any(
                np.isclose(p.get_x(), 0.2) and np.isclose(p.get_width(), 0.1) for p in spans
            ), f"{name}: {ax.get_ylabel()}"


def test_contact_wrenches_overlay_measured_and_desired_per_foot(two_feet, two_figs):
    """Per foot, a force and a moment panel with 3 measured and 3 desired lines; the dashed
    lines are the logged desired wrench."""
    fig = two_figs["contact_wrenches"]
    with RunLog(two_feet) as log:
        desired = {f: log[f"contacts/{f}/wrench_desired"] for f in log.feet}
    titles = [ax.get_title() for ax in fig.axes]
    assert "left foot" in titles and "right foot" in titles
    left_force = fig.axes[titles.index("left foot")]
    dashed = [ln for ln in left_force.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 3 and len(left_force.get_lines()) == 6
    np.testing.assert_allclose(dashed[2].get_ydata(), desired["left"][:, 2])
    assert left_force.get_ylabel() == "force f [N]"


def test_top_view_shows_cops_zmp_and_the_support_polygon(two_figs):
    """The top view has equal axes in world metres, each foot's CoP, the measured and desired
    ZMP, and the support polygon from the feet rectangles."""
    top = two_figs["cop_zmp"].axes[0]
    assert top.get_xlabel() == "world x [m]" and top.get_ylabel() == "world y [m]"
    assert top.get_aspect() == 1.0
    labels = {line.get_label() for line in top.get_lines()}
    assert {"CoP left", "CoP right", "ZMP", "ZMP desired"} <= labels
    assert "robot YAML rectangles" in top.get_title()
    assert any(p.get_label() == "support polygon" for p in top.patches)


def test_zmp_is_the_force_weighted_mean_of_the_cops_on_flat_feet(two_feet):
    """Physics check of the ZMP computation: with both soles flat on the ground the ZMP of the
    total wrench is the f_z-weighted mean of the feet's CoPs mapped to the world."""
    with RunLog(two_feet) as log:
        run_data = plots.RunData(log)
        z = plots.zmp(run_data)
        c = {f: plots.cop_world(run_data, f) for f in ("left", "right")}
        fz = {f: log[f"contacts/{f}/wrench"][:, 2] for f in ("left", "right")}
    both = np.isfinite(c["left"]).all(1) & np.isfinite(c["right"]).all(1)
    assert both.sum() > 10
    mean = (c["left"] * fz["left"][:, None] + c["right"] * fz["right"][:, None]) / (
        fz["left"] + fz["right"]
    )[:, None]
    np.testing.assert_allclose(z[both], mean[both, :2], atol=1e-5)


def test_a_fall_is_marked_in_the_title_and_by_a_red_line(fall):
    """A fall: 'fell at t = ...' in every title and a red dashed line at the fall time on the
    time axes; the foot-tilt figure appears as the feet roll onto their toes."""
    figs = _figures(fall)
    with RunLog(fall) as log:
        t_end = log.t_end
    assert "foot_tilt" in figs and "momentum_error" in figs
    for fig in figs.values():
        assert "fell at t =" in fig.get_suptitle()
    ax = figs["joint_error"].axes[0]
    vlines = [ln for ln in ax.get_lines() if np.allclose(ln.get_xdata(), t_end)]
    assert vlines and vlines[0].get_color() == plots.FALL_COLOR
    legend_texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("fell at") for t in legend_texts)
    # no H^d in a posture log: the momentum figure says it shows H itself
    assert "no H^d" in figs["momentum_error"].get_suptitle()


def test_plot_log_works_on_a_copied_log_without_scenario_or_robot_yaml(
    two_feet, tmp_path, monkeypatch
):
    """The scenario file is gone and models/ is empty: plot_log still writes every PNG from
    the copied log, and the top view draws the CoP hull instead of the feet, saying so."""
    copy = tmp_path / "elsewhere" / "copied.h5"
    copy.parent.mkdir()
    shutil.copy(two_feet, copy)
    monkeypatch.setenv("BALANCECTL_MODELS", str(tmp_path / "no_models"))
    written = plots.plot_log(copy, tmp_path / "figs", "png")
    assert {p.stem for p in written} == STANDARD
    for path in written:
        with Image.open(path) as im:
            assert im.size[0] > 800 and im.size[1] > 400
    top = _figures(copy)["cop_zmp"].axes[0]
    assert "hull of the logged CoPs" in top.get_title()
    assert "models/icub.yaml not found" in top.get_title()


def test_ramv_panels_appear_when_the_signals_exist_under_any_accepted_spelling(two_feet, tmp_path):
    """RAM/V signals added to a copy of a real log, under varied spellings, are found through
    the RAM/V controller's declared names and aliases and give its 'ramv' figure: momentum
    split, Delta-omega vs its reference, omega_C vs omega_B, foot tilt. Only once the copy is a
    RAM/V log: in the momentum controller's log they are no signal of its controller's (no
    'ramv' figure), and in the RAM/V log the momentum controller's H_tilde is none either."""
    copy = tmp_path / "ramv.h5"
    shutil.copy(two_feet, copy)
    with h5py.File(copy, "a") as f:
        T = f["time"].shape[0]
        t = f["time"][()]
        wave = np.stack([np.sin(t), np.cos(t), 0 * t], axis=1)
        spelled = {
            "controller/ramv/Omega_C": wave,
            "controller/omega_B": 0.5 * wave,
            "controller/Delta_Omega": 0.5 * wave,
            "controller/delta-omega-ref": 0.4 * wave,
            "controller/L_CRB": wave[:, :3] * 2,
            "controller/L_coupling": wave[:, :3] * -1,
        }
        for key, data in spelled.items():
            assert data.shape[0] == T
            f.create_dataset(key, data=data)
        seal_attrs(f)  # as a writer of these signals would have closed it
    with RunLog(copy) as log:
        assert log.attrs["controller"] == "momentum"
        assert "ramv" not in plots.figures(log, only=["ramv"])
        assert "l_crb" not in plots.RunData(log).controller_keys
    with h5py.File(copy, "a") as f:
        f.attrs["controller"] = "ramv"
        seal_attrs(f)
    with RunLog(copy) as log:
        data = plots.RunData(log)
        expected = {
            "omega_C": "controller/ramv/Omega_C",
            "omega_B": "controller/omega_B",
            "delta_omega": "controller/Delta_Omega",
            "delta_omega_ref": "controller/delta-omega-ref",
            "l_crb": "controller/L_CRB",
            "l_coupling": "controller/L_coupling",
        }
        found = data.controller_keys
        assert {k: v for k, v in found.items() if k in expected} == expected
        assert "H_tilde" not in found  # the momentum controller's, not RAM/V's
        figs = plots.figures(log, only=["ramv"])
    axes = figs["ramv"].axes
    assert len(axes) == 12  # 4 rows (split, delta, omega, tilt) x 3 columns
    assert {ln.get_label() for ln in axes[0].get_lines()} == {
        "l_C (momentum/centroidal)",
        "L_CRB",
        "L_coupling",
    }
    assert {ln.get_label() for ln in axes[3].get_lines()} == {"Δω", "Δω^ref"}
    np.testing.assert_allclose(axes[4].get_lines()[0].get_ydata(), 0.5 * np.cos(t))
    assert axes[6].get_ylabel() == "ω x [rad/s]"
    assert axes[9].get_ylabel() == "sole roll [deg]"


def test_unknown_format_lists_the_available_ones():
    """A bad --format names the valid formats."""
    with pytest.raises(BalancectlError, match=r"available formats: \['png', 'pdf', 'svg'\]"):
        plots.parse_formats("png,jpeg")


def test_cli_plot_missing_log_exits_2(tmp_path):
    """`balancectl plot` on a missing file: exit 2 and the path in the message, no traceback."""
    r = CliRunner().invoke(app, ["plot", str(tmp_path / "nope.h5")])
    assert r.exit_code == 2
    assert "nope.h5: no such file" in r.output
    assert "Traceback" not in r.output


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_wrench_legend_names_desired_only_when_logged(two_feet, tmp_path):
    """With wrench_desired logged the legend has "desired (dashed)"; a copy of the log without it
    gets no such entry, and the title says no desired wrench was logged."""
    import h5py

    assert "desired (dashed)" in _legend_texts(_figures(two_feet)["contact_wrenches"])
    copy = tmp_path / "run.h5"
    copy.write_bytes(two_feet.read_bytes())
    with h5py.File(copy, "a") as f:
        for foot in ("left", "right"):
            del f[f"contacts/{foot}/wrench_desired"]
        seal_attrs(f)  # a log written without them
    fig = _figures(copy)["contact_wrenches"]
    assert not any("desired" in t for t in _legend_texts(fig))
    assert "no desired wrench logged" in fig._suptitle.get_text()


def test_torque_plot_draws_each_joints_limit(two_feet, two_figs):
    """Each limb panel has +-tau_max of each of its joints (models/icub.yaml) as horizontal
    lines, and the legend says so."""
    from balancectl.model.config import load_robot_config

    limits = load_robot_config("icub").torque_limits
    fig = two_figs["joint_torques"]
    legs = [ax for ax in fig.axes if ax.get_ylabel().startswith("left leg")]
    assert legs
    levels = sorted(
        {
            round(float(ln.get_ydata()[0]), 6)
            for ln in legs[0].get_lines()
            if ln.get_linestyle() == ":"
        }
    )
    joints = ["l_hip_pitch", "l_hip_roll", "l_hip_yaw", "l_knee", "l_ankle_pitch", "l_ankle_roll"]
    expected = sorted({round(s * limits[j], 6) for j in joints for s in (1, -1)})
    assert levels == expected
    assert "torque limit ±τ_max" in _legend_texts(fig)


def test_summary_metrics_have_units_and_top_view_markers_are_explained(two_figs):
    """The summary sheet's /metrics carry units (t_end in s, cop_margin_min in m); the top view's
    legends explain the o and x markers."""
    fig = two_figs["summary"]
    text = "\n".join(t.get_text() for ax in fig.axes for t in ax.texts)
    assert re.search(r"t_end\s+\S+ s\b", text) and re.search(r"cop_margin_min\s+\S+ m\b", text)
    for stem in ("summary", "cop_zmp"):
        texts = _legend_texts(two_figs[stem])
        assert "start (o)" in texts and "end (x)" in texts, stem
