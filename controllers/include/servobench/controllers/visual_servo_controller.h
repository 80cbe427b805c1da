// One vehicle's visual-servoing controller: the paper's algorithm, Sec. III-C.
//
// Every control tick (h = control_period_s):
//   i)   take the point features the camera last delivered (normalised s, Z);
//   ii)  IBVS (ibvs.h): s~ = s - s* (1), v_c = -eta L_s^+ s~ (4);
//   iii) x* from v_c (velocity_reference.h, Eq. (18)-(19)), x~ = x - x* (20);
//   iv)  `ibvs_mpc`: the QP (28) (mpc_qp.h) from the state estimate, apply
//        du_0 and keep the predicted plan; `ibvs_pid`: the cascaded PID (pid.h);
//        `ibvs_mpc_offset_free`: the same QP around the steady state of an
//        estimated constant disturbance (offset_free.h, docs/architecture.md, "No integral action").
// The output is the absolute wrench [tau_x, tau_y, tau_z, nu_z] for the
// mixer ("hardware-level controller").
//
// Heading frame: the MPC is linearized about hover at zero yaw, so the
// controller works in H, the world rotated about z by the held yaw psi_h
// (SetHeading): v_H = Rz(-psi_h) v_W, alpha_H = [roll, pitch, psi - psi_h].
// The dynamics (6) are invariant under that rotation, so the linear model
// and its bounds hold for any heading.
//
// When the primary QP is not solved (infeasible, iteration limit, numerical
// error; docs/architecture.md, "Terminal equality"), the fallback policy applies:
//   kTerminalCost: re-solve the same step with the cost-only (`riccati`)
//                  terminal (when the primary has another terminal);
//   kShiftedPlan:  apply the next input of the last solved plan, open loop;
// and when that is not available either, the last resort: the saturated
// LQR du = K (x - x*), K the infinite-horizon gain of the same Q_x, Q_u
// (the DARE (26)), clipped to the input set U of (8) and the yaw-torque box.
// It is always defined and closes the loop, which matters because every
// QP, even the cost-only one, is infeasible once the state itself is out of
// the attitude box (e.g. a roll overshoot past pi/9 through the rotor lag the
// model ignores): no input keeps x_1 inside it. Every such tick counts as a
// fallback.
//
// Feature loss (the paper's Sec. I): with fewer than min_features usable
// points, the controller applies the remaining inputs of the last predicted
// plan, one per tick, then holds hover: the QP with x* = 0 (zero velocity,
// level, held yaw) from the state estimate (re-solved every tick; if no QP
// is feasible, the saturated LQR), or the PID with zero velocity reference. It resumes IBVS as soon as features return. The runner counts
// the lost ticks.
//
// Limits: one target per vehicle; yaw is held (not servoed).
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "servobench/controllers/ibvs.h"
#include "servobench/controllers/mpc_qp.h"
#include "servobench/controllers/offset_free.h"
#include "servobench/controllers/pid.h"
#include "servobench/controllers/quadrotor_model.h"
#include "servobench/controllers/velocity_reference.h"

namespace servobench::controllers {

enum class VisualServoType { kIbvsMpc, kIbvsPid, kIbvsMpcOffsetFree };
enum class FallbackPolicy { kTerminalCost, kShiftedPlan };
std::string_view ToString(VisualServoType type);  // "ibvs_mpc", "ibvs_pid", "ibvs_mpc_offset_free"
std::optional<VisualServoType> ParseVisualServoType(std::string_view name);
std::string_view ToString(FallbackPolicy policy);

struct VisualServoOptions {
  VisualServoType type = VisualServoType::kIbvsMpc;
  IbvsOptions ibvs;
  ReferenceOptions reference;
  MpcOptions mpc;
  FallbackPolicy fallback = FallbackPolicy::kTerminalCost;
  CascadedPidOptions pid;
  OffsetFreeOptions offset_free;  // kIbvsMpcOffsetFree only
  QuadrotorParams believed;      // mass, inertia, gravity the controller believes
  CameraMount mount;             // believed camera extrinsics
  double control_period_s = 0.01;
};

// The state estimate, world frame (as the flight controller reports it).
struct EstimateInput {
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy_rad = Eigen::Vector3d::Zero();   // ZYX [roll, pitch, yaw]
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
};

enum class ControlMode {
  kServo,          // IBVS + QP (or PID) this tick
  kFallback,       // primary QP failed; fallback QP or shifted plan
  kLostPlan,       // features lost: replaying the last plan
  kLostHover,      // features lost: holding hover
};
std::string_view ToString(ControlMode mode);

struct ControlOutput {
  Eigen::Vector4d wrench = Eigen::Vector4d::Zero();  // absolute [tau (N m); nu_z (N)]
  ControlMode mode = ControlMode::kLostHover;
  Twist v_c = Twist::Zero();             // IBVS twist (zero when features are lost)
  State x_ref = State::Zero();           // x* in the heading frame
  Eigen::Vector3d v_ref_W_mps = Eigen::Vector3d::Zero();  // x* velocity in the world frame
  int num_features = 0;                  // usable points this tick
  bool features_lost = false;
  // Solver (ibvs_mpc): the primary solve of this tick, if one ran.
  bool mpc_ran = false;
  MpcSolution::Status primary_status = MpcSolution::Status::kSolved;
  bool mpc_solved = false;               // the applied input came from a solved QP (primary, fallback or hover QP)
  bool fallback = false;                 // mode == kFallback
  double solve_us = 0.0;                 // sum of the QP solves of this tick
  int iterations = 0;
  // ibvs_mpc_offset_free: the disturbance estimate d^ (heading frame, m/s^2); zero otherwise.
  Eigen::Vector3d disturbance_mps2 = Eigen::Vector3d::Zero();
  // Numerical fault this tick: a non-finite state estimate, feature, goal or
  // disturbance estimate, or a control law that produced a non-finite wrench.
  // The wrench is then the believed hover thrust with zero torque (finite by
  // construction, so no NaN reaches the mixer), the plan is dropped, and the
  // cause names what was not finite. The caller decides what a fault means
  // for the run (the episode runner reports `numerical_error`).
  bool numerical_error = false;
  std::string_view numerical_cause;  // static text; empty without a fault
};

class VisualServoController {
 public:
  // Builds the IBVS law, the QP(s) or the PID for the believed model.
  // Fails with an Error naming the field (code SetupFailure::kInvalidOptions)
  // on invalid options, or with code SetupFailure::kIllConditioned for a
  // believed model too ill-conditioned for the Riccati equation.
  static Result<std::unique_ptr<VisualServoController>> Create(const VisualServoOptions& options);

  // The goal features s*, Z* of the current mission segment (size <= ibvs.max_features).
  void SetGoal(std::span<const FeatureGoal> goal);
  // Held yaw psi_h (rad, world).
  void SetHeading(double yaw_rad);

  // One control tick. `features` is what the camera last delivered (same
  // order and size as the goal). Allocation-free after the first call.
  const ControlOutput& Update(std::span<const FeatureMeasurement> features, const EstimateInput& estimate);
  // The same tick with a given velocity reference instead of the IBVS law
  // (the `velocity` command level of controller.h): x* = [R_HW v_ref_W; 0; 0],
  // tracked by the QP (or the PID) with the same fallbacks.
  const ControlOutput& TrackVelocity(const Eigen::Vector3d& v_ref_W_mps, const EstimateInput& estimate);

  [[nodiscard]] const VisualServoOptions& options() const { return options_; }
  [[nodiscard]] double hover_thrust_n() const { return options_.believed.HoverThrustN(); }
  [[nodiscard]] const MpcQp* qp() const { return qp_.get(); }
  [[nodiscard]] const DisturbanceObserver* observer() const { return observer_.get(); }

 private:
  VisualServoController() = default;
  void UpdateControl(std::span<const FeatureMeasurement> features, const State& x, const State& x0);
  // Applies the input that tracks output_.x_ref (PID, QP, fallbacks).
  void TrackReference(const State& x0);
  // Sets the numerical fault of this tick (see ControlOutput::numerical_error).
  const ControlOutput& NumericalFault(std::string_view cause);
  State HeadingState(const EstimateInput& estimate) const;
  // Applies du (deviation) as the output wrench.
  void ApplyDeviation(const Input& du);
  bool SolveAndApply(const MpcQp& qp, MpcWorkspace& ws, const State& x0, const State& x_ref, bool is_primary);
  void StorePlan(const MpcSolution& solution);
  void HoldHover(const State& x0);
  // Last resort: saturated LQR towards x_ref.
  void ApplySaturatedLqr(const State& x0, const State& x_ref);

  VisualServoOptions options_;
  std::unique_ptr<IbvsLaw> ibvs_;
  std::vector<FeatureGoal> goal_;
  double heading_rad_ = 0.0;
  Eigen::Matrix3d R_WH_ = Eigen::Matrix3d::Identity();
  // ibvs_mpc
  std::shared_ptr<const MpcQp> qp_;
  std::shared_ptr<const MpcQp> fallback_qp_;  // riccati terminal, when the primary is not
  std::unique_ptr<MpcWorkspace> workspace_;
  std::unique_ptr<MpcWorkspace> fallback_workspace_;
  std::vector<Input> plan_;   // du of the last solved plan
  int plan_next_ = 0;         // next unused input of plan_ (plan_.size(): used up)
  Eigen::Matrix<double, kNu, kNx> lqr_gain_ = Eigen::Matrix<double, kNu, kNx>::Zero();  // du = K (x - x*)
  // ibvs_mpc_offset_free: the observer, and the target it gives (zero for
  // ibvs_mpc): the QP runs on x - state_offset_, and input_offset_ is added
  // to every applied input deviation.
  std::unique_ptr<DisturbanceObserver> observer_;
  State state_offset_ = State::Zero();
  Input input_offset_ = Input::Zero();
  State previous_x_ = State::Zero();
  Input previous_du_ = Input::Zero();
  bool has_previous_ = false;
  // ibvs_pid
  std::unique_ptr<CascadedPid> pid_;
  ControlOutput output_;
  // TrackVelocity: the reference replaces the IBVS law for one Update.
  bool tracking_velocity_ = false;
  Eigen::Vector3d velocity_command_W_ = Eigen::Vector3d::Zero();
};

}  // namespace servobench::controllers
