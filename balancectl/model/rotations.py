"""Rotation helpers. Quaternions are ``[x, y, z, w]`` (DESIGN.md), as in PyBullet and Pinocchio's
coefficient order ``pin.Quaternion.coeffs()``."""

from __future__ import annotations

import math

import numpy as np


def skew(x: np.ndarray) -> np.ndarray:
    """S(x) with S(x) y = x × y (notation of Nava et al. 2016, Sec. II-A)."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (URDF roll, pitch, yaw)."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if abs(np.cos(pitch)) < 1e-12:  # gimbal lock: put everything into yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def rotation_about_axis(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula: rotation by ``angle`` [rad] about ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = skew(a)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def exp_so3(w: np.ndarray) -> np.ndarray:
    """exp(S(w)) for a rotation vector w [rad]."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-15:
        return np.eye(3) + skew(w)
    return rotation_about_axis(w / angle, angle)


def exp_so3_floats(wx: float, wy: float, wz: float) -> tuple[float, ...]:
    """:func:`exp_so3` on Python floats: R row-major (9,) (Rodrigues, R = 1 + sin(a) K +
    (1 - cos(a)) K^2 with K^2 = u u^T - 1, u the unit axis; numpy costs more than the arithmetic
    for one 3x3)."""
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-15:
        return (1.0, -wz, wy, wz, 1.0, -wx, -wy, wx, 1.0)
    x, y, z = wx / angle, wy / angle, wz / angle
    s, c1 = math.sin(angle), 1.0 - math.cos(angle)
    return (
        1.0 + c1 * (x * x - 1.0),
        c1 * x * y - s * z,
        c1 * x * z + s * y,
        c1 * x * y + s * z,
        1.0 + c1 * (y * y - 1.0),
        c1 * y * z - s * x,
        c1 * x * z - s * y,
        c1 * y * z + s * x,
        1.0 + c1 * (z * z - 1.0),
    )


def log_so3_floats(R: tuple[float, ...] | list[float]) -> tuple[float, float, float]:
    """:func:`log_so3` of a row-major R (9,) on Python floats (near pi: :func:`log_so3` itself)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    cos_angle = min(max((r00 + r11 + r22 - 1.0) / 2.0, -1.0), 1.0)
    angle = math.acos(cos_angle)
    vx, vy, vz = r21 - r12, r02 - r20, r10 - r01
    if angle < 1e-9:
        return 0.5 * vx, 0.5 * vy, 0.5 * vz
    if math.pi - angle < 1e-6:
        w = log_so3(np.array(R, dtype=float).reshape(3, 3))
        return float(w[0]), float(w[1]), float(w[2])
    k = angle / (2.0 * math.sin(angle))
    return k * vx, k * vy, k * vz


def matmul3_floats(A: tuple[float, ...], B: tuple[float, ...]) -> tuple[float, ...]:
    """A B for row-major 3x3 matrices (9,) on Python floats."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = A
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = B
    return (
        a00 * b00 + a01 * b10 + a02 * b20,
        a00 * b01 + a01 * b11 + a02 * b21,
        a00 * b02 + a01 * b12 + a02 * b22,
        a10 * b00 + a11 * b10 + a12 * b20,
        a10 * b01 + a11 * b11 + a12 * b21,
        a10 * b02 + a11 * b12 + a12 * b22,
        a20 * b00 + a21 * b10 + a22 * b20,
        a20 * b01 + a21 * b11 + a22 * b21,
        a20 * b02 + a21 * b12 + a22 * b22,
    )


def matmul3t_floats(A: tuple[float, ...], B: tuple[float, ...]) -> tuple[float, ...]:
    """A B^T for row-major 3x3 matrices (9,) on Python floats."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = A
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = B
    return (
        a00 * b00 + a01 * b01 + a02 * b02,
        a00 * b10 + a01 * b11 + a02 * b12,
        a00 * b20 + a01 * b21 + a02 * b22,
        a10 * b00 + a11 * b01 + a12 * b02,
        a10 * b10 + a11 * b11 + a12 * b12,
        a10 * b20 + a11 * b21 + a12 * b22,
        a20 * b00 + a21 * b01 + a22 * b02,
        a20 * b10 + a21 * b11 + a22 * b12,
        a20 * b20 + a21 * b21 + a22 * b22,
    )


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector w with exp(S(w)) = R, |w| <= pi."""
    cos_angle = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos_angle)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    if np.pi - angle < 1e-6:  # near pi: use the symmetric part
        B = (R + np.eye(3)) / 2.0
        axis = np.sqrt(np.clip(np.diag(B), 0.0, None))
        axis = axis * np.where(np.sign(v) == 0, 1.0, np.sign(v))
        return angle * axis / np.linalg.norm(axis)
    return angle / (2.0 * np.sin(angle)) * v


def quat_to_matrix(q_xyzw) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``[x, y, z, w]``."""
    x, y, z, w = np.asarray(q_xyzw, dtype=float) / np.linalg.norm(q_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[x, y, z, w]`` of a rotation matrix, with w >= 0."""
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array(
            [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
        )
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array(
            [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array(
            [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
        )
    q = q / np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def cross3(a, b) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~30 µs of argument handling per call; this ~1 µs)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )
