"""Reference tracking: momentum error (Nava et al. 2016, Fig. 1), joint error (Figs. 2-5), CoM
(Fig. 7), and the joint torques that produced them."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from balancectl.analysis.plots.data import RunData, joint_error_norm, joint_groups, momentum_error
from balancectl.analysis.plots.style import (
    AXIS_COLORS,
    AXIS_NAMES,
    COM_MIN_SPAN,
    event_handles,
    legend,
    min_span,
    new_figure,
    note,
    pretty_units,
    split_units,
    time_axis,
)


def momentum_error_figure(run: RunData) -> Figure:
    """H - H^d, linear and angular parts per axis (Nava et al. 2016, Fig. 1)."""
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    got = momentum_error(run)
    lin_u, ang_u = split_units(run.units("momentum/centroidal", "kg m/s; kg m^2/s"))
    is_error = bool(got and got[1])
    sym = "H̃" if is_error else "H"
    for k, (ax, part, units) in enumerate(
        zip(axes, ("linear", "angular"), (lin_u, ang_u), strict=True)
    ):
        sub = "L" if k == 0 else "ω"
        if got is not None:
            for i in range(3):
                ax.plot(
                    run.t,
                    got[0][:, 3 * k + i],
                    color=AXIS_COLORS[i],
                    label=f"{sym}_{sub} {AXIS_NAMES[i]}",
                )
        time_axis(ax, run, f"{part} {sym}_{sub} [{pretty_units(units)}]", last=k == 1)
        legend(ax, event_handles(run) if k == 0 else (), outside=True)
    if got is None:
        note(axes[0], "no momentum/centroidal in this log")
    what = "Momentum error H − H^d" if is_error else "Centroidal momentum H (no H^d in this log)"
    fig.suptitle(run.title(what))
    return fig


def joint_error_figure(run: RunData) -> Figure:
    """|q_j - q_j^d| and its part in each limb (Nava et al. 2016, Figs. 2-5)."""
    fig = new_figure(9.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    err = joint_error_norm(run)
    units = run.units("state/joint_positions", "rad")
    q = run.get("state/joint_positions")
    q_d = run.get("control/joint_positions_desired")
    if err is None or q is None or q_d is None:
        note(axes[0], "no control/joint_positions_desired in this log")
    else:
        axes[0].plot(run.t, err, color="k", label="|q_j − q_j^d|")
        for i, (group, idx) in enumerate(joint_groups(run.joint_names, run.limbs).items()):
            e = np.linalg.norm(q[:, idx] - q_d[:, idx], axis=1)
            axes[1].plot(run.t, e, color=f"C{i}", label=f"{group} ({len(idx)})")
    time_axis(axes[0], run, f"|q_j − q_j^d| [{units}]", last=False)
    time_axis(axes[1], run, f"per limb [{units}]")
    legend(axes[0], event_handles(run), outside=True)
    legend(axes[1], outside=True)
    fig.suptitle(run.title("Joint position error norm |q_j − q_j^d|"))
    return fig


def com_figure(run: RunData) -> Figure:
    """CoM desired vs actual per axis, and the error (Nava et al. 2016, Fig. 7)."""
    x, x_d = run.get("com/position"), run.get("com/position_desired")
    units = run.units("com/position", "m")
    rows = 4 if x_d is not None else 3
    fig = new_figure(9.0, 2.0 * rows + 1.0)
    axes = fig.subplots(rows, 1, sharex=True)
    for i in range(3):
        ax = axes[i]
        if x is not None:
            ax.plot(run.t, x[:, i], color=AXIS_COLORS[i], label=f"x_G {AXIS_NAMES[i]}")
        if x_d is not None:
            ax.plot(run.t, x_d[:, i], color="k", ls="--", lw=1.0, label="desired x_G^d")
        time_axis(ax, run, f"CoM {AXIS_NAMES[i]} [{units}]", last=i == rows - 1)
        min_span(ax, COM_MIN_SPAN if units == "m" else 0.0)
        legend(ax, event_handles(run) if i == 0 else (), outside=True)
    if x is None:
        note(axes[0], "no com/position in this log")
    if x_d is not None and x is not None:
        scale, err_units = (1e3, "mm") if units == "m" else (1.0, units)
        for i in range(3):
            axes[3].plot(
                run.t, scale * (x[:, i] - x_d[:, i]), color=AXIS_COLORS[i], label=AXIS_NAMES[i]
            )
        time_axis(axes[3], run, f"x̃_G = x_G − x_G^d [{err_units}]")
        legend(axes[3], outside=True)
        fig.suptitle(run.title("Centre of mass: desired vs actual, and error"))
    else:
        fig.suptitle(run.title("Centre of mass (no desired CoM in this log)"))
    return fig


def torque_limits(run: RunData) -> dict[str, float]:
    """[N m] each joint's torque limit from ``models/<robot>.yaml`` (empty when unreadable)."""
    from balancectl.errors import BalancectlError
    from balancectl.model.config import load_robot_config

    try:
        return dict(load_robot_config(str(run.attrs.get("robot", ""))).torque_limits)
    except BalancectlError:
        return {}


def joint_torque_figure(run: RunData) -> Figure:
    """Applied joint torques, one panel per limb."""
    groups = joint_groups(run.joint_names, run.limbs)
    tau = run.get("control/joint_torques")
    units = run.units("control/joint_torques", "N m")
    fig = new_figure(10.0, max(4.0, 1.9 * len(groups) + 1.0))  # one group: all joints
    axes = np.atleast_1d(fig.subplots(len(groups), 1, sharex=True))
    limits = torque_limits(run)
    for k, (ax, (group, idx)) in enumerate(zip(axes, groups.items(), strict=True)):
        extra: list[Any] = []
        for n, i in enumerate(idx):
            if tau is not None:
                ax.plot(run.t, tau[:, i], color=f"C{n}", lw=1.0, label=run.joint_names[i])
        # each joint's limit +-tau_max (models/<robot>.yaml torque_limits), in its colour, dotted:
        # how near the torques come to their limits, in one view
        drawn = False
        for n, i in enumerate(idx):
            lim = limits.get(run.joint_names[i])
            if lim is not None and tau is not None:
                for sign in (1, -1):
                    ax.axhline(sign * lim, color=f"C{n}", ls=":", lw=0.9)
                drawn = True
        if drawn:
            extra.append(Line2D([], [], color="0.3", ls=":", label="torque limit ±τ_max"))
        time_axis(ax, run, f"{group} [{units}]", last=k == len(groups) - 1)
        legend(ax, [*extra, *(event_handles(run) if k == 0 else ())], outside=True, fontsize=7)
    if tau is None:
        note(axes[0], "no control/joint_torques in this log")
    fig.suptitle(run.title("Applied joint torques"))
    return fig
