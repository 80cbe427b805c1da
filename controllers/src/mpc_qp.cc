#include "servobench/controllers/mpc_qp.h"

#include <chrono>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Jacobi>

#include "field_error.h"
#include "servobench/controllers/riccati.h"

namespace servobench::controllers {
namespace {

constexpr int kInputRows = 8;  // per stage k = 0..N-1
constexpr int kStateRows = 6;  // per stage k = 1..N
constexpr double kInf = std::numeric_limits<double>::infinity();
// Quadratic regularization of the soft-terminal slacks (G-I needs a strictly
// convex problem); negligible next to the L1 weight rho.
constexpr double kSlackRegularization = 1e-6;

// Options are reported under their scenario section, `mpc.`.
template <typename T>
std::string FieldError(std::string_view field, std::string_view reason, const T& value) {
  return internal::FieldError("mpc." + std::string(field), reason, value);
}

// Givens rotations are Eigen's: makeGivens(p, q, &r) gives G with
// G^T [p; q] = [r; 0], and J <- J G rotates J^T n (= d) the same way, so
// J^T N_active = [R; 0] is kept while J J^T = H^-1 is unchanged.

// Appends the row with d = J^T n (n the row's normal) to the factorization
// J^T N_active = [R; 0] of size q, rotating columns q..end of J.
void AddToFactor(Eigen::MatrixXd& J, Eigen::MatrixXd& R, Eigen::VectorXd& d, int q) {
  const Eigen::Index n = J.cols();
  Eigen::JacobiRotation<double> G;
  for (Eigen::Index i = n - 1; i > q; --i) {
    if (d[i] == 0.0) continue;
    G.makeGivens(d[i - 1], d[i], &d[i - 1]);
    d[i] = 0.0;
    J.applyOnTheRight(i - 1, i, G);
  }
  R.col(q).head(q + 1) = d.head(q + 1);
}

// Removes working-set position l of q, restoring R to triangular form.
void DropFromFactor(Eigen::MatrixXd& J, Eigen::MatrixXd& R, int l, int q) {
  for (int j = l; j < q - 1; ++j) R.col(j).head(j + 2) = R.col(j + 1).head(j + 2);
  R.col(q - 1).head(q).setZero();
  Eigen::JacobiRotation<double> G;
  for (int j = l; j < q - 1; ++j) {
    G.makeGivens(R(j, j), R(j + 1, j), &R(j, j));
    R(j + 1, j) = 0.0;
    R.block(j, j + 1, 2, q - 2 - j).applyOnTheLeft(0, 1, G.adjoint());
    J.applyOnTheRight(j, j + 1, G);
  }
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

std::optional<std::string> MpcOptions::Validate() const {
  if (horizon < 1 || horizon > 1000) return FieldError("horizon", "must be in [1, 1000]", horizon);
  for (int i = 0; i < kNx; ++i) {
    if (!(q_x[i] > 0.0) || !std::isfinite(q_x[i]))
      return FieldError("q_x[" + std::to_string(i) + "]", "must be > 0 and finite (Q_x positive definite)", q_x[i]);
  }
  for (int i = 0; i < kNu; ++i) {
    if (!(q_u[i] > 0.0) || !std::isfinite(q_u[i]))
      return FieldError("q_u[" + std::to_string(i) + "]", "must be > 0 and finite (Q_u positive definite)", q_u[i]);
  }
  if (!(tilt_limit_rad > 0.0) || !(tilt_limit_rad < 1.5))
    return FieldError("tilt_limit_rad", "must be in (0, 1.5)", tilt_limit_rad);
  if (!(yaw_limit_rad > 0.0) || !std::isfinite(yaw_limit_rad))
    return FieldError("yaw_limit_rad", "must be > 0 and finite", yaw_limit_rad);
  if (!(min_thrust_n >= 0.0) || !std::isfinite(min_thrust_n))
    return FieldError("min_thrust_n", "must be >= 0 and finite", min_thrust_n);
  if (!(max_thrust_to_weight > 1.0) || !std::isfinite(max_thrust_to_weight))
    return FieldError("max_thrust_to_weight", "must be > 1 (the vehicle must be able to hover)", max_thrust_to_weight);
  if (!(arm_length_m > 0.0) || !std::isfinite(arm_length_m))
    return FieldError("arm_length_m", "must be > 0 and finite", arm_length_m);
  if (!(yaw_torque_limit_nm > 0.0) || !std::isfinite(yaw_torque_limit_nm))
    return FieldError("yaw_torque_limit_nm", "must be > 0 and finite", yaw_torque_limit_nm);
  if (!(soft_terminal_weight > 0.0) || !std::isfinite(soft_terminal_weight))
    return FieldError("soft_terminal_weight", "must be > 0 and finite", soft_terminal_weight);
  if (max_iterations < 1) return FieldError("max_iterations", "must be >= 1", max_iterations);
  if (!(feasibility_tolerance > 0.0) || !(feasibility_tolerance < 1e-3))
    return FieldError("feasibility_tolerance", "must be in (0, 1e-3)", feasibility_tolerance);
  return std::nullopt;
}

std::shared_ptr<const MpcQp> MpcQp::Create(const DiscreteLinearModel& model, const QuadrotorParams& params,
                                           const MpcOptions& options, std::string* error, SetupFailure* failure) {
  auto fail = [&](std::string message,
                  SetupFailure why = SetupFailure::kInvalidOptions) -> std::shared_ptr<const MpcQp> {
    if (error) *error = std::move(message);
    if (failure) *failure = why;
    return nullptr;
  };
  if (auto e = options.Validate()) return fail(*e);
  if (auto e = params.Validate()) return fail(*e);
  if (!model.A.allFinite() || !model.B.allFinite()) return fail("model: A or B is not finite");
  const double hover = params.HoverThrustN();
  if (options.min_thrust_n >= hover)
    return fail(FieldError("min_thrust_n", "must be below the hover thrust m g", options.min_thrust_n));

  std::shared_ptr<MpcQp> qp(new MpcQp());
  qp->model_ = model;
  qp->options_ = options;
  const int N = options.horizon;
  qp->horizon_ = N;
  qp->hover_thrust_n_ = hover;
  qp->max_thrust_n_ = options.max_thrust_to_weight * hover;
  qp->Q_x_ = options.q_x.asDiagonal();
  qp->Q_u_ = options.q_u.asDiagonal();
  const MatrixA& A = model.A;
  const MatrixB& B = model.B;

  const DareResult dare = SolveDare(A, B, qp->Q_x_, qp->Q_u_);
  if (dare.status != DareResult::Status::kConverged || dare.relative_residual > 1e-9)
    return fail("mpc: terminal weight Q_f from the Riccati equation (26) did not converge: " +
                (dare.message.empty() ? "relative residual " + std::to_string(dare.relative_residual) +
                                            " > 1e-9 (an ill-conditioned model, e.g. an inertia near singular)"
                                      : dare.message),
                SetupFailure::kIllConditioned);
  qp->Q_f_ = 0.5 * (dare.P + dare.P.transpose());

  // Riccati factorization of the unconstrained problem (stage k uses P_{k+1}).
  qp->K_.resize(N);
  qp->SinvBt_.resize(N);
  qp->PB_.resize(N);
  MatrixA P = qp->Q_f_;
  for (int k = N - 1; k >= 0; --k) {
    const Eigen::Matrix<double, kNx, kNu> PB = P * B;
    const Eigen::Matrix<double, kNu, kNu> S = qp->Q_u_ + B.transpose() * PB;
    const Eigen::LLT<Eigen::Matrix<double, kNu, kNu>> llt(S);
    qp->SinvBt_[k] = llt.solve(B.transpose());
    qp->K_[k] = -qp->SinvBt_[k] * P * A;
    qp->PB_[k] = PB;
    MatrixA P_next = qp->Q_x_ + A.transpose() * P * A + A.transpose() * PB * qp->K_[k];
    P = 0.5 * (P_next + P_next.transpose());
  }

  // Condensed problem in v = [du_0..du_{N-1} (, slacks)]: x_k = A^k x0 + Gamma_k v.
  const int nu = kNu * N;
  const bool soft = options.terminal == TerminalConstraint::kSoft;
  const bool equality = options.terminal == TerminalConstraint::kEquality;
  const int nv = nu + (soft ? kNx : 0);
  qp->num_inputs_ = nu;
  qp->num_variables_ = nv;
  const int terminal_rows = equality ? kNx : soft ? 3 * kNx : 0;
  const int rows = (kInputRows + kStateRows) * N + terminal_rows;
  qp->num_rows_ = rows;

  std::vector<Eigen::MatrixXd> Gamma(N + 1, Eigen::MatrixXd::Zero(kNx, nu));
  for (int k = 1; k <= N; ++k) {
    Gamma[k].leftCols(kNu * (k - 1)) = A * Gamma[k - 1].leftCols(kNu * (k - 1));
    Gamma[k].middleCols(kNu * (k - 1), kNu) = B;
  }
  // Hessian of (1/2) v^T H v: the cost (27) halved, which has the same minimizer.
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(nv, nv);
  for (int k = 1; k <= N; ++k) {
    const MatrixA& Qk = (k == N) ? qp->Q_f_ : qp->Q_x_;
    H.topLeftCorner(nu, nu) += Gamma[k].transpose() * Qk * Gamma[k];
  }
  for (int k = 0; k < N; ++k) H.block(kNu * k, kNu * k, kNu, kNu) += qp->Q_u_;
  if (soft) H.bottomRightCorner(kNx, kNx).diagonal().setConstant(kSlackRegularization);
  H = 0.5 * (H + H.transpose()).eval();
  Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() != Eigen::Success) return fail("mpc: condensed Hessian is not positive definite");
  // J = L^-T.
  const Eigen::MatrixXd L = llt.matrixL();
  qp->J_init_ = L.transpose().triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(nv, nv));

  // Row normals (columns). Row values g_r = normal^T v - b_r >= 0.
  qp->normals_ = Eigen::MatrixXd::Zero(nv, rows);
  qp->row_is_equality_.assign(rows, false);
  const double c = options.arm_length_m / 4.0;
  for (int k = 0; k < N; ++k) {
    const int r0 = kInputRows * k, u0 = kNu * k;
    auto n = [&](int row, int idx, double val) { qp->normals_(u0 + idx, r0 + row) = val; };
    n(0, 3, 1.0);                  // thrust_min:  du3 - (nu_min - mg) >= 0
    n(1, 3, -1.0);                 // thrust_max:  (nu_max - mg) - du3 >= 0
    n(2, 2, 1.0);                  // yaw_torque_min: tau_z + limit >= 0
    n(3, 2, -1.0);                 // yaw_torque_max
    n(4, 0, -1.0), n(4, 3, c);     // roll_torque_upper: c (mg + du3) - tau_x >= 0
    n(5, 0, 1.0), n(5, 3, c);      // roll_torque_lower: c (mg + du3) + tau_x >= 0
    n(6, 1, -1.0), n(6, 3, c);     // pitch_torque_upper
    n(7, 1, 1.0), n(7, 3, c);      // pitch_torque_lower
  }
  for (int k = 1; k <= N; ++k) {
    const int r0 = kInputRows * N + kStateRows * (k - 1);
    for (int a = 0; a < 3; ++a) {
      qp->normals_.col(r0 + 2 * a).head(nu) = Gamma[k].row(3 + a).transpose();       // alpha + limit >= 0
      qp->normals_.col(r0 + 2 * a + 1).head(nu) = -Gamma[k].row(3 + a).transpose();  // limit - alpha >= 0
    }
  }
  const int t0 = (kInputRows + kStateRows) * N;
  if (equality) {
    for (int i = 0; i < kNx; ++i) {
      qp->normals_.col(t0 + i).head(nu) = Gamma[N].row(i).transpose();
      qp->row_is_equality_[t0 + i] = true;
      qp->initial_active_.push_back(t0 + i);
    }
  }
  if (soft) {
    for (int i = 0; i < kNx; ++i) {
      qp->normals_(nu + i, t0 + 3 * i) = 1.0;                                    // s_i >= 0
      qp->normals_.col(t0 + 3 * i + 1).head(nu) = -Gamma[N].row(i).transpose();  // s_i - e_i >= 0
      qp->normals_(nu + i, t0 + 3 * i + 1) = 1.0;
      qp->normals_.col(t0 + 3 * i + 2).head(nu) = Gamma[N].row(i).transpose();   // s_i + e_i >= 0
      qp->normals_(nu + i, t0 + 3 * i + 2) = 1.0;
      qp->initial_active_.push_back(t0 + 3 * i);
    }
  }
  if (equality) {
    // Box of the inputs for the certificate in TerminalUnreachable().
    qp->box_lo_.resize(nu);
    qp->box_hi_.resize(nu);
    const double tau_xy = qp->max_thrust_n_ * c;
    for (int k = 0; k < N; ++k) {
      qp->box_lo_.segment<kNu>(kNu * k) << -tau_xy, -tau_xy, -options.yaw_torque_limit_nm, options.min_thrust_n - hover;
      qp->box_hi_.segment<kNu>(kNu * k) << tau_xy, tau_xy, options.yaw_torque_limit_nm, qp->max_thrust_n_ - hover;
    }
    qp->gamma_N_ = Gamma[N];
    const Eigen::VectorXd half = 0.5 * (qp->box_hi_ - qp->box_lo_);
    const Eigen::MatrixXd M = Gamma[N] * half.cwiseAbs2().asDiagonal() * Gamma[N].transpose();
    qp->certificate_inverse_ = M.ldlt().solve(MatrixA::Identity());
  }
  // Factor the initial working set once: its normals do not depend on x0.
  qp->R_init_ = Eigen::MatrixXd::Zero(nv, nv);
  Eigen::VectorXd d(nv);
  int q = 0;
  for (int row : qp->initial_active_) {
    d.noalias() = qp->J_init_.transpose() * qp->normals_.col(row);
    AddToFactor(qp->J_init_, qp->R_init_, d, q);
    ++q;
  }
  qp->num_initial_active_ = q;
  for (int i = 0; i < q; ++i) {
    if (!(std::abs(qp->R_init_(i, i)) > 1e-12))
      return fail("mpc: terminal equality rows are linearly dependent (is (A, B) controllable in N steps?)");
  }
  return qp;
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

void MpcQp::RowValues(const State& x0, const Eigen::VectorXd& v, std::span<const State> x_ref,
                      MpcWorkspace& ws) const {
  const int N = horizon_;
  const MatrixA& A = model_.A;
  const MatrixB& B = model_.B;
  const double mg = hover_thrust_n_;
  const double c = options_.arm_length_m / 4.0;
  const double tilt = options_.tilt_limit_rad, yaw = options_.yaw_limit_rad;
  std::vector<State>& x = ws.x_scratch_;
  Eigen::VectorXd& g = ws.row_values_;
  x[0] = x0;
  for (int k = 0; k < N; ++k) {
    const Input du = v.segment<kNu>(kNu * k);
    const double thrust = mg + du[3];
    double* gr = g.data() + kInputRows * k;
    gr[0] = thrust - options_.min_thrust_n;
    gr[1] = max_thrust_n_ - thrust;
    gr[2] = du[2] + options_.yaw_torque_limit_nm;
    gr[3] = options_.yaw_torque_limit_nm - du[2];
    gr[4] = c * thrust - du[0];
    gr[5] = c * thrust + du[0];
    gr[6] = c * thrust - du[1];
    gr[7] = c * thrust + du[1];
    x[k + 1].noalias() = A * x[k] + B * du;
    double* gs = g.data() + kInputRows * N + kStateRows * k;
    const State& xk = x[k + 1];
    gs[0] = xk[3] + tilt;
    gs[1] = tilt - xk[3];
    gs[2] = xk[4] + tilt;
    gs[3] = tilt - xk[4];
    gs[4] = xk[5] + yaw;
    gs[5] = yaw - xk[5];
  }
  const int t0 = (kInputRows + kStateRows) * N;
  const State& r_N = x_ref.size() == 1 ? x_ref[0] : x_ref[N];
  if (options_.terminal == TerminalConstraint::kEquality) {
    for (int i = 0; i < kNx; ++i) g[t0 + i] = x[N][i] - r_N[i];
  } else if (options_.terminal == TerminalConstraint::kSoft) {
    for (int i = 0; i < kNx; ++i) {
      const double s = v[num_inputs_ + i], e = x[N][i] - r_N[i];
      g[t0 + 3 * i] = s;
      g[t0 + 3 * i + 1] = s - e;
      g[t0 + 3 * i + 2] = s + e;
    }
  }
}

bool MpcQp::TerminalUnreachable(const Eigen::VectorXd& v, MpcWorkspace& ws) const {
  const int N = horizon_, t0 = (kInputRows + kStateRows) * N;
  // Row values g = x_N(v) - x*_N = Gamma_N v - b.
  State b = gamma_N_ * v.head(num_inputs_);
  for (int i = 0; i < kNx; ++i) b[i] -= ws.row_values_[t0 + i];
  const State y = certificate_inverse_ * b;
  const double demand = y.dot(b);
  auto c = ws.z_.head(num_inputs_);
  c.noalias() = gamma_N_.transpose() * y;
  double reach = 0.0, scale = 0.0;
  for (int j = 0; j < num_inputs_; ++j) {
    reach += c[j] > 0.0 ? c[j] * box_hi_[j] : c[j] * box_lo_[j];
    scale += std::abs(c[j]) * std::max(std::abs(box_hi_[j]), std::abs(box_lo_[j]));
  }
  return demand > reach + 1e-9 * (1.0 + scale);
}

const MpcSolution& MpcQp::Solve(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws) const {
  const auto start = std::chrono::steady_clock::now();
  MpcSolution& sol = ws.solution_;
  const int N = horizon_, nv = num_variables_, rows = num_rows_;
  const MatrixA& A = model_.A;
  const MatrixB& B = model_.B;
  sol.iterations = 0;
  sol.message = {};
  sol.active.clear();
  auto finish = [&](MpcSolution::Status status, std::string_view message) -> const MpcSolution& {
    sol.status = status;
    sol.message = message;
    sol.solve_time_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
    return sol;
  };
  if (x_ref.size() != 1 && x_ref.size() != static_cast<size_t>(N + 1))
    return finish(MpcSolution::Status::kNumericalError, "x_ref must hold 1 or N + 1 states");
  bool finite = x0.allFinite();
  for (const State& r : x_ref) finite = finite && r.allFinite();
  if (!finite) return finish(MpcSolution::Status::kNumericalError, "x0 or x_ref is not finite");
  auto ref = [&](int k) -> const State& { return x_ref.size() == 1 ? x_ref[0] : x_ref[k]; };

  // 1. Unconstrained optimum from the precomputed Riccati factorization.
  std::vector<State>& p = ws.p_;
  Eigen::VectorXd& v = ws.v_;
  p[N].noalias() = -Q_f_ * ref(N);
  for (int k = N - 1; k >= 0; --k) {
    const Input kff = -SinvBt_[k] * p[k + 1];
    const State t = p[k + 1] + PB_[k] * kff;
    p[k].noalias() = A.transpose() * t;
    if (k > 0) p[k].noalias() -= Q_x_ * ref(k);
    v.segment<kNu>(kNu * k) = kff;  // feedforward, completed in the forward pass
  }
  {
    State xk = x0;
    for (int k = 0; k < N; ++k) {
      const Input du = K_[k] * xk + v.segment<kNu>(kNu * k);
      v.segment<kNu>(kNu * k) = du;
      xk = A * xk + B * du;
    }
  }
  if (nv > num_inputs_) v.tail(nv - num_inputs_).setZero();  // slacks start at 0 with s >= 0 active

  // 2. Initial working set (terminal equality rows or slack >= 0).
  // The factor J (nv x nv) is copied from the setup's only when the first
  // row enters the working set: the common unconstrained solve stays O(N).
  int q = num_initial_active_;
  bool factor_copied = false;
  for (int i = 0; i < q; ++i) ws.R_.col(i).head(q) = R_init_.col(i).head(q);
  std::fill(ws.in_working_set_.begin(), ws.in_working_set_.end(), 0);
  for (int i = 0; i < q; ++i) {
    ws.active_[i] = initial_active_[i];
    ws.in_working_set_[initial_active_[i]] = 1;
  }
  Eigen::VectorXd& u = ws.multipliers_;
  if (options_.terminal == TerminalConstraint::kEquality) {
    RowValues(x0, v, x_ref, ws);
    // Farkas certificate on a relaxation: the terminal equality needs
    // Gamma_N du = b with b = x*_N - A^N x0. Relax the inputs to their box
    // (|tau_xy| <= nu_max a_l / 4, thrust and yaw-torque boxes; tilt rows
    // dropped). For any y, y^T b <= max_{du in box} (Gamma_N^T y)^T du is
    // necessary; with y the box-weighted least-squares multiplier of b its
    // failure proves infeasibility in O(N), before any active-set work.
    if (TerminalUnreachable(v, ws)) {
      sol.iterations = 0;
      for (int k = 0; k <= N; ++k) sol.x[k] = ws.x_scratch_[k];
      for (int k = 0; k < N; ++k) sol.du[k] = v.segment<kNu>(kNu * k);
      sol.objective = 0.0;
      sol.terminal_violation = (ws.x_scratch_[N] - ref(N)).cwiseAbs().maxCoeff();
      ws.has_previous_ = false;
      return finish(MpcSolution::Status::kInfeasible,
                    "terminal equality unreachable within the input bounds (Farkas certificate)");
    }
    // Minimizer on {x_N = x*_N}: v += J1 R^-T delta, multipliers R^-1 R^-T delta.
    auto delta = ws.r_.head(q);
    for (int i = 0; i < q; ++i) delta[i] = -ws.row_values_[initial_active_[i]];
    ws.R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().transpose().solveInPlace(delta);
    v.noalias() += J_init_.leftCols(q) * delta;
    ws.R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(delta);
    u.head(q) = delta;
  } else if (options_.terminal == TerminalConstraint::kSoft) {
    // Gradient of the halved cost in s at s = 0 is rho / 2: that is the
    // multiplier of s >= 0, and the only place the L1 weight enters.
    u.head(q).setConstant(0.5 * options_.soft_terminal_weight);
  }

  // Warm start: rows active in the previous solution, shifted one stage.
  std::fill(ws.predicted_.begin(), ws.predicted_.end(), 0);
  if (options_.warm_start && ws.has_previous_) {
    for (int k = 1; k < N; ++k) {
      for (int i = 0; i < kInputRows; ++i) ws.predicted_[kInputRows * (k - 1) + i] = ws.previous_active_[kInputRows * k + i];
    }
    const int s0 = kInputRows * N;
    for (int k = 2; k <= N; ++k) {
      for (int i = 0; i < kStateRows; ++i)
        ws.predicted_[s0 + kStateRows * (k - 2) + i] = ws.previous_active_[s0 + kStateRows * (k - 1) + i];
    }
    for (int r = (kInputRows + kStateRows) * N; r < rows; ++r) ws.predicted_[r] = ws.previous_active_[r];
  }

  // 3. Dual active-set iterations (Goldfarb-Idnani).
  const double tol = options_.feasibility_tolerance;
  Eigen::VectorXd& z = ws.z_;
  Eigen::VectorXd& d = ws.d_;
  Eigen::VectorXd& rr = ws.r_;
  MpcSolution::Status status = MpcSolution::Status::kSolved;
  std::string_view message;
  bool rows_current = false;  // row values and rollout belong to the final v
  for (;;) {
    RowValues(x0, v, x_ref, ws);
    int p_row = -1;
    double worst = -tol, worst_predicted = -tol;
    int p_pred = -1;
    for (int r = 0; r < rows; ++r) {
      if (ws.in_working_set_[r]) continue;
      const double g = ws.row_values_[r];
      if (g < worst) worst = g, p_row = r;
      if (ws.predicted_[r] && g < worst_predicted) worst_predicted = g, p_pred = r;
    }
    if (p_pred >= 0) p_row = p_pred;
    if (p_row < 0) {  // primal feasible and dual feasible: optimal
      rows_current = true;
      break;
    }
    double g_p = ws.row_values_[p_row];
    if (!factor_copied) {
      ws.J_ = J_init_;
      factor_copied = true;
    }
    const auto n_p = normals_.col(p_row);
    double u_plus = 0.0;
    bool added = false;
    while (!added) {
      if (sol.iterations >= options_.max_iterations) {
        status = MpcSolution::Status::kMaxIterations;
        message = "active-set iteration limit reached";
        break;
      }
      d.noalias() = ws.J_.transpose() * n_p;
      z.noalias() = ws.J_.rightCols(nv - q) * d.tail(nv - q);
      rr.head(q) = d.head(q);
      ws.R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(rr.head(q));
      double t1 = kInf;
      int l = -1;
      for (int j = 0; j < q; ++j) {
        if (row_is_equality_[ws.active_[j]] || !(rr[j] > 0.0)) continue;
        const double ratio = u[j] / rr[j];
        if (ratio < t1) t1 = ratio, l = j;
      }
      const double ztn = z.dot(n_p);
      const double t2 = ztn > 1e-20 * d.squaredNorm() ? -g_p / ztn : kInf;
      if (t1 == kInf && t2 == kInf) {
        status = MpcSolution::Status::kInfeasible;
        message = "the constraints admit no solution (dual step unbounded)";
        break;
      }
      const double t = std::min(t1, t2);
      if (t2 < kInf) {
        v.noalias() += t * z;
        g_p += t * ztn;
      }
      u.head(q).noalias() -= t * rr.head(q);
      u_plus += t;
      ++sol.iterations;
      if (t2 <= t1) {
        AddToFactor(ws.J_, ws.R_, d, q);
        ws.active_[q] = p_row;
        u[q] = u_plus;
        ws.in_working_set_[p_row] = 1;
        ++q;
        added = true;
      } else {
        ws.in_working_set_[ws.active_[l]] = 0;
        DropFromFactor(ws.J_, ws.R_, l, q);
        for (int j = l; j < q - 1; ++j) {
          ws.active_[j] = ws.active_[j + 1];
          u[j] = u[j + 1];
        }
        --q;
      }
    }
    if (status != MpcSolution::Status::kSolved) break;
  }

  // 4. Trajectory, objective, active set.
  if (!rows_current) RowValues(x0, v, x_ref, ws);
  const std::vector<State>& x = ws.x_scratch_;
  double objective = 0.0;
  for (int k = 0; k <= N; ++k) {
    sol.x[k] = x[k];
    const State e = x[k] - ref(k);
    if (k == N) {
      objective += e.dot(Q_f_ * e);
    } else {
      sol.du[k] = v.segment<kNu>(kNu * k);
      objective += e.dot(Q_x_ * e) + sol.du[k].dot(Q_u_ * sol.du[k]);
    }
  }
  if (options_.terminal == TerminalConstraint::kSoft) objective += options_.soft_terminal_weight * v.tail(kNx).sum();
  sol.objective = objective;
  sol.terminal_violation = (x[N] - ref(N)).cwiseAbs().maxCoeff();
  std::fill(ws.previous_active_.begin(), ws.previous_active_.end(), 0);
  for (int j = 0; j < q; ++j) {
    int stage, component;
    const ConstraintKind kind = RowKind(ws.active_[j], &stage, &component);
    // G-I multipliers belong to (1/2) of the cost (27); report them for (27).
    sol.active.push_back({kind, stage, component, 2.0 * u[j]});
    ws.previous_active_[ws.active_[j]] = 1;
  }
  // Only an optimal working set predicts the next one (measured: seeding
  // the next solve with an infeasibility certificate costs iterations).
  ws.has_previous_ = status == MpcSolution::Status::kSolved;
  if (status == MpcSolution::Status::kSolved && !v.allFinite()) {
    status = MpcSolution::Status::kNumericalError;
    message = "non-finite iterate";
  }
  return finish(status, message);
}

}  // namespace servobench::controllers
