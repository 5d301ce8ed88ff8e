"""The C kernel of the momentum controller (balancectl/controllers/_momentum_kernel.c) against its
reference, the numpy path of balancectl/controllers/momentum.py: the same tick, term by term, on
random states, for one welded foot and two feet, both variants, both posture references."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.controllers import momentum as mom
from balancectl.controllers.base import ControlContext
from balancectl.controllers.references import References
from balancectl.model.sampling import random_state

CASES = [
    (feet, variant, ref)
    for feet in (("left",), ("right",), ("left", "right"))
    for variant in mom.VARIANTS
    for ref in mom.POSTURE_REFERENCES
]


def test_kernel_is_built():
    """CI builds the extension (pip install -e .): the default is the C kernel, not a fallback."""
    assert mom._momentum_kernel is not None


def _pair(robot, feet, variant, ref, s0):
    """The same controller twice, C kernel and Python path, reset at s0."""
    spec = {"com": {"type": "sinusoid", "axis": "y", "amplitude": 0.05, "frequency": 0.3}}
    out = []
    for kernel in ("c", "python"):
        refs = References(spec)
        opts = {"variant": variant, "posture_reference": ref, "kernel": kernel}
        ctx = ControlContext(
            robot, feet, len(feet) == 1, 1e-3, refs, robot.config.gains("momentum"), opts
        )
        ctrl = mom.MomentumController(ctx)
        mq = robot.model.compute(s0)
        refs.reset(0.0, mq.p_com, s0.R_world_base)
        ctrl.reset(0.0, s0, mq)
        out.append(ctrl)
    return out


def _close(a, b, what, rtol=1e-9):
    scale = max(1.0, float(np.abs(b).max()))
    err = float(np.abs(np.asarray(a) - np.asarray(b)).max())
    assert err <= rtol * scale, f"{what}: |c - python| = {err:.3g} (scale {scale:.3g})"


@pytest.mark.parametrize("feet,variant,ref", CASES)
def test_kernel_matches_the_python_path(icub, rng, feet, variant, ref):
    s0 = icub.standing_state(support="both" if len(feet) == 2 else feet[0])
    c, py = _pair(icub, feet, variant, ref, s0)
    assert c._kernel is not None and py._kernel is None
    for trial in range(4):
        s = random_state(icub, rng, velocity=0.5, spread=0.2)
        t = 0.37 * (trial + 1)
        # fresh ModelQuantities for each path: the C path reads Pinocchio's raw outputs
        a = c.evaluate(t, s, icub.model.compute(s))
        b = py.evaluate(t, s, icub.model.compute(s))
        for name in ("H_tilde", "I_H", "Hdot_star", "tau_0", "tau", "f", "q_j_desired"):
            _close(getattr(a, name), getattr(b, name), f"{feet} {variant} {ref}: {name}")
        _close(a.torque_map.tau_c, b.torque_map.tau_c, "tau_c")
        _close(a.torque_map.T_f, b.torque_map.T_f, "T_f")
        _close(a.G, b.G, "G")
        assert a.solution.status == b.solution.status
        if len(feet) == 2:  # the QP's cost, as the kernel wrote it and as build() forms it
            _close(c._builder.cost_P, py._builder.cost_P, "QP P")
            _close(c._builder.cost_q, py._builder.cost_q, "QP q")


def test_kernel_rejects_bad_arguments(icub):
    """Wrong sizes or dtypes raise (never a read past a buffer)."""
    k = mom._momentum_kernel
    n, nv = icub.n, icub.n + 6
    z = np.zeros
    args = [
        np.arange(6, nv, dtype=np.int64), np.eye(nv), z(nv), z((6, nv)), np.eye(3), z(3), z(3), 1,
        z((6, nv)), z((6, nv)), z(6), z(6), z(3), z(3), z(6), z(n), z(n), z(n), z(n),
        1.0, False, 0.0, z(n), z((n, 6)), z((6, 6)), z(n), z((6, 6)), z(6), z((1, 3)), z(3),
    ]  # fmt: skip
    bad_size = list(args)
    bad_size[15] = z(n - 1)
    with pytest.raises(ValueError, match="argument 15"):
        k.core(*bad_size)
    bad_type = list(args)
    bad_type[0] = np.arange(6, nv, dtype=float)
    with pytest.raises(TypeError, match="int64"):
        k.core(*bad_type)
    with pytest.raises(TypeError, match="30 arguments"):
        k.core(*args[:-1])
    bad_k = list(args)
    bad_k[7] = 3
    with pytest.raises(ValueError, match="k"):
        k.core(*bad_k)


def test_kernel_path_through_a_failed_qp(icub, rng, monkeypatch):
    """When the QP fails (here: every backend raises), the C path takes the reference path for that
    tick's relaxed torques (eq. 15a with the wrenches chosen): the same torques as the Python path."""
    import daqp
    import qpsolvers

    def boom(*args, **kwargs):
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(qpsolvers, "solve_problem", boom)
    monkeypatch.setattr(daqp, "solve", boom)
    s0 = icub.standing_state(support="both")
    c, py = _pair(icub, ("left", "right"), "classical", "fixed", s0)
    s = random_state(icub, rng, velocity=0.3, spread=0.1)
    a = c.evaluate(0.5, s, icub.model.compute(s))
    b = py.evaluate(0.5, s, icub.model.compute(s))
    assert a.solution.status == b.solution.status == mom.QPStatus.FAILED
    _close(a.tau, b.tau, "tau after a failed QP")
    _close(a.tau_0, b.tau_0, "tau_0 after a failed QP")


def test_cached_raw_quantities_survive_other_pinocchio_calls(icub, rng):
    """momentum_raw is cached on its ModelQuantities: computing other states on the same model
    (the same pin.Data) between two evaluations of one state changes nothing."""
    s0 = icub.standing_state(support="both")
    c, _ = _pair(icub, ("left", "right"), "corrected", "fixed", s0)
    s = random_state(icub, rng, velocity=0.3, spread=0.1)
    mq = icub.model.compute(s)
    a = c.evaluate(0.2, s, mq).tau.copy()
    for _ in range(3):
        other = random_state(icub, rng)
        _ = icub.model.compute(other).momentum_raw  # Pinocchio runs on the shared data again
    b = c.evaluate(0.2, s, mq).tau
    assert np.array_equal(a, b)


def test_kernel_refuses_big_endian_arrays(icub):
    k = mom._momentum_kernel
    A, out = np.eye(2), np.zeros(2)
    bad = np.array([1.0, 2.0], dtype=">f8" if np.little_endian else "<f8")
    with pytest.raises(ValueError):
        k.matvec(A, bad, out)
    k.matvec(A, np.array([1.0, 2.0]), out)
    assert out.tolist() == [1.0, 2.0]


@pytest.mark.parametrize("variant", mom.VARIANTS)
def test_whole_runs_agree_between_the_c_and_the_python_paths(tmp_path, variant):
    """End to end: 1.5 s of the two-feet scenario (the QP every tick) with controller.kernel c and
    python: the logged joint trajectories stay within 1e-10 rad (rounding only, not a different
    controller), and so do the torques relative to their size."""
    from pathlib import Path

    from balancectl.log import RunLog
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "nava_two_feet.yaml"
    logs = {}
    for kernel in mom.KERNELS:
        sets = ["duration=1.5", f"controller.variant={variant}", f"controller.kernel={kernel}"]
        result = run(load_scenario(scenario, sets), tmp_path / kernel)
        assert result.status == "completed", result.reason
        with RunLog(result.path) as log:
            logs[kernel] = (log["state/joint_positions"][:], log["control/joint_torques"][:])
    (q_c, tau_c), (q_py, tau_py) = logs["c"], logs["python"]
    assert np.abs(q_c - q_py).max() < 1e-10  # measured 7e-14 rad
    assert np.abs(tau_c - tau_py).max() < 1e-9 * max(1.0, np.abs(tau_py).max())  # 5e-12 N m
