// An independent plain-Eigen simulator of the quadrotor for identification
// tests and benchmarks: the same equations as physics/ (rotor lag stepped at
// 1 kHz, rigid body (6a), (6c) with linear drag by semi-implicit Euler at
// 1 kHz, the IMU specific force averaged over the last physics step), written
// without physics/ or estimation/ code, the log rows and their timing as
// server/engine/src/episode.cc writes them, and white noise of paper_real's
// estimate_noise on rates, specific force and velocity. A cascaded PD holds
// position; multisines on torques and thrust and position steps excite it.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <random>

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include "servobench/estimation/flight_log.h"

namespace servobench::testing {

namespace se = servobench::estimation;

struct Truth {
  double mass_kg = 1.73;
  Eigen::Vector3d inertia{0.045, 0.044, 0.088};
  double scale = 0.97;
  double offset_n = 0.0;
  double time_constant_s = 0.03;
  double drag = 0.1;
  double arm_m = 0.25;
  double c_m = 0.016;
  bool plus_layout = false;
  // Set: four rotors at these body positions (FLU, columns; physics/rotor.h's
  // order and spins), e.g. an asymmetric Iris-type frame; arm_m is then unused.
  std::optional<Eigen::Matrix<double, 3, 4>> positions_m;
};

struct Flight {
  double duration_s = 30.0;
  bool excite = true;        // torque and thrust multisines plus position steps
  double torque_amp_nm = 0.06;
  double thrust_amp_n = 2.0;
  double rate_sigma = 0.2 * M_PI / 180.0;  // paper_real estimate_noise
  double force_sigma = 0.05;
  double velocity_sigma = 0.005;
  bool throttle = false;     // log motor_u = sqrt-ish throttle instead of rotor_cmd_n
  std::uint64_t seed = 1;
};

inline Eigen::Vector3d Euler(const Eigen::Quaterniond& q) {
  const double w = q.w(), x = q.x(), y = q.y(), z = q.z();
  return {std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), std::asin(std::clamp(2 * (w * y - z * x), -1.0, 1.0)),
          std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))};
}

// Throttle mapping of the throttle logs: thrust = kq u^2 + ku u + k0 (truth).
constexpr double kQuad = 14.0, kLin = 3.0, kConst = 0.1;

inline se::FlightLog Simulate(const Truth& truth, const Flight& flight) {
  const double h = 0.01, dt = 0.001, g = 9.81;
  const int substeps = 10;
  se::RotorGeometry geom;
  geom.layout = truth.plus_layout ? se::RotorLayout::kPlus : se::RotorLayout::kX;
  geom.arm_length_m = truth.arm_m;
  geom.yaw_moment_per_thrust_m = truth.c_m;
  // Independent allocation: written out here, not taken from the library.
  Eigen::Matrix<double, 3, 4> P;  // rotor positions (columns)
  if (truth.positions_m) {
    P = *truth.positions_m;
  } else if (!truth.plus_layout) {
    const double q = truth.arm_m / std::sqrt(2.0);
    P << q, -q, q, -q, -q, q, q, -q, 0, 0, 0, 0;
  } else {
    const double a = truth.arm_m;
    P << 0, 0, a, -a, -a, a, 0, 0, 0, 0, 0, 0;
  }
  const Eigen::Vector4d sigma(-1, -1, 1, 1);
  Eigen::Matrix4d A;
  A.row(0) = P.row(1);
  A.row(1) = -P.row(0);
  A.row(2) = truth.c_m * sigma.transpose();
  A.row(3).setOnes();
  const Eigen::Matrix4d A_inv = A.inverse();
  const Eigen::Vector3d J_nom(0.04, 0.04, 0.1);

  std::mt19937_64 rng(flight.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto noise = [&](double s) { return Eigen::Vector3d(s * n01(rng), s * n01(rng), s * n01(rng)); };

  Eigen::Vector3d p(0, 0, 1), v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector4d f = Eigen::Vector4d::Constant(truth.mass_kg * g / 4);
  Eigen::Vector3d f_imu(0, 0, f.sum() / truth.mass_kg);
  const double lag = std::exp(-dt / truth.time_constant_s);

  se::FlightLog log;
  log.columns.velocity = true;
  log.columns.position = true;
  log.columns.rotor_cmd = !flight.throttle;
  log.columns.motor_u = flight.throttle;
  log.columns.wrench_cmd = true;
  const int ticks = static_cast<int>(std::lround(flight.duration_s / h));
  // Random phases per log, fixed frequencies (0.4 .. 4.7 Hz).
  std::uniform_real_distribution<double> phase(0.0, 2 * M_PI);
  std::array<std::array<double, 4>, 4> ph{};
  for (auto& a : ph)
    for (double& x : a) x = phase(rng);
  const std::array<std::array<double, 4>, 4> freq = {{{0.7, 1.9, 3.3, 4.7},
                                                      {0.9, 2.3, 3.7, 4.3},
                                                      {0.5, 1.3, 2.9, 4.1},
                                                      {0.4, 1.1, 2.1, 3.1}}};
  for (int k = 0; k < ticks; ++k) {
    const double t = k * h;
    // Controller (truth state; a cascaded PD), plus excitation.
    Eigen::Vector3d p_goal(0, 0, 1);
    if (flight.excite) {
      const int phase_idx = static_cast<int>(t / 4.0) % 4;
      const Eigen::Vector3d goals[4] = {{0, 0, 1}, {0.8, 0, 1.3}, {0.8, 0.8, 0.9}, {0, 0.8, 1.2}};
      p_goal = goals[phase_idx];
    }
    const Eigen::Vector3d a_des = -2.0 * (p - p_goal) - 2.5 * v;
    const Eigen::Vector3d e = Euler(q);
    const Eigen::Vector3d att_des(std::clamp(-a_des.y() / g, -0.3, 0.3), std::clamp(a_des.x() / g, -0.3, 0.3), 0.0);
    Eigen::Vector3d tau = J_nom.cwiseProduct(80.0 * (att_des - e) - 14.0 * w);
    double thrust = truth.mass_kg * (g + a_des.z()) / std::max(0.5, std::cos(e.x()) * std::cos(e.y()));
    if (flight.excite) {
      for (int ax = 0; ax < 3; ++ax) {
        double m = 0.0;
        for (int j = 0; j < 4; ++j) m += std::sin(2 * M_PI * freq[ax][j] * t + ph[ax][j]);
        tau[ax] += (ax == 2 ? 0.5 : 1.0) * flight.torque_amp_nm * m / 2.0;
      }
      double m = 0.0;
      for (int j = 0; j < 4; ++j) m += std::sin(2 * M_PI * freq[3][j] * t + ph[3][j]);
      thrust += flight.thrust_amp_n * m / 2.0;
    }
    const Eigen::Vector4d cmd = A_inv * Eigen::Vector4d(tau.x(), tau.y(), tau.z(), thrust);
    Eigen::Vector4d target;
    Eigen::Vector4d throttle = Eigen::Vector4d::Zero();
    for (int i = 0; i < 4; ++i) {
      if (flight.throttle) {  // the flight controller inverts the true quadratic (a PX4-like throttle)
        const double c0 = kConst - cmd[i];
        throttle[i] = (-kLin + std::sqrt(kLin * kLin - 4 * kQuad * c0)) / (2 * kQuad);
        target[i] = kQuad * throttle[i] * throttle[i] + kLin * throttle[i] + kConst;
      } else {
        target[i] = truth.scale * cmd[i] + truth.offset_n;
      }
    }
    // Log row k: state at t_k, the IMU of the last physics step, the command for [t_k, t_k+1).
    se::FlightLogSample row;
    row.t_s = t;
    row.p_W_m = p;
    row.v_W_mps = v + noise(flight.velocity_sigma);
    row.q_WB = q;
    row.omega_B_radps = w + noise(flight.rate_sigma);
    row.specific_force_B_mps2 = f_imu + noise(flight.force_sigma);
    row.rotor_cmd_n = cmd;
    row.thrust_cmd_n = thrust;
    row.tau_cmd_nm = tau;
    row.motor_u = throttle;
    row.rotor_thrust_n = f;
    log.samples.push_back(row);
    // Physics: rotors first, then the body with the new thrusts (the world's order).
    for (int sstep = 0; sstep < substeps; ++sstep) {
      f = target + (f - target) * lag;
      const Eigen::Matrix3d R = q.toRotationMatrix();
      const Eigen::Vector3d force_W = R * Eigen::Vector3d(0, 0, f.sum()) - truth.drag * v;
      Eigen::Vector3d tau_B = Eigen::Vector3d::Zero();
      for (int i = 0; i < 4; ++i) tau_B += P.col(i).cross(Eigen::Vector3d(0, 0, f[i]));
      tau_B.z() += truth.c_m * sigma.dot(f);
      const Eigen::Vector3d a_W = force_W / truth.mass_kg + Eigen::Vector3d(0, 0, -g);
      const Eigen::Vector3d w_dot = (tau_B - w.cross(truth.inertia.cwiseProduct(w))).cwiseQuotient(truth.inertia);
      v += a_W * dt;
      p += v * dt;
      w += w_dot * dt;
      const Eigen::Vector3d dtheta = w * dt;
      q = (q * Eigen::Quaterniond(Eigen::AngleAxisd(dtheta.norm(), dtheta.norm() > 0 ? dtheta.normalized()
                                                                                 : Eigen::Vector3d::UnitX())))
              .normalized();
      f_imu = q.toRotationMatrix().transpose() * (a_W - Eigen::Vector3d(0, 0, -g));
    }
  }
  return log;
}

}  // namespace servobench::testing
