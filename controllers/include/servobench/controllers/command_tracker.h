// What servobench does with a controller's Command (controller.h): checks
// it, clips it to the vehicle's limits, and turns it into what the vehicle
// takes: a wrench for the mixer, or rotor thrusts.
//
//   wrench           to the mixer as it is (the mixer clips each rotor to its
//                    range and the run counts those ticks, as for the
//                    built-ins: mixer_saturated).
//   rotor_thrusts    each clipped to its believed rotor range [min, max_i] (N):
//                    max_i is rotor i's own limit when the believed geometry
//                    gives one (rotors.list[i].max_thrust_n), else the common
//                    one, as the mixer clips (RotorMaxThrusts, rotor_geometry.h).
//   attitude_thrust  roll, pitch clipped to +-tilt_limit, the yaw rate to
//                    +-max_rate, the thrust as for wrench; then the PID
//                    baseline's attitude and rate loops (CascadedPid::TrackAttitude).
//   velocity         the norm clipped to max_speed_mps (30 m/s unless
//                    reference.max_speed_mps is set), the yaw rate to
//                    +-max_rate; then the scenario's inner loop (the QP (28) or
//                    the PID velocity loop, VisualServoController::TrackVelocity)
//                    with the held yaw advanced by yaw_rate h every tick.
//
// With rotors.lag_compensation set, every wrench that goes to the mixer (the
// wrench, attitude_thrust and velocity levels; the built-in controllers
// command wrenches) is corrected for the thrust the believed asymmetric
// rotor lag predicts from the vehicle's own commands (rotor_lag_compensation.h);
// rotor thrusts are not (they bypass the mixer). Off by default.
//
// A command that is not finite, or of another level than the controller
// declared, is rejected (the runner ends the vehicle with controller_error).
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"
#include "servobench/controllers/pid.h"
#include "servobench/controllers/rotor_lag_compensation.h"
#include "servobench/controllers/visual_servo_controller.h"

namespace servobench::controllers {

struct TrackedCommand {
  bool to_rotors = false;                            // value: rotor thrusts (else a wrench for the mixer)
  Eigen::Vector4d value = Eigen::Vector4d::Zero();
  Command applied;                                   // the command after clipping
  bool clipped = false;                              // some value was out of range this tick
  StepReport inner;                                  // velocity level: the inner loop's diagnostics
};

class CommandTracker {
 public:
  // `servo` holds the limits and, for the velocity level, the inner loop
  // (servo.type: kIbvsPid -> the PID velocity loop, else the QP).
  static Result<std::unique_ptr<CommandTracker>> Create(CommandLevel level, const VisualServoOptions& servo,
                                                        const BelievedRotors& rotors);

  // Sets the held yaw (the velocity level's heading) at a new segment.
  void SetHeading(double yaw_rad);

  // One tick. Fails (with "field: reason" naming the command's field) on a
  // command of another level or a non-finite value; nothing is applied then.
  Result<const TrackedCommand*> Track(const Command& command, const Observation& observation);

  [[nodiscard]] CommandLevel level() const { return level_; }

 private:
  CommandTracker() = default;
  void TrackVelocity(const Eigen::Vector4d& value, const Observation& observation);

  CommandLevel level_ = CommandLevel::kWrench;
  VisualServoOptions servo_;
  BelievedRotors rotors_;
  std::optional<RotorLagCompensator> lag_compensator_;
  double max_speed_mps_ = 30.0;
  std::unique_ptr<CascadedPid> attitude_loops_;             // attitude_thrust
  std::unique_ptr<VisualServoController> velocity_loop_;    // velocity
  double heading_rad_ = 0.0;
  TrackedCommand out_;
};

}  // namespace servobench::controllers
