// One sample of the simulated sensors (hct_rov_sim/sensors.py specifies it), compiled: the
// same arithmetic on the same normals, in the same order, so the same numbers.
#pragma once

#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <pinocchio/spatial.hpp>

#include "kinematics.hpp"  // expect_size

namespace hct_rov {
namespace sim {

using Mask = Eigen::Matrix<bool, Eigen::Dynamic, 1>;

/// sensors.NoiseSettings, and the world's per-cable truths (hardware.SimulatedHardware).
struct SensorModel {
  double encoder_resolution, encoder_noise, load_cell_noise, load_cell_bias;
  double imu_angle_noise, imu_rate_noise, depth_noise;
  Eigen::VectorXd encoder_offset;   ///< [m] (m)
  Eigen::VectorXd cell_scale;       ///< (m)
  Eigen::VectorXd cell_bias;        ///< [N] (m)

  /// The standard normals one sample draws: the IMU's angle (3) and rate (3), the encoders
  /// (m), the load cells (m) and the depth (1), each only when its noise is on.
  Eigen::Index normals() const {
    const Eigen::Index m = encoder_offset.size();
    return (imu_angle_noise != 0.0) * 3 + (imu_rate_noise != 0.0) * 3 +
           (encoder_noise != 0.0) * m + (load_cell_noise != 0.0) * m + (depth_noise != 0.0);
  }
};

/// What the sensors read: encoders [m], load cells [N] (NaN where dead), the IMU's oRb and
/// body rate [rad/s] (NaN when dead) and the depth [m].
struct SensorSample {
  Eigen::VectorXd encoders, load_cells;
  Eigen::Matrix3d R;
  Eigen::Vector3d rate;
  double depth;
};

/// One sample from the true oRb, body rate, paid-out lengths, tensions and height z, on the
/// normals z_std (SensorModel::normals() of them, in its order).
inline SensorSample measure(const SensorModel& s, const Eigen::VectorXd& z_std,
                            const Eigen::Matrix3d& R, const Eigen::Vector3d& omega_body,
                            const Eigen::VectorXd& paid_out, const Eigen::VectorXd& tension,
                            double height, const Mask& dead_encoders,
                            const Mask& dead_load_cells, bool dead_imu) {
  const Eigen::Index m = s.encoder_offset.size();
  expect_size("normals", z_std.size(), s.normals());
  expect_size("paid_out", paid_out.size(), m);
  expect_size("tension", tension.size(), m);
  expect_size("dead_encoders", dead_encoders.size(), m);
  expect_size("dead_load_cells", dead_load_cells.size(), m);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Eigen::Index next = 0;
  SensorSample out;
  // sensors.imu: R exp3(noise), rate + noise.
  out.R = R;
  if (s.imu_angle_noise != 0.0) {
    const Eigen::Vector3d angle = s.imu_angle_noise * z_std.segment<3>(next);
    next += 3;
    out.R = R * pinocchio::exp3(angle);
  }
  out.rate = omega_body;
  if (s.imu_rate_noise != 0.0) {
    out.rate = omega_body + s.imu_rate_noise * z_std.segment<3>(next);
    next += 3;
  } else {
    out.rate = (omega_body.array() + 0.0).matrix();
  }
  if (dead_imu) {
    out.R.setConstant(nan);
    out.rate.setConstant(nan);
  }
  // sensors.encoders: noise, then the quantisation (np.rint: to nearest, ties to even).
  out.encoders = paid_out + s.encoder_offset;
  if (s.encoder_noise != 0.0) {
    out.encoders += s.encoder_noise * z_std.segment(next, m);
    next += m;
  }
  if (s.encoder_resolution != 0.0)
    for (Eigen::Index k = 0; k < m; ++k)
      out.encoders(k) = std::nearbyint(out.encoders(k) / s.encoder_resolution) *
                        s.encoder_resolution;
  // sensors.load_cells: the world's scale and bias, the common bias, the noise.
  out.load_cells =
      ((s.cell_scale.cwiseProduct(tension) + s.cell_bias).array() + s.load_cell_bias).matrix();
  if (s.load_cell_noise != 0.0) {
    out.load_cells += s.load_cell_noise * z_std.segment(next, m);
    next += m;
  } else {
    out.load_cells.array() += 0.0;
  }
  for (Eigen::Index k = 0; k < m; ++k) {
    if (dead_encoders(k)) out.encoders(k) = nan;
    if (dead_load_cells(k)) out.load_cells(k) = nan;
  }
  out.depth = height + (s.depth_noise != 0.0 ? s.depth_noise * z_std(next) : 0.0);
  return out;
}

}  // namespace sim
}  // namespace hct_rov
