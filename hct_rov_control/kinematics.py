"""Cable and thruster kinematics of the HCT-ROV (paper eq. 2, 5, 6, 7 with the typos fixed).

Pose gamma = [X, Y, Z, roll, pitch, yaw] [m, rad] with R = Rz(yaw) Ry(pitch) Rx(roll).
Wrenches are in world axes, force first, then the moment about the body origin [N, N m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray


def rotation(rpy: FloatArray) -> FloatArray:
    """Rotation matrix oRb from roll, pitch, yaw [rad] (3,) -> (3, 3)."""
    return pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))


def rpy_from_rotation(R: FloatArray) -> FloatArray:
    """Roll, pitch, yaw [rad] of a rotation matrix (3, 3) -> (3,)."""
    return pin.rpy.matrixToRpy(np.asarray(R, dtype=float))


def pose_to_se3(pose: FloatArray) -> pin.SE3:
    """oMb, the body placement in the world, from gamma (6,)."""
    pose = np.asarray(pose, dtype=float)
    return pin.SE3(rotation(pose[3:6]), pose[0:3].copy())


def se3_to_pose(oMb: pin.SE3) -> FloatArray:
    """gamma (6,) from the body placement oMb."""
    return np.concatenate([oMb.translation, rpy_from_rotation(oMb.rotation)])


def rpy_rate_jacobian(rpy: FloatArray) -> FloatArray:
    """E (3, 3) such that the world angular velocity is omega = E(rpy) d(rpy)/dt."""
    return pin.rpy.computeRpyJacobian(np.asarray(rpy, dtype=float), pin.ReferenceFrame.WORLD)


@dataclass(frozen=True)
class CableGeometry:
    """Cable state at one pose.

    Attributes:
        lengths: l_i = |a_i - (p + R b_i)| [m] (m,).
        units: u_i, unit pull directions from the vehicle to the anchors (m, 3).
        lever_arms: R b_i, attachment points relative to the body origin, world axes [m] (m, 3).
    """

    lengths: FloatArray
    units: FloatArray
    lever_arms: FloatArray


def cable_geometry(model: HctRovModel, pose: FloatArray, R: FloatArray | None = None) -> CableGeometry:
    """Cable lengths (eq. 2) and unit vectors (eq. 7, sign corrected) at `pose` (6,)."""
    pose = np.asarray(pose, dtype=float)
    R = rotation(pose[3:6]) if R is None else R
    lever = model.cables.attachments @ R.T
    d = model.cables.anchors - pose[0:3] - lever
    lengths = np.linalg.norm(d, axis=1)
    return CableGeometry(lengths=lengths, units=d / lengths[:, None], lever_arms=lever)


def cable_wrench_matrix(geometry: CableGeometry) -> FloatArray:
    """W_c (6, m): column i is [u_i ; (R b_i) x u_i] (eq. 5)."""
    return np.vstack([geometry.units.T, np.cross(geometry.lever_arms, geometry.units).T])


def thruster_wrench_matrix(model: HctRovModel, R: FloatArray) -> FloatArray:
    """W_t (6, p): column j is [R v_j ; (R c_j) x (R v_j)] (eq. 6, as it should read)."""
    v = model.thrusters.directions @ R.T
    c = model.thrusters.positions @ R.T
    return np.vstack([v.T, np.cross(c, v).T])


def wrench_matrices(model: HctRovModel, pose: FloatArray) -> tuple[CableGeometry, FloatArray, FloatArray]:
    """Cable geometry, W_c and W_t at `pose`, sharing one rotation."""
    pose = np.asarray(pose, dtype=float)
    R = rotation(pose[3:6])
    geometry = cable_geometry(model, pose, R)
    return geometry, cable_wrench_matrix(geometry), thruster_wrench_matrix(model, R)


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
