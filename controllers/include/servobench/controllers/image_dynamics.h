// The image-feature dynamics of a camera rigidly mounted on the quadrotor,
// linearised for the LTV MPC (ltv_mpc.h): the paper's (2)-(3) with the camera
// twist written in the vehicle's state, which the paper's cascade leaves out
// (its Sec. V names it as future work).
//
// Vehicle state x = [v_H (3), alpha (3), omega_B (3)] as in quadrotor_model.h,
// in the heading frame H (the world rotated by the held yaw; alpha = [roll,
// pitch, yaw - held yaw]), R_HB = RotationWB(alpha). Camera mount (R_BC, p_BC):
// camera axes and centre in body coordinates. For a static target the camera's
// twist in C is
//
//   v_C     = R_BC^T (R_HB^T v_H + omega_B x p_BC)      (lever arm)
//   omega_C = R_BC^T omega_B
//
// and a point at normalised s = (x, y) and depth Z moves as (2)-(3)
//
//   s_dot = L(s, Z) v_c,        Z_dot = -v_z - y Z omega_x + x Z omega_y.
//
// The Jacobians below are analytic; tests check them, and s_dot itself,
// against finite differences of the nonlinear pinhole projection.
#pragma once

#include <Eigen/Core>

#include "servobench/controllers/ibvs.h"
#include "servobench/controllers/quadrotor_model.h"
#include "servobench/controllers/velocity_reference.h"

namespace servobench::controllers {

// v_c = [v_C; omega_C] from the state x (heading frame).
[[nodiscard]] Twist CameraTwist(const CameraMount& mount, const State& x);

// d v_c / d x (6 x 9): velocity, attitude (through R_HB^T v_H) and rates.
[[nodiscard]] Eigen::Matrix<double, 6, kNx> CameraTwistJacobian(const CameraMount& mount, const State& x);

// One point's image rate and depth rate under the camera twist v_c.
struct PointRate {
  Eigen::Vector2d s_dot = Eigen::Vector2d::Zero();
  double depth_dot = 0.0;
};
[[nodiscard]] PointRate PointFeatureRate(const Eigen::Vector2d& s, double depth_m, const Twist& v_c);

// d s_dot / d s (2 x 2) at fixed depth and twist.
[[nodiscard]] Eigen::Matrix2d PointRateJacobianS(const Eigen::Vector2d& s, double depth_m, const Twist& v_c);

// One point's linearisation at (x, s, Z): s_dot ~ s_dot(x0) + J_x dx + J_s ds.
struct PointLinearization {
  PointRate rate;
  Eigen::Matrix<double, 2, kNx> J_x;
  Eigen::Matrix2d J_s;
};
[[nodiscard]] PointLinearization LinearizePoint(const CameraMount& mount, const State& x, const Eigen::Vector2d& s,
                                                double depth_m);

// The camera twist and its Jacobian at one vehicle state, shared by every
// point of that state (LinearizePoint below, per point, from these).
struct CameraTwistLinearization {
  Twist v_c = Twist::Zero();
  Eigen::Matrix<double, 6, kNx> J = Eigen::Matrix<double, 6, kNx>::Zero();
};
[[nodiscard]] CameraTwistLinearization LinearizeCameraTwist(const CameraMount& mount, const State& x);
[[nodiscard]] PointLinearization LinearizePoint(const CameraTwistLinearization& twist, const Eigen::Vector2d& s,
                                                double depth_m);

}  // namespace servobench::controllers
