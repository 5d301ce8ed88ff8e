"""The postural forms of the corrected controller in PyBullet, with the URDF joint limits on
(controller.postural; README, Nava). CI-sized: 20 s instead of the demo's 60 s (six CoM periods:
the settling shows by the third, the literal form's limit rows from the first)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from balancectl.log import RunLog
from balancectl.runner import run
from balancectl.scenario import load_scenario
from balancectl.studies.nava2016 import claims

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PERIOD = 1.0 / 0.3  # [s] the CoM sinusoid's


def _run(tmp_path, name, scenario, sets):
    loaded = load_scenario(SCENARIOS / scenario, ["duration=20", *sets])
    result = run(loaded, tmp_path / name)
    assert result.status == "completed", (name, result.reason)
    with RunLog(result.path) as log:
        strobe = claims.per_period(log, claims.joint_error(log), PERIOD, PERIOD)
        _, rms, scale = claims.momentum_to_zero(log)
    return strobe, rms, scale, float(result.metrics["joint_limit_fraction"])


def _flat_second_half(strobe: np.ndarray) -> bool:
    """|q~| once per period does not grow over the second half of the run (10% allowance)."""
    half = strobe[len(strobe) // 2 :]
    return bool(len(half) >= 3 and half[-1] <= 1.1 * half[0] and half.max() <= 1.1 * half[0])


@pytest.mark.slow
def test_one_foot_authors_form_and_diagonal_settle_the_literal_form_does_not(tmp_path):
    """nava_one_foot (welded left foot, public gains, limits on): the authors' MATLAB form and the
    diagonal gains with eq. (22)'s integral settle (|q~| per period flat over the second half, RMS
    |H~| below 1% of max |H^d|, no row on a limit); eq. (23) read literally does not (RMS |H~|
    above 10% of max |H^d| and joints on a limit in over a quarter of the rows)."""
    out = {
        form: _run(
            tmp_path,
            form,
            "nava_one_foot.yaml",
            ["controller.variant=corrected", f"controller.postural={form}"],
        )
        for form in ("authors_matlab", "diagonal", "paper")
    }
    for form in ("authors_matlab", "diagonal"):
        strobe, rms, scale, limit = out[form]
        assert _flat_second_half(strobe), (form, strobe)
        assert rms < 0.01 * scale and limit == 0.0, (form, rms, limit)
    strobe, rms, scale, limit = out["paper"]
    assert rms > 0.1 * scale and limit > 0.25, (strobe, rms, limit)


@pytest.mark.slow
def test_two_feet_classical_grows_where_the_integral_corrected_form_does_not(tmp_path):
    """nava_two_feet (QP, limits on), 20 s: classical's |q~| per period keeps growing (the paper's
    Fig. 3), the diagonal gains with eq. (22)'s integral settle (Fig. 5's claim, without eq. 23)."""
    cl, _, _, _ = _run(tmp_path, "classical", "nava_two_feet.yaml", [])
    di, rms, scale, limit = _run(
        tmp_path,
        "diagonal",
        "nava_two_feet.yaml",
        ["controller.variant=corrected", "controller.postural=diagonal"],
    )
    slope_cl = np.polyfit(np.arange(len(cl)), cl, 1)[0]
    slope_di = np.polyfit(np.arange(len(di) - 2), di[2:], 1)[0]
    assert np.all(np.diff(cl[1:]) > 0) and slope_cl > 0.005, cl
    assert abs(slope_di) < 0.2 * slope_cl and _flat_second_half(di), di
    assert rms < 0.01 * scale and limit == 0.0, (rms, limit)
