#include "servobench/physics/mixer.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <sstream>

#include <Eigen/LU>

#include "servobench/common/rotor_split.h"

namespace servobench::physics {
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
  assert(params.Validate().ok());
  allocation_ = AllocationMatrix(params.geometry);
  inverse_allocation_ = allocation_.inverse();
  hover_shares_ = HoverShares(params.geometry);
  max_rotor_thrust_n_ = RotorMaxThrusts(params.geometry, params.max_rotor_thrust_n);
  // The thrust range in which h nu_z keeps every rotor within its limits
  // (4 f_min .. 4 f_max on the x/+ frames, exactly: h_i = 1/4).
  const Eigen::Vector2d range = TorqueFreeThrustRange(hover_shares_, params.min_rotor_thrust_n, max_rotor_thrust_n_);
  min_total_thrust_n_ = range[0];
  max_total_thrust_n_ = range[1];
}

MixResult Mixer::Mix(const Wrench& command) const {
  const RotorSplit split =
      SplitWrench(command, inverse_allocation_, hover_shares_, {min_total_thrust_n_, max_total_thrust_n_},
                  params_.min_rotor_thrust_n, max_rotor_thrust_n_);
  MixResult r;
  r.thrusts_n = split.thrusts_n;
  r.roll_pitch_scale = split.roll_pitch_scale;
  r.yaw_scale = split.yaw_scale;
  r.thrust_clamped = split.thrust_clamped;
  r.achieved = allocation_ * r.thrusts_n;
  r.commands_n = (r.thrusts_n.array() - params_.thrust_offset_n) / params_.thrust_scale;
  return r;
}

}  // namespace servobench::physics
