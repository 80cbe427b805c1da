#include "servobench/physics/vehicle.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <sstream>

#include "servobench/physics/attitude.h"

namespace servobench::physics {

Status BodyParams::Validate(std::string_view prefix) const {
  std::ostringstream os;
  if (!(mass_kg > 0.0) || !std::isfinite(mass_kg)) {
    os << prefix << "mass_kg: must be > 0, got " << mass_kg;
    return Error(os.str());
  }
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    if (!(inertia_kgm2[i] > 0.0) || !std::isfinite(inertia_kgm2[i])) {
      os << prefix << "inertia_kgm2." << kAxis[i] << ": must be > 0, got " << inertia_kgm2[i];
      return Error(os.str());
    }
  }
  for (int i = 0; i < 3 && !allow_nonphysical_inertia; ++i) {
    const double other = inertia_kgm2[(i + 1) % 3] + inertia_kgm2[(i + 2) % 3];
    if (inertia_kgm2[i] > other) {
      os << prefix << "inertia_kgm2: violates the triangle inequality, need I" << kAxis[i] << " <= I"
         << kAxis[(i + 1) % 3] << " + I" << kAxis[(i + 2) % 3] << " = " << other << ", got I" << kAxis[i]
         << " = " << inertia_kgm2[i]
         << " (set allow_nonphysical_inertia to simulate it anyway)";
      return Error(os.str());
    }
  }
  for (int i = 0; i < 3; ++i) {
    if (!(collision_half_extents_m[i] > 0.0) || !std::isfinite(collision_half_extents_m[i])) {
      os << prefix << "collision_half_extents_m." << kAxis[i] << ": must be > 0, got "
         << collision_half_extents_m[i];
      return Error(os.str());
    }
  }
  if (!(linear_drag_ns_per_m >= 0.0) || !std::isfinite(linear_drag_ns_per_m)) {
    os << prefix << "linear_drag_ns_per_m: must be >= 0, got " << linear_drag_ns_per_m;
    return Error(os.str());
  }
  return {};
}

Status VehicleParams::Validate(double gravity_mps2) const {
  if (Status err = body.Validate(); !err) return err;
  if (Status err = rotor_geometry.Validate("rotor_geometry."); !err) return err;
  if (Status err = rotor.Validate(); !err) return err;
  const double hover_n = body.mass_kg * gravity_mps2;
  // Whatever the true mapping, a rotor never exceeds its max_thrust_n; hovering
  // puts h_i m g on rotor i (h = HoverShares, 1/4 each on the x/+ frames).
  const Eigen::Vector4d shares = HoverShares(rotor_geometry);
  double max_share = 0.0;  // among the rotors with the common limit
  for (std::size_t i = 0; i < rotor_geometry.rotor_max_thrust_n.size(); ++i) {
    const auto& own = rotor_geometry.rotor_max_thrust_n[i];
    const double h = shares[static_cast<Eigen::Index>(i)];
    if (!own) {
      max_share = std::max(max_share, h);
      continue;
    }
    std::ostringstream os;
    if (!(*own > rotor.min_thrust_n)) {
      os << "rotor_geometry.list[" << i << "].max_thrust_n: must be > min_thrust_n = " << rotor.min_thrust_n
         << ", got " << *own;
      return Error(os.str());
    }
    if (*own < h * hover_n) {
      os << "rotor_geometry.list[" << i << "].max_thrust_n: the vehicle cannot hover, this rotor carries " << h
         << " of m g = " << hover_n << " N, i.e. needs max_thrust_n >= " << h * hover_n << ", got " << *own;
      return Error(os.str());
    }
  }
  if (Status err = mixer.Validate(); !err) return err;
  if (rotor.max_thrust_n < max_share * hover_n) {
    std::ostringstream os;
    if (rotor_geometry.layout == RotorLayout::kList) {
      os << "rotor.max_thrust_n: the vehicle cannot hover, its most loaded rotor carries " << max_share
         << " of m g = " << hover_n << " N, i.e. needs max_thrust_n >= " << max_share * hover_n << ", got "
         << rotor.max_thrust_n;
    } else {
      os << "rotor.max_thrust_n: the vehicle cannot hover, need 4 * max_thrust_n >= m g = " << hover_n
         << " N, i.e. max_thrust_n >= " << hover_n / kNumRotors << ", got " << rotor.max_thrust_n;
    }
    return Error(os.str());
  }
  return {};
}

VehicleModel::VehicleModel(const VehicleParams& params, double physics_step_s, double gravity_mps2)
    : params_(params),
      physics_step_s_(physics_step_s),
      gravity_mps2_(gravity_mps2),
      mixer_(params.mixer),
      rotor_p_B_(RotorPositionsB(params.rotor_geometry)),
      true_allocation_(AllocationMatrix(params.rotor_geometry)),
      rotor_max_thrust_n_(RotorMaxThrusts(params.rotor_geometry, params.rotor.max_thrust_n)),
      yaw_weights_(RotorYawWeights(params.rotor_geometry)),
      lag_factor_(RotorLagFactor(params.rotor.up_time_constant_s(), physics_step_s)),
      down_lag_factor_(RotorLagFactor(params.rotor.down_time_constant_s(), physics_step_s)) {
  assert(params.Validate(gravity_mps2).ok());
}

void VehicleModel::StepRotors(const RotorThrusts& command_n, RotorThrusts& thrust_n) const {
  for (int i = 0; i < kNumRotors; ++i) {
    const double target = TrueThrustTarget(params_.rotor, command_n[i], rotor_max_thrust_n_[i]);
    thrust_n[i] = StepRotorLag(params_.rotor.lag, thrust_n[i], target, lag_factor_, down_lag_factor_);
  }
}

Eigen::Vector3d VehicleState::EulerRpy() const { return EulerZyxFromQuaternion(q_WB); }

}  // namespace servobench::physics
