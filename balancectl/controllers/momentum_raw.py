"""The momentum controller's raw model quantities (``mq.momentum_raw``): Pinocchio's own outputs,
gathered for the C kernel (balancectl/controllers/_momentum_kernel.c) in one pass.

Registered with the model layer (:func:`balancectl.model.pinocchio_model.register_quantity`), so
that the model knows nothing of this controller; imported by balancectl/controllers/momentum.py.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from balancectl.model.pinocchio_model import (
    _LWA,
    ModelQuantities,
    PinocchioModel,
    register_quantity,
)

try:  # the C kernel (setup.py builds it); without it momentum_raw is never asked for
    from balancectl.controllers import _momentum_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _momentum_kernel = None  # type: ignore[assignment]


class MomentumRaw(NamedTuple):
    """Pinocchio's own outputs at one state, for the momentum controller's C kernel
    (balancectl/controllers/_momentum_kernel.c says how each is read): no mixed-coordinate
    products, no gathers, those happen in the kernel."""

    vidx: np.ndarray  # (n,) int64 Pinocchio velocity index of each balancectl joint
    M_pin: np.ndarray  # (nv, nv) crba (upper triangle)
    nle: np.ndarray  # (nv,) h_pin = rnea(q, v, 0)
    Ag: np.ndarray  # (6, nv) centroidal momentum matrix, Pinocchio's coordinates
    R: np.ndarray  # (3, 3) R_world_base
    p_com: np.ndarray  # (3,)
    p_base: np.ndarray  # (3,)
    feet: dict[str, tuple[np.ndarray, np.ndarray]]  # side -> (J_lwa, acc at 0)
    # side -> (4, 4) the sole's homogeneous pose (world <- sole): R_world_sole and p_sole
    T_sole: dict[str, np.ndarray]
    a0: np.ndarray  # (3,) the nonzero part of Pinocchio's acceleration S_dot nu at nu_dot = 0


def compute_momentum_raw(pm: PinocchioModel, mq: ModelQuantities) -> None:
    """:class:`MomentumRaw`, and p_com and H = A nu (= Ag v) with it, in one pass: one
    computeAllTerms (M, h, Ag, the joint Jacobians, the CoM) at Pinocchio's acceleration 0;
    the kernel adds the S_dot nu terms (h_pin + M_pin a0, J_dot nu = acc + J a0). Every array
    taken from ``pin.Data`` is a copy (the group is cached on ``mq``; views of ``pin.Data`` would
    change under it); a0 is a view of ``mq``'s own array. As few Python-level calls as the
    kernel allows (each costs ~1 us inside the control loop): the sole's pose is passed whole."""
    model, data = pm.model, pm.data
    q, v = mq._q, mq._v
    pin.computeAllTerms(model, data, q, v)
    feet, T_sole = {}, {}
    for side, fid in pm.sole_frame_ids.items():
        T_sole[side] = pin.updateFramePlacement(model, data, fid).homogeneous  # (a copy)
        # .vector is a view into the Motion that owns it (no reference kept): copy it while
        # `acc` holds the Motion (a temporary's .vector was measured to change under us)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA)
        feet[side] = (pin.getFrameJacobian(model, data, fid, _LWA), acc.vector.copy())
    p_com = data.com[0].copy()
    Ag = np.ascontiguousarray(data.Ag)  # Eigen's column-major storage: a C-ordered copy
    H = np.empty(6)
    _momentum_kernel.matvec(Ag, v, H)
    state = mq.state
    mq.__dict__["momentum_raw"] = MomentumRaw(
        pm._vidx64,
        np.ascontiguousarray(data.M),  # a C-ordered copy; the kernel reads its upper triangle,
        data.nle.copy(),  # the one Pinocchio's C++ writes
        Ag,
        state.R_world_base,
        p_com,
        state.p_base,
        feet,
        T_sole,
        mq._a0[:3],
    )
    # p_com and H as computed first (_kinematics, _centroidal have them too, rounded otherwise):
    # a quantity of ModelQuantities never changes once read
    mq.__dict__.setdefault("p_com", p_com)
    mq.__dict__.setdefault("H", H)


register_quantity("momentum_raw", compute_momentum_raw)
