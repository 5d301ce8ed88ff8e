"""The controller's model: a Pinocchio wrapper working in balancectl's conventions.

Pinocchio's free-flyer velocity is *local* (base-frame linear velocity of the base origin and
base-frame angular velocity) and its joints come in tree order. balancectl uses the *mixed* base
velocity and the joint order of ``models/<robot>.yaml`` (DESIGN.md). The change of coordinates

    nu_pin = S nu,     S = blkdiag(R^T, R^T, P)       (P: joint permutation)

is made in exactly one place, :meth:`PinocchioModel.compute`. With nu_dot_pin = S nu_dot + S_dot nu,
the equations of motion M_pin nu_dot_pin + h_pin = tau_pin become, in mixed coordinates,

    M = S^T M_pin S,   h = S^T (h_pin + M_pin S_dot nu),   S_dot nu = [-R^T (omega x v_B); 0; 0].

:meth:`PinocchioModel.compute` returns a :class:`ModelQuantities`, whose quantities are computed on
first access, each group of Pinocchio calls at most once per state (a tick pays only for what its
controller reads); Lemma 1 of Nava et al. 2016 (eqs. 3-6) is :meth:`ModelQuantities.lemma1`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from balancectl.errors import ModelError
from balancectl.model.config import RobotConfig
from balancectl.model.rotations import rpy_to_matrix, skew
from balancectl.model.state import RobotState
from balancectl.model.urdf import PreparedUrdf

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s^2] world frame, z up (DESIGN.md)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class FootQuantities(NamedTuple):
    """Kinematics of one sole frame C_k (Nava et al. 2016, eq. 2), mixed coordinates."""

    p: np.ndarray  # (3,) [m] sole origin, world
    R: np.ndarray  # (3,3) world <- sole
    J: np.ndarray  # (6, 6+n) twist [p_dot; omega] = J nu, world-aligned at the sole origin
    Jdot_nu: np.ndarray  # (6,) J_dot nu: [classical linear; angular] acceleration when nu_dot = 0


@dataclass(frozen=True)
class Lemma1:
    """The change of coordinates of Lemma 1 of Nava et al. 2016, eqs. (3)-(6).

    nu_bar = T nu = [CoM velocity; average angular velocity; dq_j]. In these coordinates the mass
    matrix is block diagonal, M_bar = T^-T M T^-1 = blkdiag(M_bar_b, M_bar_j) with
    M_bar_b = diag(m 1_3, I(q)) (eq. 6a), and G_bar = m g e_3 (eq. 6c). The bias term and the
    constraint drift follow from nu = T^-1 nu_bar:

        h_bar = T^-T (h - M a_T),   J_bar_dot nu_bar = J_dot nu - J a_T,   a_T = T^-1 T_dot nu.
    """

    T: np.ndarray  # (6+n, 6+n)
    T_inv: np.ndarray
    M_bar: np.ndarray
    h_bar: np.ndarray
    nu_bar: np.ndarray
    a_T: np.ndarray  # T^-1 T_dot nu
    J_bar: dict[str, np.ndarray]  # per foot, (6, 6+n) = J T^-1 (eq. 6d)
    Jdot_nu_bar: dict[str, np.ndarray]  # per foot, (6,) = J_bar_dot nu_bar

    @property
    def M_bar_b(self) -> np.ndarray:
        return self.M_bar[:6, :6]

    @property
    def M_bar_j(self) -> np.ndarray:
        return self.M_bar[6:, 6:]


# Which method of PinocchioModel computes each lazily computed quantity of ModelQuantities (the
# quantities of one method share its Pinocchio calls).
_GROUPS: dict[str, Any] = {  # name -> method of PinocchioModel, or a registered function
    "feet": "_kinematics",
    "p_com": "_kinematics",
    "_feet_J": "_kinematics",
    "_feet_Jdot_nu": "_kinematics",
    "v_com": "_com_rates",
    "Jdot_nu_com": "_com_rates",
    "h": "_dynamics",
    "M_j": "_dynamics",
    "_M_pin": "_dynamics",
    "M": "_mass_matrix",
    "g": "_gravity",
    "J_com": "_com_jacobian",
    "A": "_centroidal",
    "H": "_centroidal",
    "Adot_nu": "_centroidal_rate",
    "_I_com_dot": "_centroidal_rate",
}


def register_quantity(
    name: str, compute: Callable[[PinocchioModel, ModelQuantities], None]
) -> None:
    """Add a lazily computed quantity ``name`` to every :class:`ModelQuantities`: ``compute(model,
    mq)`` puts it (and may put others it computes on the way) into ``mq.__dict__``. For what one
    controller needs and nothing else reads (the momentum controller's raw Pinocchio outputs), so
    that the model layer imports no controller."""
    if name in _GROUPS:
        raise ModelError(f"model quantity {name!r} is already defined")
    _GROUPS[name] = compute


class ModelQuantities:
    """What controllers need at one state, in mixed coordinates and balancectl's joint order.

    Read-only. Each group of quantities is computed on first access and kept (:data:`_GROUPS`), so
    that a controller pays only for what it reads: the posture baseline never forms M or h, RAM/V
    never M, h or g, the momentum controller never g or J_com (each numpy call costs 1-4 us here,
    as much as a Pinocchio algorithm). Every group passes the configuration to Pinocchio again
    and reads nothing an earlier call left in the shared ``pin.Data`` (checked against a fresh
    Data, bit for bit: see _centroidal_rate for the one algorithm that needed care), so a group
    computed late, after other states were computed, is still the one of :attr:`state`.
    """

    state: RobotState
    mass: float  # [kg]
    M: np.ndarray  # (6+n, 6+n) mass matrix
    M_j: np.ndarray  # (n, n) its joint block M[6:, 6:] (formed without the rest of M)
    h: np.ndarray  # (6+n,) Coriolis, centrifugal and gravity: M nu_dot + h = B tau + sum J^T f
    g: np.ndarray  # (6+n,) gravity part of h
    p_com: np.ndarray  # (3,) [m]
    v_com: np.ndarray  # (3,) [m/s]
    J_com: np.ndarray  # (3, 6+n)
    Jdot_nu_com: np.ndarray  # (3,)
    A: np.ndarray  # (6, 6+n) centroidal momentum matrix J_G: H = A nu, H = [linear; angular] at CoM
    Adot_nu: np.ndarray  # (6,)
    H: np.ndarray  # (6,) centroidal momentum [kg m/s; kg m^2/s]
    feet: dict[str, FootQuantities]
    _I_com_dot: np.ndarray  # (3, 3) d/dt I_com (Lemma 1 needs it)
    _feet_J: np.ndarray  # (6k, 6+n) the feet's J stacked in the model's order (feet[k].J are views)
    _feet_Jdot_nu: np.ndarray  # (6k,) their J_dot nu, likewise
    _M_pin: np.ndarray  # (6+n, 6+n) Pinocchio's mass matrix (M = S^T M_pin S, formed on demand)
    _model: PinocchioModel
    _q: np.ndarray  # Pinocchio's configuration, velocity and acceleration S_dot nu at the state
    _v: np.ndarray
    _a0: np.ndarray

    def __init__(
        self,
        model: PinocchioModel,
        state: RobotState,
        q: np.ndarray,
        v: np.ndarray,
        a0: np.ndarray,
    ) -> None:
        self.__dict__.update(state=state, mass=model.mass, _model=model, _q=q, _v=v, _a0=a0)

    def __getattr__(self, name: str) -> Any:
        # Called only for an attribute not in the instance dict yet: compute its group.
        group = _GROUPS.get(name)
        if group is None:
            raise AttributeError(f"'ModelQuantities' object has no attribute {name!r}")
        if isinstance(group, str):
            getattr(self._model, group)(self)
        else:  # a group a controller registered (register_quantity)
            group(self._model, self)
        return self.__dict__[name]

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"ModelQuantities is read-only (cannot set {name!r})")

    def __repr__(self) -> str:
        done = sorted(k for k in self.__dict__ if not k.startswith("_"))
        return f"ModelQuantities(n={self.n}, computed={done})"

    @property
    def n(self) -> int:
        return self.state.n

    def stacked_feet(self, sides: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(J, J_dot nu) of the soles ``sides`` stacked in that order, (6k, 6+n) and (6k,): views
        when ``sides`` are all the model's feet in its order, new arrays otherwise."""
        feet = self.feet
        if sides == tuple(feet):
            return self._feet_J, self._feet_Jdot_nu
        return (
            np.concatenate([feet[k].J for k in sides]),
            np.concatenate([feet[k].Jdot_nu for k in sides]),
        )

    @property
    def I_com(self) -> np.ndarray:
        """Locked (composite) inertia about the CoM, world axes: I(q) of Lemma 1, I_C of Kanamiya."""
        return self.A[3:6, 3:6]

    @property
    def H_C(self) -> np.ndarray:
        """Coupling inertia H_C (Kanamiya 2018, eq. 2): joint rates -> centroidal angular momentum."""
        return self.A[3:6, 6:]

    @cached_property
    def lemma1(self) -> Lemma1:
        """Lemma 1 of Nava et al. 2016, eqs. (3)-(6)."""
        n, m = self.n, self.mass
        M_b, M_bj = self.M[:6, :6], self.M[:6, 6:]
        r = self.p_com - self.state.p_base
        cX_B = np.eye(6)
        cX_B[:3, 3:] = -skew(r)  # eq. (4b)
        cX_B_inv = np.eye(6)
        cX_B_inv[:3, 3:] = skew(r)
        Mb_inv_Mbj = np.linalg.solve(M_b, M_bj)
        T = np.eye(6 + n)
        T[:6, :6] = cX_B
        T[:6, 6:] = cX_B @ Mb_inv_Mbj  # eq. (4a)
        T_inv = np.eye(6 + n)
        T_inv[:6, :6] = cX_B_inv
        T_inv[:6, 6:] = -Mb_inv_Mbj
        nu = self.state.nu
        nu_bar = T @ nu
        # T_top = M_bar_b^-1 A, so T_top_dot nu = M_bar_b^-1 (A_dot nu - M_bar_b_dot nu_bar_b) with
        # M_bar_b_dot = diag(0, I_dot), I_dot = d/dt A[3:6, 3:6].
        M_bar_b = np.zeros((6, 6))
        M_bar_b[:3, :3] = m * np.eye(3)
        M_bar_b[3:, 3:] = self.I_com
        I_dot = self._I_com_dot
        rhs = self.Adot_nu.copy()
        rhs[3:] -= I_dot @ nu_bar[3:6]
        Tdot_nu = np.zeros(6 + n)
        Tdot_nu[:6] = np.linalg.solve(M_bar_b, rhs)
        a_T = T_inv @ Tdot_nu
        M_bar = T_inv.T @ self.M @ T_inv
        h_bar = T_inv.T @ (self.h - self.M @ a_T)
        J_bar = {k: f.J @ T_inv for k, f in self.feet.items()}
        Jdot_nu_bar = {k: f.Jdot_nu - f.J @ a_T for k, f in self.feet.items()}
        return Lemma1(T, T_inv, M_bar, h_bar, nu_bar, a_T, J_bar, Jdot_nu_bar)


class PinocchioModel:
    """The robot in Pinocchio, with the sole frames of ``models/<robot>.yaml`` added."""

    def __init__(self, config: RobotConfig, urdf: PreparedUrdf) -> None:
        self.config = config
        self.urdf = urdf
        try:
            self.model = pin.buildModelFromUrdf(str(urdf.path), pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"{urdf.path}: Pinocchio cannot load the URDF: {exc}") from exc
        self.model.gravity.linear = GRAVITY
        self.n = config.n
        if self.model.nv != 6 + self.n:
            raise ModelError(
                f"robot {config.name}: Pinocchio sees {self.model.nv - 6} joints, the YAML lists {self.n}"
            )
        self.idx_v = np.array(
            [self.model.joints[self.model.getJointId(j)].idx_v for j in config.joints]
        )
        self.idx_q = np.array(
            [self.model.joints[self.model.getJointId(j)].idx_q for j in config.joints]
        )
        self.sole_frame_ids: dict[str, int] = {}
        for side, foot in config.feet.items():
            parent = self.model.getFrameId(foot.link)
            if parent >= self.model.nframes:
                raise ModelError(f"robot {config.name}: no frame {foot.link} in the URDF")
            pf = self.model.frames[parent]
            offset = pin.SE3(
                rpy_to_matrix(np.radians(foot.rpy_deg)), np.array(foot.position, dtype=float)
            )
            frame = pin.Frame(
                foot.sole_frame,
                pf.parentJoint,
                parent,
                pf.placement * offset,
                pin.FrameType.OP_FRAME,
            )
            self.sole_frame_ids[side] = self.model.addFrame(frame)
        self.data = self.model.createData()
        self.mass = float(pin.computeTotalMass(self.model))
        nv = self.model.nv
        self._triu = np.triu(np.ones((nv, nv), dtype=bool))
        self._S_template = np.zeros((nv, nv))
        self._S_template[self.idx_v, np.arange(6, 6 + self.n)] = 1.0
        self._S = self._S_template.copy()  # the buffer of _selection_buffer, and its rotation
        self._S_rotation: np.ndarray | None = None
        self._zero_v = np.zeros(nv)
        # balancectl's joints in Pinocchio's order, when each has one coordinate (idx_q = idx_v + 1
        # covering the configuration after the free flyer): then q and v are two concatenations
        order = np.argsort(self.idx_v)
        one_dof = self.model.nq == 7 + self.n and np.array_equal(
            self.idx_v[order], np.arange(6, nv)
        )
        one_dof = one_dof and np.array_equal(self.idx_q, self.idx_v + 1)
        self._tree_order = order if one_dof else None
        # flat indices into crba's output (upper triangle) of the symmetric M_pin and of its joint
        # block M[6:, 6:] = M_pin[idx_v][:, idx_v]
        k = np.arange(nv * nv).reshape(nv, nv)
        self._sym_flat = np.where(self._triu, k, k.T)
        self._joint_flat = self.idx_v[:, None] * nv + self.idx_v[None, :]
        self._vidx64 = np.ascontiguousarray(self.idx_v, dtype=np.int64)

    # -- coordinates -------------------------------------------------------------------------
    def to_pinocchio(self, s: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of Pinocchio's free-flyer model for a balancectl state."""
        q, v, _ = self._coordinates(s)
        return q, v

    def _coordinates(self, s: RobotState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a0): :meth:`to_pinocchio` and Pinocchio's acceleration a0 = S_dot nu at
        nu_dot = 0 (:meth:`compute`), from one reading of the base's rotation and velocities."""
        # v[:6] = blkdiag(R^T, R^T) [v_B; omega_B] on Python floats: each component is the sum
        # R[0, i] x + R[1, i] y + R[2, i] z in that order, the bits of numpy's R^T @ x.
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = s.R_world_base.tolist()
        vx, vy, vz = s.v_base.tolist()
        wx, wy, wz = s.omega_base.tolist()
        # nu_dot_pin = S nu_dot + S_dot nu; with nu_dot = 0 the Pinocchio acceleration is S_dot nu:
        # a0[:3] = -R^T (omega x v_B), on Python floats (the bits of numpy's product, as above).
        cx, cy, cz = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
        a0 = self._zero_v.copy()
        a0[:3] = (
            -r00 * cx + -r10 * cy + -r20 * cz,
            -r01 * cx + -r11 * cy + -r21 * cz,
            -r02 * cx + -r12 * cy + -r22 * cz,
        )
        if self._tree_order is None:
            return (*self._to_pinocchio_indexed(s), a0)
        q = np.concatenate((s.p_base, s.quat_world_base, s.q_j.take(self._tree_order)))
        v = np.concatenate(
            (
                (
                    r00 * vx + r10 * vy + r20 * vz,
                    r01 * vx + r11 * vy + r21 * vz,
                    r02 * vx + r12 * vy + r22 * vz,
                    r00 * wx + r10 * wy + r20 * wz,
                    r01 * wx + r11 * wy + r21 * wz,
                    r02 * wx + r12 * wy + r22 * wz,
                ),
                s.dq_j.take(self._tree_order),
            )
        )
        return q, v, a0

    def _to_pinocchio_indexed(self, s: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`to_pinocchio` for any joint layout."""
        q = np.zeros(self.model.nq)
        q[:3] = s.p_base
        q[3:7] = s.quat_world_base
        q[self.idx_q] = s.q_j
        RT = s.R_world_base.T
        v = np.zeros(self.model.nv)
        v[:3] = RT @ s.v_base
        v[3:6] = RT @ s.omega_base
        v[self.idx_v] = s.dq_j
        return q, v

    def selection(self, R: np.ndarray) -> np.ndarray:
        """S with nu_pin = S nu (mixed, balancectl order)."""
        S = self._S_template.copy()
        S[:3, :3] = R.T
        S[3:6, 3:6] = R.T
        return S

    def _selection_buffer(self, R: np.ndarray) -> np.ndarray:
        """:meth:`selection` in a buffer reused by every call (valid until the next call), set for
        the rotation array ``R`` unless it was set for that same array last."""
        S = self._S
        if R is not self._S_rotation:
            RT = R.T
            S[:3, :3] = RT
            S[3:6, 3:6] = RT
            self._S_rotation = R
        return S

    def frame_pose(self, s: RobotState, name: str) -> pin.SE3:
        """World pose of any frame of the model (e.g. a link or a sole frame)."""
        q, _ = self.to_pinocchio(s)
        fid = self.model.getFrameId(name)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].copy()

    def com(self, s: RobotState) -> np.ndarray:
        q, _ = self.to_pinocchio(s)
        return pin.centerOfMass(self.model, self.data, q).copy()

    # -- the per-tick computation ------------------------------------------------------------
    def compute(self, s: RobotState) -> ModelQuantities:
        """:class:`ModelQuantities` at the state ``s`` (each quantity computed on first access)."""
        q, v, a0 = self._coordinates(s)
        return ModelQuantities(self, s, q, v, a0)

    # The groups of ModelQuantities (_GROUPS). Products with S stay dense (BLAS orders their sums
    # its own way: a product by blocks was measured to change the last bits) but share one buffer;
    # the joint block of M, a permutation of M_pin, is gathered (the same bits, checked).
    def _kinematics(self, mq: ModelQuantities) -> None:
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, mq._q, mq._v, mq._a0)
        pin.computeJointJacobians(model, data)  # from the placements just computed
        pin.updateFramePlacements(model, data)
        S = self._selection_buffer(mq.state.R_world_base)
        k = len(self.sole_frame_ids)
        J_all = np.empty((6 * k, model.nv))
        Jdot_nu_all = np.empty(6 * k)
        feet = {}
        for i, (side, fid) in enumerate(self.sole_frame_ids.items()):
            J_lwa = pin.getFrameJacobian(model, data, fid, _LWA)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA)
            T = data.oMf[fid].homogeneous  # (a copy)
            rows = slice(6 * i, 6 * i + 6)
            np.matmul(J_lwa, S, out=J_all[rows])
            Jdot_nu_all[rows] = acc.vector  # [linear; angular]
            feet[side] = FootQuantities(
                T[:3, 3].copy(), T[:3, :3].copy(), J_all[rows], Jdot_nu_all[rows]
            )
        p_com = pin.centerOfMass(model, data, pin.KinematicLevel.POSITION)  # (a copy)
        mq.__dict__.update(feet=feet, _feet_J=J_all, _feet_Jdot_nu=Jdot_nu_all)
        mq.__dict__.setdefault("p_com", p_com)  # (as computed first: _momentum_raw has it too)

    def _com_rates(self, mq: ModelQuantities) -> None:
        data = self.data
        pin.centerOfMass(self.model, data, mq._q, mq._v, mq._a0)
        mq.__dict__.update(v_com=data.vcom[0].copy(), Jdot_nu_com=data.acom[0].copy())

    def _dynamics(self, mq: ModelQuantities) -> None:
        model, data = self.model, self.data
        C = pin.crba(model, data, mq._q)  # crba fills the upper triangle
        # the symmetric completion; + 0.0 turns -0.0 into +0.0 (the bits of U + U^T)
        M_pin = C.take(self._sym_flat)
        M_pin += 0.0
        h_pin = pin.rnea(model, data, mq._q, mq._v, self._zero_v)
        S = self._selection_buffer(mq.state.R_world_base)
        mq.__dict__.update(
            h=S.T @ (h_pin + M_pin @ mq._a0),
            M_j=M_pin.take(self._joint_flat),  # (S^T M_pin S)[6:, 6:]
            _M_pin=M_pin,
        )

    def _mass_matrix(self, mq: ModelQuantities) -> None:
        M_pin = mq._M_pin
        S = self._selection_buffer(mq.state.R_world_base)
        M = S.T @ M_pin @ S
        mq.__dict__["M"] = 0.5 * (M + M.T)  # exactly symmetric (the products round differently)

    def _gravity(self, mq: ModelQuantities) -> None:
        g_pin = pin.computeGeneralizedGravity(self.model, self.data, mq._q)
        mq.__dict__["g"] = self._selection_buffer(mq.state.R_world_base).T @ g_pin

    def _com_jacobian(self, mq: ModelQuantities) -> None:
        J_com = pin.jacobianCenterOfMass(self.model, self.data, mq._q)
        mq.__dict__["J_com"] = J_com @ self._selection_buffer(mq.state.R_world_base)

    def _centroidal(self, mq: ModelQuantities) -> None:
        pin.computeCentroidalMap(self.model, self.data, mq._q)
        A = self.data.Ag @ self._selection_buffer(mq.state.R_world_base)
        # H = A nu (computeCentroidalMap fills no data.hg; dccrba not in every Pinocchio version)
        mq.__dict__["A"] = A
        mq.__dict__.setdefault("H", A @ mq.state.nu)  # (as computed first: see _momentum_raw)

    def _centroidal_rate(self, mq: ModelQuantities) -> None:
        data = self.data
        s = mq.state
        # dccrba reads what centerOfMass leaves in data (subtree CoMs, it seems) without computing it:
        # measured, its dAg otherwise depends on the state of the previous call on this data
        pin.centerOfMass(self.model, data, mq._q, mq._v, mq._a0)
        pin.computeCentroidalMapTimeVariation(self.model, data, mq._q, mq._v)
        Ag, dAg = data.Ag, data.dAg
        # d/dt A[3:6, 3:6] = (dAg S + Ag S_dot)[3:6, 3:6], S_dot[3:6, 3:6] = d/dt R^T = -R^T S(omega)
        RT = s.R_world_base.T
        mq.__dict__.update(
            Adot_nu=dAg @ mq._v + Ag @ mq._a0,
            _I_com_dot=dAg[3:6, 3:6] @ RT - Ag[3:6, 3:6] @ RT @ skew(s.omega_base),
        )
