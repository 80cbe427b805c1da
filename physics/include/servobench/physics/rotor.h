// The rotor actuator model; the rotor geometry and the allocation matrix
// are servobench/common/rotor_geometry.h (one definition for physics/, the
// controllers' limits and estimation/), re-exported here under the names
// physics/ has always used.
//
// Actuator. The *true* thrust mapping turns a thrust command c (what the
// mixer believes it asks for, N) into a steady-state target
//   f_tgt = clamp(scale g(c) + offset, f_min, f_max)
// the paper's force-to-thrust error (Sec. IV-B) being scale != 1 or
// offset != 0. g is the thrust curve, a quadratic in the normalised command
// x = c / f_max:  g(c) = f_max (k0 + k1 x + k2 x^2)  (thrust_curve = [k0, k1, k2]).
// The default [0, 1, 0] is g(c) = c, evaluated as k0 f_max + k1 c + k2 c^2 / f_max
// so that it is exactly c (bit for bit). With k2 != 0 the command is first
// clamped to [0, f_max] (a throttle saturates at 0 and 1, and the quadratic
// must not turn back below x = 0).
//   * Gazebo's motor model (PX4 SITL, gazebo_motor_model.cpp): rotor speed
//     omega = omega_0 + (omega_max - omega_0) x, thrust = k_f omega^2; with
//     s0 = omega_0 / omega_max: k0 = s0^2, k1 = 2 s0 (1 - s0), k2 = (1 - s0)^2.
//     The Iris model (omega_0 = 100, omega_max = 1100 rad/s): s0 = 1/11.
//   * PX4's THR_MDL_FAC = a (thrust = (1 - a) x + a x^2): k = [0, 1 - a, a].
// So one quadratic covers both, and it is also what identification fits for
// throttle logs (estimation/identification.h).
//
// Dynamics. A first-order lag towards the target, with separate time
// constants for spin-up (target above the state) and spin-down, as Gazebo's
// FirstOrderFilter; discretised exactly for a target held over a step h
// (an exponential approach never crosses its target, so the direction does
// not change within a step):
//   lag: thrust   f(t + h) = f_tgt + (f(t) - f_tgt) a,   a = exp(-h / T_up|down)
//   lag: speed    w(t + h) = w_tgt + (w(t) - w_tgt) a,   f = k_f w^2
// The speed lag runs on w ~ sqrt(f): the lag is linear, so k_f drops out and
// the state stays the thrust. Defaults: T_up = T_down = time_constant_s and
// the lag on thrust, which is exactly the single-time-constant model servobench
// had before the options existed. Gazebo's Iris: T_up = 1/80 s = 12.5 ms,
// T_down = 1/40 s = 25 ms, lag on speed.
//
// Limits: no motor/propeller aerodynamics (no thrust-vs-airspeed, no blade
// flapping, no ground effect); one model for all four rotors (only the upper
// limit, and the yaw moment c_i, may differ per rotor); no rotor inertia
// in the body dynamics (the yaw reaction is c f, not c f + J_r dw/dt).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/common/rotor_geometry.h"

namespace servobench::physics {

inline constexpr int kNumRotors = kRotorCount;
using RotorThrusts = Eigen::Vector4d;  // N, rotor order as above
using Wrench = Eigen::Vector4d;        // [tau_x (N m), tau_y (N m), tau_z (N m), nu_z (N)], body frame

using RotorLayout = servobench::RotorLayout;
using RotorGeometryParams = servobench::RotorGeometry;

// Rotor positions p_i in the body frame (m), rotor order as in rotor_geometry.h.
[[nodiscard]] inline std::array<Eigen::Vector3d, kNumRotors> RotorPositionsB(const RotorGeometryParams& geometry) {
  return RotorPositions(geometry);
}
// A with w = A f.
[[nodiscard]] inline Eigen::Matrix4d AllocationMatrix(const RotorGeometryParams& geometry) {
  return Allocation(geometry);
}

// Which quantity the first-order lag acts on.
enum class RotorLag { kThrust, kSpeed };

struct RotorParams {
  double time_constant_s = 0.02;  // T of the first-order lag; 0 = instantaneous
  std::optional<double> time_constant_up_s;    // spin-up T; nullopt: time_constant_s
  std::optional<double> time_constant_down_s;  // spin-down T; nullopt: time_constant_s
  RotorLag lag = RotorLag::kThrust;
  std::array<double, 3> thrust_curve{0.0, 1.0, 0.0};  // [k0, k1, k2], see above
  double min_thrust_n = 0.0;      // per rotor, physical
  double max_thrust_n = 9.0;      // per rotor, physical (4 x 9 N = 36 N for a 1.5 kg vehicle)
  double thrust_scale = 1.0;      // true mapping f_tgt = scale f_cmd + offset
  double thrust_offset_n = 0.0;

  [[nodiscard]] Status Validate(std::string_view prefix = "rotor.") const;
  [[nodiscard]] double up_time_constant_s() const { return time_constant_up_s.value_or(time_constant_s); }
  [[nodiscard]] double down_time_constant_s() const { return time_constant_down_s.value_or(time_constant_s); }
};

// g(c) of the thrust curve (N), before scale, offset and the limits, for a
// rotor whose upper limit is max_thrust_n (the curve's f_max; a listed rotor
// may have its own, rotor_geometry.h RotorMaxThrusts; default: rotor.max_thrust_n).
[[nodiscard]] double ThrustCurve(const RotorParams& rotor, double command_n, double max_thrust_n);
[[nodiscard]] inline double ThrustCurve(const RotorParams& rotor, double command_n) {
  return ThrustCurve(rotor, command_n, rotor.max_thrust_n);
}

// Target thrust of the true mapping for one command (clamped to
// [min_thrust_n, max_thrust_n]).
[[nodiscard]] double TrueThrustTarget(const RotorParams& rotor, double command_n, double max_thrust_n);
[[nodiscard]] inline double TrueThrustTarget(const RotorParams& rotor, double command_n) {
  return TrueThrustTarget(rotor, command_n, rotor.max_thrust_n);
}

// exp(-h / T), or 0 when T == 0: f_next = f_tgt + (f - f_tgt) * factor.
[[nodiscard]] double RotorLagFactor(double time_constant_s, double step_s);

// One step of one rotor's lag from thrust `thrust_n` towards `target_n` (N),
// with the factors exp(-h / T) of spin-up and spin-down.
[[nodiscard]] double StepRotorLag(RotorLag lag, double thrust_n, double target_n, double up_factor,
                                  double down_factor);

}  // namespace servobench::physics
