"""The controller's model: a Pinocchio wrapper working in balancectl's conventions.

Pinocchio's free-flyer velocity is *local* (base-frame linear velocity of the base origin and
base-frame angular velocity) and its joints come in tree order. balancectl uses the *mixed* base
velocity and the joint order of ``models/<robot>.yaml`` (DESIGN.md). The change of coordinates

    nu_pin = S nu,     S = blkdiag(R^T, R^T, P)       (P: joint permutation)

is made in exactly one place, :meth:`PinocchioModel.compute`. With nu_dot_pin = S nu_dot + S_dot nu,
the equations of motion M_pin nu_dot_pin + h_pin = tau_pin become, in mixed coordinates,

    M = S^T M_pin S,   h = S^T (h_pin + M_pin S_dot nu),   S_dot nu = [-R^T (omega x v_B); 0; 0].

Everything a controller needs is computed once per tick by :meth:`PinocchioModel.compute` and
returned as a :class:`ModelQuantities`; Lemma 1 of Nava et al. 2016 (eqs. 3-6) is
:meth:`ModelQuantities.lemma1`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from balancectl.errors import ModelError
from balancectl.model.config import RobotConfig
from balancectl.model.rotations import cross3, rpy_to_matrix, skew
from balancectl.model.state import RobotState
from balancectl.model.urdf import PreparedUrdf

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s^2] world frame, z up (DESIGN.md)


@dataclass(frozen=True)
class FootQuantities:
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


@dataclass(frozen=True)
class ModelQuantities:
    """What controllers need at one state, in mixed coordinates and balancectl's joint order."""

    state: RobotState
    mass: float  # [kg]
    M: np.ndarray  # (6+n, 6+n) mass matrix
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

    @property
    def n(self) -> int:
        return self.state.n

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

    # set by PinocchioModel.compute (needs Pinocchio's dAg, not kept otherwise)
    _I_com_dot: np.ndarray = None  # type: ignore[assignment]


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

    # -- coordinates -------------------------------------------------------------------------
    def to_pinocchio(self, s: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of Pinocchio's free-flyer model for a balancectl state."""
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
        """Everything of :class:`ModelQuantities` at the state ``s``."""
        model, data = self.model, self.data
        q, v = self.to_pinocchio(s)
        S = self.selection(s.R_world_base)
        nu = s.nu
        # nu_dot_pin = S nu_dot + S_dot nu; with nu_dot = 0 the Pinocchio acceleration is S_dot nu.
        a0 = np.zeros(model.nv)
        a0[:3] = -s.R_world_base.T @ cross3(s.omega_base, s.v_base)

        U = np.where(self._triu, pin.crba(model, data, q), 0.0)  # crba fills the upper triangle
        M_pin = U + U.T
        M_pin[np.diag_indices_from(M_pin)] *= 0.5
        h_pin = pin.rnea(model, data, q, v, np.zeros(model.nv))
        g_pin = pin.computeGeneralizedGravity(model, data, q)
        M = S.T @ M_pin @ S
        M = 0.5 * (M + M.T)  # exactly symmetric (the products above round differently)
        h = S.T @ (h_pin + M_pin @ a0)
        g = S.T @ g_pin

        pin.computeJointJacobians(model, data, q)
        pin.forwardKinematics(model, data, q, v, a0)
        pin.updateFramePlacements(model, data)
        feet = {}
        for side, fid in self.sole_frame_ids.items():
            J_lwa = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(
                model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            oMf = data.oMf[fid]
            feet[side] = FootQuantities(
                oMf.translation.copy(),
                oMf.rotation.copy(),
                J_lwa @ S,
                np.concatenate([acc.linear, acc.angular]),
            )

        pin.centerOfMass(model, data, q, v, a0)
        p_com, v_com, acom = data.com[0].copy(), data.vcom[0].copy(), data.acom[0].copy()
        J_com = pin.jacobianCenterOfMass(model, data, q) @ S

        pin.computeCentroidalMapTimeVariation(model, data, q, v)
        Ag, dAg = data.Ag, data.dAg
        A = Ag @ S
        H = A @ nu  # (dccrba does not fill data.hg in every Pinocchio version)
        Adot_nu = dAg @ v + Ag @ a0
        # d/dt A[3:6, 3:6] = (dAg S + Ag S_dot)[3:6, 3:6], S_dot[3:6, 3:6] = d/dt R^T = -R^T S(omega)
        RT = s.R_world_base.T
        I_dot = dAg[3:6, 3:6] @ RT - Ag[3:6, 3:6] @ RT @ skew(s.omega_base)
        mq = ModelQuantities(s, self.mass, M, h, g, p_com, v_com, J_com, acom, A, Adot_nu, H, feet)
        object.__setattr__(mq, "_I_com_dot", I_dot)
        return mq
