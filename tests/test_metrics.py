"""/metrics from the logged signals alone (balancectl/analysis/metrics.py): hand-made rows with
known answers, and a real log's /metrics recomputed from its datasets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from balancectl.analysis.metrics import SETTLE_BAND, run_metrics, settle_time
from balancectl.log import RunLog


def _rows(icub, n_rows: int = 3) -> dict[str, np.ndarray]:
    q_d = np.tile(icub.config.q_home, (n_rows, 1))
    q = q_d.copy()
    q[1, 0] += 0.3  # |q - q_d| = 0.3 on row 1
    q[2, :2] += (0.3, 0.4)  # 0.5 on row 2
    m = icub.model.model
    q[2, 5] = m.upperPositionLimit[icub.model.idx_q[5]]  # row 2: a joint on its upper limit
    com_d = np.zeros((n_rows, 3))
    com = com_d + np.array([[0.0, 0.0, 0.0], [0.03, 0.04, 0.0], [np.nan, 0.0, 0.0]])
    H = np.zeros((n_rows, 6))
    H[:, 3] = [1.0, 2.0, 2.0]
    rows = {
        "time": np.arange(n_rows) * 0.001,
        "state/joint_positions": q,
        "control/joint_positions_desired": q_d,
        "com/position": com,
        "com/position_desired": com_d,
        "momentum/centroidal": H,
        "momentum/desired": np.zeros((n_rows, 6)),
    }
    for side, foot in icub.config.feet.items():
        r = foot.rectangle
        cop = np.array([[0.0, 0.0], [r.x_max - 0.01, 0.0], [r.x_max + 0.5, 0.0]])
        rows[f"contacts/{side}/cop"] = cop
        rows[f"contacts/{side}/in_contact"] = np.array([True, True, side == "left"])
    return rows


def test_metrics_of_hand_made_rows(icub):
    """Each figure against its definition on three rows: joint error 0, 0.3, 0.5; CoM error 0 and
    0.05 (the NaN row left out); |H - H^d| 1, 2, 2; the left CoP leaves its rectangle on row 2."""
    rows = _rows(icub)
    m = run_metrics(icub, rows.__getitem__, "completed", 0.002, 0.001)
    je2 = math.sqrt(0.5**2 + (rows["state/joint_positions"][2, 5] - icub.config.q_home[5]) ** 2)
    assert m["joint_error_norm_end"] == pytest.approx(je2)
    assert m["joint_error_norm_max"] == pytest.approx(je2)
    assert m["com_error_rms"] == pytest.approx(math.sqrt((0.0 + 0.05**2) / 2))
    assert m["com_error_max"] == pytest.approx(0.05)
    assert m["momentum_error_rms"] == pytest.approx(math.sqrt((1 + 4 + 4) / 3))
    assert m["momentum_angular_error_rms"] == pytest.approx(m["momentum_error_rms"])
    assert m["momentum_linear_error_rms"] == 0.0
    assert m["joint_limit_fraction"] == pytest.approx(1 / 3)
    assert m["joints_at_limit"] == icub.config.joints[5]
    assert m["cop_margin_min"] == pytest.approx(-0.5)  # the left foot's row 2, 0.5 m outside
    assert m["real_time_factor"] == pytest.approx(2.0) and m["fell"] is False


def test_metrics_of_no_rows(icub):
    """A run that wrote no row (it failed at once): every figure is NaN, nothing raises."""
    empty = {k: v[:0] for k, v in _rows(icub).items()}
    m = run_metrics(icub, empty.__getitem__, "error", 0.0, 0.1)
    assert math.isnan(m["joint_error_norm_max"]) and math.isnan(m["com_error_rms"])
    assert math.isnan(m["cop_margin_min"]) and m["joint_limit_fraction"] == 0.0


def test_a_logs_metrics_against_numpy_on_its_datasets(icub, tmp_path):
    """A real run's /metrics against the definitions computed here with other numpy calls on its
    datasets (np.linalg.norm over rows, nan-aware means): joint error end and max, CoM error RMS,
    momentum error RMS, the fraction of rows with a joint on a limit."""
    from balancectl.runner import run
    from balancectl.scenario import load_scenario
    from tests.test_runner import SCENARIOS

    result = run(load_scenario(SCENARIOS / "nava_two_feet.yaml", ["duration=1.2"]), tmp_path / "r")
    with RunLog(result.path) as log:
        q, q_d = log["state/joint_positions"], log["control/joint_positions_desired"]
        c, c_d = log["com/position"], log["com/position_desired"]
        H, H_d = log["momentum/centroidal"], log["momentum/desired"]
        log_time = np.array(log.time)
        written = dict(log.metrics)
    je = np.linalg.norm(q - q_d, axis=1)
    assert written["joint_error_norm_end"] == pytest.approx(je[-1], rel=1e-12)
    assert written["joint_error_norm_max"] == pytest.approx(je.max(), rel=1e-12)
    ce = np.linalg.norm(c - c_d, axis=1)
    dH = np.linalg.norm(H - H_d, axis=1)
    for key, e in (("com_error_rms", ce), ("momentum_error_rms", dH)):
        if np.isnan(e).all():  # a controller that logs no reference (the posture baseline)
            assert math.isnan(written[key]), key
        else:
            assert written[key] == pytest.approx(np.sqrt(np.nanmean(e**2)), rel=1e-12), key
    m = icub.model.model
    lo, hi = m.lowerPositionLimit[icub.model.idx_q], m.upperPositionLimit[icub.model.idx_q]
    on = ((q <= lo + 1e-3) | (q >= hi - 1e-3)).any(axis=1).mean()
    assert written["joint_limit_fraction"] == pytest.approx(on)
    assert not np.isnan(ce).all() and not np.isnan(dH).all()  # the momentum controller logs both
    assert written["t_end"] == pytest.approx(1.2)
    # settle time: the first logged time after which every row's CoM error is within the band,
    # found here by a scan from the end (the metric takes the last row outside the band)
    t = log_time
    inside = ce <= SETTLE_BAND
    k = len(ce)
    while k > 0 and inside[k - 1]:
        k -= 1
    expected = math.nan if k == len(ce) else float(t[k])
    if math.isnan(expected):
        assert math.isnan(written["settle_time"])
    else:
        assert written["settle_time"] == expected


def test_settle_time_by_its_definition():
    """Settles at the row after the last one outside the band; never left: the first row's
    time; outside at the end, or no finite row: NaN; NaN rows (no reference) are skipped."""
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    b = SETTLE_BAND
    assert settle_time(t, np.array([0, 2 * b, 0, 2 * b, 0.5 * b])) == 0.4
    assert settle_time(t, np.array([0, 2 * b, 0, 0.5 * b, b])) == 0.2
    assert settle_time(t, np.full(5, 0.5 * b)) == 0.0
    assert math.isnan(settle_time(t, np.array([0, 0, 0, 0, 2 * b])))
    assert math.isnan(settle_time(t, np.full(5, np.nan)))
    assert settle_time(t, np.array([np.nan, 2 * b, np.nan, 0.0, np.nan])) == 0.3


def test_settle_time_only_for_a_completed_run(icub):
    """A run that fell or diverged has no settle time, whatever its last rows say."""
    rows = _rows(icub)
    rows["com/position"] = rows["com/position_desired"].copy()
    assert run_metrics(icub, rows.__getitem__, "completed", 0.002, 0.001)["settle_time"] == 0.0
    assert math.isnan(run_metrics(icub, rows.__getitem__, "fell", 0.002, 0.001)["settle_time"])
