"""tf.transformations: the rotation helpers of ROS1's transformations.py (C. Gohlke's).

Same conventions as ROS: quaternions are [x, y, z, w]; Euler angles take an `axes` string of
24 conventions (default 'sxyz': static axes, roll about x, then pitch about y, then yaw about z);
matrices are 4x4 homogeneous numpy arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

_EPS = np.finfo(float).eps * 4.0

# Axis sequences for Euler angles: (first axis, parity, repetition, frame).
_NEXT_AXIS = [1, 2, 0, 1]
_AXES2TUPLE = {
    "sxyz": (0, 0, 0, 0),
    "sxyx": (0, 0, 1, 0),
    "sxzy": (0, 1, 0, 0),
    "sxzx": (0, 1, 1, 0),
    "syzx": (1, 0, 0, 0),
    "syzy": (1, 0, 1, 0),
    "syxz": (1, 1, 0, 0),
    "syxy": (1, 1, 1, 0),
    "szxy": (2, 0, 0, 0),
    "szxz": (2, 0, 1, 0),
    "szyx": (2, 1, 0, 0),
    "szyz": (2, 1, 1, 0),
    "rzyx": (0, 0, 0, 1),
    "rxyx": (0, 0, 1, 1),
    "ryzx": (0, 1, 0, 1),
    "rxzx": (0, 1, 1, 1),
    "rxzy": (1, 0, 0, 1),
    "ryzy": (1, 0, 1, 1),
    "rzxy": (1, 1, 0, 1),
    "ryxy": (1, 1, 1, 1),
    "ryxz": (2, 0, 0, 1),
    "rzxz": (2, 0, 1, 1),
    "rxyz": (2, 1, 0, 1),
    "rzyz": (2, 1, 1, 1),
}
_TUPLE2AXES = {v: k for k, v in _AXES2TUPLE.items()}


def _axes(axes: Any) -> tuple[int, int, int, int]:
    if isinstance(axes, str) and axes in _AXES2TUPLE:
        return _AXES2TUPLE[axes]
    if isinstance(axes, tuple) and axes in _TUPLE2AXES:
        return axes
    msg = f"unknown axes {axes!r}: use a string such as 'sxyz' (one of {sorted(_AXES2TUPLE)})"
    raise ValueError(msg)


def _ijk(firstaxis: int, parity: int) -> tuple[int, int, int]:
    return firstaxis, _NEXT_AXIS[firstaxis + parity], _NEXT_AXIS[firstaxis - parity + 1]


def euler_matrix(ai: float, aj: float, ak: float, axes: Any = "sxyz") -> np.ndarray:
    """The homogeneous rotation matrix of Euler angles ai, aj, ak about `axes`."""
    firstaxis, parity, repetition, frame = _axes(axes)
    i, j, k = _ijk(firstaxis, parity)
    if frame:
        ai, ak = ak, ai
    if parity:
        ai, aj, ak = -ai, -aj, -ak
    si, sj, sk = math.sin(ai), math.sin(aj), math.sin(ak)
    ci, cj, ck = math.cos(ai), math.cos(aj), math.cos(ak)
    cc, cs = ci * ck, ci * sk
    sc, ss = si * ck, si * sk
    M = np.identity(4)
    if repetition:
        M[i, i] = cj
        M[i, j] = sj * si
        M[i, k] = sj * ci
        M[j, i] = sj * sk
        M[j, j] = -cj * ss + cc
        M[j, k] = -cj * cs - sc
        M[k, i] = -sj * ck
        M[k, j] = cj * sc + cs
        M[k, k] = cj * cc - ss
    else:
        M[i, i] = cj * ck
        M[i, j] = sj * sc - cs
        M[i, k] = sj * cc + ss
        M[j, i] = cj * sk
        M[j, j] = sj * ss + cc
        M[j, k] = sj * cs - sc
        M[k, i] = -sj
        M[k, j] = cj * si
        M[k, k] = cj * ci
    return M


def euler_from_matrix(matrix: Any, axes: Any = "sxyz") -> tuple[float, float, float]:
    """The Euler angles (ai, aj, ak) about `axes` of a rotation matrix (3x3 or 4x4)."""
    return _euler_from_rows(np.asarray(matrix, dtype=np.float64)[:3, :3].tolist(), axes)


def _euler_from_rows(M: list[list[float]], axes: Any) -> tuple[float, float, float]:
    """euler_from_matrix of the rotation's rows as Python floats: the same float operations,
    without a numpy scalar per entry (the labs call it once per scan)."""
    firstaxis, parity, repetition, frame = _axes(axes)
    i, j, k = _ijk(firstaxis, parity)
    if repetition:
        sy = math.sqrt(M[i][j] * M[i][j] + M[i][k] * M[i][k])
        if sy > _EPS:
            ax = math.atan2(M[i][j], M[i][k])
            ay = math.atan2(sy, M[i][i])
            az = math.atan2(M[j][i], -M[k][i])
        else:
            ax = math.atan2(-M[j][k], M[j][j])
            ay = math.atan2(sy, M[i][i])
            az = 0.0
    else:
        cy = math.sqrt(M[i][i] * M[i][i] + M[j][i] * M[j][i])
        if cy > _EPS:
            ax = math.atan2(M[k][j], M[k][k])
            ay = math.atan2(-M[k][i], cy)
            az = math.atan2(M[j][i], M[i][i])
        else:
            ax = math.atan2(-M[j][k], M[j][j])
            ay = math.atan2(-M[k][i], cy)
            az = 0.0
    if parity:
        ax, ay, az = -ax, -ay, -az
    if frame:
        ax, az = az, ax
    return ax, ay, az


def euler_from_quaternion(quaternion: Sequence[float], axes: Any = "sxyz") -> tuple[float, ...]:
    """(roll, pitch, yaw) for 'sxyz' of a quaternion [x, y, z, w]."""
    return _euler_from_rows(_rotation_rows(quaternion), axes)


def quaternion_from_euler(ai: float, aj: float, ak: float, axes: Any = "sxyz") -> np.ndarray:
    """The quaternion [x, y, z, w] of Euler angles ai, aj, ak about `axes`."""
    firstaxis, parity, repetition, frame = _axes(axes)
    i, j, k = _ijk(firstaxis, parity)
    if frame:
        ai, ak = ak, ai
    if parity:
        aj = -aj
    ai, aj, ak = ai / 2.0, aj / 2.0, ak / 2.0
    ci, si = math.cos(ai), math.sin(ai)
    cj, sj = math.cos(aj), math.sin(aj)
    ck, sk = math.cos(ak), math.sin(ak)
    cc, cs = ci * ck, ci * sk
    sc, ss = si * ck, si * sk
    q = np.empty((4,), dtype=np.float64)
    if repetition:
        q[i] = cj * (cs + sc)
        q[j] = sj * (cc + ss)
        q[k] = sj * (cs - sc)
        q[3] = cj * (cc - ss)
    else:
        q[i] = cj * sc - sj * cs
        q[j] = cj * ss + sj * cc
        q[k] = cj * cs - sj * sc
        q[3] = cj * cc + sj * ss
    if parity:
        q[j] *= -1
    return q


def quaternion_matrix(quaternion: Sequence[float]) -> np.ndarray:
    """The homogeneous rotation matrix of a quaternion [x, y, z, w] (normalised first)."""
    rows = [[*row, 0.0] for row in _rotation_rows(quaternion)]
    return np.array([*rows, [0.0, 0.0, 0.0, 1.0]])


def _rotation_rows(quaternion: Sequence[float]) -> list[list[float]]:
    """The 3x3 rotation of a quaternion [x, y, z, w] (normalised first), as rows of Python
    floats: transformations.py's float operations (the squared norm by np.dot, which is not
    a plain sum of four products), each product of two components computed once."""
    q = np.array(quaternion[:4], dtype=np.float64)
    nq = float(np.dot(q, q))
    if nq < _EPS:
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    scale = math.sqrt(2.0 / nq)
    x, y, z, w = (c * scale for c in q.tolist())
    xx, xy, xz, xw = x * x, x * y, x * z, x * w
    yy, yz, yw, zz, zw = y * y, y * z, y * w, z * z, z * w
    return [
        [1.0 - yy - zz, xy - zw, xz + yw],
        [xy + zw, 1.0 - xx - zz, yz - xw],
        [xz - yw, yz + xw, 1.0 - xx - yy],
    ]


def quaternion_from_matrix(matrix: Any) -> np.ndarray:
    """The quaternion [x, y, z, w] of a homogeneous rotation matrix."""
    q = np.empty((4,), dtype=np.float64)
    M = np.asarray(matrix, dtype=np.float64)[:4, :4]
    t = float(np.trace(M))
    if t > M[3, 3]:
        q[3] = t
        q[2] = M[1, 0] - M[0, 1]
        q[1] = M[0, 2] - M[2, 0]
        q[0] = M[2, 1] - M[1, 2]
    else:
        i, j, k = 0, 1, 2
        if M[1, 1] > M[0, 0]:
            i, j, k = 1, 2, 0
        if M[2, 2] > M[i, i]:
            i, j, k = 2, 0, 1
        t = M[i, i] - (M[j, j] + M[k, k]) + M[3, 3]
        q[i] = t
        q[j] = M[i, j] + M[j, i]
        q[k] = M[k, i] + M[i, k]
        q[3] = M[k, j] - M[j, k]
    q *= 0.5 / math.sqrt(t * M[3, 3])
    return q


def quaternion_multiply(quaternion1: Sequence[float], quaternion0: Sequence[float]) -> np.ndarray:
    """quaternion1 * quaternion0: rotate by quaternion0, then by quaternion1."""
    x0, y0, z0, w0 = quaternion0
    x1, y1, z1, w1 = quaternion1
    return np.array(
        [
            x1 * w0 + y1 * z0 - z1 * y0 + w1 * x0,
            -x1 * z0 + y1 * w0 + z1 * x0 + w1 * y0,
            x1 * y0 - y1 * x0 + z1 * w0 + w1 * z0,
            -x1 * x0 - y1 * y0 - z1 * z0 + w1 * w0,
        ],
        dtype=np.float64,
    )


def quaternion_conjugate(quaternion: Sequence[float]) -> np.ndarray:
    q = np.array(quaternion[:4], dtype=np.float64)
    return np.array([-q[0], -q[1], -q[2], q[3]])


def quaternion_inverse(quaternion: Sequence[float]) -> np.ndarray:
    q = quaternion_conjugate(quaternion)
    return q / np.dot(q, q)


def quaternion_about_axis(angle: float, axis: Sequence[float]) -> np.ndarray:
    """The quaternion [x, y, z, w] of a rotation by `angle` about `axis`."""
    q = np.zeros(4)
    q[:3] = axis[:3]
    qlen = float(np.linalg.norm(q))
    if qlen > _EPS:
        q *= math.sin(angle / 2.0) / qlen
    q[3] = math.cos(angle / 2.0)
    return q


def translation_matrix(direction: Sequence[float]) -> np.ndarray:
    M = np.identity(4)
    M[:3, 3] = direction[:3]
    return M


def translation_from_matrix(matrix: Any) -> np.ndarray:
    return np.array(matrix, dtype=np.float64, copy=True)[:3, 3]


def identity_matrix() -> np.ndarray:
    return np.identity(4)


def inverse_matrix(matrix: Any) -> np.ndarray:
    return np.linalg.inv(matrix)


def concatenate_matrices(*matrices: Any) -> np.ndarray:
    M = np.identity(4)
    for i in matrices:
        M = np.dot(M, i)
    return M


__all__ = [
    "concatenate_matrices",
    "euler_from_matrix",
    "euler_from_quaternion",
    "euler_matrix",
    "identity_matrix",
    "inverse_matrix",
    "quaternion_about_axis",
    "quaternion_conjugate",
    "quaternion_from_euler",
    "quaternion_from_matrix",
    "quaternion_inverse",
    "quaternion_matrix",
    "quaternion_multiply",
    "translation_from_matrix",
    "translation_matrix",
]
