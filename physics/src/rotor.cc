#include "servobench/physics/rotor.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace servobench::physics {
namespace {

Error Fail(std::string_view prefix, std::string_view field, std::string_view reason, double got) {
  std::ostringstream os;
  os << prefix << field << ": " << reason << ", got " << got;
  return Error(os.str());
}

// g must be a thrust: >= 0 and non-decreasing on x in [0, 1], and not zero everywhere.
Status ValidateCurve(std::string_view prefix, const std::array<double, 3>& k) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(k[static_cast<std::size_t>(i)]))
      return Fail(prefix, "thrust_curve[" + std::to_string(i) + "]", "must be finite", k[static_cast<std::size_t>(i)]);
  }
  if (!(k[0] >= 0.0)) return Fail(prefix, "thrust_curve[0]", "must be >= 0 (no negative thrust at zero command)", k[0]);
  if (!(k[1] >= 0.0) || !(k[1] + 2.0 * k[2] >= 0.0)) {
    std::ostringstream os;
    os << prefix << "thrust_curve: must not decrease on [0, 1], need k1 >= 0 and k1 + 2 k2 >= 0, got k1 = " << k[1]
       << ", k2 = " << k[2];
    return Error(os.str());
  }
  if (!(k[0] + k[1] + k[2] > 0.0)) {
    std::ostringstream os;
    os << prefix << "thrust_curve: must give thrust at full command, need k0 + k1 + k2 > 0, got "
       << k[0] + k[1] + k[2];
    return Error(os.str());
  }
  return {};
}

}  // namespace

Status RotorParams::Validate(std::string_view prefix) const {
  if (!(time_constant_s >= 0.0) || !std::isfinite(time_constant_s))
    return Fail(prefix, "time_constant_s", "must be >= 0", time_constant_s);
  if (time_constant_up_s && (!(*time_constant_up_s >= 0.0) || !std::isfinite(*time_constant_up_s)))
    return Fail(prefix, "time_constant_up_s", "must be >= 0", *time_constant_up_s);
  if (time_constant_down_s && (!(*time_constant_down_s >= 0.0) || !std::isfinite(*time_constant_down_s)))
    return Fail(prefix, "time_constant_down_s", "must be >= 0", *time_constant_down_s);
  if (Status err = ValidateCurve(prefix, thrust_curve); !err) return err;
  if (!(min_thrust_n >= 0.0) || !std::isfinite(min_thrust_n))
    return Fail(prefix, "min_thrust_n", "must be >= 0 (rotors only push)", min_thrust_n);
  if (!(max_thrust_n > min_thrust_n) || !std::isfinite(max_thrust_n)) {
    std::ostringstream os;
    os << prefix << "max_thrust_n: must be > min_thrust_n = " << min_thrust_n << ", got " << max_thrust_n;
    return Error(os.str());
  }
  if (!(thrust_scale > 0.0) || !std::isfinite(thrust_scale))
    return Fail(prefix, "thrust_scale", "must be > 0", thrust_scale);
  if (!std::isfinite(thrust_offset_n)) return Fail(prefix, "thrust_offset_n", "must be finite", thrust_offset_n);
  return {};
}

double ThrustCurve(const RotorParams& rotor, double command_n, double max_thrust_n) {
  const auto& k = rotor.thrust_curve;
  const double f_max = max_thrust_n;
  // With k = [0, 1, 0] this is 0 + c + 0 == c exactly (the model before the curve existed).
  const double c = k[2] != 0.0 ? std::clamp(command_n, 0.0, f_max) : command_n;
  return k[0] * f_max + k[1] * c + k[2] * (c * c / f_max);
}

double TrueThrustTarget(const RotorParams& rotor, double command_n, double max_thrust_n) {
  return std::clamp(rotor.thrust_scale * ThrustCurve(rotor, command_n, max_thrust_n) + rotor.thrust_offset_n,
                    rotor.min_thrust_n, max_thrust_n);
}

double RotorLagFactor(double time_constant_s, double step_s) {
  if (time_constant_s <= 0.0) return 0.0;
  return std::exp(-step_s / time_constant_s);
}

double StepRotorLag(RotorLag lag, double thrust_n, double target_n, double up_factor, double down_factor) {
  if (lag == RotorLag::kThrust) {
    const double a = target_n > thrust_n ? up_factor : down_factor;
    return target_n + (thrust_n - target_n) * a;
  }
  // Rotor speed w = sqrt(f / k_f); k_f cancels, so w is carried as sqrt(f).
  const double w = std::sqrt(std::max(thrust_n, 0.0));
  const double w_target = std::sqrt(std::max(target_n, 0.0));
  const double a = w_target > w ? up_factor : down_factor;
  const double w_next = w_target + (w - w_target) * a;
  return w_next * w_next;
}

}  // namespace servobench::physics
