// The vehicle's rigid-body and hydrostatic terms (paper eq. 1), compiled: the one
// implementation of the controller's `required_wrench` (hct_rov_control/dynamics.py) and of
// the forces the simulated plant integrates (hct_rov_sim/native/hardware.hpp).
#pragma once

#include <Eigen/Dense>
#include <pinocchio/spatial.hpp>

namespace hct_rov {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// One free body with its payload (hct_rov_control.dynamics.RigidBody): changes at a grasp.
struct Body {
  Matrix6d M;                     ///< rigid body + added mass, body axes [kg, kg m, kg m^2]
  Matrix6d M_inv;                 ///< its inverse
  pinocchio::Inertia inertia;     ///< rigid body (+ the payload's inertial mass)
  Matrix6d added_mass;            ///< M_A, body axes
  Vector6d damping_linear;        ///< [N s/m, N m s/rad]
  Vector6d damping_quadratic;     ///< [N s^2/m^2, N m s^2/rad^2]
  double vertical_force = 0.0;    ///< weight, buoyancy and payload along world z [N]
  Eigen::Vector3d lever_sum = Eigen::Vector3d::Zero();  ///< sum f_i r_i of their body points [N m]

  /// Weight, buoyancy and payload, world axes about the body origin: they all act along world
  /// z at body-fixed points, so the wrench is [F z; (R v) x z] with v = lever_sum.
  Vector6d static_wrench(const Eigen::Matrix3d& R) const {
    const Eigen::Vector3d r = R * lever_sum;
    Vector6d out;
    out << 0.0, 0.0, vertical_force, r(1), -r(0), 0.0;
    return out;
  }

  /// C_A(nu) nu (Fossen 2011, eq. 6.43): [w x p1; v x p1 + w x p2], p = M_A nu.
  Vector6d added_mass_coriolis(const Vector6d& nu) const {
    const Vector6d pa = added_mass * nu;
    const Eigen::Vector3d v = nu.head<3>(), w = nu.tail<3>(), p1 = pa.head<3>(), p2 = pa.tail<3>();
    Vector6d out;
    out << w.cross(p1), v.cross(p1) + w.cross(p2);
    return out;
  }

  /// C_A(nu_r) nu_r + D(nu_r) nu_r, body axes, on the velocity relative to the water.
  Vector6d hydrodynamics(const Vector6d& nu_r) const {
    Vector6d out = (damping_linear + damping_quadratic.cwiseProduct(nu_r.cwiseAbs()))
                       .cwiseProduct(nu_r);
    if (!added_mass.isZero(0.0)) out += added_mass_coriolis(nu_r);
    return out;
  }

  /// M nu_dot + C(nu) nu + D(nu) nu, body axes: for one free body pinocchio's RNEA without
  /// gravity is Y a + v x* (Y v), plus the added mass's and the damping's terms.
  Vector6d body_forces(const Vector6d& nu, const Vector6d& nu_dot) const {
    const pinocchio::Motion v(nu), a(nu_dot);
    Vector6d tau = (inertia * a).toVector() + inertia.vxiv(v).toVector();
    if (!added_mass.isZero(0.0)) tau += added_mass * nu_dot;
    return tau + hydrodynamics(nu);
  }

  /// M a + C v + D v (world axes, about the body origin) at orientation R = oRb for the
  /// world-axes twist [v; omega] and its classical time derivative `accel`.
  Vector6d inertial_wrench(const Eigen::Matrix3d& R, const Vector6d& twist,
                           const Vector6d& accel) const {
    Vector6d nu, nu_dot;
    nu << R.transpose() * twist.head<3>(), R.transpose() * twist.tail<3>();
    // pinocchio's spatial acceleration: the linear part loses the omega x v of a rotating frame.
    nu_dot << R.transpose() * accel.head<3>() - nu.tail<3>().cross(nu.head<3>()),
        R.transpose() * accel.tail<3>();
    const Vector6d tau = body_forces(nu, nu_dot);
    Vector6d out;
    out << R * tau.head<3>(), R * tau.tail<3>();
    return out;
  }

  /// The world-axes classical acceleration [m/s^2, rad/s^2] that the actuators' `wrench`
  /// (world axes, about the body origin) gives the body at R moving at `twist`: the inverse
  /// of `required_wrench` without disturbance, M_w^-1 (wrench - b) with M_w = R M R'.
  Vector6d acceleration(const Eigen::Matrix3d& R, const Vector6d& twist,
                        const Vector6d& wrench) const {
    const Vector6d drive = wrench - required_wrench(R, twist, Vector6d::Zero(), Vector6d::Zero());
    Vector6d body_drive, out;
    body_drive << R.transpose() * drive.head<3>(), R.transpose() * drive.tail<3>();
    const Vector6d a = M_inv * body_drive;
    out << R * a.head<3>(), R * a.tail<3>();
    return out;
  }

  /// M_w = [R 0; 0 R] M [R 0; 0 R]': the mass matrix in world axes at orientation R, mapping
  /// the world-axes acceleration to the world-axes wrench.
  Matrix6d world_mass_matrix(const Eigen::Matrix3d& R) const {
    Matrix6d Rb = Matrix6d::Zero();
    Rb.topLeftCorner<3, 3>() = R;
    Rb.bottomRightCorner<3, 3>() = R;
    return Rb * M * Rb.transpose();
  }

  /// tau_a: the actuator wrench (world axes, about the body origin) [N, N m] that gives the
  /// vehicle `accel` at R moving at `twist`, with a known external `disturbance`.
  Vector6d required_wrench(const Eigen::Matrix3d& R, const Vector6d& twist,
                           const Vector6d& accel, const Vector6d& disturbance) const {
    return inertial_wrench(R, twist, accel) - static_wrench(R) - disturbance;
  }
};

/// dynamics.static_load, compiled, for a body that only weighs a payload (the estimator's):
/// weight, buoyancy and the payload's weight in water act along world z at the COM, the COB
/// and the gripper, F = (V - m - kg) g and v = (-m g com + V g cob) - kg g gripper, in the
/// Python's order of operations (the same bits).
struct StaticLoad {
  double displaced_minus_mass;  ///< V - m [kg]
  double gravity;               ///< g [m/s^2]
  Eigen::Vector3d lever_empty;  ///< -m g com + V g cob [N m]
  Eigen::Vector3d gripper;      ///< body [m]

  /// `body` holding kg [kg] in water at the gripper.
  Body holding(const Body& body, double kg) const {
    Body out = body;
    out.vertical_force = (displaced_minus_mass - kg) * gravity;
    out.lever_sum = lever_empty - (kg * gravity) * gripper;
    return out;
  }
};

}  // namespace hct_rov
