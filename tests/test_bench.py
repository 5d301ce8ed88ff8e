"""The benchmark's own machinery (benchmarks/bench.py), not its timings: what it measures must
exist. (Performance figures live in ``make bench``, never in a test.)"""

from __future__ import annotations

import numpy as np

from benchmarks import bench


def test_record_qps_records_the_controllers_qps():
    """record_qps captures real two-feet QPs (the C fast tick bypasses the builder: the recording
    must not come back empty, as it once did), and each is solved by daqp as the loop solves it."""
    from balancectl.controllers.wrench_qp import QPStatus, solve_wrench_qp

    problems = bench.record_qps(seconds=0.05, problems=5)
    assert len(problems) >= 5
    for qp in problems:
        sol = solve_wrench_qp(qp, "daqp")
        assert sol.status == QPStatus.OK
        assert np.abs(qp.G @ sol.f - qp.wrench_target).max() < 1e-6 * max(
            1.0, np.abs(qp.wrench_target).max()
        )


def test_log_checksum_cost_times_logs_that_differ_by_their_checksum(tmp_path):
    """log_checksum_cost writes a log with and one without Fletcher-32 (it checks that they
    differ so) and reports finite per-row figures; their values are make bench's business."""
    cost = bench.log_checksum_cost(tmp_path, rows=600, repeats=1)
    assert set(cost) == {"write", "verify", "write_with", "write_without"}
    assert all(np.isfinite(v) for v in cost.values())
    assert cost["write_with"] > 0 and cost["write_without"] > 0


def test_bench_only_log_checksum_runs_and_writes_its_figures(tmp_path, monkeypatch):
    """``python -m benchmarks.bench --only log_checksum`` (what the lead runs on a quiet
    machine) runs alone and writes the two figures; their values are make bench's business."""
    import json

    monkeypatch.setenv("BALANCECTL_RESULTS", str(tmp_path))
    bench.main(["--only", "log_checksum", "--rows", "600", "--repeats", "1"])
    figures = json.loads((tmp_path / "bench_log_checksum.json").read_text())
    assert set(figures["log_checksum_us_per_row"]) == {"write", "verify"}
    assert set(figures["log_write_us_per_row"]) == {"fletcher32", "no_checksum"}
    assert all(np.isfinite(v) for v in figures["log_checksum_us_per_row"].values())
