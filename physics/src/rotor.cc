#include "servobench/physics/rotor.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace servobench::physics {
namespace {

std::string Fail(std::string_view prefix, std::string_view field, std::string_view reason, double got) {
  std::ostringstream os;
  os << prefix << field << ": " << reason << ", got " << got;
  return os.str();
}

}  // namespace

std::optional<std::string> RotorParams::Validate(std::string_view prefix) const {
  if (!(time_constant_s >= 0.0) || !std::isfinite(time_constant_s))
    return Fail(prefix, "time_constant_s", "must be >= 0", time_constant_s);
  if (!(min_thrust_n >= 0.0) || !std::isfinite(min_thrust_n))
    return Fail(prefix, "min_thrust_n", "must be >= 0 (rotors only push)", min_thrust_n);
  if (!(max_thrust_n > min_thrust_n) || !std::isfinite(max_thrust_n)) {
    std::ostringstream os;
    os << prefix << "max_thrust_n: must be > min_thrust_n = " << min_thrust_n << ", got " << max_thrust_n;
    return os.str();
  }
  if (!(thrust_scale > 0.0) || !std::isfinite(thrust_scale))
    return Fail(prefix, "thrust_scale", "must be > 0", thrust_scale);
  if (!std::isfinite(thrust_offset_n)) return Fail(prefix, "thrust_offset_n", "must be finite", thrust_offset_n);
  return std::nullopt;
}

double TrueThrustTarget(const RotorParams& rotor, double command_n) {
  return std::clamp(rotor.thrust_scale * command_n + rotor.thrust_offset_n, rotor.min_thrust_n,
                    rotor.max_thrust_n);
}

double RotorLagFactor(double time_constant_s, double step_s) {
  if (time_constant_s <= 0.0) return 0.0;
  return std::exp(-step_s / time_constant_s);
}

}  // namespace servobench::physics
