"""Rigid transforms as 4x4 homogeneous matrices (numpy), URDF conventions.

`T = [[R, p], [0, 1]]` maps child coordinates to parent coordinates: `x_parent = R x_child + p`.
URDF roll-pitch-yaw is `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed axes x, y, z).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Mat = NDArray[np.float64]


def rot_x(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(rpy: tuple[float, float, float] | Mat) -> Mat:
    """URDF `rpy`: `Rz(yaw) Ry(pitch) Rx(roll)`."""
    r, p, y = (float(v) for v in rpy)
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def transform(rotation: Mat, translation: Mat) -> Mat:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def xyz_rpy(xyz: Mat, rpy: Mat) -> Mat:
    return transform(rpy_matrix(rpy), np.asarray(xyz, dtype=float))


def rotation_about(axis: Mat, angle: float) -> Mat:
    """Rodrigues: rotation by `angle` about the unit vector `axis`."""
    k = np.asarray(axis, dtype=float)
    kx = skew(k)
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def skew(v: Mat) -> Mat:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def align_z(axis: Mat) -> Mat:
    """A rotation `R` with `R e_z = axis` (unit): identity for +z, a half turn about x for -z."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ a)
    if c > 1.0 - 1e-15:
        return np.eye(3)
    if c < -1.0 + 1e-15:
        return rot_x(math.pi)
    k = np.cross(z, a)
    s = float(np.linalg.norm(k))
    return rotation_about(k / s, math.atan2(s, c))


def combine_inertia(parts: list[tuple[float, Mat, Mat]]) -> tuple[float, Mat, Mat]:
    """Sum of rigid bodies `(mass, com, inertia about com)` given in one frame: the combined mass,
    centre of mass and inertia about it (parallel-axis theorem)."""
    mass = sum(m for m, _, _ in parts)
    if mass <= 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        d = c - com
        inertia += i + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia
