#include "servobench/controllers/ltv_qp.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

namespace servobench::controllers {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

std::string_view ToString(LtvSolution::Status status) {
  switch (status) {
    case LtvSolution::Status::kSolved: return "solved";
    case LtvSolution::Status::kMaxIterations: return "max_iterations";
    case LtvSolution::Status::kInfeasible: return "infeasible";
    case LtvSolution::Status::kNumericalError: return "numerical_error";
  }
  return "unknown";
}

LtvQp::LtvQp(int num_states, int horizon, int max_rows, const LtvQpOptions& options)
    : nz_(num_states),
      N_(horizon),
      nb_(options.driven_states > 0 && options.driven_states < num_states ? options.driven_states : num_states),
      options_(options) {
  stages_.resize(N_ + 1);
  for (LtvStage& s : stages_) {
    s.A = LtvMatrix::Identity(nz_, nz_);
    s.B = LtvInputMatrix::Zero(nz_, kNu);
    s.c = LtvVector::Zero(nz_);
    s.Q = LtvMatrix::Zero(nz_, nz_);
    s.q = LtvVector::Zero(nz_);
  }
  z0_ = LtvVector::Zero(nz_);
  rows_.reserve(static_cast<std::size_t>(max_rows));
  K_.assign(N_, LtvGain::Zero(kNu, nz_));
  Sinv_.resize(N_);
  P_.assign(N_ + 1, LtvMatrix::Zero(nz_, nz_));
  Acl_.assign(N_, LtvMatrix::Zero(nz_, nz_));
  PB_.assign(N_, LtvInputMatrix::Zero(nz_, kNu));
  PA_ = LtvMatrix::Zero(nz_, nz_);
  BtPA_ = LtvGain::Zero(kNu, nz_);
  p_.assign(N_ + 1, LtvVector::Zero(nz_));
  kff_.assign(N_, Input::Zero());
  q_rows_.assign(N_ + 1, LtvVector::Zero(nz_));
  r_rows_.assign(N_, Input::Zero());
  auto traj = [&] { return Trajectory{Eigen::MatrixXd::Zero(kNu, N_), Eigen::MatrixXd::Zero(nz_, N_ + 1)}; };
  x_ = traj();
  x_base_ = traj();
  w_new_ = traj();
  const int W = options_.max_working_set;
  w_.resize(W);
  for (Trajectory& t : w_) t = traj();
  active_.assign(W, -1);
  sign_.assign(W, 1.0);
  lambda_ = Eigen::VectorXd::Zero(W + 1);
  chol_ = Eigen::MatrixXd::Zero(W + 1, W + 1);
  a_ = Eigen::VectorXd::Zero(W);
  y_ = Eigen::VectorXd::Zero(W);
  r_ = Eigen::VectorXd::Zero(W);
  g_.assign(max_rows, 0.0);
  in_set_.assign(max_rows, 0);
  elastic_.assign(max_rows, 0);
  initial_elastic_.assign(max_rows, 0);
  sol_.z.assign(N_ + 1, LtvVector::Zero(nz_));
  sol_.u.assign(N_, Input::Zero());
  sol_.active_rows.reserve(W);
  sol_.active_multipliers.reserve(W);
  sol_.elastic_rows.reserve(max_rows);
}

// Backward Riccati recursion of the time-varying problem (stage k uses P_{k+1}):
//   S = R + B^T P B, K = -S^-1 B^T P A, P_k = Q + A^T P A + A^T P B K.
// With the block structure of LtvQpOptions::driven_states (b driven states,
// f = nz - b others), the products skip the zero blocks:
//   P B = P.leftCols(b) B1,  P A = [P.left(b) A11 + P.right(f) A21, P.right(f) A22],
//   A^T M = [A11^T M.top(b) + A21^T M.bottom(f); A22^T M.bottom(f)],  B^T M = B1^T M.top(b).
// With b = nz these are the dense products.
bool LtvQp::Factor() {
  const int b = nb_, f = nz_ - nb_;
  P_[N_] = 0.5 * (stages_[N_].Q + stages_[N_].Q.transpose());
  for (int k = N_ - 1; k >= 0; --k) {
    const LtvStage& s = stages_[k];
    const LtvMatrix& P = P_[k + 1];
    const auto B1 = s.B.topRows(b);
    PB_[k].noalias() = P.leftCols(b) * B1;
    Eigen::Matrix<double, kNu, kNu> S = s.R;
    S.noalias() += B1.transpose() * PB_[k].topRows(b);
    const Eigen::LLT<Eigen::Matrix<double, kNu, kNu>> llt(S);
    if (llt.info() != Eigen::Success) return false;
    Sinv_[k] = llt.solve(Eigen::Matrix<double, kNu, kNu>::Identity());
    PA_.leftCols(b).noalias() = P.leftCols(b) * s.A.topLeftCorner(b, b);
    if (f > 0) {
      PA_.leftCols(b).noalias() += P.rightCols(f) * s.A.bottomLeftCorner(f, b);
      PA_.rightCols(f).noalias() = P.rightCols(f) * s.A.bottomRightCorner(f, f);
    }
    BtPA_.noalias() = B1.transpose() * PA_.topRows(b);
    K_[k].noalias() = -Sinv_[k] * BtPA_;
    Acl_[k] = s.A;
    Acl_[k].topRows(b).noalias() += B1 * K_[k];
    LtvMatrix& Pk = P_[k];
    Pk = s.Q;
    Pk.topRows(b).noalias() += s.A.topLeftCorner(b, b).transpose() * PA_.topRows(b);
    if (f > 0) {
      Pk.topRows(b).noalias() += s.A.bottomLeftCorner(f, b).transpose() * PA_.bottomRows(f);
      Pk.bottomRows(f).noalias() += s.A.bottomRightCorner(f, f).transpose() * PA_.bottomRows(f);
    }
    Pk.noalias() += BtPA_.transpose() * K_[k];
    Pk = 0.5 * (Pk + Pk.transpose()).eval();
  }
  return P_[0].allFinite();
}

// Affine pass with the problem's linear terms plus those of the multipliers
// (q_rows_, r_rows_): V_k(z) = 1/2 z^T P_k z + p_k^T z,
//   kff = -S^-1 (r + B^T (P c + p')),  p_k = q + K^T (R kff + r) + Acl^T (P (B kff + c) + p').
void LtvQp::AffinePass(Trajectory& out) {
  p_[N_] = stages_[N_].q + q_rows_[N_];
  for (int k = N_ - 1; k >= 0; --k) {
    const LtvStage& s = stages_[k];
    const Input r = s.r + r_rows_[k];
    LtvVector w = p_[k + 1];
    w.noalias() += P_[k + 1] * s.c;
    kff_[k].noalias() = -Sinv_[k] * (r + s.B.transpose() * w);
    w.noalias() += PB_[k] * kff_[k];
    const Input Rk = s.R * kff_[k] + r;
    p_[k] = s.q + q_rows_[k];
    p_[k].noalias() += K_[k].transpose() * Rk;
    p_[k].noalias() += Acl_[k].transpose() * w;
  }
  out.z.col(0) = z0_;
  for (int k = 0; k < N_; ++k) {
    const LtvStage& s = stages_[k];
    const LtvVector zk = out.z.col(k);
    const Input uk = K_[k] * zk + kff_[k];
    out.u.col(k) = uk;
    LtvVector next = s.c;
    next.noalias() += s.A * zk;
    next.noalias() += s.B * uk;
    out.z.col(k + 1) = next;
  }
}

// H^-1 n for row `row`: the minimiser of 1/2 v^T H v - n^T v, i.e. the affine
// pass with z_0 = 0, c = 0 and the row as the only linear term (-n at its
// stage). Stages after the row's contribute nothing to the backward pass.
void LtvQp::DirectionPass(int row, Trajectory& out) {
  const LtvRow& rw = rows_[row];
  const int kr = rw.stage;
  LtvVector pn = LtvVector::Zero(nz_);
  int k_top = kr - 1;  // last stage with a feedforward term
  if (rw.on_input) {
    Input r = Input::Zero();
    for (int i = 0; i < rw.count; ++i) r[rw.index[i]] -= rw.coef[i];
    const LtvStage& s = stages_[kr];
    kff_[kr].noalias() = -Sinv_[kr] * r;
    pn.noalias() = K_[kr].transpose() * (s.R * kff_[kr] + r);
    pn.noalias() += Acl_[kr].transpose() * (PB_[kr] * kff_[kr]);
    k_top = kr;
  } else {
    for (int i = 0; i < rw.count; ++i) pn[rw.index[i]] -= rw.coef[i];
  }
  for (int k = kr - 1; k >= 0; --k) {
    const LtvStage& s = stages_[k];
    kff_[k].noalias() = -Sinv_[k] * (s.B.transpose() * pn);
    LtvVector w = pn;
    w.noalias() += PB_[k] * kff_[k];
    pn.noalias() = K_[k].transpose() * (s.R * kff_[k]);
    pn.noalias() += Acl_[k].transpose() * w;
  }
  out.z.col(0).setZero();
  for (int k = 0; k < N_; ++k) {
    const LtvStage& s = stages_[k];
    const LtvVector zk = out.z.col(k);
    Input uk = K_[k] * zk;
    if (k <= k_top) uk += kff_[k];
    out.u.col(k) = uk;
    LtvVector next(nz_);
    next.noalias() = s.A * zk;
    next.noalias() += s.B * uk;
    out.z.col(k + 1) = next;
  }
}

double LtvQp::RowLinear(const LtvRow& row, const Trajectory& t) const {
  double v = 0.0;
  for (int i = 0; i < row.count; ++i)
    v += row.coef[i] * (row.on_input ? t.u(row.index[i], row.stage) : t.z(row.index[i], row.stage));
  return v;
}

void LtvQp::EvaluateRows() {
  for (std::size_t r = 0; r < rows_.size(); ++r) g_[r] = RowLinear(rows_[r], x_) + rows_[r].constant;
}

// The most violated row: a row with g < 0, or the mirror (-g >= 0, sign -1)
// of an elastic row that has become satisfied (g > 0: its multiplier must
// come down from rho). -1 when there is none.
int LtvQp::MostViolatedRow(double* sign) const {
  int best = -1;
  double worst = options_.feasibility_tolerance;
  for (std::size_t r = 0; r < rows_.size(); ++r) {
    if (in_set_[r]) continue;
    const double violation = elastic_[r] ? g_[r] : -g_[r];
    if (violation > worst) worst = violation, best = static_cast<int>(r), *sign = elastic_[r] ? -1.0 : 1.0;
  }
  return best;
}

// r = (N_A^T H^-1 N_A)^-1 a on the working set of size m, by the factor L
// kept up to date by AddRow and DropRow: y = L^-1 a, r = L^-T y (O(m^2)).
void LtvQp::SolveGram(int m, const Eigen::VectorXd& a, Eigen::VectorXd& r) {
  const auto L = chol_.topLeftCorner(m, m);
  y_.head(m) = a.head(m);
  L.triangularView<Eigen::Lower>().solveInPlace(y_.head(m));
  r.head(m) = y_.head(m);
  L.triangularView<Eigen::Lower>().transpose().solveInPlace(r.head(m));
}

// The linear cost term of a row with multiplier `multiplier`: -multiplier a_r.
void LtvQp::AddRowTerm(int row, double multiplier) {
  const LtvRow& rw = rows_[row];
  for (int i = 0; i < rw.count; ++i) {
    if (rw.on_input) {
      r_rows_[rw.stage][rw.index[i]] -= multiplier * rw.coef[i];
    } else {
      q_rows_[rw.stage][rw.index[i]] -= multiplier * rw.coef[i];
    }
  }
}

// The primal point of the elastic rows alone, x_base = H^-1 (rho N_E - q):
// one affine pass with their linear terms (the warm start's elastic rows).
void LtvQp::ElasticBasePass() {
  for (LtvVector& q : q_rows_) q.setZero();
  for (Input& r : r_rows_) r.setZero();
  for (std::size_t r = 0; r < rows_.size(); ++r)
    if (elastic_[r]) AddRowTerm(static_cast<int>(r), Rho(static_cast<int>(r)));
  AffinePass(x_base_);
}

// The primal iterate of the current multipliers: x = H^-1 (N lambda - q) =
// x_base + sum_j lambda_j w_j, plus lambda_p w_new for a row whose step was
// cut short (lambda_p = 0 otherwise). A row turning elastic (or a mirror
// releasing one) moves rho w into x_base, so the sum stays exact.
void LtvQp::AssemblePrimal(double lambda_p) {
  x_.u = x_base_.u;
  x_.z = x_base_.z;
  for (int j = 0; j < m_; ++j) {
    x_.u.noalias() += lambda_[j] * w_[j].u;
    x_.z.noalias() += lambda_[j] * w_[j].z;
  }
  if (lambda_p != 0.0) {
    x_.u.noalias() += lambda_p * w_new_.u;
    x_.z.noalias() += lambda_p * w_new_.z;
  }
}

// The largest dual step that keeps the working set's multipliers in their
// box (>= 0; <= rho for soft rows), the position *l of the row that limits
// it, and *to_cap whether that row reaches rho (it turns elastic) rather than 0.
double LtvQp::PartialStep(const Eigen::VectorXd& r, int m, int* l, bool* to_cap) const {
  double t1 = kInf;
  for (int j = 0; j < m; ++j) {
    if (r[j] > 0.0) {
      const double ratio = lambda_[j] / r[j];
      if (ratio < t1) t1 = ratio, *l = j, *to_cap = false;
    } else if (r[j] < 0.0 && (rows_[active_[j]].soft || sign_[j] < 0.0)) {
      const double ratio = (Rho(active_[j]) - lambda_[j]) / -r[j];
      if (ratio < t1) t1 = ratio, *l = j, *to_cap = true;
    }
  }
  return t1;
}

// Removes position l. L loses row l; the rows below it then reach one
// column past the diagonal, which Givens rotations of columns (i, i+1) clear
// (L Q Q^T L^T = L L^T: the factor of the reduced Gram matrix, O(m^2)).
void LtvQp::DropRow(int l) {
  in_set_[active_[l]] = 0;
  for (int j = l; j < m_ - 1; ++j) {
    active_[j] = active_[j + 1];
    sign_[j] = sign_[j + 1];
    lambda_[j] = lambda_[j + 1];
    chol_.row(j).head(j + 2) = chol_.row(j + 1).head(j + 2);
    std::swap(w_[j], w_[j + 1]);
  }
  for (int i = l; i < m_ - 1; ++i) {
    const double a = chol_(i, i), b = chol_(i, i + 1), h = std::hypot(a, b);
    const double c = a / h, sn = b / h;
    for (int q = i; q < m_ - 1; ++q) {
      const double li = chol_(q, i), lj = chol_(q, i + 1);
      chol_(q, i) = c * li + sn * lj;
      chol_(q, i + 1) = -sn * li + c * lj;
    }
    chol_(i, i + 1) = 0.0;
  }
  --m_;
}

// One Goldfarb-Idnani step sequence for the violated row p: full steps add
// it, partial steps drop the working-set row that limits the dual step, and
// a soft row whose multiplier reaches rho turns elastic.
//
// A mirror (sign -1) stands for an elastic row p whose multiplier rho - mu
// comes down as its own multiplier mu goes up; at mu = rho, p is released.
bool LtvQp::AddRow(int p, double sign) {
  const LtvRow& row = rows_[p];
  DirectionPass(p, w_new_);
  if (sign < 0.0) {
    w_new_.u = -w_new_.u;
    w_new_.z = -w_new_.z;
  }
  const double npw = RowLinear(row, w_new_) * sign;
  double g_p = g_[p] * sign;
  double lambda_p = 0.0;
  bool ok = true;
  for (;;) {
    if (sol_.iterations >= options_.max_iterations) {
      sol_.status = LtvSolution::Status::kMaxIterations;
      ok = false;
      break;
    }
    ++sol_.iterations;
    for (int j = 0; j < m_; ++j) a_[j] = sign_[j] * RowLinear(rows_[active_[j]], w_new_);
    SolveGram(m_, a_, r_);
    const double ztn = npw - y_.head(m_).squaredNorm();  // n_p^T (I - N r) direction: |z|^2_H
    int l = -1;
    bool to_cap = false;
    const double t1 = PartialStep(r_, m_, &l, &to_cap);
    const double t2 = ztn > 1e-12 * std::max(npw, 1e-300) ? -g_p / ztn : kInf;
    const double t3 = row.soft || sign < 0.0 ? Rho(p) - lambda_p : kInf;
    const double t = std::min({t1, t2, t3});
    if (t == kInf) {
      sol_.status = LtvSolution::Status::kInfeasible;
      ok = false;
      break;
    }
    if (t2 < kInf || t3 < kInf) g_p += t * ztn;
    lambda_.head(m_).noalias() -= t * r_.head(m_);
    lambda_p += t;
    if (t2 <= t1 && t2 <= t3) {
      if (m_ >= options_.max_working_set) {
        sol_.status = LtvSolution::Status::kMaxIterations;
        ok = false;
        break;
      }
      chol_.row(m_).head(m_) = y_.head(m_);
      chol_(m_, m_) = std::sqrt(ztn);
      std::swap(w_[m_], w_new_);
      active_[m_] = p;
      sign_[m_] = sign;
      lambda_[m_] = lambda_p;
      in_set_[p] = 1;
      ++m_;
      lambda_p = 0.0;
      break;
    }
    if (t3 <= t1) {
      elastic_[p] = sign > 0.0;  // a row turns elastic; a mirror releases its row
      x_base_.u.noalias() += Rho(p) * w_new_.u;  // either way: + rho w_new
      x_base_.z.noalias() += Rho(p) * w_new_.z;
      lambda_p = 0.0;
      break;
    }
    // A soft row leaves the working set at lambda = rho (elastic); a mirror
    // at mu = rho releases its row; at 0 a mirror's row stays elastic.
    if (to_cap) {
      elastic_[active_[l]] = sign_[l] > 0.0;
      x_base_.u.noalias() += Rho(active_[l]) * w_[l].u;
      x_base_.z.noalias() += Rho(active_[l]) * w_[l].z;
    }
    DropRow(l);
  }
  AssemblePrimal(lambda_p);
  return ok;
}

const LtvSolution& LtvQp::Solve() {
  sol_.status = LtvSolution::Status::kSolved;
  sol_.iterations = 0;
  m_ = 0;
  std::fill(in_set_.begin(), in_set_.end(), 0);
  for (std::size_t r = 0; r < rows_.size(); ++r) elastic_[r] = initial_elastic_[r] && rows_[r].soft;
  if (!Factor()) {
    sol_.status = LtvSolution::Status::kNumericalError;
    Finish();
    return sol_;
  }
  ElasticBasePass();
  AssemblePrimal(0.0);
  for (;;) {
    EvaluateRows();
    double sign = 1.0;
    const int p = MostViolatedRow(&sign);
    if (p < 0) break;
    if (!AddRow(p, sign)) break;
  }
  EvaluateRows();
  Finish();
  return sol_;
}

void LtvQp::Finish() {
  for (int k = 0; k <= N_; ++k) sol_.z[k] = x_.z.col(k);
  for (int k = 0; k < N_; ++k) sol_.u[k] = x_.u.col(k);
  sol_.active_rows.clear();
  sol_.active_multipliers.clear();
  sol_.elastic_rows.clear();
  for (int j = 0; j < m_; ++j) {
    sol_.active_rows.push_back(active_[j]);
    sol_.active_multipliers.push_back(sign_[j] > 0.0 ? lambda_[j] : Rho(active_[j]) - lambda_[j]);
  }
  double objective = 0.0, max_soft = 0.0;
  int slack = 0;
  for (std::size_t r = 0; r < rows_.size(); ++r) {
    if (elastic_[r] && !in_set_[r]) {
      sol_.elastic_rows.push_back(static_cast<int>(r));
      if (g_[r] > options_.feasibility_tolerance) ++slack;
    }
    if (rows_[r].soft && g_[r] < 0.0) {
      objective += Rho(static_cast<int>(r)) * -g_[r];
      max_soft = std::max(max_soft, -g_[r]);
    }
  }
  for (int k = 0; k <= N_; ++k) {
    const LtvStage& s = stages_[k];
    const LtvVector zk = sol_.z[k];
    objective += 0.5 * zk.dot(s.Q * zk) + s.q.dot(zk);
    if (k < N_) objective += 0.5 * sol_.u[k].dot(s.R * sol_.u[k]) + s.r.dot(sol_.u[k]);
  }
  sol_.objective = objective;
  sol_.max_soft_violation = max_soft;
  sol_.kkt_elastic_slack = slack;
  const bool finite = x_.u.allFinite() && x_.z.allFinite();
  if (!finite && sol_.status == LtvSolution::Status::kSolved) sol_.status = LtvSolution::Status::kNumericalError;
}

}  // namespace servobench::controllers
