// `ibvs_ltv_mpc`: the paper's announced successor (Sec. V) as a controller.
// One linear time-varying MPC holds the vehicle's dynamics and the image
// features together, instead of the cascade IBVS -> velocity reference -> QP.
//
// Prediction model, state z = [x (9, quadrotor_model.h, heading frame); s (2n)]
// and input u = [tau; nu_z - m g] (the QP (28)'s deviation from hover):
//   x_{k+1} = A x_k + B u_k                (the exact ZOH of (10)-(14), as ibvs_mpc)
//   s_{k+1} = s_k + h L(s_k, Z_k) v_c(x_k) (image_dynamics.h; explicit Euler)
// linearised at every stage about a nominal trajectory: the previous solve's
// inputs shifted by one tick, rolled out from the current estimate and
// features through the nonlinear feature model (so A_k, B_k change along the
// horizon and from tick to tick). The depths Z_k along the horizon start at
// the measured ones and follow the roll-out (Z_dot of image_dynamics.h); they
// are parameters of the linearisation, not states. One real-time iteration
// per tick by default: linearise once, solve once (ltv_qp.h); params.iterations
// repeats both about the new solution.
//
// Cost per stage k = 1..N (terminal stage: times terminal_factor):
//   feature_weight |s_k - s*|^2                      the predicted feature error
//   + decay_weight |s_dot_k + eta (s_k - s*)|^2      the IBVS decay (4) as a cost
//   + track_weight |v_k - v*_k|^2                    v*_k: the IBVS twist (4), (18) at
//                                                    the nominal predicted features of stage k
//   + x_k^T diag(q_velocity, q_attitude, q_rate) x_k + u_k^T diag(q_u) u_k
// (all halved; s in normalised units, s_dot linearised as the dynamics). The
// decay term asks the predicted image motion to be the one the IBVS law (4)
// wants, and, unlike the cascade, it sees the image motion that tilting
// causes: the paper's known problem of the transient rise. The tracking term
// is the cascade's velocity reference, but evaluated along the predicted
// image trajectory instead of held from the current frame: with a 0.2 s
// horizon, image-space terms alone cannot see the seconds the translation
// takes (measured: without it the vehicle overshoots the goal and drifts).
//
// Constraints per stage: the input set (8) and the yaw-torque box (hard, as
// ibvs_mpc: the hover input always satisfies them), the attitude boxes
// |roll|, |pitch| <= tilt, |yaw| <= yaw_limit (soft here, so that a state
// already outside the box never makes the QP infeasible), and the field of
// view: every predicted feature inside the image with a margin,
//   margin <= fx x + cx <= width - margin,  margin <= fy y + cy <= height - margin
// (in px; linear in s, which is a state, so the linearisation is that of the
// dynamics). Soft rows carry the exact L1 penalty rho = fov_weight (per px, or
// per rad on the attitude rows), so the QP always has a solution.
//
// Features missing from a frame take their predicted value from the last
// plan; with fewer than ibvs.min_features usable points the controller holds
// hover (zero-velocity cost, no feature terms) and reports the loss.
// Yaw is held at the segment's goal yaw (as the other built-ins).
#pragma once

#include <memory>
#include <vector>

#include "servobench/controllers/controller.h"
#include "servobench/controllers/ltv_qp.h"

namespace servobench::controllers {

struct LtvMpcOptions {
  int horizon = 20;
  double gain = -1.0;               // eta (1/s); < 0: the scenario's ibvs.gain
  double feature_weight = 1.0;
  double decay_weight = 1.0;
  double track_weight = 100.0;       // on v_k - v*_k, v* from the IBVS law (4) at the predicted features
  Eigen::Vector3d q_velocity = Eigen::Vector3d::Constant(0.0);
  Eigen::Vector3d q_attitude = Eigen::Vector3d::Constant(1.0);
  Eigen::Vector3d q_rate = Eigen::Vector3d::Constant(1.0);
  Eigen::Matrix<double, kNu, 1> q_u = (Eigen::Matrix<double, kNu, 1>() << 2, 2, 2, 1).finished();
  double terminal_factor = 10.0;
  double hold_velocity_weight = 100.0;  // features lost: cost on the velocity
  double fov_margin_px = 20.0;
  double fov_weight = 100.0;        // rho of the soft rows (per px; per rad on the attitude rows unless attitude_weight)
  double attitude_weight = 0.0;     // rho of the attitude rows (per rad); 0: fov_weight
  int max_iterations = 500;         // active-set steps per QP
  int iterations = 1;               // real-time iterations per tick: linearise and solve this many times
};

// Reads `controller.params` of an ibvs_ltv_mpc vehicle (every key optional).
Status ReadLtvMpcParams(const Params& params, LtvMpcOptions& options);

// The registry entry (a built-in: controller.h's BuiltinControllerTypes).
ControllerType LtvMpcControllerType();

// Row tags of the QP (LtvRow::tag).
enum class LtvRowKind { kInput = 0, kAttitude = 1, kFieldOfView = 2 };

class IbvsLtvMpc final : public Controller {
 public:
  IbvsLtvMpc(const LtvMpcOptions& options, const VisualServoOptions& servo);
  Status Reset(const ControllerSetup& setup) override;
  const Command& Step(const Observation& observation) override;
  [[nodiscard]] const StepReport& report() const override { return report_; }

  // For tests and benchmarks: the QP of the last tick.
  [[nodiscard]] const LtvQp* qp() const { return qp_.get(); }
  [[nodiscard]] int fov_active_rows() const { return fov_active_rows_; }

 private:
  void BuildRows();
  void ReadState(const Observation& obs);
  void RollOutNominal(int shift);
  void FillStages();
  void AddStageCost(int k, double factor);
  void Apply(const LtvSolution& sol);
  void WarmStart();

  LtvMpcOptions options_;
  VisualServoOptions servo_;
  ControllerSetup setup_;
  int n_ = 0, nz_ = 0, N_ = 0;
  double eta_ = 0.5, heading_rad_ = 0.0;
  MatrixA A_v_;
  MatrixB B_v_;
  std::unique_ptr<LtvQp> qp_;
  std::unique_ptr<IbvsLaw> ibvs_;
  std::vector<FeatureMeasurement> measured_;  // the nominal features of one stage
  std::vector<Eigen::Vector3d> v_star_;       // v*_k, heading frame
  std::vector<FeatureGoal> goal_;
  // This tick: state and features; the nominal trajectory and its linearisation.
  State x0_ = State::Zero();
  LtvVector s0_, depth0_;
  std::vector<State> x_bar_;
  std::vector<LtvVector> s_bar_, depth_bar_, s_dot_bar_;
  std::vector<LtvMatrix> J_x_;  // 2n x 9 per stage (top rows used)
  std::vector<LtvMatrix> J_s_;  // 2n x 2n, block diagonal
  std::vector<Input> plan_u_;
  std::vector<LtvVector> plan_z_;
  bool has_plan_ = false, lost_ = false;
  int valid_ = 0, fov_active_rows_ = 0;
  int state_rows_begin_ = 0, state_rows_per_stage_ = 0;  // BuildRows' layout
  std::vector<char> flags_;                                 // the last solve's warm-start flags
  Command command_;
  StepReport report_;
};

}  // namespace servobench::controllers
