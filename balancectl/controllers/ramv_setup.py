"""From the RAM/V controller's settings and robot to what its tick reads
(balancectl/controllers/ramv.py): the sole tilt e_oF of eq. (22) (per sole and of the mean
stance normal), the torso joints of ``rav_joints: arms``, and the gains of eqs. (11), (12),
(14), (21), (22) as arrays. Split from ramv.py by responsibility; ramv.py re-exports the names."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from balancectl.controllers import ramv_fast as fast
from balancectl.controllers.base import broadcast_gain, required_gain
from balancectl.controllers.ramv_settings import RamvGainSettings
from balancectl.errors import BalancectlError
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.robot import Robot


def sole_tilt(R_sole: np.ndarray) -> np.ndarray:
    """e_oF (3,) [rad]: the world rotation vector of the smallest rotation taking the sole normal
    R_sole e_z to the world e_z, i.e. log(R^des R^T) with R^des the sole levelled (yaw kept)."""
    return _tilt(*R_sole[:, 2].tolist())


def _tilt(zx: float, zy: float, zz: float) -> np.ndarray:
    """:func:`sole_tilt` of the normal (zx, zy, zz) (any length)."""
    return np.array(fast.tilt_floats(zx, zy, zz))


def mean_tilt(mq: ModelQuantities, feet: tuple[str, ...]) -> np.ndarray:
    """e_oF of the mean normal of the soles ``feet`` (both stance feet of a double stance)."""
    zx = zy = zz = 0.0  # the normals summed on Python floats, from 0 as before
    for k in feet:
        x, y, z = mq.feet[k].R[:, 2].tolist()
        zx, zy, zz = zx + x, zy + y, zz + z
    return _tilt(zx, zy, zz)  # _tilt needs only the direction of the summed normals


def upper_body_joints(robot: Robot) -> np.ndarray:
    """Indices (balancectl order) of the controlled joints between the base and the link the
    robot calls ``torso`` (``link_aliases``): iCub's torso_pitch, torso_roll, torso_yaw."""
    cfg = robot.config
    link = cfg.link_aliases.get("torso")
    if link is None:
        return np.zeros(0, dtype=int)
    m = robot.model.model
    fid = m.getFrameId(link)
    if fid >= m.nframes:
        raise BalancectlError(f"robot {cfg.name}: no link {link!r} (link_aliases.torso)")
    names, j = [], m.frames[fid].parentJoint
    while j > 0:
        names.append(m.names[j])
        j = m.parents[j]
    return np.array(sorted(cfg.joints.index(k) for k in names if k in cfg.joints), dtype=int)


# -- gains -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RamvGains:
    """Diagonal gains [1/s] of eqs. (11), (12), (14), (21), (22) and of the joint limits."""

    k_pc: np.ndarray  # (3,) K_pC
    k_ob: np.ndarray  # (3,) K_oB
    k_rav: np.ndarray | None  # (3,) the separate RAV gain of eq. (21); None: K_oB, as written
    k_of: np.ndarray  # (3,) K_oF
    k_sw: np.ndarray  # (6,) K_SW [linear; angular]
    k_limits: float  # gradient-projection gain


def resolve_gains(gains: RamvGainSettings, robot_name: str) -> RamvGains:
    """The resolved gain block (robot defaults + scenario) as arrays."""

    def required(key: str, size: int) -> np.ndarray:
        return required_gain(gains, key, size, robot_name, "ramv")

    k_rav, k_limits = gains.k_rav, required("k_limits", 1)[0]
    return RamvGains(
        k_pc=required("k_pc", 3),
        k_ob=required("k_ob", 3),
        k_rav=None if k_rav is None else broadcast_gain(k_rav, 3, what="controller.gains.k_rav"),
        k_of=required("k_of", 3),
        k_sw=required("k_sw", 6),
        k_limits=float(k_limits),
    )
