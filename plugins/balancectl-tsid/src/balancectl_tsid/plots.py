"""The figure controller.type ``tsid`` declares (TsidSettings.plots): ``balancectl plot`` draws
it from the logged signals (balancectl_tsid/settings.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

from balancectl.analysis.plots.style import AXIS_COLORS, AXIS_NAMES, FOOT_COLORS, new_figure


def _foot_signal(run: Any, name: str) -> tuple[np.ndarray, str] | None:
    """``/controller/<name>`` (a per-foot signal: ``cop_left``) as (T, k) and its units."""
    data = run.get(f"controller/{name}")
    if data is None:
        return None
    return data.reshape(len(data), -1), run.units(f"controller/{name}")


def tsid_figure(run: Any) -> Any:
    """CoM error, each contact's normal force and CoP (sole frame), and the QP's active set,
    over time; None when the log has none of them."""
    com = run.signal("com_error")
    feet = [k for k in run.feet if _foot_signal(run, f"cop_{k}") is not None]
    active = run.signal("qp_active")
    if com is None and not feet and active is None:
        return None
    fig = new_figure(9.0, 8.0)
    ax_com, ax_fz, ax_cop, ax_qp = fig.subplots(4, 1, sharex=True)
    t = run.t
    if com is not None:
        data, units = com
        for i, name in enumerate(AXIS_NAMES):
            ax_com.plot(t, data[:, i], color=AXIS_COLORS[i], label=name)
        ax_com.set_ylabel(f"x_com - x_com^d [{units}]")
        ax_com.legend(loc="upper right", fontsize=8)
    for j, side in enumerate(feet):
        color = FOOT_COLORS[j % len(FOOT_COLORS)]
        wrench = _foot_signal(run, f"wrench_{side}")
        if wrench is not None:
            ax_fz.plot(t, wrench[0][:, 2], color=color, label=side)
        cop, units = _foot_signal(run, f"cop_{side}")  # type: ignore[misc]
        ax_cop.plot(t, cop[:, 0], color=color, label=f"{side} x")
        ax_cop.plot(t, cop[:, 1], color=color, ls="--", label=f"{side} y")
        ax_cop.set_ylabel(f"CoP, sole frame [{units}]")
    ax_fz.set_ylabel("F_z [N]")
    if feet:
        ax_fz.legend(loc="upper right", fontsize=8)
        ax_cop.legend(loc="upper right", fontsize=8, ncol=2)
    if active is not None:
        ax_qp.step(t, active[0][:, 0], where="post", color="k", label="active inequalities")
        status = run.signal("qp_status")
        if status is not None:
            bad = status[0][:, 0] > 0
            if np.any(bad):
                ax_qp.plot(t[bad], active[0][bad, 0], "rx", label="relaxed / failed")
        ax_qp.legend(loc="upper right", fontsize=8)
    ax_qp.set_ylabel("QP active set [-]")
    ax_qp.set_xlabel("t [s]")
    fig.suptitle(run.title("TSID: CoM, contacts, QP"))
    return fig
