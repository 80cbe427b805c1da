#include "servobench/controllers/visual_servo_controller.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "servobench/controllers/discretization.h"
#include "servobench/controllers/riccati.h"

namespace servobench::controllers {
namespace {

double WrapAngle(double angle_rad) {
  return std::remainder(angle_rad, 2.0 * std::numbers::pi);
}

Eigen::Matrix3d RotationZ(double yaw_rad) {
  const double c = std::cos(yaw_rad);
  const double s = std::sin(yaw_rad);
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

}  // namespace

std::string_view ToString(VisualServoType type) {
  switch (type) {
    case VisualServoType::kIbvsMpc: return "ibvs_mpc";
    case VisualServoType::kIbvsPid: return "ibvs_pid";
    case VisualServoType::kIbvsMpcOffsetFree: return "ibvs_mpc_offset_free";
  }
  return "unknown";
}

std::optional<VisualServoType> ParseVisualServoType(std::string_view name) {
  for (const VisualServoType t : {VisualServoType::kIbvsMpc, VisualServoType::kIbvsPid, VisualServoType::kIbvsMpcOffsetFree}) {
    if (ToString(t) == name) return t;
  }
  return std::nullopt;
}

std::string_view ToString(FallbackPolicy policy) {
  switch (policy) {
    case FallbackPolicy::kTerminalCost: return "terminal_cost";
    case FallbackPolicy::kShiftedPlan: return "shifted_plan";
  }
  return "unknown";
}

std::string_view ToString(ControlMode mode) {
  switch (mode) {
    case ControlMode::kServo: return "servo";
    case ControlMode::kFallback: return "fallback";
    case ControlMode::kLostPlan: return "lost_plan";
    case ControlMode::kLostHover: return "lost_hover";
  }
  return "unknown";
}

Result<std::unique_ptr<VisualServoController>> VisualServoController::Create(const VisualServoOptions& options) {
  auto fail = [](std::string message, SetupFailure why = SetupFailure::kInvalidOptions) {
    return Error(std::move(message), why);
  };
  if (!(options.control_period_s > 0.0) || !std::isfinite(options.control_period_s)) {
    return fail("control_period_s: must be > 0, got " + std::to_string(options.control_period_s));
  }
  if (Status e = options.believed.Validate(); !e) return fail("model." + e.error().message);
  if (Status e = options.ibvs.Validate(); !e) return fail(e.error().message);
  if (Status e = options.reference.Validate(); !e) return fail(e.error().message);

  std::unique_ptr<VisualServoController> c(new VisualServoController());
  c->options_ = options;
  Result<std::unique_ptr<IbvsLaw>> ibvs = IbvsLaw::Create(options.ibvs);
  if (!ibvs) return fail(ibvs.error().message);
  c->ibvs_ = std::move(ibvs).value();
  c->goal_.reserve(static_cast<std::size_t>(options.ibvs.max_features));

  if (options.type != VisualServoType::kIbvsPid) {
    const ContinuousLinearModel continuous = LinearizeAtHover(options.believed);
    const DiscreteLinearModel model = DiscretizeZoh(continuous.A_c, continuous.B_c, options.control_period_s);
    Result<std::shared_ptr<const MpcQp>> qp = MpcQp::Create(model, options.believed, options.mpc);
    if (!qp) return qp.error();
    c->qp_ = std::move(qp).value();
    c->workspace_ = std::make_unique<MpcWorkspace>(*c->qp_);
    if (options.fallback == FallbackPolicy::kTerminalCost && options.mpc.terminal != TerminalConstraint::kRiccati) {
      MpcOptions fallback_options = options.mpc;
      fallback_options.terminal = TerminalConstraint::kRiccati;
      Result<std::shared_ptr<const MpcQp>> fallback_qp = MpcQp::Create(model, options.believed, fallback_options);
      if (!fallback_qp) return fallback_qp.error();
      c->fallback_qp_ = std::move(fallback_qp).value();
      c->fallback_workspace_ = std::make_unique<MpcWorkspace>(*c->fallback_qp_);
    }
    const DareResult dare = SolveDare(model.A, model.B, Eigen::MatrixXd(options.mpc.q_x.asDiagonal()),
                                      Eigen::MatrixXd(options.mpc.q_u.asDiagonal()));
    if (dare.status != DareResult::Status::kConverged)
      return fail("mpc: the LQR fallback gain: " + dare.message, SetupFailure::kIllConditioned);
    c->lqr_gain_ = dare.K;
    c->plan_.assign(static_cast<std::size_t>(options.mpc.horizon), Input::Zero());
    c->plan_next_ = options.mpc.horizon;  // no plan yet
    if (options.type == VisualServoType::kIbvsMpcOffsetFree) {
      Result<std::unique_ptr<DisturbanceObserver>> observer =
          DisturbanceObserver::Create(continuous, model, options.offset_free);
      if (!observer) return fail(observer.error().message);
      c->observer_ = std::move(observer).value();
    }
  } else {
    Result<std::unique_ptr<CascadedPid>> pid = CascadedPid::Create(options.pid, options.believed, options.control_period_s);
    if (!pid) return fail(pid.error().message);
    c->pid_ = std::move(pid).value();
  }
  c->output_.wrench = Eigen::Vector4d(0, 0, 0, options.believed.HoverThrustN());
  return c;
}

void VisualServoController::SetGoal(std::span<const FeatureGoal> goal) {
  if (goal.size() > static_cast<std::size_t>(options_.ibvs.max_features)) {
    throw std::invalid_argument("VisualServoController::SetGoal: more points than ibvs.max_features");
  }
  goal_.assign(goal.begin(), goal.end());
}

void VisualServoController::SetHeading(double yaw_rad) {
  if (observer_) {
    observer_->RotateHeading(WrapAngle(yaw_rad - heading_rad_));
    previous_x_.head<3>() = RotationZ(-(yaw_rad - heading_rad_)) * previous_x_.head<3>();
    previous_x_(5) = WrapAngle(previous_x_(5) - (yaw_rad - heading_rad_));
  }
  heading_rad_ = yaw_rad;
  R_WH_ = RotationZ(yaw_rad);
}

State VisualServoController::HeadingState(const EstimateInput& estimate) const {
  State x;
  x.segment<3>(0) = R_WH_.transpose() * estimate.v_W_mps;
  x(3) = estimate.rpy_rad(0);
  x(4) = estimate.rpy_rad(1);
  x(5) = WrapAngle(estimate.rpy_rad(2) - heading_rad_);
  x.segment<3>(6) = estimate.omega_B_radps;
  return x;
}

void VisualServoController::ApplyDeviation(const Input& du) {
  output_.wrench = du + input_offset_;
  output_.wrench(3) += options_.believed.HoverThrustN();
  if (observer_) {
    // The QP bounded the effective thrust; bound the commanded one too (offset_free.h).
    const MpcOptions& o = options_.mpc;
    output_.wrench(3) = std::clamp(output_.wrench(3), o.min_thrust_n, o.max_thrust_to_weight * qp_->hover_thrust_n());
  }
}

void VisualServoController::StorePlan(const MpcSolution& solution) {
  for (std::size_t k = 0; k < plan_.size(); ++k) plan_[k] = solution.du[k];
  plan_next_ = 1;  // du_0 is applied now
}

bool VisualServoController::SolveAndApply(const MpcQp& qp, MpcWorkspace& ws, const State& x0, const State& x_ref,
                                          bool is_primary) {
  const MpcSolution& solution = qp.Solve(x0, std::span<const State>(&x_ref, 1), ws);
  output_.solve_us += solution.solve_time_us;
  output_.iterations += solution.iterations;
  if (is_primary) {
    output_.mpc_ran = true;
    output_.primary_status = solution.status;
  }
  if (solution.status != MpcSolution::Status::kSolved) return false;
  ApplyDeviation(solution.du[0]);
  StorePlan(solution);
  output_.mpc_solved = true;
  return true;
}

void VisualServoController::ApplySaturatedLqr(const State& x0, const State& x_ref) {
  const MpcOptions& o = options_.mpc;
  const double hover = options_.believed.HoverThrustN();
  Input du = lqr_gain_ * (x0 - x_ref) + input_offset_;
  const double thrust = std::clamp(hover + du(3), o.min_thrust_n, o.max_thrust_to_weight * hover);
  // The a_l / 4 expression as it was, so the symmetric frames keep their numbers.
  const Eigen::Vector2d tau_xy = o.torque_per_thrust_m ? Eigen::Vector2d(thrust * (*o.torque_per_thrust_m)[0], thrust * (*o.torque_per_thrust_m)[1])
                                                       : Eigen::Vector2d::Constant(thrust * o.arm_length_m / 4.0);
  output_.wrench << std::clamp(du(0), -tau_xy[0], tau_xy[0]), std::clamp(du(1), -tau_xy[1], tau_xy[1]),
      std::clamp(du(2), -o.yaw_torque_limit_nm, o.yaw_torque_limit_nm), thrust;
  if (!output_.wrench.allFinite()) output_.wrench << 0, 0, 0, hover;
  plan_next_ = static_cast<int>(plan_.size());
}

void VisualServoController::HoldHover(const State& x0) {
  output_.x_ref.setZero();
  output_.v_ref_W_mps.setZero();
  if (pid_) {
    output_.wrench = pid_->Update(x0, output_.x_ref);
    return;
  }
  // The hover QP: x* = 0. With large body rates even this can be infeasible
  // (tilt box at k = 1); then the cost-only QP, then plain hover thrust.
  // Hover is held in closed loop, re-solved every tick: its plan is never replayed.
  if (!SolveAndApply(*qp_, *workspace_, x0, output_.x_ref, /*is_primary=*/false) &&
      !(fallback_qp_ && SolveAndApply(*fallback_qp_, *fallback_workspace_, x0, output_.x_ref, false))) {
    ApplySaturatedLqr(x0, output_.x_ref);
  }
  plan_next_ = static_cast<int>(plan_.size());
}

const ControlOutput& VisualServoController::NumericalFault(std::string_view cause) {
  output_.numerical_error = true;
  output_.numerical_cause = cause;
  output_.wrench = Eigen::Vector4d(0, 0, 0, options_.believed.HoverThrustN());
  output_.mpc_solved = false;
  output_.v_c.setZero();
  output_.x_ref.setZero();
  output_.v_ref_W_mps.setZero();
  plan_next_ = static_cast<int>(plan_.size());  // never replay a plan made from bad numbers
  has_previous_ = false;                         // the observer restarts from the next good state
  return output_;
}

const ControlOutput& VisualServoController::Update(std::span<const FeatureMeasurement> features,
                                                   const EstimateInput& estimate) {
  output_.numerical_error = false;
  output_.numerical_cause = {};
  // NaN/Inf in: every comparison with NaN is false, so the IBVS validity
  // checks, the QP's active-set tests and the clamps would let it through.
  if (!estimate.v_W_mps.allFinite()) return NumericalFault("state estimate: velocity is not finite");
  if (!estimate.rpy_rad.allFinite()) return NumericalFault("state estimate: attitude is not finite");
  if (!estimate.omega_B_radps.allFinite()) return NumericalFault("state estimate: body rates are not finite");
  for (const FeatureMeasurement& f : features) {
    if (f.valid && (!f.s.allFinite() || !std::isfinite(f.depth_m))) {
      return NumericalFault("features: a measured point (s or Z) is not finite");
    }
  }
  for (const FeatureGoal& g : goal_) {
    if (!g.s.allFinite() || !std::isfinite(g.depth_m)) return NumericalFault("goal: a point of s* or Z* is not finite");
  }
  const State x = HeadingState(estimate);
  if (observer_) {
    if (has_previous_) {
      observer_->Update(previous_x_, previous_du_, x.head<3>());
    } else {
      observer_->Reset(x.head<3>());
    }
    state_offset_ = observer_->state_offset();
    input_offset_ = observer_->input_offset();
    output_.disturbance_mps2 = observer_->disturbance_mps2();
  }
  if (observer_ && (!state_offset_.allFinite() || !input_offset_.allFinite())) {
    return NumericalFault("offset_free: the disturbance estimate is not finite");
  }
  UpdateControl(features, x, x - state_offset_);
  if (!output_.wrench.allFinite()) return NumericalFault("the control law produced a non-finite wrench");
  if (observer_) {
    previous_x_ = x;
    previous_du_ = output_.wrench;
    previous_du_(3) -= options_.believed.HoverThrustN();
    has_previous_ = output_.wrench.allFinite();
  }
  return output_;
}

const ControlOutput& VisualServoController::TrackVelocity(const Eigen::Vector3d& v_ref_W_mps,
                                                          const EstimateInput& estimate) {
  if (!v_ref_W_mps.allFinite()) {
    output_.numerical_error = false;
    return NumericalFault("velocity command is not finite");
  }
  tracking_velocity_ = true;
  velocity_command_W_ = v_ref_W_mps;
  const ControlOutput& out = Update({}, estimate);
  tracking_velocity_ = false;
  return out;
}

// One tick of the control law. x: the heading state; x0: the state the QP
// sees (x minus the disturbance target for ibvs_mpc_offset_free, else x).
void VisualServoController::UpdateControl(std::span<const FeatureMeasurement> features, const State& x,
                                          const State& x0) {
  output_.mpc_ran = false;
  output_.mpc_solved = false;
  output_.fallback = false;
  output_.features_lost = false;
  output_.solve_us = 0.0;
  output_.iterations = 0;
  output_.primary_status = MpcSolution::Status::kSolved;

  if (tracking_velocity_) {
    output_.num_features = 0;
    output_.v_c.setZero();
    output_.x_ref.setZero();
    output_.x_ref.head<3>() = R_WH_.transpose() * velocity_command_W_;
    output_.v_ref_W_mps = velocity_command_W_;
    output_.mode = ControlMode::kServo;
    TrackReference(x0);
    return;
  }
  const IbvsResult& ibvs = features.size() == goal_.size() && !goal_.empty()
                               ? ibvs_->Compute(features, goal_)
                               : ibvs_->Compute({}, {});
  output_.num_features = ibvs.num_features;

  if (!ibvs.ok) {
    // Feature loss: the rest of the last plan, then hover.
    output_.features_lost = true;
    output_.v_c.setZero();
    if (qp_ && plan_next_ < static_cast<int>(plan_.size())) {
      output_.mode = ControlMode::kLostPlan;
      ApplyDeviation(plan_[static_cast<std::size_t>(plan_next_++)]);
    } else {
      output_.mode = ControlMode::kLostHover;
      HoldHover(x0);
    }
    return;
  }

  output_.v_c = ibvs.v_c;
  output_.x_ref = VelocityReference(ibvs.v_c, options_.mount, x.segment<3>(3), options_.reference);
  output_.v_ref_W_mps = R_WH_ * output_.x_ref.segment<3>(0);
  output_.mode = ControlMode::kServo;
  TrackReference(x0);
}

void VisualServoController::TrackReference(const State& x0) {
  if (pid_) {
    output_.wrench = pid_->Update(x0, output_.x_ref);
    return;
  }
  if (SolveAndApply(*qp_, *workspace_, x0, output_.x_ref, /*is_primary=*/true)) return;

  output_.mode = ControlMode::kFallback;
  output_.fallback = true;
  if (fallback_qp_ && SolveAndApply(*fallback_qp_, *fallback_workspace_, x0, output_.x_ref, false)) return;
  if (options_.fallback == FallbackPolicy::kShiftedPlan && plan_next_ < static_cast<int>(plan_.size())) {
    ApplyDeviation(plan_[static_cast<std::size_t>(plan_next_++)]);
    return;
  }
  ApplySaturatedLqr(x0, output_.x_ref);
}

}  // namespace servobench::controllers
