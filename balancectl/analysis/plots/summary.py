"""The summary sheet: the key panels of every figure on one page, with the ``/metrics`` numbers."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from balancectl.analysis.plots.contacts import draw_top_view, endpoint_handles
from balancectl.analysis.plots.data import RunData, joint_error_norm, momentum_error
from balancectl.analysis.plots.style import (
    AXIS_COLORS,
    AXIS_NAMES,
    DESIRED,
    FOOT_COLORS,
    MEASURED,
    event_handles,
    legend,
    new_figure,
    pretty_units,
    split_units,
    time_axis,
)

METRIC_TEXT_CHARS = 34  # a longer text metric would run off the summary sheet


def _metrics_text(run: RunData) -> str:
    metrics = run.log.metrics
    if not metrics:
        return "no /metrics in this log"
    from balancectl.log.metric_units import METRIC_UNITS

    lines = []
    for key in sorted(metrics):
        value = metrics[key]
        if isinstance(value, float):
            units = METRIC_UNITS.get(key, "")
            text = f"{value:.4g}" + (f" {units}" if units and units != "-" else "")
        else:
            text = str(value)
            if len(text) > METRIC_TEXT_CHARS:  # e.g. the list of joints that met a limit
                text = text[: METRIC_TEXT_CHARS - 3] + "..."
        lines.append(f"{key:<27}{text}")
    return "\n".join(lines)


def summary_figure(run: RunData) -> Figure:
    """The key panels on one sheet."""
    fig = new_figure(14.0, 11.0)
    grid = fig.add_gridspec(3, 2)
    ax_q = fig.add_subplot(grid[0, 0])
    ax_h = fig.add_subplot(grid[0, 1], sharex=ax_q)
    ax_c = fig.add_subplot(grid[1, 0], sharex=ax_q)
    ax_f = fig.add_subplot(grid[1, 1], sharex=ax_q)
    ax_top = fig.add_subplot(grid[2, 0])
    ax_m = fig.add_subplot(grid[2, 1])

    err = joint_error_norm(run)
    if err is not None:
        ax_q.plot(run.t, err, color="k", label="|q_j − q_j^d|")
    time_axis(ax_q, run, f"|q_j − q_j^d| [{run.units('state/joint_positions', 'rad')}]")
    ax_q.set_title("joint error norm")
    legend(ax_q, event_handles(run))

    got = momentum_error(run)
    lin_u, ang_u = split_units(run.units("momentum/centroidal", "kg m/s; kg m^2/s"))
    sym = "H̃" if got and got[1] else "H"
    ax_h2 = ax_h.twinx()
    if got is not None:
        ax_h.plot(
            run.t, np.linalg.norm(got[0][:, :3], axis=1), color="tab:blue", label=f"|{sym}_L|"
        )
        ax_h2.plot(
            run.t, np.linalg.norm(got[0][:, 3:], axis=1), color="tab:red", label=f"|{sym}_ω|"
        )
    time_axis(ax_h, run, f"|{sym}_L| [{pretty_units(lin_u)}]")
    ax_h.yaxis.label.set_color("tab:blue")
    ax_h2.set_ylabel(f"|{sym}_ω| [{pretty_units(ang_u)}]", color="tab:red")
    ax_h.set_title("momentum error norms" if sym == "H̃" else "momentum norms (no H^d logged)")
    for ax in (ax_h, ax_h2):  # headroom for the legend above the curves of both y axes
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + 0.25 * (hi - lo))
    ax_h.legend(
        handles=[*ax_h.get_legend_handles_labels()[0], *ax_h2.get_legend_handles_labels()[0]],
        loc="upper center",
        ncol=2,
        framealpha=0.8,
    )

    x, x_d = run.get("com/position"), run.get("com/position_desired")
    if x is not None and x_d is not None:
        for i in range(3):
            ax_c.plot(run.t, 1e3 * (x[:, i] - x_d[:, i]), color=AXIS_COLORS[i], label=AXIS_NAMES[i])
        time_axis(ax_c, run, "x_G − x_G^d [mm]")
        ax_c.set_title("CoM error")
    elif x is not None:
        for i in range(3):
            ax_c.plot(run.t, 1e3 * (x[:, i] - x[0, i]), color=AXIS_COLORS[i], label=AXIS_NAMES[i])
        time_axis(ax_c, run, "x_G − x_G(0) [mm]")
        ax_c.set_title("CoM displacement (no desired CoM logged)")
    legend(ax_c)

    f_u = split_units(run.units("contacts/left/wrench", "N; N m"))[0] if run.feet else "N"
    for j, foot in enumerate(run.feet):
        color = FOOT_COLORS[j % len(FOOT_COLORS)]
        w = run.get(f"contacts/{foot}/wrench")
        w_d = run.get(f"contacts/{foot}/wrench_desired")
        if w is not None:
            ax_f.plot(run.t, w[:, 2], color=color, label=f"{foot} measured", **MEASURED)
        if w_d is not None:
            ax_f.plot(run.t, w_d[:, 2], color=color, label=f"{foot} desired", **DESIRED)
    time_axis(ax_f, run, f"f_z [{f_u}]")
    welded = (
        f" ({', '.join(sorted(run.welded_feet))} welded: measured = 0)" if run.welded_feet else ""
    )
    ax_f.set_title("vertical contact forces" + welded)
    legend(ax_f, fontsize=8)

    draw_top_view(ax_top, run, compact=True)
    legend(ax_top, endpoint_handles(ax_top), outside=True, fontsize=8)

    ax_m.axis("off")
    ax_m.text(0.0, 1.0, _metrics_text(run), family="monospace", fontsize=8.5, va="top",
              transform=ax_m.transAxes)  # fmt: skip
    ax_m.set_title("/metrics", loc="left")
    fig.suptitle(run.title("Summary"))
    return fig
