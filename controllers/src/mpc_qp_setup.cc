// MpcQp setup: options, Create() and the factorizations it computes once
// (Riccati, condensed Hessian, row normals, terminal certificate, initial
// working set); the workspace and the row layout. Solve() is in
// mpc_qp_solve.cc.
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>

#include "field_error.h"
#include "mpc_qp_internal.h"
#include "servobench/controllers/mpc_qp.h"
#include "servobench/controllers/riccati.h"

namespace servobench::controllers {
namespace {

using internal::AddToFactor;
using internal::kInputRows;
using internal::kStateRows;

// Quadratic regularization of the soft-terminal slacks (G-I needs a strictly
// convex problem); negligible next to the L1 weight rho.
constexpr double kSlackRegularization = 1e-6;

// Options are reported under their scenario section, `mpc.`.
template <typename T>
std::string FieldError(std::string_view field, std::string_view reason, const T& value) {
  return internal::FieldError("mpc." + std::string(field), reason, value);
}

Error InvalidOptions(std::string message) { return Error(std::move(message), SetupFailure::kInvalidOptions); }

// The checks of Create() that need no factorization.
Status CheckCreateInputs(const DiscreteLinearModel& model, const QuadrotorParams& params,
                         const MpcOptions& options) {
  if (Status e = options.Validate(); !e) return InvalidOptions(e.error().message);
  if (Status e = params.Validate(); !e) return InvalidOptions(e.error().message);
  if (!model.A.allFinite() || !model.B.allFinite()) return InvalidOptions("model: A or B is not finite");
  if (options.min_thrust_n >= params.HoverThrustN())
    return InvalidOptions(FieldError("min_thrust_n", "must be below the hover thrust m g", options.min_thrust_n));
  return {};
}

// Gamma[k], k = 0..N, of x_k = A^k x0 + Gamma[k] v (the input columns of v).
std::vector<Eigen::MatrixXd> PredictionMatrices(const MatrixA& A, const MatrixB& B, int N) {
  std::vector<Eigen::MatrixXd> Gamma(N + 1, Eigen::MatrixXd::Zero(kNx, kNu * N));
  for (int k = 1; k <= N; ++k) {
    Gamma[k].leftCols(kNu * (k - 1)) = A * Gamma[k - 1].leftCols(kNu * (k - 1));
    Gamma[k].middleCols(kNu * (k - 1), kNu) = B;
  }
  return Gamma;
}

// Q_f from the Riccati equation (26).
Result<MatrixA> TerminalWeight(const DiscreteLinearModel& model, const MatrixA& Q_x,
                               const Eigen::Matrix<double, kNu, kNu>& Q_u) {
  const DareResult dare = SolveDare(model.A, model.B, Q_x, Q_u);
  if (dare.status != DareResult::Status::kConverged || dare.relative_residual > 1e-9)
    return Error("mpc: terminal weight Q_f from the Riccati equation (26) did not converge: " +
                     (dare.message.empty() ? "relative residual " + std::to_string(dare.relative_residual) +
                                                 " > 1e-9 (an ill-conditioned model, e.g. an inertia near singular)"
                                           : dare.message),
                 SetupFailure::kIllConditioned);
  return MatrixA(0.5 * (dare.P + dare.P.transpose()));
}

}  // namespace

std::string_view ToString(TerminalConstraint terminal) {
  switch (terminal) {
    case TerminalConstraint::kRiccati: return "riccati";
    case TerminalConstraint::kEquality: return "equality";
    case TerminalConstraint::kSoft: return "soft";
  }
  return "unknown";
}

std::optional<TerminalConstraint> ParseTerminalConstraint(std::string_view name) {
  if (name == "riccati") return TerminalConstraint::kRiccati;
  if (name == "equality") return TerminalConstraint::kEquality;
  if (name == "soft") return TerminalConstraint::kSoft;
  return std::nullopt;
}

std::string_view ToString(ConstraintKind kind) {
  switch (kind) {
    case ConstraintKind::kThrustMin: return "thrust_min";
    case ConstraintKind::kThrustMax: return "thrust_max";
    case ConstraintKind::kYawTorqueMin: return "yaw_torque_min";
    case ConstraintKind::kYawTorqueMax: return "yaw_torque_max";
    case ConstraintKind::kRollTorqueUpper: return "roll_torque_upper";
    case ConstraintKind::kRollTorqueLower: return "roll_torque_lower";
    case ConstraintKind::kPitchTorqueUpper: return "pitch_torque_upper";
    case ConstraintKind::kPitchTorqueLower: return "pitch_torque_lower";
    case ConstraintKind::kRollMin: return "roll_min";
    case ConstraintKind::kRollMax: return "roll_max";
    case ConstraintKind::kPitchMin: return "pitch_min";
    case ConstraintKind::kPitchMax: return "pitch_max";
    case ConstraintKind::kYawMin: return "yaw_min";
    case ConstraintKind::kYawMax: return "yaw_max";
    case ConstraintKind::kTerminalEquality: return "terminal_equality";
    case ConstraintKind::kSlackNonnegative: return "slack_nonnegative";
    case ConstraintKind::kSlackUpper: return "slack_upper";
    case ConstraintKind::kSlackLower: return "slack_lower";
  }
  return "unknown";
}

std::string_view ToString(MpcSolution::Status status) {
  switch (status) {
    case MpcSolution::Status::kSolved: return "solved";
    case MpcSolution::Status::kMaxIterations: return "max_iterations";
    case MpcSolution::Status::kInfeasible: return "infeasible";
    case MpcSolution::Status::kNumericalError: return "numerical_error";
  }
  return "unknown";
}

Status MpcOptions::Validate() const {
  if (horizon < 1 || horizon > 1000) return Error(FieldError("horizon", "must be in [1, 1000]", horizon));
  for (int i = 0; i < kNx; ++i) {
    if (!(q_x[i] > 0.0) || !std::isfinite(q_x[i]))
      return Error(FieldError("q_x[" + std::to_string(i) + "]", "must be > 0 and finite (Q_x positive definite)", q_x[i]));
  }
  for (int i = 0; i < kNu; ++i) {
    if (!(q_u[i] > 0.0) || !std::isfinite(q_u[i]))
      return Error(FieldError("q_u[" + std::to_string(i) + "]", "must be > 0 and finite (Q_u positive definite)", q_u[i]));
  }
  if (!(tilt_limit_rad > 0.0) || !(tilt_limit_rad < 1.5))
    return Error(FieldError("tilt_limit_rad", "must be in (0, 1.5)", tilt_limit_rad));
  if (!(yaw_limit_rad > 0.0) || !std::isfinite(yaw_limit_rad))
    return Error(FieldError("yaw_limit_rad", "must be > 0 and finite", yaw_limit_rad));
  if (!(min_thrust_n >= 0.0) || !std::isfinite(min_thrust_n))
    return Error(FieldError("min_thrust_n", "must be >= 0 and finite", min_thrust_n));
  if (!(max_thrust_to_weight > 1.0) || !std::isfinite(max_thrust_to_weight))
    return Error(FieldError("max_thrust_to_weight", "must be > 1 (the vehicle must be able to hover)", max_thrust_to_weight));
  if (!(arm_length_m > 0.0) || !std::isfinite(arm_length_m))
    return Error(FieldError("arm_length_m", "must be > 0 and finite", arm_length_m));
  for (int i = 0; torque_per_thrust_m && i < 2; ++i) {
    const double k = (*torque_per_thrust_m)[i];
    if (!(k > 0.0) || !std::isfinite(k))
      return Error(FieldError("torque_per_thrust_m[" + std::to_string(i) + "]", "must be > 0 and finite", k));
  }
  if (!(yaw_torque_limit_nm > 0.0) || !std::isfinite(yaw_torque_limit_nm))
    return Error(FieldError("yaw_torque_limit_nm", "must be > 0 and finite", yaw_torque_limit_nm));
  if (!(soft_terminal_weight > 0.0) || !std::isfinite(soft_terminal_weight))
    return Error(FieldError("soft_terminal_weight", "must be > 0 and finite", soft_terminal_weight));
  if (max_iterations < 1) return Error(FieldError("max_iterations", "must be >= 1", max_iterations));
  if (!(feasibility_tolerance > 0.0) || !(feasibility_tolerance < 1e-3))
    return Error(FieldError("feasibility_tolerance", "must be in (0, 1e-3)", feasibility_tolerance));
  return {};
}


Result<std::shared_ptr<const MpcQp>> MpcQp::Create(const DiscreteLinearModel& model, const QuadrotorParams& params,
                                                   const MpcOptions& options) {
  if (Status s = CheckCreateInputs(model, params, options); !s) return s.error();
  std::shared_ptr<MpcQp> qp(new MpcQp());
  qp->model_ = model;
  qp->options_ = options;
  qp->horizon_ = options.horizon;
  qp->hover_thrust_n_ = params.HoverThrustN();
  qp->max_thrust_n_ = options.max_thrust_to_weight * qp->hover_thrust_n_;
  qp->Q_x_ = options.q_x.asDiagonal();
  qp->Q_u_ = options.q_u.asDiagonal();
  Result<MatrixA> Q_f = TerminalWeight(model, qp->Q_x_, qp->Q_u_);
  if (!Q_f) return Q_f.error();
  qp->Q_f_ = *Q_f;
  qp->FactorUnconstrained();
  qp->SizeProblem();
  const std::vector<Eigen::MatrixXd> Gamma = PredictionMatrices(model.A, model.B, qp->horizon_);
  if (Status s = qp->FactorCondensedHessian(Gamma); !s) return s.error();
  qp->BuildRowNormals(Gamma);
  if (options.terminal == TerminalConstraint::kEquality) qp->BuildTerminalCertificate(Gamma);
  if (Status s = qp->FactorInitialWorkingSet(); !s) return s.error();
  return std::shared_ptr<const MpcQp>(std::move(qp));
}

// Riccati factorization of the unconstrained problem (stage k uses P_{k+1}).
void MpcQp::FactorUnconstrained() {
  const int N = horizon_;
  const MatrixA& A = model_.A;
  const MatrixB& B = model_.B;
  K_.resize(N);
  SinvBt_.resize(N);
  PB_.resize(N);
  MatrixA P = Q_f_;
  for (int k = N - 1; k >= 0; --k) {
    const Eigen::Matrix<double, kNx, kNu> PB = P * B;
    const Eigen::Matrix<double, kNu, kNu> S = Q_u_ + B.transpose() * PB;
    const Eigen::LLT<Eigen::Matrix<double, kNu, kNu>> llt(S);
    SinvBt_[k] = llt.solve(B.transpose());
    K_[k] = -SinvBt_[k] * P * A;
    PB_[k] = PB;
    MatrixA P_next = Q_x_ + A.transpose() * P * A + A.transpose() * PB * K_[k];
    P = 0.5 * (P_next + P_next.transpose());
  }
}

// Condensed problem in v = [du_0..du_{N-1} (, slacks)]: x_k = A^k x0 + Gamma_k v.
void MpcQp::SizeProblem() {
  const int N = horizon_;
  const bool soft = options_.terminal == TerminalConstraint::kSoft;
  const bool equality = options_.terminal == TerminalConstraint::kEquality;
  num_inputs_ = kNu * N;
  num_variables_ = num_inputs_ + (soft ? kNx : 0);
  const int terminal_rows = equality ? kNx : soft ? 3 * kNx : 0;
  num_rows_ = (kInputRows + kStateRows) * N + terminal_rows;
}

// Hessian of (1/2) v^T H v: the cost (27) halved, which has the same
// minimizer; J_init_ = L^-T of its Cholesky factor L.
Status MpcQp::FactorCondensedHessian(const std::vector<Eigen::MatrixXd>& Gamma) {
  const int N = horizon_, nu = num_inputs_, nv = num_variables_;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(nv, nv);
  for (int k = 1; k <= N; ++k) {
    const MatrixA& Qk = (k == N) ? Q_f_ : Q_x_;
    H.topLeftCorner(nu, nu) += Gamma[k].transpose() * Qk * Gamma[k];
  }
  for (int k = 0; k < N; ++k) H.block(kNu * k, kNu * k, kNu, kNu) += Q_u_;
  if (options_.terminal == TerminalConstraint::kSoft)
    H.bottomRightCorner(kNx, kNx).diagonal().setConstant(kSlackRegularization);
  H = 0.5 * (H + H.transpose()).eval();
  Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() != Eigen::Success) return InvalidOptions("mpc: condensed Hessian is not positive definite");
  const Eigen::MatrixXd L = llt.matrixL();
  J_init_ = L.transpose().triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(nv, nv));
  return {};
}

// Row normals (columns). Row values g_r = normal^T v - b_r >= 0. Also marks
// the equality rows and lists the initial working set (equality rows or
// slack >= 0).
void MpcQp::BuildRowNormals(const std::vector<Eigen::MatrixXd>& Gamma) {
  const int N = horizon_, nu = num_inputs_, rows = num_rows_;
  normals_ = Eigen::MatrixXd::Zero(num_variables_, rows);
  row_is_equality_.assign(rows, false);
  const Eigen::Vector2d c = options_.TorquePerThrust();
  for (int k = 0; k < N; ++k) {
    const int r0 = kInputRows * k, u0 = kNu * k;
    auto n = [&](int row, int idx, double val) { normals_(u0 + idx, r0 + row) = val; };
    n(0, 3, 1.0);                  // thrust_min:  du3 - (nu_min - mg) >= 0
    n(1, 3, -1.0);                 // thrust_max:  (nu_max - mg) - du3 >= 0
    n(2, 2, 1.0);                  // yaw_torque_min: tau_z + limit >= 0
    n(3, 2, -1.0);                 // yaw_torque_max
    n(4, 0, -1.0), n(4, 3, c[0]);  // roll_torque_upper: k_x (mg + du3) - tau_x >= 0
    n(5, 0, 1.0), n(5, 3, c[0]);   // roll_torque_lower: k_x (mg + du3) + tau_x >= 0
    n(6, 1, -1.0), n(6, 3, c[1]);  // pitch_torque_upper
    n(7, 1, 1.0), n(7, 3, c[1]);   // pitch_torque_lower
  }
  for (int k = 1; k <= N; ++k) {
    const int r0 = kInputRows * N + kStateRows * (k - 1);
    for (int a = 0; a < 3; ++a) {
      normals_.col(r0 + 2 * a).head(nu) = Gamma[k].row(3 + a).transpose();       // alpha + limit >= 0
      normals_.col(r0 + 2 * a + 1).head(nu) = -Gamma[k].row(3 + a).transpose();  // limit - alpha >= 0
    }
  }
  const int t0 = (kInputRows + kStateRows) * N;
  if (options_.terminal == TerminalConstraint::kEquality) {
    for (int i = 0; i < kNx; ++i) {
      normals_.col(t0 + i).head(nu) = Gamma[N].row(i).transpose();
      row_is_equality_[t0 + i] = true;
      initial_active_.push_back(t0 + i);
    }
  }
  if (options_.terminal == TerminalConstraint::kSoft) {
    for (int i = 0; i < kNx; ++i) {
      normals_(nu + i, t0 + 3 * i) = 1.0;                                    // s_i >= 0
      normals_.col(t0 + 3 * i + 1).head(nu) = -Gamma[N].row(i).transpose();  // s_i - e_i >= 0
      normals_(nu + i, t0 + 3 * i + 1) = 1.0;
      normals_.col(t0 + 3 * i + 2).head(nu) = Gamma[N].row(i).transpose();   // s_i + e_i >= 0
      normals_(nu + i, t0 + 3 * i + 2) = 1.0;
      initial_active_.push_back(t0 + 3 * i);
    }
  }
}

// Terminal equality only: the input box and the matrix of the certificate
// in TerminalUnreachable().
void MpcQp::BuildTerminalCertificate(const std::vector<Eigen::MatrixXd>& Gamma) {
  const int N = horizon_, nu = num_inputs_;
  const double hover = hover_thrust_n_;
  box_lo_.resize(nu);
  box_hi_.resize(nu);
  const Eigen::Vector2d tau_xy = max_thrust_n_ * options_.TorquePerThrust();
  for (int k = 0; k < N; ++k) {
    box_lo_.segment<kNu>(kNu * k) << -tau_xy[0], -tau_xy[1], -options_.yaw_torque_limit_nm,
        options_.min_thrust_n - hover;
    box_hi_.segment<kNu>(kNu * k) << tau_xy[0], tau_xy[1], options_.yaw_torque_limit_nm, max_thrust_n_ - hover;
  }
  gamma_N_ = Gamma[N];
  const Eigen::VectorXd half = 0.5 * (box_hi_ - box_lo_);
  const Eigen::MatrixXd M = Gamma[N] * half.cwiseAbs2().asDiagonal() * Gamma[N].transpose();
  certificate_inverse_ = M.ldlt().solve(MatrixA::Identity());
}

// Factor the initial working set once: its normals do not depend on x0.
Status MpcQp::FactorInitialWorkingSet() {
  const int nv = num_variables_;
  R_init_ = Eigen::MatrixXd::Zero(nv, nv);
  Eigen::VectorXd d(nv);
  int q = 0;
  for (int row : initial_active_) {
    d.noalias() = J_init_.transpose() * normals_.col(row);
    AddToFactor(J_init_, R_init_, d, q);
    ++q;
  }
  num_initial_active_ = q;
  for (int i = 0; i < q; ++i) {
    if (!(std::abs(R_init_(i, i)) > 1e-12))
      return InvalidOptions("mpc: terminal equality rows are linearly dependent (is (A, B) controllable in N steps?)");
  }
  return {};
}

MpcWorkspace::MpcWorkspace(const MpcQp& qp) {
  const int nv = qp.num_variables_, rows = qp.num_rows_, N = qp.horizon_;
  J_.resize(nv, nv);
  R_.resize(nv, nv);
  v_.resize(nv);
  z_.resize(nv);
  d_.resize(nv);
  r_.resize(nv);
  multipliers_.resize(nv);
  row_values_.resize(rows);
  active_.resize(nv);
  in_working_set_.assign(rows, 0);
  predicted_.assign(rows, 0);
  previous_active_.assign(rows, 0);
  x_scratch_.resize(N + 1);
  p_.resize(N + 1);
  solution_.x.resize(N + 1);
  solution_.du.resize(N);
  solution_.active.reserve(nv);
}

ConstraintKind MpcQp::RowKind(int row, int* stage, int* component) const {
  const int N = horizon_;
  int st = 0, comp = 0;
  ConstraintKind kind;
  if (row < kInputRows * N) {
    st = row / kInputRows;
    static constexpr ConstraintKind kInputKinds[kInputRows] = {
        ConstraintKind::kThrustMin,        ConstraintKind::kThrustMax,        ConstraintKind::kYawTorqueMin,
        ConstraintKind::kYawTorqueMax,     ConstraintKind::kRollTorqueUpper,  ConstraintKind::kRollTorqueLower,
        ConstraintKind::kPitchTorqueUpper, ConstraintKind::kPitchTorqueLower};
    kind = kInputKinds[row % kInputRows];
  } else if (row < (kInputRows + kStateRows) * N) {
    const int rr = row - kInputRows * N;
    st = rr / kStateRows + 1;
    static constexpr ConstraintKind kStateKinds[kStateRows] = {ConstraintKind::kRollMin,  ConstraintKind::kRollMax,
                                                               ConstraintKind::kPitchMin, ConstraintKind::kPitchMax,
                                                               ConstraintKind::kYawMin,   ConstraintKind::kYawMax};
    kind = kStateKinds[rr % kStateRows];
  } else {
    const int rr = row - (kInputRows + kStateRows) * N;
    st = N;
    if (options_.terminal == TerminalConstraint::kEquality) {
      kind = ConstraintKind::kTerminalEquality;
      comp = rr;
    } else {
      static constexpr ConstraintKind kSoftKinds[3] = {ConstraintKind::kSlackNonnegative, ConstraintKind::kSlackUpper,
                                                       ConstraintKind::kSlackLower};
      kind = kSoftKinds[rr % 3];
      comp = rr / 3;
    }
  }
  if (stage) *stage = st;
  if (component) *component = comp;
  return kind;
}

bool MpcQp::RowIsEquality(int row) const { return row_is_equality_[row]; }

}  // namespace servobench::controllers
