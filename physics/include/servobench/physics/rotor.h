// Rotor geometry, the allocation matrix, and the rotor actuator model.
//
// Geometry. Rotor i sits at p_i (body frame, z = 0) and pushes along +z_B
// with thrust f_i >= 0, so its torque is p_i x [0 0 f_i] = [p_iy f_i, -p_ix f_i, 0];
// its drag adds a yaw reaction torque sigma_i c f_i (c = yaw moment per unit
// thrust, sigma_i = -1 for a rotor spinning counter-clockwise seen from above,
// +1 clockwise). Stacking gives the allocation (wrench from thrusts)
//   w = [tau_x, tau_y, tau_z, nu_z] = A f,   A = [p_y^T; -p_x^T; c sigma^T; 1^T].
// Rotor order and spin follow PX4, so logs compare with real flights:
//   X layout: 0 front-right (CCW), 1 rear-left (CCW), 2 front-left (CW), 3 rear-right (CW),
//             rotors on the diagonals at distance a_l from the centre;
//   + layout: 0 right (CCW), 1 left (CCW), 2 front (CW), 3 rear (CW), on the axes.
//
// Actuator. The *true* thrust mapping turns a thrust command f_cmd (what the
// mixer believes it asks for, N) into a target f_tgt = clamp(scale f_cmd +
// offset, f_min, f_max); the paper's force-to-thrust error (Sec. IV-B) is
// scale != 1 or offset != 0. A first-order lag follows, discretised exactly
// for a piecewise-constant target over a step h:
//   f(t + h) = f_tgt + (f(t) - f_tgt) exp(-h / T),   T = time_constant_s (T = 0: no lag).
//
// Limits: no motor/propeller aerodynamics (no thrust-vs-airspeed, no blade
// flapping, no ground effect); the lag is on thrust, not rotor speed.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

namespace servobench::physics {

inline constexpr int kNumRotors = 4;
using RotorThrusts = Eigen::Vector4d;  // N, rotor order as above
using Wrench = Eigen::Vector4d;        // [tau_x (N m), tau_y (N m), tau_z (N m), nu_z (N)], body frame

enum class RotorLayout { kX, kPlus };

struct RotorGeometryParams {
  RotorLayout layout = RotorLayout::kX;
  double arm_length_m = 0.25;             // a_l, centre to rotor axis (default: docs/architecture.md)
  double yaw_moment_per_thrust_m = 0.016; // c: |tau_z| per N of thrust (N m / N)

  // nullopt when valid, else "<prefix>field: reason, got value".
  [[nodiscard]] std::optional<std::string> Validate(std::string_view prefix = "rotor_geometry.") const;
};

// Rotor positions p_i in the body frame (m), rotor order as in the header.
[[nodiscard]] std::array<Eigen::Vector3d, kNumRotors> RotorPositionsB(const RotorGeometryParams& geometry);
// Spin signs sigma_i (yaw reaction torque is sigma_i c f_i).
[[nodiscard]] std::array<double, kNumRotors> RotorYawSigns();
// A with w = A f. Invertible for both layouts when a_l > 0 and c > 0.
[[nodiscard]] Eigen::Matrix4d AllocationMatrix(const RotorGeometryParams& geometry);

struct RotorParams {
  double time_constant_s = 0.02;  // T of the first-order lag; 0 = instantaneous
  double min_thrust_n = 0.0;      // per rotor, physical
  double max_thrust_n = 9.0;      // per rotor, physical (4 x 9 N = 36 N for a 1.5 kg vehicle)
  double thrust_scale = 1.0;      // true mapping f_tgt = scale f_cmd + offset
  double thrust_offset_n = 0.0;

  [[nodiscard]] std::optional<std::string> Validate(std::string_view prefix = "rotor.") const;
};

// Target thrust of the true mapping for one command (clamped to the limits).
[[nodiscard]] double TrueThrustTarget(const RotorParams& rotor, double command_n);

// exp(-h / T), or 0 when T == 0: f_next = f_tgt + (f - f_tgt) * factor.
[[nodiscard]] double RotorLagFactor(double time_constant_s, double step_s);

}  // namespace servobench::physics
