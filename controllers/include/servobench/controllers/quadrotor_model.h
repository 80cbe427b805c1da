// Quadrotor rigid-body model of the paper, Eq. (6a)-(6c), and its
// linearization about hover, Eq. (10)-(14), derived for servobench's frames.
//
// State x = [v_W (3), alpha (3), omega_B (3)] (Eq. (5)): world velocity,
// attitude alpha = [roll, pitch, yaw] as ZYX Euler angles (R_WB = Rz(yaw)
// Ry(pitch) Rx(roll)), body angular rate. World z is up, body z is up.
//
//   v_dot     = R_WB [0 0 nu_z]^T / m + g_W,   g_W = [0 0 -g]      (6a)
//   alpha_dot = T(alpha) omega_B                                     (6b)
//   omega_dot = M^-1 (tau - omega_B x M omega_B)                     (6c)
//
// Departure from the paper (docs/architecture.md, "Discrete model"): the signs of
// [g]_x in (11) fit a z-down frame. Here the linearization is derived for
// z up: d(v_dot)/d(alpha) = [[0, g, 0], [-g, 0, 0], [0, 0, 0]] (pitch forward
// accelerates +x, roll right accelerates -y), and the input is the deviation
// from hover du = [tau_x, tau_y, tau_z, nu_z - m g] so that x = 0, du = 0 is
// an equilibrium. Tests check A_c and B_c against finite differences of (6).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "servobench/common/result.h"

namespace servobench::controllers {

inline constexpr int kNx = 9;  // [v_W, alpha, omega_B]
inline constexpr int kNu = 4;  // [tau_x, tau_y, tau_z, nu_z] (absolute) or its hover deviation

using State = Eigen::Matrix<double, kNx, 1>;
using Input = Eigen::Matrix<double, kNu, 1>;
using MatrixA = Eigen::Matrix<double, kNx, kNx>;
using MatrixB = Eigen::Matrix<double, kNx, kNu>;

// Physical parameters as the controller believes them.
struct QuadrotorParams {
  double mass_kg = 1.5;                                        // Sec. IV-A
  Eigen::Vector3d inertia_kgm2 = {0.034, 0.046, 0.098};        // diag(M), Sec. IV-A
  double gravity_mps2 = 9.81;

  // ok when valid, else the Error "field: reason, got value".
  [[nodiscard]] Status Validate() const;
  double HoverThrustN() const { return mass_kg * gravity_mps2; }
};

// R_WB for ZYX Euler angles alpha = [roll, pitch, yaw].
Eigen::Matrix3d RotationWB(const Eigen::Vector3d& alpha);

// T(alpha) of (6b): alpha_dot = T omega_B (ZYX Euler rates). Singular at
// pitch = +-pi/2, far outside the MPC's tilt box.
Eigen::Matrix3d EulerRateMatrix(const Eigen::Vector3d& alpha);

// Eq. (6): time derivative of x under the absolute input u = [tau (N m); nu_z (N)].
State NonlinearDynamics(const QuadrotorParams& params, const State& x, const Input& u_abs);

// Continuous linear model x_dot = A_c x + B_c du about hover (x = 0, yaw = 0),
// du = [tau; nu_z - m g]. Eq. (10)-(14) for z up.
struct ContinuousLinearModel {
  MatrixA A_c;
  MatrixB B_c;
};
ContinuousLinearModel LinearizeAtHover(const QuadrotorParams& params);

}  // namespace servobench::controllers
