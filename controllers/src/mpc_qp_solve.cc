// MpcQp::Solve(): the Riccati pass for the unconstrained optimum, then, only
// if a row is violated, the dual active-set method of Goldfarb & Idnani on
// the condensed problem. The setup it relies on is in mpc_qp_setup.cc.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <span>
#include <string_view>
#include <vector>

#include "mpc_qp_internal.h"
#include "servobench/controllers/mpc_qp.h"

namespace servobench::controllers {
namespace {

using internal::AddToFactor;
using internal::DropFromFactor;
using internal::kInputRows;
using internal::kStateRows;

constexpr double kInf = std::numeric_limits<double>::infinity();

// x*_k: the one reference held over the horizon, or the k-th of N + 1.
const State& RefAt(std::span<const State> x_ref, int k) { return x_ref.size() == 1 ? x_ref[0] : x_ref[k]; }

const MpcSolution& Finish(MpcSolution& sol, MpcSolution::Status status, std::string_view message,
                          std::chrono::steady_clock::time_point start) {
  sol.status = status;
  sol.message = message;
  sol.solve_time_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  return sol;
}

}  // namespace

// The working set of one solve and how the solve ended.
struct MpcQp::ActiveSetState {
  int q = 0;                   // rows in the working set (ws.active_[0..q))
  bool factor_copied = false;  // ws.J_ holds a copy of J_init_
  MpcSolution::Status status = MpcSolution::Status::kSolved;
  std::string_view message;
  bool rows_current = false;  // row values and rollout belong to the final v
};

void MpcQp::RowValues(const State& x0, const Eigen::VectorXd& v, std::span<const State> x_ref,
                      MpcWorkspace& ws) const {
  const int N = horizon_;
  const MatrixA& A = model_.A;
  const MatrixB& B = model_.B;
  const double mg = hover_thrust_n_;
  const Eigen::Vector2d c = options_.TorquePerThrust();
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
    gr[4] = c[0] * thrust - du[0];
    gr[5] = c[0] * thrust + du[0];
    gr[6] = c[1] * thrust - du[1];
    gr[7] = c[1] * thrust + du[1];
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
  const int N = horizon_;
  sol.iterations = 0;
  sol.message = {};
  sol.active.clear();
  if (x_ref.size() != 1 && x_ref.size() != static_cast<size_t>(N + 1))
    return Finish(sol, MpcSolution::Status::kNumericalError, "x_ref must hold 1 or N + 1 states", start);
  bool finite = x0.allFinite();
  for (const State& r : x_ref) finite = finite && r.allFinite();
  if (!finite) return Finish(sol, MpcSolution::Status::kNumericalError, "x0 or x_ref is not finite", start);

  UnconstrainedOptimum(x0, x_ref, ws);
  ActiveSetState state;
  if (!InitialWorkingSet(x0, x_ref, ws, state)) {
    return Finish(sol, MpcSolution::Status::kInfeasible,
                  "terminal equality unreachable within the input bounds (Farkas certificate)", start);
  }
  PredictWorkingSet(ws);
  DualActiveSet(x0, x_ref, ws, state);
  ReportSolution(x0, x_ref, ws, state);
  return Finish(sol, state.status, state.message, start);
}

// 1. Unconstrained optimum from the precomputed Riccati factorization.
void MpcQp::UnconstrainedOptimum(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws) const {
  const int N = horizon_, nv = num_variables_;
  const MatrixA& A = model_.A;
  const MatrixB& B = model_.B;
  std::vector<State>& p = ws.p_;
  Eigen::VectorXd& v = ws.v_;
  p[N].noalias() = -Q_f_ * RefAt(x_ref, N);
  for (int k = N - 1; k >= 0; --k) {
    const Input kff = -SinvBt_[k] * p[k + 1];
    const State t = p[k + 1] + PB_[k] * kff;
    p[k].noalias() = A.transpose() * t;
    if (k > 0) p[k].noalias() -= Q_x_ * RefAt(x_ref, k);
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
}

// 2. Initial working set (terminal equality rows or slack >= 0).
// The factor J (nv x nv) is copied from the setup's only when the first
// row enters the working set: the common unconstrained solve stays O(N).
bool MpcQp::InitialWorkingSet(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws,
                              ActiveSetState& state) const {
  const int N = horizon_;
  Eigen::VectorXd& v = ws.v_;
  int& q = state.q;
  q = num_initial_active_;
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
    // (|tau_x|, |tau_y| <= nu_max k_x, k_y, thrust and yaw-torque boxes; tilt rows
    // dropped). For any y, y^T b <= max_{du in box} (Gamma_N^T y)^T du is
    // necessary; with y the box-weighted least-squares multiplier of b its
    // failure proves infeasibility in O(N), before any active-set work.
    if (TerminalUnreachable(v, ws)) {
      MpcSolution& sol = ws.solution_;
      sol.iterations = 0;
      for (int k = 0; k <= N; ++k) sol.x[k] = ws.x_scratch_[k];
      for (int k = 0; k < N; ++k) sol.du[k] = v.segment<kNu>(kNu * k);
      sol.objective = 0.0;
      sol.terminal_violation = (ws.x_scratch_[N] - RefAt(x_ref, N)).cwiseAbs().maxCoeff();
      ws.has_previous_ = false;
      return false;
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
  return true;
}

// Warm start: rows active in the previous solution, shifted one stage.
void MpcQp::PredictWorkingSet(MpcWorkspace& ws) const {
  const int N = horizon_, rows = num_rows_;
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
}

// 3. Dual active-set iterations (Goldfarb-Idnani): add the most violated
// row (a predicted one first) until none is violated.
void MpcQp::DualActiveSet(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws,
                          ActiveSetState& state) const {
  const int rows = num_rows_;
  const double tol = options_.feasibility_tolerance;
  for (;;) {
    RowValues(x0, ws.v_, x_ref, ws);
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
      state.rows_current = true;
      break;
    }
    if (!state.factor_copied) {
      ws.J_ = J_init_;
      state.factor_copied = true;
    }
    AddViolatedRow(p_row, ws, state);
    if (state.status != MpcSolution::Status::kSolved) break;
  }
}

// The largest dual step that keeps the multipliers of the working set's
// inequality rows >= 0 (the G-I partial step t1, kInf if none limits it),
// and the position *l of the row that limits it (-1 if none).
double MpcQp::PartialStepLength(const MpcWorkspace& ws, int q, int* l) const {
  const Eigen::VectorXd& u = ws.multipliers_;
  const Eigen::VectorXd& rr = ws.r_;
  double t1 = kInf;
  for (int j = 0; j < q; ++j) {
    if (row_is_equality_[ws.active_[j]] || !(rr[j] > 0.0)) continue;
    const double ratio = u[j] / rr[j];
    if (ratio < t1) t1 = ratio, *l = j;
  }
  return t1;
}

// One G-I step sequence: full steps add p_row; partial steps drop the
// blocking row of the working set and retry.
void MpcQp::AddViolatedRow(int p_row, MpcWorkspace& ws, ActiveSetState& state) const {
  const int nv = num_variables_;
  MpcSolution& sol = ws.solution_;
  Eigen::VectorXd& v = ws.v_;
  Eigen::VectorXd& u = ws.multipliers_;
  Eigen::VectorXd& z = ws.z_;
  Eigen::VectorXd& d = ws.d_;
  Eigen::VectorXd& rr = ws.r_;
  int& q = state.q;
  double g_p = ws.row_values_[p_row];
  const auto n_p = normals_.col(p_row);
  double u_plus = 0.0;
  bool added = false;
  while (!added) {
    if (sol.iterations >= options_.max_iterations) {
      state.status = MpcSolution::Status::kMaxIterations;
      state.message = "active-set iteration limit reached";
      break;
    }
    d.noalias() = ws.J_.transpose() * n_p;
    z.noalias() = ws.J_.rightCols(nv - q) * d.tail(nv - q);
    rr.head(q) = d.head(q);
    ws.R_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(rr.head(q));
    int l = -1;
    const double t1 = PartialStepLength(ws, q, &l);
    const double ztn = z.dot(n_p);
    const double t2 = ztn > 1e-20 * d.squaredNorm() ? -g_p / ztn : kInf;
    if (t1 == kInf && t2 == kInf) {
      state.status = MpcSolution::Status::kInfeasible;
      state.message = "the constraints admit no solution (dual step unbounded)";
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
}

// 4. Trajectory, objective, active set.
void MpcQp::ReportSolution(const State& x0, std::span<const State> x_ref, MpcWorkspace& ws,
                           ActiveSetState& state) const {
  const int N = horizon_;
  MpcSolution& sol = ws.solution_;
  const Eigen::VectorXd& v = ws.v_;
  const Eigen::VectorXd& u = ws.multipliers_;
  if (!state.rows_current) RowValues(x0, v, x_ref, ws);
  const std::vector<State>& x = ws.x_scratch_;
  double objective = 0.0;
  for (int k = 0; k <= N; ++k) {
    sol.x[k] = x[k];
    const State e = x[k] - RefAt(x_ref, k);
    if (k == N) {
      objective += e.dot(Q_f_ * e);
    } else {
      sol.du[k] = v.segment<kNu>(kNu * k);
      objective += e.dot(Q_x_ * e) + sol.du[k].dot(Q_u_ * sol.du[k]);
    }
  }
  if (options_.terminal == TerminalConstraint::kSoft) objective += options_.soft_terminal_weight * v.tail(kNx).sum();
  sol.objective = objective;
  sol.terminal_violation = (x[N] - RefAt(x_ref, N)).cwiseAbs().maxCoeff();
  std::fill(ws.previous_active_.begin(), ws.previous_active_.end(), 0);
  for (int j = 0; j < state.q; ++j) {
    int stage, component;
    const ConstraintKind kind = RowKind(ws.active_[j], &stage, &component);
    // G-I multipliers belong to (1/2) of the cost (27); report them for (27).
    sol.active.push_back({kind, stage, component, 2.0 * u[j]});
    ws.previous_active_[ws.active_[j]] = 1;
  }
  // Only an optimal working set predicts the next one (measured: seeding
  // the next solve with an infeasibility certificate costs iterations).
  ws.has_previous_ = state.status == MpcSolution::Status::kSolved;
  if (state.status == MpcSolution::Status::kSolved && !v.allFinite()) {
    state.status = MpcSolution::Status::kNumericalError;
    state.message = "non-finite iterate";
  }
}

}  // namespace servobench::controllers
