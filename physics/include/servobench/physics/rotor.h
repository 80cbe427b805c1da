// The rotor actuator model; the rotor geometry and the allocation matrix
// are servobench/common/rotor_geometry.h (one definition for physics/, the
// controllers' limits and estimation/), re-exported here under the names
// physics/ has always used.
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
