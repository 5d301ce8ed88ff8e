"""Ensembles of chaotic runs (``balancectl compare --ensemble N``): seeded perturbations of the
initial state, members planned with seeds 0..N-1, every metric summarised as median and range
from the members' logs; the foot-roll initial rate."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from balancectl.errors import ScenarioError
from balancectl.experiments import compare, ensemble
from balancectl.experiments import variants as variants_module
from balancectl.log import RunLog
from balancectl.scenario import load_scenario
from balancectl.sim.initial import foot_roll_pivot, initial_posture, initial_state

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
ROLL = SCENARIOS / "ramv_foot_roll.yaml"


def test_perturbation_is_seeded_gaussian_of_the_given_size(icub):
    """initial_state.perturbation = sigma: q_j(0) = the unperturbed posture + N(0, sigma^2) per
    joint from default_rng(seed): the same seed gives the same state, another seed another one;
    0 leaves the state as it was."""
    base = load_scenario(SCENARIOS / "ramv_stand.yaml").scenario
    q0 = initial_posture(icub, base)
    s_a = initial_state(
        icub,
        load_scenario(
            SCENARIOS / "ramv_stand.yaml", ["initial_state.perturbation=0.01", "seed=3"]
        ).scenario,
    )
    s_b = initial_state(
        icub,
        load_scenario(
            SCENARIOS / "ramv_stand.yaml", ["initial_state.perturbation=0.01", "seed=3"]
        ).scenario,
    )
    s_c = initial_state(
        icub,
        load_scenario(
            SCENARIOS / "ramv_stand.yaml", ["initial_state.perturbation=0.01", "seed=4"]
        ).scenario,
    )
    assert np.array_equal(s_a.q_j, s_b.q_j) and not np.array_equal(s_a.q_j, s_c.q_j)
    expected = q0 + np.random.default_rng(3).normal(0.0, 0.01, q0.shape)
    assert np.array_equal(s_a.q_j, expected)
    assert np.array_equal(initial_state(icub, base).q_j, q0)


def test_roll_rate_turns_the_body_about_the_edge(icub):
    """foot_roll.rate_deg_s: the robot starts turning rigidly about the edge line, further into
    the roll: omega_B = rate * (the roll's signed axis), every point's velocity omega x (p - pivot),
    so the toe edge is still and the heel rises (toe roll: omega about +y)."""
    sc = load_scenario(ROLL).scenario
    s = initial_state(icub, sc)
    pivot, axis, sign = foot_roll_pivot(icub, s, "both", "toe")
    omega = np.radians(sc.initial_state.foot_roll.rate_deg_s) * sign * axis
    assert np.allclose(s.omega_base, omega, atol=1e-15) and omega[1] > 0
    assert np.allclose(s.v_base, np.cross(omega, s.p_base - pivot), atol=1e-15)
    assert np.all(s.dq_j == 0)
    mq = icub.model.compute(s)
    for side in ("left", "right"):  # the velocity of the toe-edge midpoint of each sole is ~0
        foot = mq.feet[side]
        r = icub.config.feet[side].rectangle
        toe = foot.p + foot.R @ np.array([r.x_max, 0.5 * (r.y_min + r.y_max), 0.0])
        v = (foot.J[:3] @ np.r_[s.v_base, s.omega_base, s.dq_j]) + np.cross(
            foot.J[3:] @ np.r_[s.v_base, s.omega_base, s.dq_j], toe - foot.p
        )
        assert np.abs(v).max() < 1e-3 * np.linalg.norm(omega)  # the edge lines differ by ~mm


def test_ensemble_plans_seeded_members_and_needs_a_perturbation(tmp_path):
    """--ensemble N: N members per variant with seed=0..N-1 (the last override), logs in
    <variant>/seed-<i>/; with initial_state.perturbation 0 the members would be identical: a
    clear error naming the key."""
    variants, _ = variants_module.plan_variants(
        ROLL,
        ["controller.rav=off,roll_collocated"],
        ["initial_state.perturbation=1e-4"],
        tmp_path,
        3,
    )
    assert len(variants) == 6
    assert [v.member for v in variants] == [0, 1, 2, 0, 1, 2]
    assert variants[4].overrides[-1] == "seed=1" and variants[4].group == "rav=roll_collocated"
    assert variants[4].log_path == tmp_path / "rav-roll_collocated" / "seed-1" / "run.h5"
    with pytest.raises(ScenarioError, match="initial_state.perturbation"):
        variants_module.plan_variants(ROLL, ["controller.rav=off"], [], tmp_path, 3)
    with pytest.raises(ScenarioError, match="--ensemble"):
        variants_module.plan_variants(ROLL, ["controller.rav=off"], [], tmp_path, 0)


def test_ensemble_summary_is_median_and_range_of_the_logs(tmp_path):
    """Three members of 0.05 s: the summary's median/min/max of each numeric metric are those of
    the three logs' /metrics (re-computed here), written to compare_ensemble.json."""
    result = compare.compare_scenario(
        ROLL,
        ["controller.rav=off"],
        ["duration=0.05", "initial_state.perturbation=1e-3"],
        tmp_path,
        workers=1,
        figures=False,
        ensemble=3,
    )
    (e,) = result.ensembles
    assert e.n == 3 and e.summary("status") == {"completed": 3}
    values = []
    for p in e.paths:
        with RunLog(p) as log:
            values.append(float(log.metrics["com_error_rms"]))
    assert len(set(values)) == 3  # the perturbation did perturb
    s = e.summary("com_error_rms")
    assert (s["median"], s["min"], s["max"]) == (sorted(values)[1], min(values), max(values))
    data = json.loads((tmp_path / "compare_ensemble.json").read_text())
    m = data["variants"][0]["metrics"]["com_error_rms"]
    assert m["values"] == values and m["median"] == s["median"]
    assert e.text("fell") == "0/3"
    assert math.isnan(ensemble.EnsembleStats("x", [], [], {"a": [math.nan]}).summary("a")["median"])
