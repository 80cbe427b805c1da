// Cascaded PID baseline (`ibvs_pid`): the classic approach the paper argues
// against, tracking the same velocity reference x* as the MPC with the same
// limits enforced by saturation. All quantities in the heading frame H
// (see velocity_reference.h); state x = [v_H, alpha_H, omega_B] as in the MPC.
//
//   velocity loop (PI, anti-windup by clamping):  a_cmd = Kp_v (v* - v) + Ki_v int(v* - v)
//   thrust and attitude (small-angle inversion of (6a) about hover):
//       nu_z = m (g + a_cmd,z) / (cos roll cos pitch),   clamped to [nu_min, nu_max]
//       pitch* =  a_cmd,x / g,  roll* = -a_cmd,y / g,   clamped to +-tilt_limit
//       yaw* = 0 (held)
//   attitude loop (P):  omega* = Kp_att (alpha* - alpha), clamped to +-max_rate
//   rate loop (PID, derivative on measurement): tau = M (Kp_w e_w + Ki_w int e_w - Kd_w d omega/dt)
//       |tau_x|, |tau_y| <= nu_z a_l / 4,  |tau_z| <= yaw_torque_limit    (the MPC's (8))
//
// Output is the absolute wrench [tau_x, tau_y, tau_z, nu_z] (N m, N).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

struct CascadedPidOptions {
  Eigen::Vector3d velocity_kp{2.0, 2.0, 4.0};      // 1/s
  Eigen::Vector3d velocity_ki{0.5, 0.5, 1.0};      // 1/s^2
  double velocity_integral_limit_mps = 1.0;        // |int(v* - v)| per axis (m/s * s ... clamp of the integral term in m/s^2 / ki)
  Eigen::Vector3d attitude_kp{6.0, 6.0, 3.0};      // 1/s
  Eigen::Vector3d rate_kp{20.0, 20.0, 10.0};       // 1/s
  Eigen::Vector3d rate_ki{0.0, 0.0, 0.0};          // 1/s^2
  Eigen::Vector3d rate_kd{0.0, 0.0, 0.0};          // 1
  double max_rate_radps = 3.0;
  // Limits (same meaning as in MpcOptions)
  double tilt_limit_rad = 0.3490658503988659;      // pi/9
  double min_thrust_n = 0.0;
  double max_thrust_to_weight = 4.0;
  double arm_length_m = 0.25;
  double yaw_torque_limit_nm = 0.2;

  [[nodiscard]] std::optional<std::string> Validate() const;  // "pid.field: reason, got value"
};

class CascadedPid {
 public:
  // Throws std::invalid_argument on invalid options/params or control_period_s <= 0.
  CascadedPid(const CascadedPidOptions& options, const QuadrotorParams& believed, double control_period_s);

  // One control period: state estimate x and reference x* (only the velocity
  // part of x* is tracked; attitude and rate references come from the cascade).
  [[nodiscard]] Eigen::Vector4d Update(const State& x, const State& x_ref);
  void Reset();  // integrators and derivative memory

  [[nodiscard]] const CascadedPidOptions& options() const { return options_; }

 private:
  CascadedPidOptions options_;
  QuadrotorParams params_;
  double h_;
  Eigen::Vector3d velocity_integral_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d rate_integral_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d previous_rate_ = Eigen::Vector3d::Zero();
  bool has_previous_ = false;
};

}  // namespace servobench::controllers
