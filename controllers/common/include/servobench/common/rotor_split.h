// The mixer's split of a wrench into rotor thrusts, with its saturation
// priorities (physics/mixer.h, steps 1-3), in one place: the mixer flies it
// and the command tracker's lag compensation (controllers/
// rotor_lag_compensation.h) predicts with it. Declared apart from
// rotor_geometry.h, which nearly every file includes. Definitions:
// src/rotor_geometry.cc, next to Allocation and HoverShares.
#pragma once

#include <Eigen/Core>

namespace servobench {

// [f_min / min_i h_i, min_i f_max,i / h_i]: the total thrusts h nu_z keeps
// within every rotor's limits (h: HoverShares; [4 f_min, 4 f_max] on the x/+
// frames). The upper end is MaxTorqueFreeThrust's, bit for bit.
[[nodiscard]] Eigen::Vector2d TorqueFreeThrustRange(const Eigen::Vector4d& hover_shares, double min_thrust_n,
                                                    const Eigen::Vector4d& max_thrust_n);

struct RotorSplit {
  Eigen::Vector4d thrusts_n = Eigen::Vector4d::Zero();  // within [f_min, f_max,i]
  double roll_pitch_scale = 1.0;  // a: the share of the roll/pitch torque met (1 = all)
  double yaw_scale = 1.0;         // b: the same for yaw
  bool thrust_clamped = false;    // nu_z was outside thrust_range_n
};

// The wrench [tau_x, tau_y, tau_z, nu_z] as rotor thrusts: nu_z clamped to
// thrust_range_n and split by h; then the roll/pitch part A^-1 [tau_x,
// tau_y, 0, 0] scaled by the largest a in [0, 1] that keeps every rotor in
// [f_min, f_max,i]; then the yaw part likewise with b; then clamped (a
// binding scale can leave a rotor 1 ulp outside). Unsaturated this is
// A^-1 w up to rounding.
[[nodiscard]] RotorSplit SplitWrench(const Eigen::Vector4d& wrench, const Eigen::Matrix4d& inverse_allocation,
                                     const Eigen::Vector4d& hover_shares, const Eigen::Vector2d& thrust_range_n,
                                     double min_thrust_n, const Eigen::Vector4d& max_thrust_n);

}  // namespace servobench
