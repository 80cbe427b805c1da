#include "reference_qp.h"

#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "ipopt_qp.h"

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

// Variables: x_1..x_N (9N), then du_0..du_{N-1} (4N), then s (9, kSoft only).
// Rows (all linear, constant Jacobian):
//   dynamics   9N  x_{k+1} - A x_k - B du_k = 0 (k = 0: x_1 - B du_0 = A x_0)
//   torques    4N  du_k[j] - c du_k[3] <= c m g, du_k[j] + c du_k[3] >= -c m g, j = 0, 1; c = a_l / 4
//   terminal    9  x_N = r_N                      (kEquality)
//   soft       18  s - x_N >= -r_N, s + x_N >= r_N  (kSoft)
// State, thrust and yaw-torque boxes are variable bounds.
class QpTnlp final : public SparseQpTnlp {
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

  Ipopt::SmartPtr<QpTnlp> tnlp = new QpTnlp(problem);
  const IpoptRun run = RunIpopt(tnlp, IpoptTolerances{});
  result.message = run.message;
  result.iterations = run.iterations;
  if (!run.ran) return result;
  if (run.status == Ipopt::Solve_Succeeded) {
    result.status = ReferenceQpSolution::Status::kSolved;
  } else if (run.status == Ipopt::Infeasible_Problem_Detected) {
    result.status = ReferenceQpSolution::Status::kInfeasible;
  }

  const int n = tnlp->horizon();
  if (!tnlp->finalized() || static_cast<int>(tnlp->solution().size()) < (kNx + kNu) * n) {
    if (result.status == ReferenceQpSolution::Status::kSolved) {
      result.status = ReferenceQpSolution::Status::kFailed;
      result.message += " (no solution returned)";
    }
    return result;
  }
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
  return result;
}

}  // namespace servobench::testing
