#include "reference_qp.h"

#include <cmath>
#include <cstddef>
#include <exception>
#include <limits>
#include <string>
#include <vector>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

namespace servobench::testing {
namespace {

using controllers::TerminalConstraint;
using Ipopt::Index;
using Ipopt::Number;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Vec4 = Eigen::Matrix<double, 4, 1>;

constexpr int kNx = 9;
constexpr int kNu = 4;
constexpr double kInf = 2e19;  // beyond Ipopt's nlp_{lower,upper}_bound_inf (+-1e19): no bound

const char* StatusName(Ipopt::ApplicationReturnStatus status) {
  switch (status) {
    case Ipopt::Solve_Succeeded: return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates: return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop: return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found: return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed: return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option: return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception: return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory: return "Insufficient_Memory";
    case Ipopt::Internal_Error: return "Internal_Error";
  }
  return "unknown Ipopt status";
}

// Variables: x_1..x_N (9N), then du_0..du_{N-1} (4N), then s (9, kSoft only).
// Rows (all linear, constant Jacobian):
//   dynamics   9N  x_{k+1} - A x_k - B du_k = 0 (k = 0: x_1 - B du_0 = A x_0)
//   torques    4N  du_k[j] - c du_k[3] <= c m g, du_k[j] + c du_k[3] >= -c m g, j = 0, 1; c = a_l / 4
//   terminal    9  x_N = r_N                      (kEquality)
//   soft       18  s - x_N >= -r_N, s + x_N >= r_N  (kSoft)
// State, thrust and yaw-torque boxes are variable bounds.
class QpTnlp final : public Ipopt::TNLP {
 public:
  explicit QpTnlp(const ReferenceQpProblem& problem)
      : p_(problem),
        n_(problem.options.horizon),
        terminal_(problem.options.terminal),
        Qf_(0.5 * (problem.Q_f + problem.Q_f.transpose())) {
    num_vars_ = (kNx + kNu) * n_ + (terminal_ == TerminalConstraint::kSoft ? kNx : 0);
    num_rows_ = kNx * n_ + 4 * n_;
    if (terminal_ == TerminalConstraint::kEquality) num_rows_ += kNx;
    if (terminal_ == TerminalConstraint::kSoft) num_rows_ += 2 * kNx;
    BuildJacobian();
    BuildHessian();
  }

  const std::vector<Number>& solution() const { return solution_; }
  Ipopt::SolverReturn solver_return() const { return solver_return_; }
  bool finalized() const { return finalized_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = num_vars_;
    m = num_rows_;
    nnz_jac_g = static_cast<Index>(jac_val_.size());
    nnz_h_lag = static_cast<Index>(hess_val_.size());
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index, Number* x_l, Number* x_u, Index, Number* g_l, Number* g_u) override {
    const controllers::MpcOptions& o = p_.options;
    const double mg = p_.hover_thrust_n;
    for (Index i = 0; i < num_vars_; ++i) {
      x_l[i] = -kInf;
      x_u[i] = kInf;
    }
    for (int k = 1; k <= n_; ++k) {
      for (int i = 3; i <= 5; ++i) {
        const double limit = i == 5 ? o.yaw_limit_rad : o.tilt_limit_rad;
        x_l[Xi(k, i)] = -limit;
        x_u[Xi(k, i)] = limit;
      }
    }
    for (int k = 0; k < n_; ++k) {
      x_l[Ui(k, 2)] = -o.yaw_torque_limit_nm;
      x_u[Ui(k, 2)] = o.yaw_torque_limit_nm;
      x_l[Ui(k, 3)] = o.min_thrust_n - mg;
      x_u[Ui(k, 3)] = o.max_thrust_to_weight * mg - mg;
    }
    if (terminal_ == TerminalConstraint::kSoft) {
      for (int i = 0; i < kNx; ++i) x_l[Si(i)] = 0.0;
    }

    const Vec9 Ax0 = p_.A * p_.x0;
    int row = 0;
    for (int k = 0; k < n_; ++k) {
      for (int i = 0; i < kNx; ++i, ++row) g_l[row] = g_u[row] = k == 0 ? Ax0[i] : 0.0;
    }
    const double c_mg = 0.25 * o.arm_length_m * mg;
    for (int k = 0; k < n_; ++k) {
      for (int j = 0; j < 2; ++j) {
        g_l[row] = -kInf;  // du_j - c du_3 <= c m g
        g_u[row++] = c_mg;
        g_l[row] = -c_mg;  // du_j + c du_3 >= -c m g
        g_u[row++] = kInf;
      }
    }
    const Vec9& r_n = Ref(n_);
    if (terminal_ == TerminalConstraint::kEquality) {
      for (int i = 0; i < kNx; ++i, ++row) g_l[row] = g_u[row] = r_n[i];
    }
    if (terminal_ == TerminalConstraint::kSoft) {
      for (int i = 0; i < kNx; ++i) {
        g_l[row] = -r_n[i];  // s_i - x_N[i] >= -r_N[i]
        g_u[row++] = kInf;
        g_l[row] = r_n[i];  // s_i + x_N[i] >= r_N[i]
        g_u[row++] = kInf;
      }
    }
    return true;
  }

  // Rollout with du = 0, slacks 1 above |x_N - r_N|; Ipopt moves it inside the bounds.
  bool get_starting_point(Index, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    Vec9 state = p_.x0;
    for (int k = 1; k <= n_; ++k) {
      state = p_.A * state;
      for (int i = 0; i < kNx; ++i) x[Xi(k, i)] = state[i];
    }
    for (int k = 0; k < n_; ++k) {
      for (int j = 0; j < kNu; ++j) x[Ui(k, j)] = 0.0;
    }
    if (terminal_ == TerminalConstraint::kSoft) {
      for (int i = 0; i < kNx; ++i) x[Si(i)] = std::abs(state[i] - Ref(n_)[i]) + 1.0;
    }
    return true;
  }

  bool eval_f(Index, const Number* x, bool, Number& obj_value) override {
    obj_value = Objective(x);
    return true;
  }

  bool eval_grad_f(Index, const Number* x, bool, Number* grad_f) override {
    const controllers::MpcOptions& o = p_.options;
    for (int k = 1; k <= n_; ++k) {
      const Vec9 e = StateAt(x, k) - Ref(k);
      const Vec9 g = k < n_ ? Vec9(2.0 * o.q_x.cwiseProduct(e)) : Vec9(2.0 * Qf_ * e);
      for (int i = 0; i < kNx; ++i) grad_f[Xi(k, i)] = g[i];
    }
    for (int k = 0; k < n_; ++k) {
      for (int j = 0; j < kNu; ++j) grad_f[Ui(k, j)] = 2.0 * o.q_u[j] * x[Ui(k, j)];
    }
    if (terminal_ == TerminalConstraint::kSoft) {
      for (int i = 0; i < kNx; ++i) grad_f[Si(i)] = o.soft_terminal_weight;
    }
    return true;
  }

  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    for (std::size_t r = 0; r < static_cast<std::size_t>(num_rows_); ++r) g[r] = 0.0;
    for (std::size_t e = 0; e < jac_val_.size(); ++e) g[jac_row_[e]] += jac_val_[e] * x[jac_col_[e]];
    return true;
  }

  bool eval_jac_g(Index, const Number*, bool, Index, Index nele_jac, Index* iRow, Index* jCol,
                  Number* values) override {
    for (Index e = 0; e < nele_jac; ++e) {
      if (values == nullptr) {
        iRow[e] = jac_row_[e];
        jCol[e] = jac_col_[e];
      } else {
        values[e] = jac_val_[e];
      }
    }
    return true;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index nele_hess,
              Index* iRow, Index* jCol, Number* values) override {
    for (Index e = 0; e < nele_hess; ++e) {
      if (values == nullptr) {
        iRow[e] = hess_row_[e];
        jCol[e] = hess_col_[e];
      } else {
        values[e] = obj_factor * hess_val_[e];
      }
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    solver_return_ = status;
    finalized_ = true;
    solution_.assign(x, x + n);
  }

  int horizon() const { return n_; }
  Index Xi(int k, int i) const { return kNx * (k - 1) + i; }  // k = 1..N
  Index Ui(int k, int j) const { return kNx * n_ + kNu * k + j; }
  Index Si(int i) const { return (kNx + kNu) * n_ + i; }
  const Vec9& Ref(int k) const { return p_.x_ref.size() == 1 ? p_.x_ref[0] : p_.x_ref[static_cast<std::size_t>(k)]; }

  Vec9 StateAt(const Number* x, int k) const {
    if (k == 0) return p_.x0;
    return Eigen::Map<const Vec9>(x + Xi(k, 0));
  }
  Vec4 InputAt(const Number* x, int k) const { return Eigen::Map<const Vec4>(x + Ui(k, 0)); }

  // Cost of the problem statement, with the constant k = 0 term; for kSoft the
  // penalty is on the slacks (equal to rho ||x_N - r_N||_1 at the optimum).
  double Objective(const Number* x) const {
    const controllers::MpcOptions& o = p_.options;
    double f = 0.0;
    for (int k = 0; k < n_; ++k) {
      const Vec9 e = StateAt(x, k) - Ref(k);
      const Vec4 u = InputAt(x, k);
      f += e.dot(o.q_x.cwiseProduct(e)) + u.dot(o.q_u.cwiseProduct(u));
    }
    const Vec9 e_n = StateAt(x, n_) - Ref(n_);
    f += e_n.dot(Qf_ * e_n);
    if (terminal_ == TerminalConstraint::kSoft) {
      for (int i = 0; i < kNx; ++i) f += o.soft_terminal_weight * x[Si(i)];
    }
    return f;
  }

  const Eigen::Matrix<double, 9, 9>& terminal_weight() const { return Qf_; }

 private:
  void AddJac(Index row, Index col, double value) {
    if (value == 0.0) return;
    jac_row_.push_back(row);
    jac_col_.push_back(col);
    jac_val_.push_back(value);
  }
  void AddHess(Index row, Index col, double value) {  // lower triangle, row >= col
    if (value == 0.0) return;
    hess_row_.push_back(row);
    hess_col_.push_back(col);
    hess_val_.push_back(value);
  }

  void BuildJacobian() {
    Index row = 0;
    for (int k = 0; k < n_; ++k) {
      for (int i = 0; i < kNx; ++i, ++row) {
        AddJac(row, Xi(k + 1, i), 1.0);
        if (k > 0) {
          for (int j = 0; j < kNx; ++j) AddJac(row, Xi(k, j), -p_.A(i, j));
        }
        for (int j = 0; j < kNu; ++j) AddJac(row, Ui(k, j), -p_.B(i, j));
      }
    }
    const double c = 0.25 * p_.options.arm_length_m;
    for (int k = 0; k < n_; ++k) {
      for (int j = 0; j < 2; ++j) {
        AddJac(row, Ui(k, j), 1.0);
        AddJac(row++, Ui(k, 3), -c);
        AddJac(row, Ui(k, j), 1.0);
        AddJac(row++, Ui(k, 3), c);
      }
    }
    if (terminal_ == TerminalConstraint::kEquality) {
      for (int i = 0; i < kNx; ++i) AddJac(row++, Xi(n_, i), 1.0);
    }
    if (terminal_ == TerminalConstraint::kSoft) {
      for (int i = 0; i < kNx; ++i) {
        AddJac(row, Si(i), 1.0);
        AddJac(row++, Xi(n_, i), -1.0);
        AddJac(row, Si(i), 1.0);
        AddJac(row++, Xi(n_, i), 1.0);
      }
    }
  }

  void BuildHessian() {
    const controllers::MpcOptions& o = p_.options;
    for (int k = 1; k < n_; ++k) {
      for (int i = 0; i < kNx; ++i) AddHess(Xi(k, i), Xi(k, i), 2.0 * o.q_x[i]);
    }
    for (int i = 0; i < kNx; ++i) {
      for (int j = 0; j <= i; ++j) AddHess(Xi(n_, i), Xi(n_, j), 2.0 * Qf_(i, j));
    }
    for (int k = 0; k < n_; ++k) {
      for (int j = 0; j < kNu; ++j) AddHess(Ui(k, j), Ui(k, j), 2.0 * o.q_u[j]);
    }
  }

  const ReferenceQpProblem& p_;
  const int n_;
  const TerminalConstraint terminal_;
  const Eigen::Matrix<double, 9, 9> Qf_;
  Index num_vars_ = 0;
  Index num_rows_ = 0;
  std::vector<Index> jac_row_, jac_col_, hess_row_, hess_col_;
  std::vector<Number> jac_val_, hess_val_;
  std::vector<Number> solution_;
  Ipopt::SolverReturn solver_return_ = Ipopt::UNASSIGNED;
  bool finalized_ = false;
};

std::string CheckProblem(const ReferenceQpProblem& p) {
  const int n = p.options.horizon;
  if (n < 1) return "options.horizon: must be >= 1, got " + std::to_string(n);
  if (p.x_ref.size() != 1 && p.x_ref.size() != static_cast<std::size_t>(n) + 1) {
    return "x_ref: size must be 1 or N + 1 = " + std::to_string(n + 1) + ", got " + std::to_string(p.x_ref.size());
  }
  bool finite = p.A.allFinite() && p.B.allFinite() && p.Q_f.allFinite() && p.x0.allFinite() &&
                p.options.q_x.allFinite() && p.options.q_u.allFinite() && std::isfinite(p.hover_thrust_n) &&
                std::isfinite(p.options.tilt_limit_rad) && std::isfinite(p.options.yaw_limit_rad) &&
                std::isfinite(p.options.min_thrust_n) && std::isfinite(p.options.max_thrust_to_weight) &&
                std::isfinite(p.options.arm_length_m) && std::isfinite(p.options.yaw_torque_limit_nm) &&
                std::isfinite(p.options.soft_terminal_weight);
  for (const Vec9& r : p.x_ref) finite = finite && r.allFinite();
  if (!finite) return "problem data: not finite";
  if ((p.options.q_x.array() < 0.0).any() || (p.options.q_u.array() <= 0.0).any()) {
    return "options.q_x >= 0 and options.q_u > 0 required";
  }
  return {};
}

}  // namespace

ReferenceQpSolution SolveReferenceQp(const ReferenceQpProblem& problem) {
  ReferenceQpSolution result;
  result.message = CheckProblem(problem);
  if (!result.message.empty()) return result;

  try {
    Ipopt::SmartPtr<QpTnlp> tnlp = new QpTnlp(problem);
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    Ipopt::OptionsList& opt = *app->Options();
    opt.SetIntegerValue("print_level", 0);
    opt.SetStringValue("sb", "yes");
    opt.SetStringValue("linear_solver", "mumps");
    opt.SetStringValue("mu_strategy", "adaptive");
    opt.SetStringValue("hessian_constant", "yes");
    opt.SetStringValue("jac_c_constant", "yes");
    opt.SetStringValue("jac_d_constant", "yes");
    opt.SetNumericValue("bound_relax_factor", 0.0);
    opt.SetStringValue("honor_original_bounds", "yes");
    opt.SetNumericValue("tol", 1e-12);
    opt.SetNumericValue("constr_viol_tol", 1e-12);
    opt.SetNumericValue("dual_inf_tol", 1e-9);
    opt.SetNumericValue("compl_inf_tol", 1e-12);
    opt.SetIntegerValue("max_iter", 3000);

    Ipopt::ApplicationReturnStatus status = app->Initialize();
    if (status != Ipopt::Solve_Succeeded) {
      result.message = std::string("Ipopt Initialize: ") + StatusName(status);
      return result;
    }
    status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(Ipopt::GetRawPtr(tnlp)));
    result.message = StatusName(status);
    if (Ipopt::IsValid(app->Statistics())) result.iterations = app->Statistics()->IterationCount();

    if (status == Ipopt::Solve_Succeeded) {
      result.status = ReferenceQpSolution::Status::kSolved;
    } else if (status == Ipopt::Infeasible_Problem_Detected) {
      result.status = ReferenceQpSolution::Status::kInfeasible;
    } else {
      result.status = ReferenceQpSolution::Status::kFailed;
    }

    const int n = tnlp->horizon();
    if (tnlp->finalized() && static_cast<int>(tnlp->solution().size()) >= (kNx + kNu) * n) {
      const Number* z = tnlp->solution().data();
      result.x.resize(static_cast<std::size_t>(n) + 1);
      result.du.resize(static_cast<std::size_t>(n));
      for (int k = 0; k <= n; ++k) result.x[static_cast<std::size_t>(k)] = tnlp->StateAt(z, k);
      for (int k = 0; k < n; ++k) result.du[static_cast<std::size_t>(k)] = tnlp->InputAt(z, k);
      // Objective of the returned trajectory, with the exact L1 term (not the slacks).
      const controllers::MpcOptions& o = problem.options;
      double f = 0.0;
      for (int k = 0; k < n; ++k) {
        const Vec9 e = result.x[static_cast<std::size_t>(k)] - tnlp->Ref(k);
        const Vec4& u = result.du[static_cast<std::size_t>(k)];
        f += e.dot(o.q_x.cwiseProduct(e)) + u.dot(o.q_u.cwiseProduct(u));
      }
      const Vec9 e_n = result.x[static_cast<std::size_t>(n)] - tnlp->Ref(n);
      f += e_n.dot(tnlp->terminal_weight() * e_n);
      if (o.terminal == TerminalConstraint::kSoft) f += o.soft_terminal_weight * e_n.lpNorm<1>();
      result.objective = f;
    } else if (result.status == ReferenceQpSolution::Status::kSolved) {
      result.status = ReferenceQpSolution::Status::kFailed;
      result.message += " (no solution returned)";
    }
  } catch (const std::exception& e) {
    result.status = ReferenceQpSolution::Status::kFailed;
    result.message = std::string("exception: ") + e.what();
  } catch (...) {
    result.status = ReferenceQpSolution::Status::kFailed;
    result.message = "unknown exception";
  }
  return result;
}

}  // namespace servobench::testing
