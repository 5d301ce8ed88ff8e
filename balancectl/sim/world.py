"""The plant: a PyBullet world with a ground plane and the robot (DESIGN.md, sim/).

Conventions handled here, in one place:

* PyBullet's base pose and velocity are those of the base *inertial* frame; balancectl's are those
  of the URDF root frame B with a mixed velocity. :meth:`World.set_state` / :meth:`World.get_state`
  convert.
* PyBullet's joint order differs from balancectl's: joints are mapped by name.
* Default velocity motors are disabled (VELOCITY_CONTROL with zero force), and link linear/angular
  damping and joint damping are set to zero: the defaults were measured to make one-step
  accelerations 23% off the rigid-body model.
* The robot is loaded with ``URDF_USE_INERTIA_FROM_FILE`` (PyBullet otherwise recomputes inertia
  from collision shapes) and without ``URDF_MERGE_FIXED_LINKS`` (see model/urdf.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from balancectl.sim.quiet import c_output_silenced

with c_output_silenced():  # PyBullet prints its build time at import
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

from balancectl.errors import SimulationError, UnknownNameError
from balancectl.model.robot import Robot
from balancectl.model.rotations import cross3, matrix_to_quat, quat_to_matrix, rpy_to_matrix
from balancectl.model.state import RobotState, quat_rows

try:  # get_state's conversion in C (setup.py builds it; _get_state_python is the reference)
    from balancectl.sim import _state_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _state_kernel = None  # type: ignore[assignment]


JOINT_LIMIT_OFF = 100.0  # [rad] the limits of World(joint_limits=False): far beyond any motion


@dataclass(frozen=True)
class ContactWrench:
    """Ground-on-robot wrench of one foot at its sole origin, world axes (DESIGN.md)."""

    wrench: np.ndarray  # (6,) [N; N m]
    cop: np.ndarray  # (2,) [m] centre of pressure in the sole frame (nan when not in contact)
    in_contact: bool
    n_points: int


class World:
    """PyBullet world, DIRECT mode (no display), one robot on a ground plane."""

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        gravity: float = -9.81,
        ground: bool = True,
        mu: float = 1.0,
        restitution: float = 0.0,
        rolling_friction: float = 0.0,
        spinning_friction: float = 0.0,
        contact_stiffness: float | None = None,
        contact_damping: float | None = None,
        solver_iterations: int = 50,
        kernel: bool = True,
        joint_limits: bool = True,
    ) -> None:
        """``kernel``: get_state's conversion in C (balancectl/sim/_state_kernel.c) when built;
        False takes the Python reference path. ``joint_limits``: PyBullet enforces the URDF limits
        of the controlled joints (False: they are widened to +-JOINT_LIMIT_OFF rad, i.e. off)."""
        self.robot = robot
        self._state_kernel = _state_kernel if kernel else None
        self.dt = dt
        with c_output_silenced():  # PyBullet prints 'argv[0]=' at connect
            self.p = BulletClient(connection_mode=pybullet.DIRECT)
        p = self.p
        p.setPhysicsEngineParameter(
            fixedTimeStep=dt,
            numSubSteps=0,
            numSolverIterations=solver_iterations,
            deterministicOverlappingPairs=1,
        )
        p.setGravity(0.0, 0.0, gravity)
        self.plane = -1
        if ground:
            shape = p.createCollisionShape(pybullet.GEOM_PLANE)
            self.plane = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape)
            p.changeDynamics(
                self.plane,
                -1,
                lateralFriction=mu,
                restitution=restitution,
                rollingFriction=rolling_friction,
                spinningFriction=spinning_friction,
            )
        flags = pybullet.URDF_USE_INERTIA_FROM_FILE
        self.body = p.loadURDF(
            str(robot.urdf.path), basePosition=[0, 0, 1], useFixedBase=False, flags=flags
        )

        cfg = robot.config
        name_to_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {p.getBodyInfo(self.body)[0].decode(): -1}
        for i in range(p.getNumJoints(self.body)):
            info = p.getJointInfo(self.body, i)
            self.link_index[info[12].decode()] = i
            if info[2] != pybullet.JOINT_FIXED:
                name_to_index[info[1].decode()] = i
        missing = [j for j in cfg.joints if j not in name_to_index]
        if missing or len(name_to_index) != cfg.n:
            raise SimulationError(
                f"PyBullet's movable joints {sorted(name_to_index)} differ from the robot's {cfg.joints}"
            )
        self.joint_indices = [name_to_index[j] for j in cfg.joints]
        self.foot_link = {side: self.link_index[f.link] for side, f in cfg.feet.items()}
        self._sole_in_link = {}
        for side, f in cfg.feet.items():
            self._sole_in_link[side] = (
                np.array(f.position, dtype=float),
                rpy_to_matrix(np.radians(f.rpy_deg)),
            )

        # Base inertial frame in the root frame B: PyBullet's base pose is that frame's pose.
        dyn = p.getDynamicsInfo(self.body, -1)
        self._p_B_inertial = np.array(dyn[3])
        self._R_B_inertial = np.ascontiguousarray(quat_to_matrix(dyn[4]))
        # No damping anywhere, the ground's friction on every link.
        for link in [-1, *range(p.getNumJoints(self.body))]:
            p.changeDynamics(
                self.body,
                link,
                linearDamping=0.0,
                angularDamping=0.0,
                jointDamping=0.0,
                lateralFriction=mu,
                restitution=restitution,
                rollingFriction=rolling_friction,
                spinningFriction=spinning_friction,
            )
            if contact_stiffness is not None and contact_damping is not None:
                p.changeDynamics(
                    self.body,
                    link,
                    contactStiffness=contact_stiffness,
                    contactDamping=contact_damping,
                )
        p.changeDynamics(self.body, -1, maxJointVelocity=1000.0)
        if not joint_limits:
            for idx in self.joint_indices:
                p.changeDynamics(
                    self.body,
                    idx,
                    jointLowerLimit=-JOINT_LIMIT_OFF,
                    jointUpperLimit=JOINT_LIMIT_OFF,
                )
        self.disable_motors()
        self._constraints: list[int] = []

    # -- actuation ---------------------------------------------------------------------------
    def disable_motors(self) -> None:
        """Turn PyBullet's default velocity motors off, so that torques act alone."""
        self.p.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            pybullet.VELOCITY_CONTROL,
            forces=[0.0] * len(self.joint_indices),
        )

    def apply_torques(self, tau: np.ndarray) -> None:
        """Joint torques [N m] in balancectl's joint order, held until changed."""
        pybullet.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            pybullet.TORQUE_CONTROL,
            forces=np.asarray(tau, dtype=float).tolist(),
            physicsClientId=self.p._client,
        )

    def apply_servo(
        self, q_ref: np.ndarray, dq_ref: np.ndarray, kp: float, kd: float, tau_max: np.ndarray
    ) -> None:
        """Stiff joint servo (PyBullet POSITION_CONTROL): position/velocity targets, force-limited."""
        n = len(self.joint_indices)
        self.p.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            pybullet.POSITION_CONTROL,
            targetPositions=list(map(float, q_ref)),
            targetVelocities=list(map(float, dq_ref)),
            positionGains=[kp] * n,
            velocityGains=[kd] * n,
            forces=list(map(float, tau_max)),
        )

    def step(self) -> None:
        self.p.stepSimulation()

    # -- state -------------------------------------------------------------------------------
    def set_state(self, s: RobotState) -> None:
        """Put the robot in state ``s`` (balancectl conventions)."""
        R = s.R_world_base
        p_inertial = s.p_base + R @ self._p_B_inertial
        R_inertial = R @ self._R_B_inertial
        self.p.resetBasePositionAndOrientation(
            self.body, p_inertial.tolist(), matrix_to_quat(R_inertial).tolist()
        )
        v_inertial = s.v_base + cross3(s.omega_base, R @ self._p_B_inertial)
        self.p.resetBaseVelocity(self.body, v_inertial.tolist(), s.omega_base.tolist())
        for idx, q, dq in zip(self.joint_indices, s.q_j, s.dq_j, strict=True):
            self.p.resetJointState(self.body, idx, float(q), float(dq))

    def get_state(self) -> RobotState:
        """The robot's state in balancectl's conventions."""
        # pybullet directly: the BulletClient wrapper builds a functools.partial per call
        cid = self.p._client
        pos, orn = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        lin, ang = pybullet.getBaseVelocity(self.body, physicsClientId=cid)
        js = pybullet.getJointStates(self.body, self.joint_indices, physicsClientId=cid)
        if self._state_kernel is not None:
            n = len(js)
            buf = np.empty(25 + 2 * n)
            args = (pos, orn, lin, ang, js, self._R_B_inertial, self._p_B_inertial, buf)
            if self._state_kernel.state(*args):
                s = RobotState.__new__(
                    RobotState
                )  # views of one fresh buffer (layout: the C source)
                s.p_base, s.quat_world_base = buf[0:3], buf[3:7]
                s.R_world_base = buf[7:16].reshape(3, 3)
                s.v_base, s.omega_base = buf[16:19], buf[19:22]
                s.q_j, s.dq_j = buf[25 : 25 + n], buf[25 + n :]
                return s
        return self._get_state_python(pos, orn, lin, ang, js)

    def _get_state_python(self, pos, orn, lin, ang, js) -> RobotState:
        """get_state's reference path (and the path of a non-finite state)."""
        q_j = np.array([j[0] for j in js])
        dq_j = np.array([j[1] for j in js])
        if not math.isfinite(sum(pos) + sum(orn) + sum(lin) + sum(ang)):
            return self._state_from(pos, orn, lin, ang, q_j, dq_j)
        # As _state_from, with the small vectors on Python floats (the same operations in the same
        # order, hence the same bits; the 3x3 products stay numpy's).
        try:
            R_inertial = np.array(quat_rows(orn))
        except ZeroDivisionError:  # a zero quaternion (numpy gives NaN)
            return self._state_from(pos, orn, lin, ang, q_j, dq_j)
        R = R_inertial @ self._R_B_inertial.T
        rx, ry, rz = (R @ self._p_B_inertial).tolist()
        wx, wy, wz = ang
        return RobotState.from_rotation(
            np.array([pos[0] - rx, pos[1] - ry, pos[2] - rz]),
            R.tolist(),
            q_j,
            # v_B = v_inertial - omega x r
            np.array(
                [
                    lin[0] - (wy * rz - wz * ry),
                    lin[1] - (wz * rx - wx * rz),
                    lin[2] - (wx * ry - wy * rx),
                ]
            ),
            np.array(ang),
            dq_j,
        )

    def _state_from(self, pos, orn, lin, ang, q_j: np.ndarray, dq_j: np.ndarray) -> RobotState:
        """get_state from PyBullet's base pose and velocity (the numpy path: any input)."""
        R_inertial = quat_to_matrix(orn)
        R = R_inertial @ self._R_B_inertial.T
        r = R @ self._p_B_inertial
        p_base = np.asarray(pos) - r
        omega = np.asarray(ang)
        v_base = np.asarray(lin) - cross3(omega, r)
        return RobotState(p_base, matrix_to_quat(R), q_j, v_base, omega, dq_j)

    def joint_torques_applied(self) -> np.ndarray:
        """Motor torques PyBullet applied in the last step [N m] (servo mode)."""
        return np.array([j[3] for j in self.p.getJointStates(self.body, self.joint_indices)])

    # -- links, frames, contacts -------------------------------------------------------------
    def link_id(self, name: str) -> int:
        try:
            return self.link_index[name]
        except KeyError:
            raise UnknownNameError("link", name, self.link_index) from None

    def link_frame_pose(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a link's URDF frame."""
        if link == -1:
            s = self.get_state()
            return s.p_base, s.R_world_base
        ls = self.p.getLinkState(self.body, link, computeForwardKinematics=True)
        return np.asarray(ls[4]), quat_to_matrix(ls[5])

    def sole_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation (world <- sole) of a sole frame."""
        p_link, R_link = self.link_frame_pose(self.foot_link[side])
        p_off, R_off = self._sole_in_link[side]
        return p_link + R_link @ p_off, R_link @ R_off

    def foot_wrench(
        self, side: str, pose: tuple[np.ndarray, np.ndarray] | None = None
    ) -> ContactWrench:
        """Measured ground-on-foot wrench at the sole origin, world axes, and the CoP. ``pose``:
        the sole's (position, rotation) now, if the caller has it (:meth:`sole_pose`)."""
        p_sole, R_sole = self.sole_pose(side) if pose is None else pose
        pts = (
            self.p.getContactPoints(
                bodyA=self.body, bodyB=self.plane, linkIndexA=self.foot_link[side]
            )
            if self.plane >= 0
            else ()
        )
        # On Python floats, component by component in numpy's order (the same bits as the
        # vector form f += c9 n + c10 l1 + c12 l2, m += (p - p_sole) x force; ~10x cheaper).
        sx, sy, sz = p_sole.tolist()
        fx = fy = fz = mx = my = mz = 0.0
        for c in pts:
            # contactNormalOnB points from the ground (B) to the robot (A); friction directions as given.
            n, l1, l2, a, b, d = c[7], c[11], c[13], c[9], c[10], c[12]
            gx = a * n[0] + b * l1[0] + d * l2[0]
            gy = a * n[1] + b * l1[1] + d * l2[1]
            gz = a * n[2] + b * l1[2] + d * l2[2]
            pc = c[6]
            rx, ry, rz = pc[0] - sx, pc[1] - sy, pc[2] - sz
            fx, fy, fz = fx + gx, fy + gy, fz + gz
            mx, my, mz = (
                mx + (ry * gz - rz * gy),
                my + (rz * gx - rx * gz),
                mz + (rx * gy - ry * gx),
            )
        f = np.array([fx, fy, fz])
        m = np.array([mx, my, mz])
        wrench = np.array([fx, fy, fz, mx, my, mz])
        cop = np.full(2, np.nan)
        fz_sole = (R_sole.T @ f)[2]
        if len(pts) and fz_sole > 1e-6:
            m_sole = R_sole.T @ m
            cop = np.array([-m_sole[1] / fz_sole, m_sole[0] / fz_sole])
        return ContactWrench(wrench, cop, bool(len(pts)), len(pts))

    def ground_contact_links(self) -> set[int]:
        """Links of the robot touching the ground now."""
        if self.plane < 0:
            return set()
        return {c[3] for c in self.p.getContactPoints(bodyA=self.body, bodyB=self.plane)}

    def apply_external_force(self, link: int, force: np.ndarray, point_in_link: np.ndarray) -> None:
        """A force [N] in the world frame at a point given in the link's URDF frame; lasts one step."""
        p_link, R_link = self.link_frame_pose(link)
        pos = p_link + R_link @ np.asarray(point_in_link, dtype=float)
        self.p.applyExternalForce(
            self.body, link, list(map(float, force)), pos.tolist(), pybullet.WORLD_FRAME
        )

    def weld_foot(self, side: str) -> int:
        """Fix a foot to the world where it is (Assumption 1 of Nava et al. 2016)."""
        link = self.foot_link[side]
        p_link, R_link = self.link_frame_pose(link)
        ls = self.p.getLinkState(self.body, link)
        # Constraint frames are relative to the link's inertial frame (PyBullet's link frame).
        p_in, R_in = np.asarray(ls[0]), quat_to_matrix(ls[1])
        child_pos = R_in.T @ (p_link - p_in)
        child_orn = matrix_to_quat(R_in.T @ R_link)
        cid = self.p.createConstraint(
            self.body,
            link,
            -1,
            -1,
            pybullet.JOINT_FIXED,
            [0, 0, 0],
            parentFramePosition=child_pos.tolist(),
            childFramePosition=p_link.tolist(),
            parentFrameOrientation=child_orn.tolist(),
            childFrameOrientation=matrix_to_quat(R_link).tolist(),
        )
        self.p.changeConstraint(cid, maxForce=1e7)
        self._constraints.append(cid)
        return cid

    def constraint_wrench(self, cid: int) -> np.ndarray:
        """Reaction of a weld constraint (PyBullet's getConstraintState), as given by PyBullet."""
        return np.asarray(self.p.getConstraintState(cid))

    def close(self) -> None:
        try:
            self.p.disconnect()
        except pybullet.error:
            pass
