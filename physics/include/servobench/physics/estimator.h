// State estimate handed to the controller: what a flight controller's
// estimator would provide, modelled as truth plus independent Gaussian noise
// drawn from a seeded per-vehicle generator (docs/architecture.md "The control tick"):
//   v_hat = v_W + n_v,  q_hat = q_WB * exp([n_theta]_x) (body-frame tilt error),
//   w_hat = w_B + n_w,  f_hat = f_B + n_f,  each n ~ N(0, sigma^2 I).
// The Euler angles are derived from q_hat, so they stay consistent with it.
//
// Limits: white noise only (no bias, no correlation, no estimator lag).
// Reproducibility: std::mt19937_64 is specified by the standard, but
// std::normal_distribution is not, so identical bits are guaranteed for one
// standard library (libstdc++ here), not across them.
#pragma once

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <string_view>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"
#include "servobench/physics/vehicle.h"

namespace servobench::physics {

struct EstimateNoiseParams {
  double velocity_sigma_mps = 0.0;
  double attitude_sigma_rad = 0.0;      // per axis of the body-frame rotation error
  double body_rate_sigma_radps = 0.0;
  double specific_force_sigma_mps2 = 0.0;

  [[nodiscard]] Status Validate(std::string_view prefix = "estimate_noise.") const;
};

struct StateEstimate {
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d euler_rpy_rad = Eigen::Vector3d::Zero();  // ZYX of q_WB
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d specific_force_B_mps2 = Eigen::Vector3d::Zero();  // IMU
};

class StateEstimator {
 public:
  // Precondition: noise.Validate() is ok (asserted in debug builds).
  StateEstimator(const EstimateNoiseParams& noise, std::uint64_t seed);

  // Draws one estimate; advances the generator (call once per control tick).
  [[nodiscard]] StateEstimate Estimate(const VehicleState& truth, const ImuSample& imu);

 private:
  Eigen::Vector3d Draw(double sigma);

  EstimateNoiseParams noise_;
  bool noise_free_ = false;  // every sigma zero: Estimate() draws nothing
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_normal_{0.0, 1.0};
};

}  // namespace servobench::physics
