"""RAM/V (Kanamiya 2018): the angular momentum split (eq. 2), Delta-omega vs its reference,
omega_C vs omega_B, and foot tilt (Sec. 7)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from balancectl.analysis.plots.data import RunData, sole_tilt
from balancectl.analysis.plots.style import (
    AXIS_NAMES,
    FOOT_COLORS,
    TILT_FIGURE_MIN_DEG,
    TILT_MIN_SPAN_DEG,
    event_handles,
    legend,
    min_span,
    new_figure,
    pretty_units,
    time_axis,
)


def support_feet(run: RunData) -> list[str]:
    """The feet that touch the ground at some time, or are welded (a swing foot's tilt is
    not a foot tilt)."""
    out = []
    for foot in run.feet:
        contact = run.get(f"contacts/{foot}/in_contact")
        if foot in run.welded_feet or (contact is not None and contact.any()):
            out.append(foot)
    return out


def _tilt_row(axes: Sequence[Axes], run: RunData, last: bool) -> None:
    names = ("roll", "pitch", "tilt")
    for k, ax in enumerate(axes):
        for j, foot in enumerate(run.feet):
            if foot not in support_feet(run):
                continue
            tilt = sole_tilt(run, foot)
            if tilt is not None:
                ax.plot(run.t, np.degrees(tilt[:, k]), color=FOOT_COLORS[j % 4], label=foot)
        signal = run.signal("foot_tilt")
        if signal is not None and k < signal[0].shape[1]:
            scale = 180.0 / math.pi if signal[1] == "rad" else 1.0
            ax.plot(run.t, scale * signal[0][:, k], color="k", ls=":", label="controller")
        time_axis(ax, run, f"sole {names[k]} [deg]", last=last)
        min_span(ax, TILT_MIN_SPAN_DEG)
    legend(axes[-1], outside=True, fontsize=8)


def ramv_figure(run: RunData) -> Figure | None:
    """RAM/V runs: angular momentum split l_C = L_CRB + L_coupling, Delta-omega vs its reference,
    omega_C vs omega_B (Kanamiya, RAM/V), and the foot tilt: the figure the RAM/V controller
    declares (balancectl/controllers/ramv_settings.py). None without RAM/V signals."""
    if not any(
        run.signal(k)
        for k in ("l_crb", "l_coupling", "delta_omega", "delta_omega_ref", "omega_C", "omega_B")
    ):
        return None
    rows: list[str] = []
    if run.signal("l_crb") or run.signal("l_coupling"):
        rows.append("split")
    if run.signal("delta_omega") or run.signal("delta_omega_ref"):
        rows.append("delta")
    if run.signal("omega_C") or run.signal("omega_B"):
        rows.append("omega")
    rows.append("tilt")
    fig = new_figure(13.0, 2.4 * len(rows) + 1.0)
    axes = np.asarray(fig.subplots(len(rows), 3, sharex=True, squeeze=False))
    H = run.get("momentum/centroidal")
    for r, row in enumerate(rows):
        last = r == len(rows) - 1
        if row == "tilt":
            _tilt_row(axes[r], run, last)
            continue
        if row == "split":
            entries = [("L_CRB", run.signal("l_crb"), "tab:blue", "-"),
                       ("L_coupling", run.signal("l_coupling"), "tab:orange", "-")]  # fmt: skip
            if H is not None:
                entries.insert(0, ("l_C (momentum/centroidal)", (H[:, 3:], "kg m^2/s"), "k", "-"))
            sym = "angular momentum"
        elif row == "delta":
            entries = [("Δω", run.signal("delta_omega"), "tab:blue", "-"),
                       ("Δω^ref", run.signal("delta_omega_ref"), "k", "--")]  # fmt: skip
            sym = "Δω"
        else:
            entries = [("ω_C", run.signal("omega_C"), "tab:blue", "-"),
                       ("ω_B", run.signal("omega_B"), "tab:green", "-")]  # fmt: skip
            sym = "ω"
        units = next((e[1][1] for e in entries if e[1] is not None), "-")
        for k, ax in enumerate(axes[r]):
            for label, got, color, ls in entries:
                if got is not None and k < got[0].shape[1]:
                    ax.plot(run.t, got[0][:, k], color=color, ls=ls, lw=1.1, label=label)
            time_axis(ax, run, f"{sym} {AXIS_NAMES[k]} [{pretty_units(units)}]", last=last)
        legend(axes[r][-1], event_handles(run) if r == 0 else (), outside=True, fontsize=8)
    fig.suptitle(run.title("RAM/V: angular momentum split, relative angular velocity, foot tilt"))
    return fig


def foot_tilt_figure(run: RunData) -> Figure | None:
    """Sole roll, pitch and tilt of each foot; None when no sole tilts beyond 1 deg."""
    tilts = [t for f in support_feet(run) if (t := sole_tilt(run, f)) is not None]
    if not tilts or max(np.nanmax(np.abs(t[:, 2])) for t in tilts) < math.radians(
        TILT_FIGURE_MIN_DEG
    ):
        return None
    fig = new_figure(13.0, 3.6)
    axes = fig.subplots(1, 3, sharex=True)
    _tilt_row(axes, run, last=True)
    fig.suptitle(run.title("Foot tilt (from contacts/<foot>/sole_pose)"))
    return fig
