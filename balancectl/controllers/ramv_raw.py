"""The RAM/V controller's raw model quantities (``mq.ramv_raw``): what one tick of Kanamiya 2018's
eq. (15) reads, from one Pinocchio pass, in the form the controller's fast path uses
(balancectl/controllers/ramv.py, :meth:`RamvController.evaluate_fast`).

One pass: ``ccrba(q, v)`` (the placements, the centroidal map A_G and the centroidal momentum
h_G = A_G v, the CoM), then the joint Jacobians and the sole frames from those placements. From
them, in the quasi-velocity coordinates of Kanamiya 2018, Sec. 2 (quasi_velocity.py):

* J_com,j = A_G[:3, j] / m: the CoM's joint Jacobian is the linear rows of the centroidal map over
  the mass (m v_C = the linear momentum), so no jacobianCenterOfMass pass;
* J_c (6k, n) of eq. (4): [J_F,lin,j - J_com,j; J_F,ang,j] per sole (the mixed base columns of
  J_F X^-1 are C_c^T = [[1, -S(p_F - p_C)], [0, 1]] in closed form: X = [[1, -S(p_C - p_B)],
  [0, 1]] has the closed-form inverse [[1, S(p_C - p_B)], [0, 1]], so no 6x6 inverse);
* I_C = A_G[3:, 3:6] R^T and H_C = A_G[3:, j] (eq. 2); H = h_G, v_C = h_G[:3] / m.

The joint columns are gathered from Pinocchio's tree order into balancectl's (``idx_v``): the same
numbers, no product. Registered with the model layer like momentum_raw.py, so that the model
knows nothing of this controller.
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
from balancectl.model.rotations import matmul3t_floats


class RamvRaw(NamedTuple):
    """One state's quantities for RAM/V's fast path (module docstring), feet in the model's order
    (``PinocchioModel.sole_frame_ids``). Tuples are Python floats."""

    J_c: np.ndarray  # (6k, n) eq. (4)'s J_c of all the model's soles stacked, C-ordered
    H_C: np.ndarray  # (3, n) coupling inertia (a view of the gathered A_G rows)
    I_com: tuple[float, ...]  # (9,) I_C row-major, world axes at the CoM [kg m^2]
    H: np.ndarray  # (6,) centroidal momentum [kg m/s; kg m^2/s]
    p_com: tuple[float, float, float]  # [m]
    v_com: tuple[float, float, float]  # [m/s] = H[:3] / m
    feet_p: tuple[tuple[float, float, float], ...]  # per sole, its origin [m]
    feet_R: tuple[tuple[float, ...], ...]  # per sole, R_world_sole row-major (9,)


def compute_ramv_raw(pm: PinocchioModel, mq: ModelQuantities) -> None:
    """:class:`RamvRaw` (module docstring), and p_com and H with it (as computed first: a quantity
    of ModelQuantities never changes once read). Every array is new (the group is cached on
    ``mq``; views of ``pin.Data`` would change under it)."""
    model, data = pm.model, pm.data
    pin.ccrba(model, data, mq._q, mq._v)  # placements, A_G, h_G, CoM
    pin.computeJointJacobians(model, data)  # from the placements just computed
    blocks, feet_p, feet_R = [], [], []
    for fid in pm.sole_frame_ids.values():
        T = pin.updateFramePlacement(model, data, fid).homogeneous.tolist()
        blocks.append(pin.getFrameJacobian(model, data, fid, _LWA))
        feet_p.append((T[0][3], T[1][3], T[2][3]))
        feet_R.append((*T[0][:3], *T[1][:3], *T[2][:3]))
    blocks.append(data.Ag)
    k6 = 6 * len(feet_p)
    rows = np.concatenate(blocks).take(pm.idx_v, axis=1)  # (6k + 6, n), balancectl's order
    m = pm.mass
    J_com_j = rows[k6 : k6 + 3] / m
    rows[:k6].reshape(-1, 2, 3, pm.n)[:, 0] -= J_com_j  # the linear rows: J_F,lin,j - J_com,j
    H = data.hg.vector.copy()
    hx, hy, hz = H[:3].tolist()
    # I_C = A_G[3:, 3:6] R^T (Pinocchio's free-flyer omega is in the base frame)
    I_com = matmul3t_floats(
        tuple(data.Ag[3:6, 3:6].ravel().tolist()), tuple(mq.state.R_world_base.ravel().tolist())
    )
    p_com = data.com[0].copy()
    raw = RamvRaw(
        rows[:k6],
        rows[k6 + 3 :],
        I_com,
        H,
        tuple(p_com.tolist()),
        (hx / m, hy / m, hz / m),
        tuple(feet_p),
        tuple(feet_R),
    )
    mq.__dict__["ramv_raw"] = raw
    mq.__dict__.setdefault("p_com", p_com)
    mq.__dict__.setdefault("H", H)


register_quantity("ramv_raw", compute_ramv_raw)
