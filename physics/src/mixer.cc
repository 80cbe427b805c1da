#include "servobench/physics/mixer.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/LU>

namespace servobench::physics {
namespace {

// Largest s in [0, 1] with lo <= base + s * dir <= hi componentwise, given
// that base itself lies within the bounds.
double LargestFeasibleScale(const RotorThrusts& base, const RotorThrusts& dir, double lo, const RotorThrusts& hi) {
  double s = 1.0;
  for (int i = 0; i < kNumRotors; ++i) {
    if (dir[i] > 0.0) {
      s = std::min(s, (hi[i] - base[i]) / dir[i]);
    } else if (dir[i] < 0.0) {
      s = std::min(s, (lo - base[i]) / dir[i]);
    }
  }
  return std::max(0.0, s);
}

}  // namespace

Status MixerParams::Validate(std::string_view prefix) const {
  if (Status err = geometry.Validate(std::string(prefix) + "geometry."); !err) return err;
  std::ostringstream os;
  if (!(min_rotor_thrust_n >= 0.0) || !std::isfinite(min_rotor_thrust_n)) {
    os << prefix << "min_rotor_thrust_n: must be >= 0, got " << min_rotor_thrust_n;
    return Error(os.str());
  }
  if (!(max_rotor_thrust_n > min_rotor_thrust_n) || !std::isfinite(max_rotor_thrust_n)) {
    os << prefix << "max_rotor_thrust_n: must be > min_rotor_thrust_n = " << min_rotor_thrust_n << ", got "
       << max_rotor_thrust_n;
    return Error(os.str());
  }
  for (std::size_t i = 0; i < geometry.rotor_max_thrust_n.size(); ++i) {
    const auto& own = geometry.rotor_max_thrust_n[i];
    if (own && !(*own > min_rotor_thrust_n)) {
      os << prefix << "geometry.list[" << i << "].max_thrust_n: must be > min_rotor_thrust_n = " << min_rotor_thrust_n
         << ", got " << *own;
      return Error(os.str());
    }
  }
  if (!(thrust_scale > 0.2 && thrust_scale <= 5.0)) {
    os << prefix << "thrust_scale: must be in (0.2, 5], got " << thrust_scale;
    return Error(os.str());
  }
  if (!std::isfinite(thrust_offset_n) || !(std::abs(thrust_offset_n) < max_rotor_thrust_n)) {
    os << prefix << "thrust_offset_n: must be finite with |offset| < max_rotor_thrust_n = " << max_rotor_thrust_n
       << ", got " << thrust_offset_n;
    return Error(os.str());
  }
  return {};
}

Mixer::Mixer(const MixerParams& params) : params_(params) {
  if (Status err = params.Validate(); !err) throw std::invalid_argument(err.error().message);
  allocation_ = AllocationMatrix(params.geometry);
  inverse_allocation_ = allocation_.inverse();
  hover_shares_ = HoverShares(params.geometry);
  max_rotor_thrust_n_ = RotorMaxThrusts(params.geometry, params.max_rotor_thrust_n);
  // The thrust range in which h nu_z keeps every rotor within its limits
  // (4 f_min .. 4 f_max on the x/+ frames, exactly: h_i = 1/4).
  min_total_thrust_n_ = params.min_rotor_thrust_n / hover_shares_.minCoeff();
  max_total_thrust_n_ = MaxTorqueFreeThrust(params.geometry, params.max_rotor_thrust_n);
}

MixResult Mixer::Mix(const Wrench& command) const {
  MixResult r;
  const double lo = params_.min_rotor_thrust_n;
  const RotorThrusts& hi = max_rotor_thrust_n_;
  const double nu_z = std::clamp(command[3], min_total_thrust_n_, max_total_thrust_n_);
  r.thrust_clamped = nu_z != command[3];

  const RotorThrusts base = hover_shares_ * nu_z;
  const RotorThrusts d_rp = inverse_allocation_.col(0) * command[0] + inverse_allocation_.col(1) * command[1];
  r.roll_pitch_scale = LargestFeasibleScale(base, d_rp, lo, hi);
  const RotorThrusts with_rp = base + r.roll_pitch_scale * d_rp;

  const RotorThrusts d_yaw = inverse_allocation_.col(2) * command[2];
  r.yaw_scale = LargestFeasibleScale(with_rp, d_yaw, lo, hi);
  r.thrusts_n = with_rp + r.yaw_scale * d_yaw;
  // Round-off can leave a rotor 1 ulp outside when a scale is binding.
  r.thrusts_n = r.thrusts_n.cwiseMax(lo).cwiseMin(hi);
  r.achieved = allocation_ * r.thrusts_n;
  r.commands_n = (r.thrusts_n.array() - params_.thrust_offset_n) / params_.thrust_scale;
  return r;
}

}  // namespace servobench::physics
