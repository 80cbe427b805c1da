#include "servobench/controllers/command_tracker.h"

#include <algorithm>
#include <cmath>

namespace servobench::controllers {
namespace {

// Clamps v to [lo, hi]; sets `clipped` when it moved.
double Clip(double v, double lo, double hi, bool& clipped) {
  const double c = std::clamp(v, lo, hi);
  clipped = clipped || c != v;
  return c;
}

}  // namespace

Result<std::unique_ptr<CommandTracker>> CommandTracker::Create(CommandLevel level, const VisualServoOptions& servo,
                                                                const BelievedRotors& rotors) {
  std::unique_ptr<CommandTracker> t(new CommandTracker());
  t->level_ = level;
  t->servo_ = servo;
  t->rotors_ = rotors;
  if (rotors.lag_compensation)
    t->lag_compensator_.emplace(rotors, *rotors.lag_compensation, servo.control_period_s);
  if (servo.reference.max_speed_mps > 0.0) t->max_speed_mps_ = servo.reference.max_speed_mps;
  if (level == CommandLevel::kAttitudeThrust) {
    Result<std::unique_ptr<CascadedPid>> loops = CascadedPid::Create(servo.pid, servo.believed, servo.control_period_s);
    if (!loops) return Error(loops.error().message, SetupFailure::kInvalidOptions);
    t->attitude_loops_ = std::move(loops).value();
  }
  if (level == CommandLevel::kVelocity) {
    Result<std::unique_ptr<VisualServoController>> loop = VisualServoController::Create(servo);
    if (!loop) return loop.error();
    t->velocity_loop_ = std::move(loop).value();
  }
  t->out_.applied.level = level;
  return t;
}

void CommandTracker::SetHeading(double yaw_rad) {
  heading_rad_ = yaw_rad;
  if (velocity_loop_) velocity_loop_->SetHeading(yaw_rad);
}

Result<const TrackedCommand*> CommandTracker::Track(const Command& command, const Observation& observation) {
  if (command.level != level_)
    return Error("command: level " + std::string(ToString(command.level)) + ", but the controller declared " +
                 std::string(ToString(level_)));
  const std::span<const std::string_view> fields = CommandFieldNames(level_);
  for (int i = 0; i < 4; ++i) {
    if (!std::isfinite(command.value[i]))
      return Error("command." + std::string(fields[static_cast<std::size_t>(i)]) + ": must be finite, got " +
                   (std::isnan(command.value[i]) ? std::string("nan") : std::string(command.value[i] > 0 ? "inf" : "-inf")));
  }
  TrackedCommand& out = out_;
  out.clipped = false;
  out.to_rotors = false;
  out.inner = StepReport{};
  Eigen::Vector4d v = command.value;
  const double max_rate = servo_.pid.max_rate_radps;
  const double max_thrust = servo_.mpc.max_thrust_to_weight * servo_.believed.HoverThrustN();
  switch (level_) {
    case CommandLevel::kWrench:
      out.value = v;
      break;
    case CommandLevel::kRotorThrusts:
      for (int i = 0; i < 4; ++i) v[i] = Clip(v[i], rotors_.min_thrust_n, rotors_.max_thrust_n[i], out.clipped);
      out.to_rotors = true;
      out.value = v;
      break;
    case CommandLevel::kAttitudeThrust: {
      const double tilt = servo_.pid.tilt_limit_rad;
      v[0] = Clip(v[0], -tilt, tilt, out.clipped);
      v[1] = Clip(v[1], -tilt, tilt, out.clipped);
      v[2] = Clip(v[2], -max_rate, max_rate, out.clipped);
      v[3] = Clip(v[3], servo_.pid.min_thrust_n, max_thrust, out.clipped);
      State x = State::Zero();
      x.segment<3>(0) = observation.v_W_mps;
      x.segment<3>(3) = observation.rpy_rad;
      x.segment<3>(6) = observation.omega_B_radps;
      out.value = attitude_loops_->TrackAttitude(x, v[0], v[1], v[2], v[3]);
      break;
    }
    case CommandLevel::kVelocity: {
      const double speed = v.head<3>().norm();
      if (speed > max_speed_mps_) {
        v.head<3>() *= max_speed_mps_ / speed;
        out.clipped = true;
      }
      v[3] = Clip(v[3], -max_rate, max_rate, out.clipped);
      TrackVelocity(v, observation);
      break;
    }
  }
  if (lag_compensator_ && !out.to_rotors) out.value = lag_compensator_->Correct(out.value);
  out.applied.level = level_;
  out.applied.value = v;
  return &out_;
}

void CommandTracker::TrackVelocity(const Eigen::Vector4d& value, const Observation& observation) {
  EstimateInput in;
  in.v_W_mps = observation.v_W_mps;
  in.rpy_rad = observation.rpy_rad;
  in.omega_B_radps = observation.omega_B_radps;
  const ControlOutput& o = velocity_loop_->TrackVelocity(value.head<3>(), in);
  out_.value = o.wrench;
  out_.inner = ToStepReport(o);
  // The held yaw turns at the commanded rate (the next tick's heading).
  SetHeading(heading_rad_ + value[3] * servo_.control_period_s);
}

}  // namespace servobench::controllers
