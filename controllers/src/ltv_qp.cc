#include "servobench/controllers/ltv_qp.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

namespace servobench::controllers {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// A row whose H^-1-norm is less than this fraction outside the working set's
// span is treated as dependent on it. (1e-12 let a random test problem with
// infeasible hard rows reach multipliers of 1e15 on rounding noise.)
constexpr double kDependent = 1e-9;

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
      db_(nb_ < num_states && options.undriven_block > 0 && (num_states - nb_) % options.undriven_block == 0
              ? options.undriven_block
              : 0),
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
  PB_.assign(N_, LtvInputMatrix::Zero(nz_, kNu));
  a11_.resize(N_);
  b1_.resize(N_);
  PA_ = LtvMatrix::Zero(nz_, nz_);
  BtPA_ = LtvGain::Zero(kNu, nz_);
  Pc_.assign(N_, LtvVector::Zero(nz_));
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
  batch_.assign(W, 0);
  order_.assign(W, 0);
  multi_pn_ = Eigen::MatrixXd::Zero(nz_, W);
  multi_w_ = Eigen::MatrixXd::Zero(nz_, W);
  multi_z_ = Eigen::MatrixXd::Zero(nz_, W);
  multi_u_ = Eigen::MatrixXd::Zero(kNu, W);
  multi_kff_ = Eigen::MatrixXd::Zero(kNu, static_cast<Eigen::Index>(W) * N_);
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

double LtvQp::RowLinear(const LtvRow& row, const Trajectory& t) const {
  const double* x = row.on_input ? t.u.col(row.stage).data() : t.z.col(row.stage).data();
  double v = 0.0;
  for (int i = 0; i < row.count; ++i) v += row.coef[i] * x[row.index[i]];
  return v;
}

void LtvQp::EvaluateRows() { EvaluateRowsAt(x_); }

void LtvQp::EvaluateRowsAt(const Trajectory& t) {
  for (std::size_t r = 0; r < rows_.size(); ++r) g_[r] = RowLinear(rows_[r], t) + rows_[r].constant;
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
// The sum costs m (nz (N + 1) + nu N) multiply-adds; with a large working set
// one affine pass is cheaper (about 2 nz^2 + 8 nz per stage, P c being
// stored): the elastic rows at rho and every working-set row at its
// multiplier (sign_j lambda_j: a mirror's term has the opposite sign) as
// linear cost terms. Both give the same point up to rounding.
void LtvQp::AssemblePrimal(double lambda_p) {
  const long sum_cost = static_cast<long>(m_ + (lambda_p != 0.0)) * (nz_ * (N_ + 1) + kNu * N_);
  const long pass_cost = static_cast<long>(N_) * (2 * nz_ * nz_ + 8 * nz_);
  if (sum_cost > pass_cost) {
    for (LtvVector& q : q_rows_) q.setZero();
    for (Input& r : r_rows_) r.setZero();
    for (std::size_t r = 0; r < rows_.size(); ++r)
      if (elastic_[r]) AddRowTerm(static_cast<int>(r), Rho(static_cast<int>(r)));
    for (int j = 0; j < m_; ++j) AddRowTerm(active_[j], sign_[j] * lambda_[j]);
    if (lambda_p != 0.0) AddRowTerm(pending_row_, pending_sign_ * lambda_p);
    AffinePass(x_);
    return;
  }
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
    // |z|^2_H is the part of n_p's H^-1-norm outside the working set's span;
    // below kDependent of it the row counts as dependent (no primal step).
    const double t2 = ztn > kDependent * std::max(npw, 1e-300) ? -g_p / ztn : kInf;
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
  pending_row_ = p, pending_sign_ = sign;
  AssemblePrimal(lambda_p);
  return ok;
}

// Warm working set (rows flagged kLtvWarmActive): their H^-1 n passes run
// at once (DirectionPasses: one pass on a matrix of right-hand sides), then
// each row enters with one new row of the Cholesky factor of the Gram
// matrix (the factor built row by row), linearly dependent ones are
// skipped, and the multipliers that make all of them active at once solve
// L L^T lambda = -g(x_base). While a multiplier lies outside its box (< 0, or
// > rho for a soft row), the row farthest outside is dropped and the rest
// solved again (FarthestOutOfBox), so the start is
// a point of the dual method: the minimiser on the working set, dual
// feasible. The iterations then go on from it as from a cold start. Each
// warm row counts as one iteration (LtvSolution::iterations: the work).
void LtvQp::WarmWorkingSet() {
  const int W = options_.max_working_set;
  std::size_t r = 0;
  while (m_ < W) {
    // One batch: the next flagged rows, as many as may still enter; their
    // H^-1 n passes at once into w_[m_..m_ + count).
    int count = 0;
    for (; r < rows_.size() && m_ + count < W; ++r)
      if (initial_elastic_[r] & kLtvWarmActive) batch_[count++] = static_cast<int>(r);
    if (count == 0) break;
    sol_.iterations += count;  // one step of work each, as an added row: its pass and its Gram row
    const int first = m_;
    DirectionPasses(count, first);
    for (int j = 0; j < count; ++j) {
      const int p = batch_[j];
      const double sign = elastic_[p] ? -1.0 : 1.0;  // an elastic row enters as its mirror
      Trajectory& wp = w_[first + j];
      if (sign < 0.0) {
        wp.u = -wp.u;
        wp.z = -wp.z;
      }
      // The next row of the Cholesky factor of the working set's Gram matrix.
      for (int i = 0; i < m_; ++i) a_[i] = sign_[i] * RowLinear(rows_[active_[i]], wp);
      y_.head(m_) = a_.head(m_);
      chol_.topLeftCorner(m_, m_).triangularView<Eigen::Lower>().solveInPlace(y_.head(m_));
      const double npw = RowLinear(rows_[p], wp) * sign;
      const double ztn = npw - y_.head(m_).squaredNorm();
      if (!(ztn > kDependent * std::max(npw, 1e-300))) continue;  // dependent on the rows already in
      chol_.row(m_).head(m_) = y_.head(m_);
      chol_(m_, m_) = std::sqrt(ztn);
      std::swap(w_[m_], wp);  // m_ <= first + j: the slots between hold skipped rows
      active_[m_] = p;
      sign_[m_] = sign;
      in_set_[p] = 1;
      ++m_;
    }
  }
  if (m_ == 0) return;
  EvaluateRowsAt(x_base_);
  while (m_ > 0) {
    for (int j = 0; j < m_; ++j) a_[j] = -sign_[j] * g_[static_cast<std::size_t>(active_[j])];
    SolveGram(m_, a_, r_);
    const int l = FarthestOutOfBox(r_, m_);
    if (l < 0) {
      lambda_.head(m_) = r_.head(m_);
      return;
    }
    DropRow(l);
  }
}

// The working-set position whose multiplier in `lambda` lies farthest
// outside its box (below 0, or above rho for a soft row or a mirror),
// measured as the excess times the row's H^-1-norm sqrt(n^T H^-1 n), which
// does not change when a row is scaled; -1 when every one is inside.
// WarmWorkingSet drops one row at a time, this one, and solves again: a
// row's multiplier is often negative only because of another wrong row, and
// comes back inside once that one is out. (Dropping every row outside its
// box at once dropped 41 of the 60 warm rows of bench mpc's slowest solve,
// and 36 of them came back, one dual step each.)
int LtvQp::FarthestOutOfBox(const Eigen::VectorXd& lambda, int m) const {
  int worst = -1;
  double worst_excess = 0.0;
  for (int j = 0; j < m; ++j) {
    const bool capped = rows_[active_[j]].soft || sign_[j] < 0.0;
    const double norm = std::sqrt(std::max(0.0, sign_[j] * RowLinear(rows_[active_[j]], w_[j])));
    const double excess = std::max(-lambda[j], capped ? lambda[j] - Rho(active_[j]) : 0.0) * norm;
    if (excess > worst_excess) worst_excess = excess, worst = j;
  }
  return worst;
}

void LtvQp::WarmStartFlags(std::vector<char>& flags) const {
  flags.assign(rows_.size(), 0);
  for (std::size_t r = 0; r < rows_.size(); ++r)
    if (elastic_[r] && !in_set_[r]) flags[r] = kLtvWarmElastic;
  for (int j = 0; j < m_; ++j)
    flags[static_cast<std::size_t>(active_[j])] = static_cast<char>(kLtvWarmActive | (sign_[j] < 0.0 ? kLtvWarmElastic : 0));
}

const LtvSolution& LtvQp::Solve() {
  sol_.status = LtvSolution::Status::kSolved;
  sol_.iterations = 0;
  m_ = 0;
  std::fill(in_set_.begin(), in_set_.end(), 0);
  for (std::size_t r = 0; r < rows_.size(); ++r) elastic_[r] = (initial_elastic_[r] & kLtvWarmElastic) && rows_[r].soft;
  if (!Factor()) {
    sol_.status = LtvSolution::Status::kNumericalError;
    Finish();
    return sol_;
  }
  ElasticBasePass();
  WarmWorkingSet();
  AssemblePrimal(0.0);
  for (;;) {
    EvaluateRows();
    double sign = 1.0;
    const int p = MostViolatedRow(&sign);
    if (p < 0) break;  // g_ is that of the solution
    if (!AddRow(p, sign)) {
      EvaluateRows();
      break;
    }
  }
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
  // On the compile-time size where there is one (ltv_qp_riccati.cc): the
  // run-time-size products cost a few % of an unconstrained solve.
  objective += StageCosts();
  sol_.objective = objective;
  sol_.max_soft_violation = max_soft;
  sol_.kkt_elastic_slack = slack;
  const bool finite = x_.u.allFinite() && x_.z.allFinite();
  if (!finite && sol_.status == LtvSolution::Status::kSolved) sol_.status = LtvSolution::Status::kNumericalError;
}

}  // namespace servobench::controllers
