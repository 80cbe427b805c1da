#include "reference_ltv_qp.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "ipopt_qp.h"

namespace servobench::testing {
namespace {

using controllers::Input;
using controllers::LtvQp;
using controllers::LtvRow;
using controllers::LtvVector;
using controllers::kNu;
using Ipopt::Index;
using Ipopt::Number;

constexpr double kInf = 2e19;  // beyond Ipopt's +-1e19: no bound

// Variables: z_1..z_N (nz N), u_0..u_{N-1} (4 N), one slack per soft row.
// Rows: dynamics (nz N), then one per LtvRow (g_r [+ t_r] >= 0).
class LtvTnlp final : public SparseQpTnlp {
 public:
  explicit LtvTnlp(const LtvQp& qp) : qp_(qp), nz_(qp.num_states()), n_(qp.horizon()) {
    int soft = 0;
    slack_of_.assign(qp.rows().size(), -1);
    for (std::size_t r = 0; r < qp.rows().size(); ++r) {
      if (qp.rows()[r].soft) slack_of_[r] = soft++;
    }
    num_vars_ = (nz_ + kNu) * n_ + soft;
    num_rows_ = nz_ * n_ + static_cast<Index>(qp.rows().size());
    BuildJacobian();
    BuildHessian();
  }

  Index Zi(int k, int i) const { return nz_ * (k - 1) + i; }  // k = 1..N
  Index Ui(int k, int j) const { return nz_ * n_ + kNu * k + j; }
  Index Ti(int slack) const { return (nz_ + kNu) * n_ + slack; }
  Index RowVar(const LtvRow& row, int entry) const {
    return row.on_input ? Ui(row.stage, row.index[entry]) : Zi(row.stage, row.index[entry]);
  }
  double Rho(const LtvRow& row) const { return row.weight > 0.0 ? row.weight : qp_.options().soft_weight; }

  LtvVector StateAt(const Number* x, int k) const {
    if (k == 0) return qp_.z0();
    return Eigen::Map<const Eigen::VectorXd>(x + Zi(k, 0), nz_);
  }
  Input InputAt(const Number* x, int k) const { return Eigen::Map<const Input>(x + Ui(k, 0)); }
  double RowValue(const LtvRow& row, const Number* x) const {
    double g = row.constant;
    for (int e = 0; e < row.count; ++e) g += row.coef[e] * x[RowVar(row, e)];
    return g;
  }
  bool get_bounds_info(Index, Number* x_l, Number* x_u, Index, Number* g_l, Number* g_u) override {
    for (Index i = 0; i < num_vars_; ++i) x_l[i] = -kInf, x_u[i] = kInf;
    for (Index i = (nz_ + kNu) * n_; i < num_vars_; ++i) x_l[i] = 0.0;
    const auto& st = qp_.stages();
    const LtvVector first = st[0].A * qp_.z0() + st[0].c;
    Index row = 0;
    for (int k = 0; k < n_; ++k) {
      for (int i = 0; i < nz_; ++i, ++row) g_l[row] = g_u[row] = k == 0 ? first[i] : st[k].c[i];
    }
    for (const LtvRow& r : qp_.rows()) {
      g_l[row] = -r.constant;
      g_u[row++] = kInf;
    }
    return true;
  }

  // u = 0 rolled out; slacks 1 above the violation.
  bool get_starting_point(Index, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    std::fill(x, x + num_vars_, 0.0);
    LtvVector z = qp_.z0();
    for (int k = 1; k <= n_; ++k) {
      z = qp_.stages()[k - 1].A * z + qp_.stages()[k - 1].c;
      for (int i = 0; i < nz_; ++i) x[Zi(k, i)] = z[i];
    }
    for (std::size_t r = 0; r < qp_.rows().size(); ++r) {
      if (slack_of_[r] >= 0) x[Ti(slack_of_[r])] = std::max(0.0, -RowValue(qp_.rows()[r], x)) + 1.0;
    }
    return true;
  }

  bool eval_f(Index, const Number* x, bool, Number& f) override {
    f = QuadraticCost(x);
    for (std::size_t r = 0; r < qp_.rows().size(); ++r) {
      if (slack_of_[r] >= 0) f += Rho(qp_.rows()[r]) * x[Ti(slack_of_[r])];
    }
    return true;
  }

  bool eval_grad_f(Index, const Number* x, bool, Number* grad) override {
    const auto& st = qp_.stages();
    for (int k = 1; k <= n_; ++k) {
      const LtvVector g = 0.5 * (st[k].Q + st[k].Q.transpose()) * StateAt(x, k) + st[k].q;
      for (int i = 0; i < nz_; ++i) grad[Zi(k, i)] = g[i];
    }
    for (int k = 0; k < n_; ++k) {
      const Input g = 0.5 * (st[k].R + st[k].R.transpose()) * InputAt(x, k) + st[k].r;
      for (int j = 0; j < kNu; ++j) grad[Ui(k, j)] = g[j];
    }
    for (std::size_t r = 0; r < qp_.rows().size(); ++r) {
      if (slack_of_[r] >= 0) grad[Ti(slack_of_[r])] = Rho(qp_.rows()[r]);
    }
    return true;
  }

  // The quadratic part, with the constant k = 0 state term.
  double QuadraticCost(const Number* x) const {
    const auto& st = qp_.stages();
    double f = 0.0;
    for (int k = 0; k <= n_; ++k) {
      const LtvVector z = StateAt(x, k);
      f += 0.5 * z.dot(st[k].Q * z) + st[k].q.dot(z);
      if (k < n_) {
        const Input u = InputAt(x, k);
        f += 0.5 * u.dot(st[k].R * u) + st[k].r.dot(u);
      }
    }
    return f;
  }

 private:
  void BuildJacobian() {
    const auto& st = qp_.stages();
    Index row = 0;
    for (int k = 0; k < n_; ++k) {
      for (int i = 0; i < nz_; ++i, ++row) {
        AddJac(row, Zi(k + 1, i), 1.0);
        if (k > 0) {
          for (int j = 0; j < nz_; ++j) AddJac(row, Zi(k, j), -st[k].A(i, j));
        }
        for (int j = 0; j < kNu; ++j) AddJac(row, Ui(k, j), -st[k].B(i, j));
      }
    }
    for (std::size_t r = 0; r < qp_.rows().size(); ++r, ++row) {
      const LtvRow& lr = qp_.rows()[r];
      for (int e = 0; e < lr.count; ++e) AddJac(row, RowVar(lr, e), lr.coef[e]);
      if (slack_of_[r] >= 0) AddJac(row, Ti(slack_of_[r]), 1.0);
    }
  }

  void BuildHessian() {
    const auto& st = qp_.stages();
    for (int k = 1; k <= n_; ++k) {
      for (int i = 0; i < nz_; ++i)
        for (int j = 0; j <= i; ++j) AddHess(Zi(k, i), Zi(k, j), 0.5 * (st[k].Q(i, j) + st[k].Q(j, i)));
    }
    for (int k = 0; k < n_; ++k) {
      for (int i = 0; i < kNu; ++i)
        for (int j = 0; j <= i; ++j) AddHess(Ui(k, i), Ui(k, j), 0.5 * (st[k].R(i, j) + st[k].R(j, i)));
    }
  }

  const LtvQp& qp_;
  const int nz_, n_;
  std::vector<int> slack_of_;
};

std::string CheckProblem(const LtvQp& qp) {
  const int nz = qp.num_states(), n = qp.horizon();
  if (static_cast<int>(qp.stages().size()) != n + 1) return "stages: must hold N + 1 entries";
  bool finite = qp.z0().allFinite();
  for (int k = 0; k <= n; ++k) {
    const controllers::LtvStage& s = qp.stages()[k];
    finite = finite && s.Q.allFinite() && s.q.allFinite() && s.R.allFinite() && s.r.allFinite();
    if (k < n) finite = finite && s.A.allFinite() && s.B.allFinite() && s.c.allFinite();
  }
  if (!finite) return "problem data: not finite";
  for (std::size_t r = 0; r < qp.rows().size(); ++r) {
    const LtvRow& row = qp.rows()[r];
    const int size = row.on_input ? kNu : nz;
    const bool stage_ok = row.on_input ? row.stage >= 0 && row.stage < n : row.stage >= 1 && row.stage <= n;
    bool ok = stage_ok && (row.count == 1 || row.count == 2) && std::isfinite(row.constant);
    for (int e = 0; ok && e < row.count; ++e) ok = row.index[e] >= 0 && row.index[e] < size && std::isfinite(row.coef[e]);
    if (!ok) return "rows[" + std::to_string(r) + "]: stage, count, index or value out of range";
  }
  return {};
}

}  // namespace

ReferenceLtvSolution SolveReferenceLtvQp(const LtvQp& qp) {
  ReferenceLtvSolution result;
  result.message = CheckProblem(qp);
  if (!result.message.empty()) return result;
  Ipopt::SmartPtr<LtvTnlp> tnlp = new LtvTnlp(qp);
  const IpoptRun run = RunIpopt(tnlp, IpoptTolerances{1e-11, 1e-11, 1e-8, 1e-11});
  result.message = run.message;
  result.iterations = run.iterations;
  if (!run.ran || !tnlp->finalized()) return result;
  const Number* x = tnlp->solution().data();
  const int n = qp.horizon();
  for (int k = 0; k <= n; ++k) result.z.push_back(tnlp->StateAt(x, k));
  for (int k = 0; k < n; ++k) result.u.push_back(tnlp->InputAt(x, k));
  // The objective with the exact penalty max(0, -g) (not the slacks).
  double f = tnlp->QuadraticCost(x);
  for (const LtvRow& row : qp.rows()) {
    const double g = tnlp->RowValue(row, x);
    if (row.soft) f += tnlp->Rho(row) * std::max(0.0, -g);
    if (!row.soft) result.max_hard_violation = std::max(result.max_hard_violation, -g);
  }
  result.objective = f;
  if (run.status == Ipopt::Solve_Succeeded) result.status = ReferenceLtvSolution::Status::kSolved;
  return result;
}

}  // namespace servobench::testing
