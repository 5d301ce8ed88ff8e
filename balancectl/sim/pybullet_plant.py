"""The PyBullet plant: a PyBullet world with a ground plane and the robot (sim/plant.py's interface).

The only module of balancectl that imports pybullet. Conventions handled here, in one place:

* PyBullet's base pose and velocity are those of the base *inertial* frame; balancectl's are those
  of the URDF root frame B with a mixed velocity. :meth:`PyBulletPlant.reset` /
  :meth:`PyBulletPlant.read_state` convert.
* PyBullet's joint order differs from balancectl's: joints are mapped by name.
* Default velocity motors are disabled (VELOCITY_CONTROL with zero force), and link linear/angular
  damping is set to zero (the defaults were measured to make one-step accelerations 23% off the
  rigid-body model). Joint damping is ``options.joint_damping`` (by a scenario's default the
  URDF's ``<dynamics damping>``), PyBullet's explicit ``jointDamping``.
* The robot is loaded with ``URDF_USE_INERTIA_FROM_FILE`` (PyBullet otherwise recomputes inertia
  from collision shapes) and without ``URDF_MERGE_FIXED_LINKS`` (see model/urdf.py).

The per-tick I/O (state read, torques, step, ground contacts) goes through Bullet's client C API
when sim/bullet_capi.py can verify it on this pybullet (``kernel_name`` ``c-api``; its docstring
says what that costs in fragility), else through pybullet's functions with the state converted
in C (``c``: the same bits as ``c-api``) or in numpy (``python``, ``kernel=False``: the reference,
equal to rounding).
"""

from __future__ import annotations

import math
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from balancectl.sim.quiet import c_output_silenced

with c_output_silenced():  # PyBullet prints its build time at import
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

from balancectl.errors import BalancectlError, SimulationError, UnknownNameError
from balancectl.model.robot import Robot
from balancectl.model.rotations import cross3, matrix_to_quat, quat_to_matrix, rpy_to_matrix
from balancectl.model.state import RobotState, quat_rows
from balancectl.sim.bullet_capi import CapiIO, open_capi
from balancectl.sim.plant import FootContact, Plant, PlantOptions

try:  # read_state's conversion in C (setup.py builds it; _get_state_python is the reference)
    from balancectl.sim import _state_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _state_kernel = None  # type: ignore[assignment]


def _inertial_pose(
    s: RobotState, p_B_inertial: np.ndarray, R_B_inertial: np.ndarray
) -> tuple[list[float], list[float]]:
    """PyBullet's base pose (that of the base *inertial* frame: position, xyzw) for the root frame
    pose of ``s``: the one conversion of plant and scene alike."""
    R = s.R_world_base
    p_inertial = s.p_base + R @ p_B_inertial
    return p_inertial.tolist(), matrix_to_quat(R @ R_B_inertial).tolist()


JOINT_LIMIT_OFF = (
    100.0  # [rad] the limits with PlantOptions(joint_limits=False): far beyond any motion
)


class PyBulletPlant(Plant):
    """PyBullet world, DIRECT mode (no display), one robot on a ground plane.

    Contact parameters: ``mu`` is PyBullet's ``lateralFriction`` (pyramidal cone of its sequential
    impulse solver), set on the ground and on every robot link; ``stiffness``/``damping`` (both or
    neither) make PyBullet's contact compliant (``contactStiffness``/``contactDamping``), else it is
    rigid (an inelastic constraint with PyBullet's default ERP). ``joint_limits`` False widens the
    URDF limits of the controlled joints to +-JOINT_LIMIT_OFF rad, i.e. off.
    """

    engine = "pybullet"

    def __init__(
        self,
        robot: Robot,
        options: PlantOptions | None = None,
        solver_iterations: int = 50,
        kernel: bool = True,
        capi: bool = True,
    ) -> None:
        """``kernel``: read_state's conversion in C (balancectl/sim/_state_kernel.c) when built;
        False takes the Python reference path (and no C API). ``capi``: the per-tick I/O through
        Bullet's client C API (sim/bullet_capi.py) when it verifies on this pybullet."""
        options = PlantOptions() if options is None else options
        super().__init__(robot, options)
        c = options.contact
        mu, restitution = c.mu, c.restitution
        rolling_friction, spinning_friction = c.rolling_friction, c.spinning_friction
        contact_stiffness, contact_damping = c.stiffness, c.damping
        dt, gravity, ground, joint_limits = (
            self.dt,
            options.gravity,
            options.ground,
            options.joint_limits,
        )
        self._state_kernel = _state_kernel if kernel else None
        self._io: CapiIO | None = None
        with c_output_silenced():  # PyBullet prints 'argv[0]=' at connect
            self.p = BulletClient(connection_mode=pybullet.DIRECT)
        self._cid = self.p._client  # for the per-tick calls, made on the module directly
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
        qu_index: dict[int, tuple[int, int]] = {}  # joint -> Bullet's actual-state q, u indices
        self.link_index: dict[str, int] = {p.getBodyInfo(self.body)[0].decode(): -1}
        for i in range(p.getNumJoints(self.body)):
            info = p.getJointInfo(self.body, i)
            self.link_index[info[12].decode()] = i
            if info[2] != pybullet.JOINT_FIXED:
                name_to_index[info[1].decode()] = i
                qu_index[i] = (info[3], info[4])
        missing = [j for j in cfg.joints if j not in name_to_index]
        if missing or len(name_to_index) != cfg.n:
            self.close()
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
        # The joint damping D of options.joint_damping (PyBullet's own, from the URDF, was zeroed
        # above): Bullet's jointDamping, which stepSimulation applies as the explicit torque
        # -D dq_j of the step's start velocity, before the forward dynamics (tests/
        # test_engines_agree.py checks one step against pinocchio.aba with tau - D dq_j).
        for idx, d in zip(self.joint_indices, self.joint_damping.tolist(), strict=True):
            if d:
                p.changeDynamics(self.body, idx, jointDamping=d)
        p.changeDynamics(self.body, -1, maxJointVelocity=1000.0)
        if not joint_limits:
            for idx in self.joint_indices:
                p.changeDynamics(
                    self.body,
                    idx,
                    jointLowerLimit=-JOINT_LIMIT_OFF,
                    jointUpperLimit=JOINT_LIMIT_OFF,
                )
        self._link_name = {i: name for name, i in self.link_index.items()}
        self.disable_motors()
        self._constraints: list[int] = []
        # The robot's contact points with the ground since the last step, queried once and shared
        # by every foot and the stop check (one getContactPoints instead of three per tick).
        # (With the C API: the number of points, buffered in self._io.)
        self._points: tuple | int | None = None
        if capi and self._state_kernel is not None:
            self._io = open_capi(
                pybullet,
                self._cid,
                self.body,
                self.plane,
                self.joint_indices,
                [qu_index[j][0] for j in self.joint_indices],
                [qu_index[j][1] for j in self.joint_indices],
            )

    @property
    def kernel_name(self) -> str:
        """The per-tick path: ``c-api`` (Bullet's client C API), ``c`` (pybullet's functions, the
        state converted in C) or ``python``."""
        if self._io is not None:
            return "c-api"
        return "c" if self._state_kernel is not None else "python"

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
        if self._io is not None:
            self._io.apply_torques(np.ascontiguousarray(tau, dtype=float))
            return
        pybullet.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            pybullet.TORQUE_CONTROL,
            forces=np.asarray(tau, dtype=float).tolist(),
            physicsClientId=self._cid,
        )

    def apply_position_servo(
        self, q_ref: np.ndarray, dq_ref: np.ndarray, kp: float, kd: float, tau_max: np.ndarray
    ) -> None:
        """PyBullet's POSITION_CONTROL: position/velocity targets, force-limited. Bullet solves it as
        a velocity constraint (target kp (q_ref - q) / dt + kd dq_ref), rigid up to ``tau_max``."""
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
        if self._io is not None:
            self._io.step()
        else:
            pybullet.stepSimulation(physicsClientId=self._cid)  # (the wrapper: a partial per call)
        self._points = None

    def refresh_contacts(self) -> None:
        self.p.performCollisionDetection()
        self._points = None
        if self._io is not None:
            self._ground_count()  # verifies the C API's first contacts before a run starts

    def _ground_count(self) -> int | None:
        """With the C API: the number of the robot's ground contact points now, buffered in
        self._io (cached until the next step); None on the Python path. The first non-empty
        set is checked against getContactPoints; a difference turns the C API off."""
        io = self._io
        if io is None:
            return None
        if self._points is None:
            n = io.ground_points()
            if n and not io.contacts_verified and not io.verify_contacts(pybullet, n):
                self._io = None
                return None
            self._points = n
        return self._points  # type: ignore[return-value]

    def _ground_points(self) -> tuple:
        """PyBullet's contact points of the robot with the ground now (cached until the next step;
        in PyBullet's order, which a per-link query keeps: the same sums, bit for bit)."""
        if self._io is not None:  # (self._points is the C API's count then: not cached here)
            return self._query_points()
        if self._points is None:
            self._points = self._query_points()
        return self._points  # type: ignore[return-value]

    def _query_points(self) -> tuple:
        if self.plane < 0:
            return ()
        return pybullet.getContactPoints(
            bodyA=self.body, bodyB=self.plane, physicsClientId=self._cid
        )

    # -- state -------------------------------------------------------------------------------
    def reset(self, s: RobotState) -> None:
        """Put the robot in state ``s`` (balancectl conventions)."""
        self._points = None
        R = s.R_world_base
        self.p.resetBasePositionAndOrientation(
            self.body, *_inertial_pose(s, self._p_B_inertial, self._R_B_inertial)
        )
        v_inertial = s.v_base + cross3(s.omega_base, R @ self._p_B_inertial)
        self.p.resetBaseVelocity(self.body, v_inertial.tolist(), s.omega_base.tolist())
        for idx, q, dq in zip(self.joint_indices, s.q_j, s.dq_j, strict=True):
            self.p.resetJointState(self.body, idx, float(q), float(dq))

    def read_state(self) -> RobotState:
        """The robot's state in balancectl's conventions."""
        io = self._io
        if io is not None:
            n = io.n
            buf = np.empty(25 + 2 * n)
            if io.read_state(self._R_B_inertial, self._p_B_inertial, buf):
                s = RobotState.__new__(RobotState)  # views of one fresh buffer, as below
                s.p_base, s.quat_world_base = buf[0:3], buf[3:7]
                s.R_world_base = buf[7:16].reshape(3, 3)
                s.v_base, s.omega_base = buf[16:19], buf[19:22]
                s.q_j, s.dq_j = buf[25 : 25 + n], buf[25 + n :]
                return s
            return self._get_state_python(*io.raw_state())  # a non-finite state: numpy's rules
        # pybullet directly: the BulletClient wrapper builds a functools.partial per call
        cid = self._cid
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
        """read_state's reference path (and the path of a non-finite state)."""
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
        """read_state from PyBullet's base pose and velocity (the numpy path: any input)."""
        R_inertial = quat_to_matrix(orn)
        R = R_inertial @ self._R_B_inertial.T
        r = R @ self._p_B_inertial
        p_base = np.asarray(pos) - r
        omega = np.asarray(ang)
        v_base = np.asarray(lin) - cross3(omega, r)
        return RobotState(p_base, matrix_to_quat(R), q_j, v_base, omega, dq_j)

    def applied_torques(self) -> np.ndarray:
        """Motor torques PyBullet applied in the last step [N m] (servo mode)."""
        return np.array([j[3] for j in self.p.getJointStates(self.body, self.joint_indices)])

    # -- links, frames, contacts -------------------------------------------------------------
    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.link_index)

    def _link(self, name: str) -> int:
        try:
            return self.link_index[name]
        except KeyError:
            raise UnknownNameError("link", name, self.link_index) from None

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        return self._link_frame_pose(self._link(link))

    def _link_frame_pose(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a link's URDF frame (PyBullet's link index)."""
        if link == -1:
            s = self.read_state()
            return s.p_base, s.R_world_base
        ls = pybullet.getLinkState(
            self.body, link, computeForwardKinematics=True, physicsClientId=self._cid
        )
        # quat_rows: rotations.quat_to_matrix on Python floats (the same operations, the same
        # bits; tests/test_pybullet_plant.py), ~15 us cheaper per call
        return np.array(ls[4]), np.array(quat_rows(ls[5]))

    def sole_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation (world <- sole) of a sole frame."""
        p_link, R_link = self._link_frame_pose(self.foot_link[side])
        p_off, R_off = self._sole_in_link[side]
        return p_link + R_link @ p_off, R_link @ R_off

    def foot_contact(self, side: str) -> FootContact:
        """Measured ground-on-foot wrench at the sole origin, world axes, the CoP and the sole pose,
        summed over PyBullet's contact points of the foot link with the ground."""
        p_sole, R_sole = self.sole_pose(side)
        link = self.foot_link[side]
        n = self._ground_count()
        if n is not None:  # the C API: the same sums in C (_bullet_capi.c, foot_wrench)
            wrench, count = self._io.foot_wrench(n, link, p_sole)  # type: ignore[union-attr]
            cop = (
                FootContact.centre_of_pressure(wrench[:3], wrench[3:], R_sole)
                if count
                else np.full(2, np.nan)
            )
            return FootContact(wrench, cop, count > 0, count, p_sole, R_sole)
        pts = [c for c in self._ground_points() if c[3] == link]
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
        wrench = np.array([fx, fy, fz, mx, my, mz])
        cop = (
            FootContact.centre_of_pressure(wrench[:3], wrench[3:], R_sole)
            if pts
            else np.full(2, np.nan)
        )
        return FootContact(wrench, cop, bool(pts), len(pts), p_sole, R_sole)

    def ground_contact_links(self) -> set[str]:
        """Links of the robot touching the ground now."""
        n = self._ground_count()
        if n is not None:
            return {self._link_name[i] for i in self._io.links[:n].tolist()}  # type: ignore[union-attr]
        return {self._link_name[c[3]] for c in self._ground_points()}

    def apply_wrench(self, link: str, force: np.ndarray, point_in_link: np.ndarray) -> None:
        """A force [N] in the world frame at a point given in the link's URDF frame; lasts one step."""
        index = self._link(link)
        p_link, R_link = self._link_frame_pose(index)
        pos = p_link + R_link @ np.asarray(point_in_link, dtype=float)
        self.p.applyExternalForce(
            self.body, index, list(map(float, force)), pos.tolist(), pybullet.WORLD_FRAME
        )

    def weld_foot(self, side: str) -> None:
        """Fix a foot to the world where it is (Assumption 1 of Nava et al. 2016): a fixed
        constraint of PyBullet, force-limited at 1e7 N."""
        link = self.foot_link[side]
        p_link, R_link = self._link_frame_pose(link)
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

    # -- the engine's own view of the robot (sim/agreement.py compares it with Pinocchio) --------
    def mass_and_com(self) -> tuple[float, np.ndarray]:
        """Total mass [kg] and CoM [m] from PyBullet's links and their inertial frames."""
        p, body = self.p, self.body
        pos, _ = p.getBasePositionAndOrientation(body)
        total = p.getDynamicsInfo(body, -1)[0]
        moment = total * np.asarray(pos)
        for i in range(p.getNumJoints(body)):
            m = p.getDynamicsInfo(body, i)[0]
            total += m
            moment = moment + m * np.asarray(
                p.getLinkState(body, i, computeForwardKinematics=True)[0]
            )
        return total, moment / total

    def _joint_mass_matrix_of(self, body: int, n_base: int) -> np.ndarray:
        p = self.p
        order = [
            i
            for i in range(p.getNumJoints(body))
            if p.getJointInfo(body, i)[2] != pybullet.JOINT_FIXED
        ]
        q = [p.getJointState(body, i)[0] for i in order]
        with c_output_silenced():  # b3Warning lines about non-unit (normalised) joint axes
            M = np.array(p.calculateMassMatrix(body, q))
        perm = [n_base + order.index(j) for j in self.joint_indices]
        return M[np.ix_(perm, perm)]

    def joint_mass_matrix(self) -> np.ndarray:
        """PyBullet's joint-space mass matrix block (n, n) now, in balancectl's joint order."""
        return self._joint_mass_matrix_of(self.body, 6)

    def kinetic_energy(self) -> float:
        """Kinetic energy [J] summed over PyBullet's links from PyBullet's own link velocities."""
        p, body = self.p, self.body
        ke = 0.0
        for link in [-1, *range(p.getNumJoints(body))]:
            m, _, inertia_diag = p.getDynamicsInfo(body, link)[:3]
            if link == -1:
                _, orn = p.getBasePositionAndOrientation(body)
                v, w = map(np.asarray, p.getBaseVelocity(body))
            else:
                ls = p.getLinkState(
                    body, link, computeLinkVelocity=True, computeForwardKinematics=True
                )
                orn, v, w = ls[1], np.asarray(ls[6]), np.asarray(ls[7])
            R = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
            w_local = R.T @ w  # PyBullet's inertial frames are principal: diagonal inertia
            ke += 0.5 * m * v @ v + 0.5 * w_local @ (np.asarray(inertia_diag) * w_local)
        return float(ke)

    def joint_gravity_torques(self, s: RobotState, tau_probe: np.ndarray) -> np.ndarray:
        """PyBullet's joint gravity torques at the posture of ``s``, read from its forward dynamics.

        A copy of the URDF with its root welded at the state's base pose gets ``tau_probe`` for one
        step from rest; its joint accelerations a give g = tau_probe - M a. (PyBullet's
        calculateInverseDynamics was found to give wrong torques for this model.) The robot is
        moved out of the way meanwhile: reset it afterwards.
        """
        p = self.p
        fb = p.loadURDF(
            str(self.robot.urdf.path),
            basePosition=s.p_base.tolist(),
            baseOrientation=s.quat_world_base.tolist(),
            useFixedBase=True,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        )
        try:
            for i in range(-1, p.getNumJoints(fb)):
                p.changeDynamics(fb, i, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
            for j, q in zip(self.joint_indices, s.q_j, strict=True):
                p.resetJointState(fb, j, float(q), 0.0)
            p.setJointMotorControlArray(
                fb, self.joint_indices, pybullet.TORQUE_CONTROL, forces=tau_probe.tolist()
            )
            p.resetBasePositionAndOrientation(self.body, [0, 0, 50], [0, 0, 0, 1])  # out of the way
            self.apply_torques(np.zeros(self.robot.n))
            p.stepSimulation()
            self._points = None
            a = np.array([p.getJointState(fb, j)[1] for j in self.joint_indices]) / self.dt
            return tau_probe - self._joint_mass_matrix_of(fb, 0) @ a
        finally:
            p.removeBody(fb)

    def versions(self) -> dict[str, str]:
        return {"pybullet_version": str(pybullet.getAPIVersion())}

    def close(self) -> None:
        self._io = None  # its client handle dies with the connection
        try:
            self.p.disconnect()
        except pybullet.error:
            pass


# ------------------------------------------------------------------------------ offscreen scene
_MESH = re.compile(r'<mesh\s+filename="([^"]+)"[^>]*/>')
_MISSING_MESH_RADIUS = 0.03  # [m]


def _relocate_meshes(urdf: str) -> tuple[str, int]:
    """The URDF with each missing mesh file looked up under ``sys.prefix/share``, else replaced
    by a small sphere; and the number replaced."""
    missing = 0

    def fix(match: re.Match[str]) -> str:
        nonlocal missing
        name = match.group(1)
        if Path(name).is_file():
            return match.group(0)
        if "/share/" in name:
            here = Path(sys.prefix, "share", name.split("/share/", 1)[1])
            if here.is_file():
                return match.group(0).replace(name, str(here))
        missing += 1
        return f'<sphere radius="{_MISSING_MESH_RADIUS}"/>'

    return _MESH.sub(fix, urdf), missing


class PyBulletScene:
    """A robot posed from balancectl states (no dynamics) in a DIRECT client, on a checkered ground,
    drawn by PyBullet's software renderer (``ER_TINY_RENDERER``): what ``balancectl render`` draws.

    ``kind``: ``"robot"`` (the robot's prepared URDF, :meth:`for_robot`) or ``"log-urdf"`` (a log's
    URDF text, :meth:`for_urdf_text`). The base is posed through :func:`_inertial_pose`, the
    plant's own conversion."""

    def __init__(
        self,
        urdf_path: Path,
        joint_names: list[str],
        aliases: dict[str, str],
        kind: str,
        what: str = "",
    ) -> None:
        """``what``: how errors name the URDF (default: by its path)."""
        what = what or f"the URDF {urdf_path}"
        self.kind = kind
        self.notes: list[str] = []
        self.aliases = aliases
        with c_output_silenced():
            self.p = BulletClient(connection_mode=pybullet.DIRECT)
        try:
            with c_output_silenced():
                self.body = self.p.loadURDF(
                    str(urdf_path), flags=pybullet.URDF_USE_INERTIA_FROM_FILE
                )
        except pybullet.error as exc:
            self.close()
            raise BalancectlError(f"PyBullet cannot load {what}: {exc}") from exc
        p = self.p
        by_name: dict[str, int] = {}
        self.link_index = {p.getBodyInfo(self.body)[0].decode(): -1}
        for i in range(p.getNumJoints(self.body)):
            info = p.getJointInfo(self.body, i)
            by_name[info[1].decode()] = i
            self.link_index[info[12].decode()] = i
        absent = [j for j in joint_names if j not in by_name]
        if absent:
            self.close()
            raise BalancectlError(f"{what} lacks the joints {absent}")
        self.joint_indices = [by_name[j] for j in joint_names]
        dyn = p.getDynamicsInfo(self.body, -1)
        self._p_B_inertial = np.array(dyn[3])
        self._R_B_inertial = np.ascontiguousarray(quat_to_matrix(dyn[4]))
        self._add_ground()

    @classmethod
    def for_robot(cls, robot: Robot) -> PyBulletScene:
        return cls(
            robot.urdf.path, list(robot.config.joints), dict(robot.config.link_aliases), "robot"
        )

    @classmethod
    def for_urdf_text(
        cls, text: str, joint_names: list[str], aliases: dict[str, str]
    ) -> PyBulletScene:
        text, missing = _relocate_meshes(text)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp, "model.urdf")
            path.write_text(text, encoding="utf-8")
            scene = cls(path, joint_names, aliases, "log-urdf", what="the log's URDF")
        if missing:
            scene.notes.append(f"{missing} mesh file(s) not found here: drawn as spheres")
        return scene

    def _add_ground(self) -> None:
        """A checkered ground plane (pybullet_data's plane.urdf), if PyBullet ships it."""
        try:
            import pybullet_data
        except ImportError:
            self.notes.append("no pybullet_data: no ground drawn")
            return
        self.p.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"))

    def pose(self, state: RobotState) -> None:
        """Base pose and joint positions of ``state`` (velocities are not drawn)."""
        self.p.resetBasePositionAndOrientation(
            self.body, *_inertial_pose(state, self._p_B_inertial, self._R_B_inertial)
        )
        for idx, q in zip(self.joint_indices, state.q_j, strict=True):
            self.p.resetJointState(self.body, idx, float(q), 0.0)

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray] | None:
        """World position and rotation of a link's URDF frame (an alias of the robot YAML too), or
        None for an unknown link."""
        index = self.link_index.get(self.aliases.get(link, link))
        if index is None:
            return None
        if index == -1:
            pos, orn = self.p.getBasePositionAndOrientation(self.body)
            R = quat_to_matrix(orn) @ self._R_B_inertial.T
            return np.asarray(pos) - R @ self._p_B_inertial, R
        ls = self.p.getLinkState(self.body, index, computeForwardKinematics=True)
        return np.asarray(ls[4]), quat_to_matrix(ls[5])

    def projection(self, fov: float, aspect: float, near: float, far: float) -> Any:
        """PyBullet's projection matrix (a column-major 16-list)."""
        return self.p.computeProjectionMatrixFOV(fov=fov, aspect=aspect, nearVal=near, farVal=far)

    def view(
        self, target: tuple[float, float, float], distance: float, yaw: float, pitch: float
    ) -> Any:
        """PyBullet's view matrix (a column-major 16-list) of an orbit camera, z up [m, deg]."""
        return self.p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=list(target),
            distance=distance,
            yaw=yaw,
            pitch=pitch,
            roll=0.0,
            upAxisIndex=2,
        )

    def image(self, width: int, height: int, view: Any, proj: Any) -> np.ndarray:
        """The camera's RGB picture, (height, width, 3) uint8."""
        img = self.p.getCameraImage(
            width,
            height,
            view,
            proj,
            renderer=pybullet.ER_TINY_RENDERER,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
            lightDirection=[1.0, -0.5, 2.0],
            lightAmbientCoeff=0.6,
            lightDiffuseCoeff=0.5,
            lightSpecularCoeff=0.1,
        )
        return np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))[:, :, :3]

    def close(self) -> None:
        try:
            self.p.disconnect()
        except Exception:  # an already closed client
            pass
