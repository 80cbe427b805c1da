#include "reference_ltv_qp.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <string>
#include <vector>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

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
class LtvTnlp final : public Ipopt::TNLP {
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
  const std::vector<Number>& solution() const { return solution_; }
  bool finalized() const { return finalized_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
    n = num_vars_;
    m = num_rows_;
    nnz_jac_g = static_cast<Index>(jac_val_.size());
    nnz_h_lag = static_cast<Index>(hess_val_.size());
    style = C_STYLE;
    return true;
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

  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    std::fill(g, g + num_rows_, 0.0);
    for (std::size_t e = 0; e < jac_val_.size(); ++e) g[jac_row_[e]] += jac_val_[e] * x[jac_col_[e]];
    return true;
  }

  bool eval_jac_g(Index, const Number*, bool, Index, Index nele, Index* iRow, Index* jCol, Number* values) override {
    for (Index e = 0; e < nele; ++e) {
      if (values == nullptr) {
        iRow[e] = jac_row_[e], jCol[e] = jac_col_[e];
      } else {
        values[e] = jac_val_[e];
      }
    }
    return true;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index nele, Index* iRow,
              Index* jCol, Number* values) override {
    for (Index e = 0; e < nele; ++e) {
      if (values == nullptr) {
        iRow[e] = hess_row_[e], jCol[e] = hess_col_[e];
      } else {
        values[e] = obj_factor * hess_val_[e];
      }
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    finalized_ = true;
    solution_.assign(x, x + n);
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
  void AddJac(Index row, Index col, double v) {
    if (v == 0.0) return;
    jac_row_.push_back(row), jac_col_.push_back(col), jac_val_.push_back(v);
  }
  void AddHess(Index row, Index col, double v) {  // lower triangle
    if (v == 0.0) return;
    hess_row_.push_back(row), hess_col_.push_back(col), hess_val_.push_back(v);
  }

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
  Index num_vars_ = 0, num_rows_ = 0;
  std::vector<Index> jac_row_, jac_col_, hess_row_, hess_col_;
  std::vector<Number> jac_val_, hess_val_, solution_;
  bool finalized_ = false;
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

void SetOptions(Ipopt::OptionsList& opt) {
  opt.SetIntegerValue("print_level", 0);
  opt.SetStringValue("sb", "yes");
  opt.SetStringValue("linear_solver", "mumps");
  opt.SetStringValue("mu_strategy", "adaptive");
  opt.SetStringValue("hessian_constant", "yes");
  opt.SetStringValue("jac_c_constant", "yes");
  opt.SetStringValue("jac_d_constant", "yes");
  opt.SetNumericValue("bound_relax_factor", 0.0);
  opt.SetStringValue("honor_original_bounds", "yes");
  opt.SetNumericValue("tol", 1e-11);
  opt.SetNumericValue("constr_viol_tol", 1e-11);
  opt.SetNumericValue("dual_inf_tol", 1e-8);
  opt.SetNumericValue("compl_inf_tol", 1e-11);
  opt.SetIntegerValue("max_iter", 3000);
}

}  // namespace

ReferenceLtvSolution SolveReferenceLtvQp(const LtvQp& qp) {
  ReferenceLtvSolution result;
  result.message = CheckProblem(qp);
  if (!result.message.empty()) return result;
  try {
    Ipopt::SmartPtr<LtvTnlp> tnlp = new LtvTnlp(qp);
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    SetOptions(*app->Options());
    Ipopt::ApplicationReturnStatus status = app->Initialize();
    if (status != Ipopt::Solve_Succeeded) {
      result.message = "Ipopt Initialize failed";
      return result;
    }
    status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(Ipopt::GetRawPtr(tnlp)));
    result.message = status == Ipopt::Solve_Succeeded ? "Solve_Succeeded" : "Ipopt status " + std::to_string(status);
    if (Ipopt::IsValid(app->Statistics())) result.iterations = app->Statistics()->IterationCount();
    if (!tnlp->finalized()) return result;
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
    if (status == Ipopt::Solve_Succeeded) result.status = ReferenceLtvSolution::Status::kSolved;
  } catch (const std::exception& e) {
    result.message = std::string("exception: ") + e.what();
  } catch (...) {
    result.message = "unknown exception";
  }
  return result;
}

}  // namespace servobench::testing
