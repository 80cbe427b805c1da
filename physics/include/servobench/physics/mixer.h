// Mixer: stands in for the PX4 hardware-level controller. Turns a wrench
// command w = [tau_x, tau_y, tau_z, nu_z] (body frame, N m and N) into four
// rotor thrust commands with the geometry the *controller believes* (which
// may differ from the true vehicle's, see vehicle.h):
//   f = A^-1 w                    (A from rotor.h: w = A f)
// when every f_i lies in [min_rotor_thrust_n, f_max,i] (f_max,i: the believed
// geometry's per-rotor max_thrust_n where a listed rotor gives one, else
// max_rotor_thrust_n; the per-rotor c_i enter through A).
//
// Saturation policy (total thrust and roll/pitch first, yaw last):
//   1. nu_z is clamped to the range where f0 = h nu_z keeps every rotor in
//      its limits, h = HoverShares (rotor_geometry.h: the split with no
//      torque; 1/4 each on the x/+ frames, so [4 f_min, 4 f_max] there).
//   2. Roll/pitch: f1 = f0 + a d_rp, d_rp = A^-1 [tau_x, tau_y, 0, 0], with the
//      largest a in [0, 1] keeping every rotor in its limits. d_rp sums to zero
//      and has no yaw torque, so total thrust is kept exactly and the roll/pitch
//      torque keeps its direction (scaled by a) when it cannot be met in full.
//   3. Yaw: f = f1 + b d_yaw, d_yaw = A^-1 [0, 0, tau_z, 0], largest b in [0, 1].
//      d_yaw has no thrust and no roll/pitch component, so yaw is what gives.
// Unlike PX4 "airmode" the thrust is never raised to make room for torque:
// the MPC owns the thrust, and a silent thrust change would bias altitude.
//   4. Believed thrust mapping: the flight-control layer believes a rotor
//      delivers thrust_scale * command + thrust_offset_n (the identified model
//      file), so it sends command_i = (f_i - offset) / scale. The limits of
//      steps 1-3 stay in thrust (N); only the last step turns thrust into
//      commands. The default belief is 1:1 (command = thrust), whatever the
//      truth is (rotor.h): that is how paper_real's thrust error is written.
//
// Limits: the allocation assumes thrust along +z_B only (no tilted rotors).
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/physics/rotor.h"

namespace servobench::physics {

struct MixerParams {
  RotorGeometryParams geometry;   // believed geometry
  double min_rotor_thrust_n = 0.0;  // believed per-rotor limits
  double max_rotor_thrust_n = 9.0;  // unless geometry.rotor_max_thrust_n[i] gives rotor i its own
  double thrust_scale = 1.0;        // believed mapping thrust = scale * command + offset, scale in (0.2, 5]
  double thrust_offset_n = 0.0;     // |offset| < max_rotor_thrust_n

  [[nodiscard]] Status Validate(std::string_view prefix = "mixer.") const;
};

struct MixResult {
  RotorThrusts thrusts_n = RotorThrusts::Zero();   // desired rotor thrusts (N), within the believed limits
  RotorThrusts commands_n = RotorThrusts::Zero();  // what is sent to the rotors: (thrusts_n - offset) / scale
  Wrench achieved = Wrench::Zero();   // A thrusts: what the believed geometry delivers
  double roll_pitch_scale = 1.0;      // a of step 2 (1 = roll/pitch met in full)
  double yaw_scale = 1.0;             // b of step 3
  bool thrust_clamped = false;        // step 1 changed nu_z
  [[nodiscard]] bool saturated() const { return thrust_clamped || roll_pitch_scale < 1.0 || yaw_scale < 1.0; }
};

class Mixer {
 public:
  // Precondition: params.Validate() is ok (asserted in debug builds).
  explicit Mixer(const MixerParams& params);

  [[nodiscard]] MixResult Mix(const Wrench& command) const;
  // Wrench the believed geometry produces from rotor thrusts: A f.
  [[nodiscard]] Wrench Allocate(const RotorThrusts& thrusts_n) const { return allocation_ * thrusts_n; }
  [[nodiscard]] const MixerParams& params() const { return params_; }

 private:
  MixerParams params_;
  Eigen::Matrix4d allocation_;
  Eigen::Matrix4d inverse_allocation_;
  Eigen::Vector4d hover_shares_;
  Eigen::Vector4d max_rotor_thrust_n_;  // f_max,i
  double min_total_thrust_n_ = 0.0;
  double max_total_thrust_n_ = 0.0;
};

}  // namespace servobench::physics
