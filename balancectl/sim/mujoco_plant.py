"""The MuJoCo plant: the same prepared URDF in MuJoCo (sim/plant.py's interface).

The only module of balancectl that imports mujoco. MuJoCo loads the prepared URDF (robot.urdf.path,
the file PyBullet and Pinocchio load) through ``MjSpec.from_file``; what its URDF import does
differently from the other two libraries is fixed here, in code:

* MuJoCo welds the URDF root to the world (and would fuse ``root_link`` into it: 27.97 kg instead
  of 33.06): a free joint is added to the root body, which makes the robot floating as in PyBullet
  and Pinocchio (nq/nv = 7 + n / 6 + n).
* Links on fixed joints (feet, hands, head...) are fused into their parent by default: ``fusestatic``
  is turned off so that every URDF link is a MuJoCo body, addressed by its URDF name (the dynamics
  are the same: a fixed body adds its inertia to its parent's composite inertia either way).
* Joint damping is ``options.joint_damping`` (what the URDF import made of ``<dynamics
  damping>`` is replaced), MuJoCo's ``dof_damping``; its Euler integrator's implicit treatment of
  it is turned off (``mjDSBL_EULERDAMP``), so that the damping torque is -D dq_j of the step's
  start velocity, as in PyBullet and in Gazebo's ODE joints: one step is ABA with tau - D dq_j.
* A URDF ``<dynamics friction>`` (TALOS has 1.0) becomes MuJoCo's dry joint friction
  (``frictionloss``, a constraint); PyBullet does not apply it and Pinocchio's ABA has none: 0.
* The timestep is ``options.dt`` (MuJoCo's default is 2 ms), the integrator MuJoCo's semi-implicit
  Euler (as PyBullet's), gravity along world z.
* A ground plane z = 0 is added (the URDF has none). Self-collision is off as in PyBullet: robot
  geoms have contype 1 / conaffinity 0 and the ground contype 0 / conaffinity 1, so only
  robot-ground pairs collide. Collision geometry is the URDF's collision geometry (MuJoCo discards
  the visual meshes of a URDF by default; meshes become convex hulls; the soles are boxes).

State conventions (checked in tests/test_mujoco_plant.py against ``mj_integratePos`` and against
Pinocchio's kinetic energy): the free joint's ``qpos`` is the world position of the root body
origin (= the URDF root frame B, whose MuJoCo body frame is the URDF link frame) and the
quaternion world <- B as ``[w, x, y, z]``; ``qvel[0:3]`` is the world linear velocity of the body
origin, ``qvel[3:6]`` the angular velocity *in the body frame*. balancectl's mixed velocity is
therefore v_B = qvel[0:3], omega_B = R qvel[3:6]: :meth:`MuJoCoPlant.read_state` and
:meth:`MuJoCoPlant.reset` convert, once.

Contact (see :class:`MuJoCoPlant` for the parameters and where they differ from PyBullet).
"""

from __future__ import annotations

import math
import os

# MuJoCo picks its OpenGL back end when imported: without a display, EGL (headless; MuJoCoScene's
# renderer). The plant itself never renders.
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from balancectl.engine_options import engine_option_issues  # noqa: E402
from balancectl.errors import BalancectlError, SimulationError, UnknownNameError  # noqa: E402
from balancectl.model.robot import Robot  # noqa: E402
from balancectl.model.rotations import rpy_to_matrix  # noqa: E402
from balancectl.model.state import RobotState, quat_rows, unit_quat  # noqa: E402
from balancectl.sim.plant import FootContact, Plant, PlantError, PlantOptions  # noqa: E402

try:  # read_state's conversion in C (setup.py builds it; _read_state_python is the reference)
    from balancectl.sim import _state_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _state_kernel = None  # type: ignore[assignment]

# Contact and constraint softness. MuJoCo's constraints are soft by design: each one is a
# mass-spring-damper with time constant timeconst and damping ratio dampratio (solref), and an
# impedance d in (0, 1) (solimp: the fraction of the constraint force that is "rigid"). PyBullet's
# contact is an inelastic constraint corrected by ERP; the closest MuJoCo allows is the stiffest
# stable setting: timeconst = 2 dt (MuJoCo's documented floor: below 2 dt the reference
# acceleration is not resolved by the integrator), critical damping, and an impedance of 0.99 to
# 0.999 over the first 1 mm of penetration.
SOLREF_TIMECONST_DT = 2.0  # [dt] solref[0] = this * dt
SOLREF_DAMPRATIO = 1.0  # [-] solref[1]
SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)  # (d0, d_width, width [m], midpoint, power)
# MuJoCo's elliptic cone is the Coulomb cone |f_t| <= mu f_n. PyBullet clamps two tangent
# directions independently (a square cone, |f_1|, |f_2| <= mu f_n, the first direction along the
# sliding velocity, so the two agree while sliding); MuJoCo's pyramidal cone is the inscribed
# square |f_1| + |f_2| <= mu f_n, further from it. impratio > 1 makes the friction rows stiffer than
# the normal row (less creep in stiction, which PyBullet's rigid friction does not have).
CONE = mujoco.mjtCone.mjCONE_ELLIPTIC
IMPRATIO = 10.0
SOLVER_ITERATIONS = 100  # MuJoCo's Newton solver; it converges in a few (tolerance 1e-8)
JOINT_LIMIT_OFF = 100.0  # [rad] not used: the limits are switched off outright (limited=false)


class MuJoCoPlant(Plant):
    """MuJoCo model of the robot on a ground plane (see the module docstring).

    Contact parameters: ``mu`` is the sliding friction of the ground and of every robot geom
    (MuJoCo combines a pair by the maximum: the same mu). ``spinning_friction`` /
    ``rolling_friction`` [m] are MuJoCo's torsional / rolling friction (condim 4 / 6; 3, sliding
    only, when both are 0, as PyBullet's defaults). ``restitution`` must be 0 (MuJoCo's contact has
    no restitution coefficient; a bounce comes only from an underdamped solref). ``stiffness`` /
    ``damping`` (PyBullet's compliant contact, per contact point in N/m, N s/m) have no MuJoCo
    equivalent in those units (MuJoCo's direct stiffness is mass-normalised, per constraint row):
    refused with a PlantError rather than mapped to something else. Joint limits are MuJoCo limit
    constraints with the contact's solref/solimp; ``joint_limits`` False removes them.
    """

    engine = "mujoco"

    def __init__(
        self, robot: Robot, options: PlantOptions | None = None, kernel: bool = True
    ) -> None:
        """``kernel``: read_state's conversion in C (balancectl/sim/_state_kernel.c) when built;
        False takes its Python reference (:meth:`_read_state_python`)."""
        options = PlantOptions() if options is None else options
        super().__init__(robot, options)
        c = options.contact
        refused = engine_option_issues("mujoco", c.restitution, c.stiffness, c.damping)
        if refused:  # (the scenario's validation refuses these first, with file:line)
            key, message = refused[0]
            raise PlantError(f"{key} = {message}")
        cfg = robot.config
        solref = [SOLREF_TIMECONST_DT * self.dt, SOLREF_DAMPRATIO]
        spec = mujoco.MjSpec.from_file(str(robot.urdf.path))
        spec.compiler.fusestatic = False  # every URDF link a body, by its URDF name
        spec.option.timestep = self.dt
        spec.option.gravity = [0.0, 0.0, float(options.gravity)]
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)  # explicit damping
        spec.option.cone = CONE
        spec.option.impratio = IMPRATIO
        spec.option.iterations = SOLVER_ITERATIONS
        root = spec.worldbody.first_body()
        root.add_freejoint()  # the URDF root floats (MuJoCo would weld it to the world)
        torsion, rolling = float(c.spinning_friction), float(c.rolling_friction)
        condim = 6 if rolling > 0.0 else 4 if torsion > 0.0 else 3
        friction = [float(c.mu), torsion, rolling]
        damping = dict(zip(cfg.joints, self.joint_damping.tolist(), strict=True))
        for j in spec.joints:
            # MuJoCo's damping is a polynomial in the joint velocity (linear, then higher terms):
            # the linear coefficient is options.joint_damping, the rest 0 (not the import's)
            # (older MuJoCo: a scalar, the linear coefficient alone)
            d = damping.get(j.name, 0.0)
            if np.ndim(j.damping) == 0:
                j.damping = d
            else:
                coeffs = np.zeros_like(np.asarray(j.damping, dtype=float))
                coeffs[0] = d
                j.damping = coeffs
            j.frictionloss = 0.0  # a URDF <dynamics friction> (TALOS): dry friction in MuJoCo only
            j.solref_limit = solref
            j.solimp_limit = list(SOLIMP)
            if not options.joint_limits and j.type == mujoco.mjtJoint.mjJNT_HINGE:
                j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        for g in spec.geoms:  # every geom of the URDF is the robot's (collision geometry)
            g.contype, g.conaffinity = 1, 0
            g.friction, g.condim = friction, condim
            g.solref, g.solimp = solref, list(SOLIMP)
        if options.ground:
            floor = spec.worldbody.add_geom(
                name="balancectl_ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0]
            )
            floor.contype, floor.conaffinity = 0, 1
            floor.friction, floor.condim = friction, condim
            floor.solref, floor.solimp = solref, list(SOLIMP)
        # One weld per foot (Assumption 1 of Nava et al. 2016), inactive until weld_foot sets its
        # pose and turns it on. Stiffest stable softness, as the contact.
        self._weld_eq: dict[str, int] = {}
        for side, f in cfg.feet.items():
            spec.add_equality(
                name=f"balancectl_weld_{side}",
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                name1="world",
                name2=f.link,
                active=0,
                solref=solref,
                solimp=list(SOLIMP),
            )
        try:
            self.m = m = spec.compile()
        except ValueError as exc:  # MuJoCo's compile errors
            raise SimulationError(f"MuJoCo cannot compile {robot.urdf.path}: {exc}") from exc
        self.d = mujoco.MjData(m)
        self._spec = spec
        for side in cfg.feet:
            self._weld_eq[side] = m.equality(f"balancectl_weld_{side}").id

        self.root_body = m.body(root.name).id
        free = int(m.body_jntadr[self.root_body])
        if m.jnt_type[free] != mujoco.mjtJoint.mjJNT_FREE:
            raise SimulationError("MuJoCo's root body has no free joint")
        self._qa, self._va = int(m.jnt_qposadr[free]), int(m.jnt_dofadr[free])
        try:
            jids = [m.joint(j).id for j in cfg.joints]
        except KeyError as exc:
            raise SimulationError(f"MuJoCo's model lacks a joint of the robot: {exc}") from None
        if m.nv != 6 + cfg.n:
            raise SimulationError(f"MuJoCo's model has nv = {m.nv}, the robot 6 + {cfg.n}")
        self.idx_q = np.array([m.jnt_qposadr[i] for i in jids])
        self.idx_v = np.array([m.jnt_dofadr[i] for i in jids])
        self.body_index = {m.body(i).name: i for i in range(1, m.nbody)}
        self.floor = m.geom("balancectl_ground").id if options.ground else -1
        self.foot_body = {side: self.body_index[f.link] for side, f in cfg.feet.items()}
        self._sole_in_link = {
            side: (np.array(f.position, dtype=float), rpy_to_matrix(np.radians(f.rpy_deg)))
            for side, f in cfg.feet.items()
        }
        self._body_name = {i: name for name, i in self.body_index.items()}
        self._geom_body = m.geom_bodyid.tolist()
        self._kinematics_current = False  # d.xpos/xmat/xipos are those of d.qpos
        # MjData's arrays, viewed once (each attribute access builds a new view, ~1 us in the
        # loop): MjData never reallocates them
        self._qpos, self._qvel, self._qfrc = self.d.qpos, self.d.qvel, self.d.qfrc_applied
        self._xpos, self._xmat = self.d.xpos, self.d.xmat
        self._idx_q64 = np.ascontiguousarray(self.idx_q, dtype=np.int64)
        self._idx_v64 = np.ascontiguousarray(self.idx_v, dtype=np.int64)
        self._omega_body = self._qvel[self._va + 3 : self._va + 6]  # the free joint's, body axes
        # the joints' torques: a gather into qfrc_applied's contiguous joint block when the joints
        # fill it (then qfrc[j0 + k] = tau[order[k]]), a scatter by idx_v otherwise
        j0, order = 6 + self._va, np.argsort(self.idx_v)
        block = np.array_equal(self.idx_v[order], np.arange(j0, j0 + cfg.n)) and m.nv == j0 + cfg.n
        self._torque_order = order if block else None
        self._qfrc_joints = self._qfrc[j0 : j0 + cfg.n]
        self._state_kernel = _state_kernel if kernel else None

    @property
    def kernel_name(self) -> str:
        """read_state's path: ``c`` (balancectl/sim/_state_kernel.c) or ``python``."""
        return "c" if self._state_kernel is not None else "python"

    # -- state -------------------------------------------------------------------------------
    def reset(self, s: RobotState) -> None:
        """qpos / qvel from ``s``: the base pose as is (B is the root body's frame), the angular
        velocity to the body frame (MuJoCo's free joint), v_B as is."""
        d, qa, va = self.d, self._qa, self._va
        x, y, z, w = s.quat_world_base
        d.qpos[qa : qa + 3] = s.p_base
        d.qpos[qa + 3 : qa + 7] = (w, x, y, z)
        d.qpos[self.idx_q] = s.q_j
        d.qvel[va : va + 3] = s.v_base
        d.qvel[va + 3 : va + 6] = s.R_world_base.T @ s.omega_base
        d.qvel[self.idx_v] = s.dq_j
        d.qacc_warmstart[:] = 0.0
        self._kinematics_current = False
        self._contacts = None

    def read_state(self) -> RobotState:
        """The state in balancectl's conventions: omega_B = R qvel[3:6] (body -> world axes); in C
        (_state_kernel.mujoco_state, the same bits as :meth:`_read_state_python`) when built."""
        k = self._state_kernel
        if k is not None:
            n = len(self._idx_q64)
            buf = np.empty(25 + 2 * n)
            qpos, qvel, iq, iv = self._qpos, self._qvel, self._idx_q64, self._idx_v64
            if k.mujoco_state(qpos, qvel, self._qa, self._va, iq, iv, buf):
                s = RobotState.__new__(RobotState)  # views of one fresh buffer (layout: the C)
                s.p_base, s.quat_world_base = buf[0:3], buf[3:7]
                s.R_world_base = buf[7:16].reshape(3, 3)
                s.v_base, s.omega_base = buf[16:19], buf[19:22]
                s.q_j, s.dq_j = buf[25 : 25 + n], buf[25 + n :]
                np.matmul(s.R_world_base, self._omega_body, out=s.omega_base)  # numpy's bits
                return s
        return self._read_state_python()

    def _read_state_python(self) -> RobotState:
        """read_state's reference path (and the path of a non-finite state)."""
        qpos, qvel, qa, va = self._qpos, self._qvel, self._qa, self._va
        w, x, y, z = qpos[qa + 3 : qa + 7].tolist()
        if not math.isfinite(w + x + y + z) or w * w + x * x + y * y + z * z == 0.0:
            return RobotState(  # the plain path: NaNs stay NaNs for the runner's stop check
                qpos[qa : qa + 3],
                np.array([x, y, z, w]),
                qpos[self.idx_q],
                qvel[va : va + 3],
                np.full(3, np.nan),
                qvel[self.idx_v],
            )
        quat = unit_quat(x, y, z, w)
        R = np.array(quat_rows(quat))
        s = RobotState.__new__(RobotState)  # fresh arrays, the quaternion already unit
        s.p_base = qpos[qa : qa + 3].copy()
        s.quat_world_base = np.array(quat)
        s.R_world_base = R
        s.q_j = qpos[self.idx_q]  # fancy indexing: a copy
        s.v_base = qvel[va : va + 3].copy()
        s.omega_base = R @ qvel[va + 3 : va + 6]
        s.dq_j = qvel[self.idx_v]
        return s

    # -- inputs ------------------------------------------------------------------------------
    def apply_torques(self, tau: np.ndarray) -> None:
        """Joint torques as MuJoCo's qfrc_applied (held until changed, as PyBullet's motors)."""
        order = self._torque_order
        if order is not None and isinstance(tau, np.ndarray) and tau.dtype == np.float64:
            if tau.shape == order.shape:  # (anything else: the scatter's own error)
                # the method, unbuffered (mode "clip": ``order`` holds valid indices only, so
                # nothing is clipped): ~0.3 us, np.take(..., out=) buffers its output (~1.6 us)
                tau.take(order, out=self._qfrc_joints, mode="clip")
                return
        self._qfrc[self.idx_v] = tau

    def applied_torques(self) -> np.ndarray:
        return self._qfrc[self.idx_v]

    def apply_wrench(self, link: str, force: np.ndarray, point_in_link: np.ndarray) -> None:
        """``xfrc_applied`` of the link's body: MuJoCo takes a world force and torque at the body's
        CoM, so the torque is (p - c) x f with p the point and c the CoM in world (at the current
        configuration, the one the next step starts from). Cleared after the step."""
        b = self._body(link)
        self._kinematics()
        d = self.d
        f = np.asarray(force, dtype=float)
        p = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(point_in_link, dtype=float)
        d.xfrc_applied[b, :3] += f
        d.xfrc_applied[b, 3:] += np.cross(p - d.xipos[b], f)
        self._pushed = True

    _pushed = False

    def weld_foot(self, side: str) -> None:
        """Fix a foot to the world where it is: the foot's weld equality (world, foot body), its
        relative pose set to the foot's pose now, turned on. MuJoCo's weld is a soft constraint
        (the contact's solref/solimp): the foot drifts by micrometres under load, where PyBullet's
        fixed constraint drifts by its ERP correction."""
        eq = self._weld_eq[side]
        b = self.foot_body[side]
        self._kinematics()
        d, m = self.d, self.m
        # eq_data of a weld: anchor (3, in body2's frame), relpose of body2 in body1 (pos 3, quat
        # wxyz 4), torquescale. body1 = world: relpose is the foot's world pose.
        data = np.zeros(m.eq_data.shape[1])
        data[3:6] = d.xpos[b]
        data[6:10] = d.xquat[b]
        data[10] = 1.0
        m.eq_data[eq] = data
        d.eq_active[eq] = 1

    def step(self) -> None:
        mujoco.mj_step(self.m, self.d)
        self._contacts = None
        if self._pushed:
            self.d.xfrc_applied[:] = 0.0
            self._pushed = False
        self._kinematics_current = False

    # -- contacts ----------------------------------------------------------------------------
    def refresh_contacts(self) -> None:
        """mj_forward: contacts (and their forces) at the current state, no step."""
        mujoco.mj_forward(self.m, self.d)
        self._contacts = None
        self._kinematics_current = True

    def _kinematics(self) -> None:
        if not self._kinematics_current:
            mujoco.mj_kinematics(self.m, self.d)
            self._kinematics_current = True

    def _ground_contacts(self) -> list[tuple[int, tuple[float, ...], tuple[float, ...]]]:
        """The active robot-ground contacts of the last step (or refresh), as PyBullet's contact
        points: (robot body, world position, ground-on-robot force and moment in world axes
        (fx, fy, fz, mx, my, mz)) each, computed once per step.

        MuJoCo's contact force acts from geom1 on geom2, along the frame's first row (the normal,
        from geom1 to geom2), then the two tangents (rows 2, 3) and, with condim 4/6, the
        torsional and rolling moments about the same axes. With the elliptic cone (CONE) the force
        in the contact frame is efc_force[efc_address : efc_address + condim] itself (what
        mj_contactForce returns for it; tests/test_mujoco_plant.py checks one against the other
        and the sums against Newton-Euler); sign turns the force on geom2 into the force on the
        robot. On Python floats: a handful of contacts, where numpy's per-call cost dominates."""
        if self._contacts is not None:
            return self._contacts
        out: list[tuple[int, tuple[float, ...], tuple[float, ...]]] = []
        self._contacts = out
        d, floor, n = self.d, self.floor, self.d.ncon
        if floor < 0 or n == 0:
            return out
        con = d.contact
        g1s, g2s = con.geom1[:n].tolist(), con.geom2[:n].tolist()
        adrs, dims = con.efc_address[:n].tolist(), con.dim[:n].tolist()
        # each MjData / contact array read once, as Python floats (a view per access otherwise)
        efc, frames, points = d.efc_force.tolist(), con.frame[:n].tolist(), con.pos[:n].tolist()
        bodyid = self._geom_body
        for i in range(n):
            g1, g2, adr = g1s[i], g2s[i], adrs[i]
            if adr < 0 or (g1 != floor and g2 != floor):
                continue
            robot_geom, sign = (g2, 1.0) if g1 == floor else (g1, -1.0)
            dim = dims[i]
            f = efc[adr : adr + dim] + [0.0] * (6 - dim)
            n0, n1, n2, t0, t1, t2, u0, u1, u2 = frames[i]
            a, b, c = sign * f[0], sign * f[1], sign * f[2]
            e, g, h = sign * f[3], sign * f[4], sign * f[5]
            wrench = (
                a * n0 + b * t0 + c * u0,
                a * n1 + b * t1 + c * u1,
                a * n2 + b * t2 + c * u2,
                e * n0 + g * t0 + h * u0,
                e * n1 + g * t1 + h * u1,
                e * n2 + g * t2 + h * u2,
            )
            out.append((bodyid[robot_geom], tuple(points[i]), wrench))
        return out

    _contacts: list[tuple[int, tuple[float, ...], tuple[float, ...]]] | None = None

    def sole_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        p_link, R_link = self.link_pose(self.robot.config.feet[side].link)
        p_off, R_off = self._sole_in_link[side]
        return p_link + R_link @ p_off, R_link @ R_off

    def foot_contact(self, side: str) -> FootContact:
        """Ground-on-foot wrench at the sole origin in world axes: the foot body's contact forces
        with the ground (:meth:`_ground_contacts`), moved from their points to the sole origin."""
        p_sole, R_sole = self.sole_pose(side)
        foot = self.foot_body[side]
        sx, sy, sz = p_sole.tolist()
        fx = fy = fz = mx = my = mz = 0.0
        n = 0
        for body, (px, py, pz), (gx, gy, gz, ex, ey, ez) in self._ground_contacts():
            if body != foot:
                continue
            rx, ry, rz = px - sx, py - sy, pz - sz
            fx, fy, fz = fx + gx, fy + gy, fz + gz
            mx += ex + (ry * gz - rz * gy)
            my += ey + (rz * gx - rx * gz)
            mz += ez + (rx * gy - ry * gx)
            n += 1
        wrench = np.array([fx, fy, fz, mx, my, mz])
        if n == 0:
            return FootContact(wrench, np.full(2, np.nan), False, 0, p_sole, R_sole)
        cop = FootContact.centre_of_pressure(wrench[:3], wrench[3:], R_sole)
        return FootContact(wrench, cop, True, n, p_sole, R_sole)

    def ground_contact_links(self) -> set[str]:
        """The robot bodies in active contact with the ground (every control tick: from the
        contacts' geom ids alone, without their forces)."""
        if self._contacts is not None:
            return {self._body_name[c[0]] for c in self._contacts}
        d, floor, n = self.d, self.floor, self.d.ncon
        if floor < 0 or n == 0:
            return set()
        con = d.contact
        pairs, adrs = con.geom[:n], con.efc_address[:n]
        # the same contacts as at the last scan (geom pairs and constraint rows, byte for byte):
        # the same links, without the scan
        key = pairs.tobytes() + adrs.tobytes()
        last = self._last_links
        if last is not None and last[0] == key:
            return set(last[1])
        bodyid, names = self._geom_body, self._body_name
        out = set()
        for (g1, g2), adr in zip(pairs.tolist(), adrs.tolist(), strict=True):
            if adr >= 0 and (g1 == floor or g2 == floor):
                out.add(names[bodyid[g2 if g1 == floor else g1]])
        self._last_links = (key, frozenset(out))
        return out

    _last_links: tuple[bytes, frozenset[str]] | None = None

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.body_index)

    def _body(self, name: str) -> int:
        try:
            return self.body_index[name]
        except KeyError:
            raise UnknownNameError("link", name, self.body_index) from None

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the link's body frame (= its URDF frame: the import keeps link frames)."""
        b = self._body(link)
        self._kinematics()
        return self._xpos[b].copy(), self._xmat[b].reshape(3, 3).copy()

    # -- the engine's own view of the robot (sim/agreement.py) -------------------------------
    def mass_and_com(self) -> tuple[float, np.ndarray]:
        """MuJoCo's subtree mass and subtree CoM of the root body (mj_comPos)."""
        self._kinematics()
        mujoco.mj_comPos(self.m, self.d)
        b = self.root_body
        return float(self.m.body_subtreemass[b]), self.d.subtree_com[b].copy()

    def _full_mass_matrix(self) -> np.ndarray:
        m, d = self.m, self.d
        self._kinematics()
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        return M

    def joint_mass_matrix(self) -> np.ndarray:
        """MuJoCo's joint block of M (mj_crb, mj_fullM), in the YAML's joint order."""
        return self._full_mass_matrix()[np.ix_(self.idx_v, self.idx_v)]

    def kinetic_energy(self) -> float:
        """1/2 qvel^T M qvel with MuJoCo's own M and its own (free-joint) velocity coordinates."""
        M = self._full_mass_matrix()
        v = self.d.qvel
        return float(0.5 * v @ M @ v)

    def joint_gravity_torques(self, s: RobotState, tau_probe: np.ndarray) -> np.ndarray:
        """MuJoCo's bias forces at rest (qfrc_bias = C v + g with v = 0, mj_forward): g's joint
        part at the posture of ``s``. ``tau_probe`` is not needed."""
        self.reset(s.with_velocity(np.zeros(6 + self.robot.n)))
        mujoco.mj_forward(self.m, self.d)
        self._kinematics_current = True
        return self.d.qfrc_bias[self.idx_v].copy()

    def mixed_acceleration(self, s: RobotState, tau: np.ndarray) -> np.ndarray:
        """MuJoCo's forward dynamics (mj_forward's qacc) at ``s`` under joint torques ``tau``, as
        balancectl's mixed acceleration [a_B; alpha_B; ddq_j]: d/dt v_B = qacc[0:3] (qvel[0:3] is
        the world velocity of the origin), d/dt (R w_local) = R qacc[3:6] (R (w x w) = 0)."""
        self.reset(s)
        self.apply_torques(tau)
        mujoco.mj_forward(self.m, self.d)
        self._kinematics_current = True
        qacc, va = self.d.qacc, self._va
        return np.concatenate(
            [qacc[va : va + 3], s.R_world_base @ qacc[va + 3 : va + 6], qacc[self.idx_v]]
        )

    # -- bookkeeping -------------------------------------------------------------------------
    def versions(self) -> dict[str, str]:
        return {"mujoco_version": mujoco.__version__}

    def close(self) -> None:
        pass  # MjModel / MjData are freed with the object


# ------------------------------------------------------------------------------ offscreen scene
def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> list[float]:
    """OpenGL's view matrix (gluLookAt) as a column-major 16-list, PyBullet's format."""
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = s, u, -f
    V[:3, 3] = -V[:3, :3] @ eye
    return V.T.reshape(-1).tolist()


class MuJoCoScene:
    """A robot posed from balancectl states (no dynamics) in MuJoCo, drawn by MuJoCo's offscreen
    renderer (EGL here): ``balancectl render``'s scene when the machine allows it (the interface
    of pybullet_plant.PyBulletScene: pose, link_pose, projection, view, image, close).

    The model is the plant's (the same URDF, free joint, no fused links), with the URDF's visual
    meshes kept (the plant discards them), a checkered ground and a light. The camera is the
    PyBullet scene's orbit camera: :meth:`view` returns the same OpenGL view matrix PyBullet's
    computeViewMatrixFromYawPitchRoll gives (eye = target + distance (cos p sin y, -cos p cos y,
    -sin p)), so the overlays projected with it (push arrows) land where MuJoCo draws; MuJoCo's
    free camera is set to that eye: azimuth = yaw + 90 deg, elevation = pitch, fovy = the
    projection's."""

    kind = "robot"
    renderer = "mujoco"

    def __init__(self, robot: Robot) -> None:
        self.notes: list[str] = []
        self.aliases = dict(robot.config.link_aliases)
        spec = mujoco.MjSpec.from_file(str(robot.urdf.path))
        spec.compiler.fusestatic = False
        spec.compiler.discardvisual = False
        spec.worldbody.first_body().add_freejoint()
        tex = spec.add_texture(
            name="balancectl_checker",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            width=256,
            height=256,
            rgb1=[0.82, 0.84, 0.86],
            rgb2=[0.62, 0.65, 0.68],
        )
        mat = spec.add_material(name="balancectl_ground", texrepeat=[8, 8])
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20.0, 20.0, 0.1], material=mat.name
        )
        spec.worldbody.add_light(pos=[1.0, -0.5, 4.0], dir=[-0.2, 0.1, -1.0], diffuse=[0.7] * 3)
        spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
        try:
            self.m = spec.compile()
        except ValueError as exc:
            raise BalancectlError(f"MuJoCo cannot compile {robot.urdf.path}: {exc}") from exc
        self.d = mujoco.MjData(self.m)
        free = int(self.m.body_jntadr[1])
        self._qa = int(self.m.jnt_qposadr[free])
        self.idx_q = np.array([self.m.jnt_qposadr[self.m.joint(j).id] for j in robot.config.joints])
        self.body_index = {self.m.body(i).name: i for i in range(1, self.m.nbody)}
        self._renderer: mujoco.Renderer | None = None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE

    @classmethod
    def for_robot(cls, robot: Robot) -> MuJoCoScene:
        return cls(robot)

    @staticmethod
    def available() -> str | None:
        """None when MuJoCo can render offscreen here, else why not. Without a display, GLFW (the
        back end when mujoco was imported before this module set MUJOCO_GL=egl) aborts the
        process instead of raising: it is not tried."""
        try:
            from mujoco.rendering.classic import gl_context

            backend = gl_context.GLContext.__module__
        except (ImportError, AttributeError):
            backend = ""
        if backend.endswith("glfw") and not os.environ.get("DISPLAY"):
            return "MuJoCo's OpenGL back end is GLFW and there is no display (set MUJOCO_GL=egl)"
        try:
            m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
            with mujoco.Renderer(m, 16, 16) as r:
                r.update_scene(mujoco.MjData(m))
                r.render()
        except Exception as exc:  # no EGL/OSMesa/display: every back end fails differently
            return f"MuJoCo cannot render offscreen here (MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {exc})"
        return None

    def pose(self, state: RobotState) -> None:
        x, y, z, w = state.quat_world_base
        qa = self._qa
        self.d.qpos[qa : qa + 3] = state.p_base
        self.d.qpos[qa + 3 : qa + 7] = (w, x, y, z)
        self.d.qpos[self.idx_q] = state.q_j
        mujoco.mj_kinematics(self.m, self.d)

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray] | None:
        b = self.body_index.get(self.aliases.get(link, link))
        if b is None:
            return None
        return self.d.xpos[b].copy(), self.d.xmat[b].reshape(3, 3).copy()

    def projection(self, fov: float, aspect: float, near: float, far: float) -> list[float]:
        """OpenGL's perspective matrix (vertical ``fov`` [deg]), column-major: PyBullet's
        computeProjectionMatrixFOV. MuJoCo's fovy is set to ``fov``."""
        self.m.vis.global_.fovy = fov
        f = 1.0 / math.tan(math.radians(fov) / 2.0)
        P = np.zeros((4, 4))
        P[0, 0], P[1, 1] = f / aspect, f
        P[2, 2], P[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
        P[3, 2] = -1.0
        return P.T.reshape(-1).tolist()

    def view(
        self, target: tuple[float, float, float], distance: float, yaw: float, pitch: float
    ) -> list[float]:
        y, p = math.radians(yaw), math.radians(pitch)
        t = np.asarray(target, dtype=float)
        eye = t + distance * np.array(
            [math.cos(p) * math.sin(y), -math.cos(p) * math.cos(y), -math.sin(p)]
        )
        cam = self._camera
        cam.lookat[:] = t
        cam.distance, cam.azimuth, cam.elevation = distance, yaw + 90.0, pitch
        return _look_at(eye, t, np.array([0.0, 0.0, 1.0]))

    def image(self, width: int, height: int, view: list[float], proj: list[float]) -> np.ndarray:
        """The camera's RGB picture, (height, width, 3) uint8 (the camera set by :meth:`view`)."""
        r = self._renderer
        if r is None or (r.width, r.height) != (width, height):
            if r is not None:
                r.close()
            self.m.vis.global_.offwidth = max(width, self.m.vis.global_.offwidth)
            self.m.vis.global_.offheight = max(height, self.m.vis.global_.offheight)
            r = self._renderer = mujoco.Renderer(self.m, height, width)
        r.update_scene(self.d, self._camera)
        return np.ascontiguousarray(r.render())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
