"""The mock plant: Pinocchio's own rigid-body dynamics with welded feet, no engine at all.

For controller tests that must not depend on a physics engine (DESIGN.md, sim/; upkie keeps a mock
backend for the same reason). What it is, exactly:

* the robot model is the controller's own (the prepared URDF in Pinocchio), so model and plant
  agree by construction: a failure on the mock is the controller's, not the engine's;
* no ground and no collisions. A foot is either free or *welded*: by :meth:`weld_foot`, and at
  :meth:`refresh_contacts` (the runner calls it once before t = 0) every foot resting flat on the
  ground plane (sole within 2 mm of z = 0, tilted less than 1 deg) is welded where it is. Two feet
  on the ground are therefore a bilateral contact: no lift-off, no slip, no friction cone;
* each weld is a 6-D constraint at the sole frame, J_c a + Jdot_c v = -K_p e - K_d J_c v (Baumgarte
  stabilisation of the drift, ``BAUMGARTE_HZ``), solved with the equations of motion as one KKT
  system, M a + h = S^T tau + J_ext^T w_ext + J_c^T lambda; lambda is the ground-on-foot wrench;
* semi-implicit Euler: v <- v + a dt, q <- q (+) v dt on the configuration manifold;
* no joint limits, no torque saturation (the runner saturates); the joint damping of
  ``options.joint_damping`` (-D dq_j, explicit), none by default.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from balancectl.errors import UnknownNameError
from balancectl.model.robot import Robot
from balancectl.model.rotations import quat_to_matrix
from balancectl.model.state import RobotState
from balancectl.sim.plant import FootContact, Plant, PlantError, PlantOptions

BAUMGARTE_HZ = 50.0  # [Hz] natural frequency of the weld's drift correction (critically damped)
WELD_HEIGHT_TOL = 2e-3  # [m] a sole this close to z = 0 ...
WELD_TILT_TOL = np.radians(1.0)  # [rad] ... and this flat rests on the ground: welded at t = 0


class MockPlant(Plant):
    """Pinocchio forward dynamics with welded feet (see the module docstring)."""

    engine = "mock"

    def __init__(self, robot: Robot, options: PlantOptions | None = None) -> None:
        options = PlantOptions() if options is None else options
        super().__init__(robot, options)
        self.pm = robot.model
        self.model = pin.Model(robot.model.model)  # a copy: its gravity is this plant's own
        self.model.gravity.linear = np.array([0.0, 0.0, float(options.gravity)])
        self.data = self.model.createData()
        nv = self.model.nv
        self._q = pin.neutral(self.model)
        self._v = np.zeros(nv)
        self._tau = np.zeros(nv)
        self._f_ext = np.zeros(nv)  # generalised external forces of this step
        self._welds: dict[str, pin.SE3] = {}  # side -> world pose of the welded sole frame
        self._wrench: dict[str, np.ndarray] = {}  # side -> last step's ground-on-foot wrench, world
        self._damped = bool(np.any(self.joint_damping))
        w = 2.0 * np.pi * BAUMGARTE_HZ
        self._kp, self._kd = w * w, 2.0 * w
        self._frame_of_link = {
            name: self.model.getFrameId(name, pin.FrameType.BODY) for name in robot.urdf_link_names
        }

    # -- state -------------------------------------------------------------------------------
    def reset(self, s: RobotState) -> None:
        """The state ``s``; welds made before stay where they were made (as PyBullet's
        constraints do), the last step's wrenches and this step's pushes are forgotten."""
        q, v = self.pm.to_pinocchio(s)
        self._q, self._v = q.copy(), v.copy()
        self._wrench.clear()
        self._f_ext[:] = 0.0

    def read_state(self) -> RobotState:
        q, v = self._q, self._v
        R = quat_to_matrix(q[3:7])
        return RobotState(
            q[:3],
            q[3:7],
            q[self.pm.idx_q],
            R @ v[:3],
            R @ v[3:6],
            v[self.pm.idx_v],
        )

    # -- inputs ------------------------------------------------------------------------------
    def apply_torques(self, tau: np.ndarray) -> None:
        self._tau[:] = 0.0
        self._tau[self.pm.idx_v] = tau

    def apply_wrench(self, link: str, force: np.ndarray, point_in_link: np.ndarray) -> None:
        """Adds J^T [f; r x f] (LOCAL_WORLD_ALIGNED Jacobian of the link frame, r from its origin
        to the point in world axes) to this step's generalised forces."""
        fid = self._frame(link)
        pin.forwardKinematics(self.model, self.data, self._q)
        pin.updateFramePlacements(self.model, self.data)
        oMf = self.data.oMf[fid]
        r = oMf.rotation @ np.asarray(point_in_link, dtype=float)
        f = np.asarray(force, dtype=float)
        J = pin.computeFrameJacobian(
            self.model, self.data, self._q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        self._f_ext += J.T @ np.concatenate([f, np.cross(r, f)])

    def weld_foot(self, side: str) -> None:
        self._welds[side] = self._sole_placement(side)

    def step(self) -> None:
        model, data, q, v = self.model, self.data, self._q, self._v
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(model, data, q, v, np.zeros(model.nv))  # C(q, v) v + g(q)
        rhs = self._tau + self._f_ext - h
        if self._damped:  # options.joint_damping: -D dq_j at the step's start velocity
            rhs[self.pm.idx_v] -= self.joint_damping * v[self.pm.idx_v]
        sides = list(self._welds)
        if sides:
            # Frame kinematics at (q, v, a = 0): the frame accelerations are then Jdot v.
            pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            Jc, gamma = [], []
            for side in sides:
                fid = self.pm.sole_frame_ids[side]
                J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
                drift = pin.getFrameAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL).vector
                e = pin.log6(self._welds[side].actInv(data.oMf[fid])).vector
                Jc.append(J)
                gamma.append(-self._kp * e - self._kd * (J @ v) - drift)
            J_c = np.vstack(Jc)
            k = J_c.shape[0]
            K = np.block([[M, J_c.T], [J_c, np.zeros((k, k))]])
            sol = np.linalg.solve(K, np.concatenate([rhs, np.concatenate(gamma)]))
            a, lam = sol[: model.nv], -sol[model.nv :]
            for i, side in enumerate(sides):  # to world axes with the sole's rotation of the solve
                R = data.oMf[self.pm.sole_frame_ids[side]].rotation
                f, m = lam[6 * i : 6 * i + 3], lam[6 * i + 3 : 6 * i + 6]
                self._wrench[side] = np.concatenate([R @ f, R @ m])
        else:
            a = np.linalg.solve(M, rhs)
        self._v = v + a * self.dt
        self._q = pin.integrate(model, q, self._v * self.dt)
        self._f_ext[:] = 0.0

    # -- contacts ----------------------------------------------------------------------------
    def refresh_contacts(self) -> None:
        """The mock's ground: weld each foot resting flat on z = 0 (see the module docstring). A
        robot with the ground on and no foot welded would fall through it: refused."""
        if not self.options.ground:
            return
        for side in self.robot.config.feet:
            if side in self._welds:
                continue
            T = self._sole_placement(side)
            tilt = np.arccos(np.clip(T.rotation[2, 2], -1.0, 1.0))
            if abs(T.translation[2]) <= WELD_HEIGHT_TOL and tilt <= WELD_TILT_TOL:
                self._welds[side] = T
        if not self._welds:
            raise PlantError(
                "the mock plant has no ground contact, only welds: no foot rests flat on z = 0 "
                f"(within {WELD_HEIGHT_TOL * 1e3:g} mm and {np.degrees(WELD_TILT_TOL):g} deg) and "
                "none is welded; a foot-roll start needs a real engine (plant.engine: pybullet)"
            )

    def foot_contact(self, side: str) -> FootContact:
        T = self._sole_placement(side)
        R = T.rotation
        if side not in self._welds:
            return FootContact(np.zeros(6), np.full(2, np.nan), False, 0, T.translation, R)
        wrench = self._wrench.get(side, np.zeros(6))  # before the first step: none yet
        cop = FootContact.centre_of_pressure(wrench[:3], wrench[3:], R)
        return FootContact(wrench.copy(), cop, True, 0, T.translation, R)

    def ground_contact_links(self) -> set[str]:
        return {self.robot.config.feet[side].link for side in self._welds}

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(sorted(self._frame_of_link))

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        fid = self._frame(link)
        pin.framesForwardKinematics(self.model, self.data, self._q)
        T = self.data.oMf[fid]
        return T.translation.copy(), T.rotation.copy()

    def versions(self) -> dict[str, str]:
        return {"mock_plant_version": f"pinocchio {pin.__version__}"}

    # -- helpers -----------------------------------------------------------------------------
    def _frame(self, link: str) -> int:
        try:
            return self._frame_of_link[link]
        except KeyError:
            raise UnknownNameError("link", link, sorted(self._frame_of_link)) from None

    def _sole_placement(self, side: str) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, self._q)
        return self.data.oMf[self.pm.sole_frame_ids[side]].copy()
