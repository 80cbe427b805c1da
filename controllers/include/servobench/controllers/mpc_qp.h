// The MPC quadratic program of the paper, Eq. (24)-(29), and a solver built
// for its structure.
//
//   min  sum_{k=0}^{N-1} (x_k - x*_k)^T Q_x (x_k - x*_k) + du_k^T Q_u du_k
//        + (x_N - x*_N)^T Q_f (x_N - x*_N)  [+ rho ||x_N - x*_N||_1 for `soft`]
//   s.t. x_{k+1} = A x_k + B du_k,  x_0 given                          (28b)
//        |roll_k|, |pitch_k| <= tilt, |yaw_k| <= yaw_limit, k = 1..N   (22), (28c)
//        nu_min <= m g + du_k[3] <= nu_max                             (8)
//        |tau_x,k| <= (m g + du_k[3]) k_x, |tau_y,k| <= (m g + du_k[3]) k_y   (8)
//        with k_x = k_y = a_l / 4 as in the paper, or per axis from a listed
//        rotor geometry (MpcOptions::torque_per_thrust_m)
//        |tau_z,k| <= yaw_torque_limit                                 (not in the paper)
//        x_N = x*_N                       only for terminal `equality` (29)
//
// x is the absolute deviation from hover (x_eq = 0), so a time-varying
// reference x*_k is simply the cost's target; the paper's constant x* of
// Remark 1 is the special case of one reference. Q_f is the DARE solution
// (26). du is the input's deviation from hover [tau; nu_z - m g]; the thrust
// bounds are written on the absolute thrust, as in (8).
//
// Departures from the paper, and why:
// - Terminal `riccati` (cost only, the default) and `soft` (exact L1 penalty
//   on x_N - x*_N) next to the paper's `equality` (29): with N = 10 and
//   h = 0.01 s the equality is infeasible for all but tiny velocity errors
//   (docs/architecture.md, "Terminal equality"). Infeasibility is detected exactly and
//   reported as kInfeasible; the caller decides the fallback.
// - A yaw-torque box, which (8) lacks: rotor drag bounds the yaw torque.
// - (8)'s a_l / 4 holds for a symmetric frame only. For a listed (e.g.
//   asymmetric Iris-type) geometry the scenario reader derives per-axis
//   coefficients k_x, k_y, an inner box of the rotors' exact limits with a
//   yaw reserve (servobench/common/rotor_geometry.h, RollPitchTorquePerThrust,
//   which gives exactly a_l / 4 on the X frame); the rows keep the form of (8).
//
// Solver (why this method): in closed loop most steps have no active
// inequality, and then the unconstrained optimum is the answer. Because
// A, B, Q, R, Q_f do not change between solves, the Riccati factorization
// of the unconstrained problem is computed once at setup; a solve first runs
// its O(N) affine backward/forward pass and checks every inequality along the
// predicted trajectory. Only if one is violated does it run a dual active-set
// method (Goldfarb & Idnani 1983) on the condensed problem in the inputs,
// starting from that unconstrained optimum and reusing the Cholesky factor of
// the constant condensed Hessian, also computed at setup. The dual method adds
// only constraints that are violated (usually a handful), needs no feasible
// starting point, and proves infeasibility exactly (the dual step is
// unbounded), which an interior-point method can only suspect. Warm start:
// the shifted active set of the previous solve is tried first when choosing
// which violated constraint to add. For the terminal equality an O(N) Farkas
// certificate on the input box is tried before any active-set work, so most
// infeasible steps are rejected at the cost of an unconstrained solve. Its cost per active-set change is
// O((4N)^2), so it suits the short horizons of this paper; long horizons with
// many active constraints pay that quadratic term.
//
// Model/data split: MpcQp is immutable after Create() and can be shared by
// any number of vehicles; MpcWorkspace holds one vehicle's mutable state and
// every buffer a solve needs, allocated in its constructor; Solve() allocates
// nothing.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/controllers/discretization.h"
#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

enum class TerminalConstraint {
  kRiccati,   // terminal cost Q_f only
  kEquality,  // Eq. (29): x_N = x*_N (and Q_f)
  kSoft,      // Q_f + rho * ||x_N - x*_N||_1 (exact penalty: equals kEquality when feasible and rho is large enough)
};
std::string_view ToString(TerminalConstraint terminal);
std::optional<TerminalConstraint> ParseTerminalConstraint(std::string_view name);

struct MpcOptions {
  int horizon = 10;                                   // N
  Eigen::Matrix<double, kNx, 1> q_x = (Eigen::Matrix<double, kNx, 1>() << 100, 100, 100, 1, 1, 1, 1, 1, 1).finished();
  Eigen::Matrix<double, kNu, 1> q_u = (Eigen::Matrix<double, kNu, 1>() << 2, 2, 2, 1).finished();
  double tilt_limit_rad = 0.3490658503988659;        // pi/9, on |roll| and |pitch|
  double yaw_limit_rad = 0.3490658503988659;         // pi/9
  double min_thrust_n = 0.0;                          // (8)
  double max_thrust_to_weight = 4.0;                  // nu_max = 4 m g, (8)
  double arm_length_m = 0.25;                         // a_l in |tau_xy| <= nu_z a_l / 4
  // (k_x, k_y) in |tau_x| <= k_x nu_z, |tau_y| <= k_y nu_z, each > 0; nullopt:
  // a_l / 4 on both (the paper). Controllers without per-axis rows
  // (ibvs_ltv_mpc) use arm_length_m, which the reader then sets to 4 min(k).
  // (A std::array, not an Eigen vector: GCC 12 at -O1 warns that a copied
  // std::optional<Eigen::Vector2d> may be uninitialized.)
  std::optional<std::array<double, 2>> torque_per_thrust_m;
  [[nodiscard]] Eigen::Vector2d TorquePerThrust() const {
    if (!torque_per_thrust_m) return Eigen::Vector2d::Constant(arm_length_m / 4.0);
    return {(*torque_per_thrust_m)[0], (*torque_per_thrust_m)[1]};
  }
  double yaw_torque_limit_nm = 0.2;                   // ~ 0.016 m drag/thrust ratio x hover thrust
  TerminalConstraint terminal = TerminalConstraint::kRiccati;
  double soft_terminal_weight = 1e4;                  // rho
  int max_iterations = 2000;                          // active-set changes per solve
  double feasibility_tolerance = 1e-9;                // on constraint rows (N, N m, rad)
  bool warm_start = true;

  // ok when valid, else the Error "mpc.field: reason, got value".
  [[nodiscard]] Status Validate() const;
};

// One inequality/equality row of the QP, for reporting and tests.
enum class ConstraintKind {
  kThrustMin, kThrustMax, kYawTorqueMin, kYawTorqueMax,
  kRollTorqueUpper, kRollTorqueLower, kPitchTorqueUpper, kPitchTorqueLower,  // tau_x, tau_y vs thrust
  kRollMin, kRollMax, kPitchMin, kPitchMax, kYawMin, kYawMax,                // attitude boxes
  kTerminalEquality,                                                         // x_N[i] = x*_N[i]
  kSlackNonnegative, kSlackUpper, kSlackLower,                               // soft terminal rows
};
std::string_view ToString(ConstraintKind kind);

struct ActiveConstraint {
  ConstraintKind kind;
  int stage;          // input rows: k of du_k; state rows: k of x_k; terminal rows: N
  int component;      // terminal and slack rows: state index; otherwise 0
  double multiplier;  // >= 0 for inequalities (for the cost (27) as written, without 1/2)
};

struct MpcSolution {
  enum class Status { kSolved, kMaxIterations, kInfeasible, kNumericalError };
  Status status = Status::kNumericalError;
  int iterations = 0;          // active-set changes; 0 means the unconstrained optimum was feasible
  double solve_time_us = 0.0;
  double objective = 0.0;      // cost (27), plus the soft penalty
  std::vector<State> x;        // predicted x_0..x_N (size N + 1)
  std::vector<Input> du;       // du_0..du_{N-1} (size N), deviation from hover
  std::vector<ActiveConstraint> active;  // active rows at the solution (capacity fixed at setup)
  double terminal_violation = 0.0;       // ||x_N - x*_N||_inf
  std::string_view message;              // static text, set on failure
};
std::string_view ToString(MpcSolution::Status status);

class MpcWorkspace;

// Why a Create() failed: the code of its Error (error().code_as<SetupFailure>()).
enum class SetupFailure {
  kInvalidOptions,  // a field out of range: bad input; the error names the field
  kIllConditioned,  // every field valid, but the model too ill-conditioned for the Riccati equation (26)
                    // (e.g. an inertia near singular): a numerical fault, not bad input
};

class MpcQp {
 public:
  // Builds the problem for the discrete model and the hover thrust m g of
  // `params`. Fails with an Error naming the bad field (code
  // SetupFailure::kInvalidOptions) on invalid options, or with code
  // SetupFailure::kIllConditioned when the DARE (26) does not converge.
  static Result<std::shared_ptr<const MpcQp>> Create(const DiscreteLinearModel& model, const QuadrotorParams& params,
                                                     const MpcOptions& options);

  // Solves from x0 for the reference x_ref: either one state (held over the
  // horizon) or N + 1 states x*_0..x*_N. Allocation-free. The returned
  // reference stays valid until the next Solve() on the same workspace.
  const MpcSolution& Solve(const State& x0, std::span<const State> x_ref, MpcWorkspace& workspace) const;

  int horizon() const { return horizon_; }
  int num_variables() const { return num_variables_; }
  int num_rows() const { return num_rows_; }
  const MpcOptions& options() const { return options_; }
  const DiscreteLinearModel& model() const { return model_; }
  const MatrixA& terminal_weight() const { return Q_f_; }
  double hover_thrust_n() const { return hover_thrust_n_; }
  // Absolute bounds as used by the rows (for reference solvers and reports).
  double max_thrust_n() const { return max_thrust_n_; }

  // Row description and the row's value g_r(x_0..N, du) >= 0 at a trajectory:
  // how tests and reports read the constraints without re-deriving them.
  ConstraintKind RowKind(int row, int* stage, int* component) const;
  bool RowIsEquality(int row) const;

 private:
  friend class MpcWorkspace;
  struct ActiveSetState;  // the working set of one Solve() (mpc_qp_solve.cc)
  MpcQp() = default;

  // Setup phases of Create() (mpc_qp_setup.cc), in call order. `Gamma` is
  // the prediction x_k = A^k x_0 + Gamma[k] v, k = 0..N.
  void FactorUnconstrained();
  void SizeProblem();
  [[nodiscard]] Status FactorCondensedHessian(const std::vector<Eigen::MatrixXd>& Gamma);
  void BuildRowNormals(const std::vector<Eigen::MatrixXd>& Gamma);
  void BuildTerminalCertificate(const std::vector<Eigen::MatrixXd>& Gamma);
  [[nodiscard]] Status FactorInitialWorkingSet();

  // Phases of Solve() (mpc_qp_solve.cc), numbered as there.
  // 1. The unconstrained optimum into ws.v_.
  void UnconstrainedOptimum(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws) const;
  // 2. The initial working set; false when the terminal equality is proven
  // unreachable (the solution then holds the unconstrained rollout).
  bool InitialWorkingSet(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws,
                         ActiveSetState& state) const;
  void PredictWorkingSet(MpcWorkspace& ws) const;
  // 3. Goldfarb-Idnani iterations until optimal, infeasible or out of iterations.
  void DualActiveSet(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws, ActiveSetState& state) const;
  // Adds the violated row p_row, dropping rows from the working set as needed.
  void AddViolatedRow(int p_row, MpcWorkspace& ws, ActiveSetState& state) const;
  double PartialStepLength(const MpcWorkspace& ws, int q, int* l) const;
  // 4. Trajectory, objective and active set of the solution.
  void ReportSolution(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws,
                      ActiveSetState& state) const;

  // Terminal equality only: an O(N) proof that x_N = x*_N is out of reach
  // of the input box (see Solve()); false means "not proven", not "feasible".
  bool TerminalUnreachable(const Eigen::VectorXd& v, MpcWorkspace& ws) const;

  // Slack of every row, g_r >= 0 feasible, from a rollout of the input vector.
  void RowValues(const State& x0, const Eigen::VectorXd& v, std::span<const State> x_ref, MpcWorkspace& ws) const;

  DiscreteLinearModel model_;
  MpcOptions options_;
  int horizon_ = 0;
  int num_inputs_ = 0;      // 4N
  int num_variables_ = 0;   // 4N (+ 9 slacks for soft)
  int num_rows_ = 0;
  int num_initial_active_ = 0;
  double hover_thrust_n_ = 0.0;
  double max_thrust_n_ = 0.0;
  MatrixA Q_x_, Q_f_;
  Eigen::Matrix<double, kNu, kNu> Q_u_;
  // Time-invariant Riccati factorization of the unconstrained problem:
  // du_k = K_k x_k + k_k, k_k = -(S_k^-1 B^T) (p_{k+1}),
  // p_k = -Q_k x*_k + A^T (p_{k+1} + (P_{k+1} B) k_k).
  std::vector<Eigen::Matrix<double, kNu, kNx>> K_;
  std::vector<Eigen::Matrix<double, kNu, kNx>> SinvBt_;
  std::vector<Eigen::Matrix<double, kNx, kNu>> PB_;  // P_{k+1} B
  // Condensed problem: normals of all rows (columns), the factor J = L^-T of
  // the condensed Hessian with the initial working set (equality rows or
  // slack >= 0) already added, and that working set's triangular factor.
  Eigen::MatrixXd normals_;
  Eigen::MatrixXd J_init_;
  Eigen::MatrixXd R_init_;
  std::vector<int> initial_active_;
  // Terminal-equality certificate: Gamma_N, the input box, (Gamma_N W Gamma_N^T)^-1.
  Eigen::Matrix<double, kNx, Eigen::Dynamic> gamma_N_;
  Eigen::VectorXd box_lo_, box_hi_;
  MatrixA certificate_inverse_;
  std::vector<bool> row_is_equality_;
};

class MpcWorkspace {
 public:
  explicit MpcWorkspace(const MpcQp& qp);
  // Forget the previous solution (no warm start for the next solve).
  void Reset() { has_previous_ = false; }
  const MpcSolution& solution() const { return solution_; }

 private:
  friend class MpcQp;
  MpcSolution solution_;
  Eigen::MatrixXd J_, R_;
  Eigen::VectorXd v_, z_, d_, r_, multipliers_, row_values_;
  std::vector<int> active_;           // rows in the working set, in factor order
  std::vector<char> in_working_set_;  // per row
  std::vector<char> predicted_;       // per row: active in the shifted previous solution
  std::vector<char> previous_active_;
  std::vector<State> x_scratch_;
  std::vector<State> p_;              // Riccati affine terms
  bool has_previous_ = false;
};

}  // namespace servobench::controllers
