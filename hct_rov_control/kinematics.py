"""Cable and thruster kinematics of the HCT-ROV (paper eq. 2, 5, 6, 7 with the typos fixed).

Pose gamma = [X, Y, Z, roll, pitch, yaw] [m, rad] with R = Rz(yaw) Ry(pitch) Rx(roll).
Wrenches are in world axes, force first, then the moment about the body origin [N, N m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hct_rov_control import _native
from hct_rov_control.arrays import Vector
from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray


def rotation(rpy: FloatArray) -> FloatArray:
    """Rotation matrix oRb from roll, pitch, yaw [rad] (3,) -> (3, 3)."""
    return pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))


def rpy_from_rotation(R: FloatArray) -> FloatArray:
    """Roll, pitch, yaw [rad] of a rotation matrix (3, 3) -> (3,)."""
    return pin.rpy.matrixToRpy(np.asarray(R, dtype=float))


_IDENTITY = pin.SE3.Identity()


def placement(R: FloatArray, p: FloatArray) -> pin.SE3:
    """The SE3 of rotation R (3, 3) and translation p (3,), copies of both: pin.SE3(R, p) at a
    third of its cost (0.5 us against 1.3-2), which boost.python spends trying SE3's other
    constructors first. Several are built each control step."""
    oMb = _IDENTITY.copy()
    oMb.rotation = R
    oMb.translation = p
    return oMb


def pose_to_se3(pose: Vector) -> pin.SE3:
    """oMb, the body placement in the world, from gamma (6,)."""
    pose = np.asarray(pose, dtype=float)
    return placement(pin.rpy.rpyToMatrix(pose[3:6]), pose[0:3])


def se3_to_pose(oMb: pin.SE3) -> FloatArray:
    """gamma (6,) from the body placement oMb."""
    return np.concatenate([oMb.translation, rpy_from_rotation(oMb.rotation)])


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> FloatArray | None:
    """oRb (3, 3) from a quaternion as messages carry it (normalised), or None when it is no
    rotation (not finite, or of norm under 1e-6). The nodes and `hct-rov replay` both read
    messages through this, so a replay computes on the very bits the node did."""
    quat = pin.Quaternion(float(w), float(x), float(y), float(z))
    norm = quat.norm()
    if not np.isfinite(norm) or norm < 1e-6:
        return None
    quat.normalize()
    return quat.matrix()


def se3_from_pose_message(pose) -> pin.SE3:
    """oMb from any geometry_msgs/Pose-shaped object (rclpy's, or a bag reader's).

    Raises:
        ValueError: the orientation is no rotation quaternion.
    """
    q, p = pose.orientation, pose.position
    R = rotation_from_quaternion(q.x, q.y, q.z, q.w)
    if R is None:
        raise ValueError(f'orientation: not a rotation quaternion {(q.x, q.y, q.z, q.w)}')
    return placement(R, np.array([p.x, p.y, p.z], dtype=float))


def quaternion_from_rotation(R: FloatArray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix, as messages carry it."""
    q = pin.Quaternion(np.asarray(R, dtype=float))
    return float(q.x), float(q.y), float(q.z), float(q.w)


def rpy_rate_jacobian(rpy: FloatArray) -> FloatArray:
    """E (3, 3) such that the world angular velocity is omega = E(rpy) d(rpy)/dt."""
    return pin.rpy.computeRpyJacobian(np.asarray(rpy, dtype=float), pin.ReferenceFrame.WORLD)


@dataclass(frozen=True)
class CableGeometry:
    """Cable state at one pose.

    Attributes:
        lengths: l_i = |a_i - (p + R b_i)| [m] (m,).
        units: u_i, unit pull directions from the vehicle to the anchors (m, 3).
    """

    lengths: FloatArray
    units: FloatArray


def all_finite(x: FloatArray) -> bool:
    """Every value of the 1-D float array x is finite (a hot-path check, several a control
    step). Up to 16 values, on a list (0.3-0.6 us); beyond, a dot with zeros, NaN exactly
    when one is not (0.8 us, a third of `np.isfinite(x).all()`)."""
    n = x.size
    if n <= 16:
        return all(map(math.isfinite, x.tolist()))
    return math.isfinite(x.dot(_ZEROS[:n] if n <= _ZEROS.size else np.zeros(n)))


def finite_or(values: FloatArray, fallback: FloatArray | float) -> FloatArray:
    """values (any shape) where finite, fallback's entries (or the number) elsewhere. When
    every value is finite, values itself, without np.where's allocation (the usual case, on
    hot paths): read it, do not write into it."""
    values = np.asarray(values, dtype=float)
    if all_finite(values.reshape(-1)):
        return values
    return np.where(np.isfinite(values), values, fallback)


_ZEROS = np.zeros(64)
_ZEROS.setflags(write=False)


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b for 3-vectors.

    np.cross costs ~10 us of argument handling per call; this is the hot-path replacement.
    """
    return np.array([a[1] * b[2] - a[2] * b[1],
                     a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def fill_wrench_matrix(model: HctRovModel, pose: FloatArray, W: FloatArray) -> FloatArray:
    """Write [W_c W_t] (6, m + p) at `pose` into `W` and return the cable lengths [m] (m,).

    Column i < m is [u_i ; (R b_i) x u_i] (eq. 5, with eq. 7's sign fixed: u_i points from the
    vehicle to the anchor); column m + j is [R v_j ; (R c_j) x (R v_j)] (eq. 6 as it should
    read), which is the constant body-axes column rotated, since (R c) x (R v) = R (c x v).
    This is the hot path of the allocator, the estimator and the simulator: the compiled core
    (native/kinematics.hpp) writes W in place.
    """
    return fill_wrench_matrix_at(model, pose[0:3], rotation(pose[3:6]), W)


def fill_wrench_matrix_at(model: HctRovModel, p: FloatArray, R: FloatArray, W: FloatArray) -> FloatArray:
    """`fill_wrench_matrix` for a position p (3,) and rotation R (3, 3), as the simulator has
    them. W must be a C-contiguous float64 (6, m + p) array."""
    return _native.fill_wrench_matrix(model.geometry, p, R, W)


def actuator_wrench_at(model: HctRovModel, p: FloatArray, R: FloatArray, tensions: FloatArray,
                       thrusts: FloatArray) -> FloatArray:
    """W_c t + W_t f (6,) [N, N m]: what cable tensions t (m,) [N] and thrusts f (p,) [N] exert
    at position p (3,) and rotation R (3, 3), world axes about the body origin."""
    return _native.actuator_wrench(model.geometry, p, R, tensions, thrusts)


def wrench_matrices(model: HctRovModel, pose: FloatArray) -> tuple[CableGeometry, FloatArray, FloatArray]:
    """Cable geometry, W_c (6, m) and W_t (6, p) at `pose` (6,)."""
    W = np.empty((6, model.m + model.p))
    lengths = fill_wrench_matrix(model, np.asarray(pose, dtype=float), W)
    units = W[0:3, : model.m].T.copy()
    return CableGeometry(lengths, units), W[:, : model.m], W[:, model.m:]


def cable_geometry(model: HctRovModel, pose: FloatArray) -> CableGeometry:
    """Cable lengths (eq. 2) and unit vectors (eq. 7, sign corrected) at `pose` (6,)."""
    return wrench_matrices(model, pose)[0]


def rotate_wrench(R: FloatArray, wrench: FloatArray) -> FloatArray:
    """Re-express a body-axes wrench (6,) or wrench matrix (6, k) in world axes; the moment
    stays about the body origin."""
    # ndarray.dot: the BLAS product `@` calls, bit for bit, at half its dispatch cost here.
    return np.concatenate([R.dot(wrench[:3]), R.dot(wrench[3:])])


def length_jacobian_twist(W_c: FloatArray) -> FloatArray:
    """dl/d(twist) (m, 6) for a world-axes twist [v; omega] of the body origin.

    By virtual work, dl_i = -u_i . dp - ((R b_i) x u_i) . dtheta, i.e. -W_c'.
    """
    return -W_c.T


def length_jacobian(model: HctRovModel, pose: FloatArray) -> FloatArray:
    """Analytic dl/dgamma (m, 6) with gamma = [X, Y, Z, roll, pitch, yaw]."""
    pose = np.asarray(pose, dtype=float)
    _, W_c, _ = wrench_matrices(model, pose)
    J = length_jacobian_twist(W_c)
    J[:, 3:6] = J[:, 3:6] @ rpy_rate_jacobian(pose[3:6])
    return J
