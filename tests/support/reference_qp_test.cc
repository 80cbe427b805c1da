// Checks the Ipopt reference solver against things that do not depend on
// Ipopt: a dense condensed formulation of the same QP written here (explicit
// matrix powers, least-squares / KKT solves), the KKT conditions of that
// formulation at the returned point, infeasibility of an equality terminal
// that cannot be met, and exactness of the soft terminal penalty.
#include "reference_qp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <iostream>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/QR>
#include <gtest/gtest.h>

#include "servobench/controllers/discretization.h"
#include "servobench/controllers/quadrotor_model.h"
#include "servobench/controllers/riccati.h"

namespace servobench::testing {
namespace {

using controllers::MpcOptions;
using controllers::TerminalConstraint;
using Status = ReferenceQpSolution::Status;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;
using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double kPeriod = 0.01;

Vec9 MakeState(double vx, double vy, double vz, double roll, double pitch, double yaw, double wx, double wy,
               double wz) {
  Vec9 x;
  x << vx, vy, vz, roll, pitch, yaw, wx, wy, wz;
  return x;
}

// A full SPD terminal weight: 10 diag(q_x) plus a rank-one coupling.
Mat9 CoupledTerminalWeight(const MpcOptions& options) {
  Vec9 w;
  w << 3, -2, 1, 0.5, -0.5, 0.2, 0.1, -0.1, 0.05;
  return Mat9(10.0 * options.q_x.asDiagonal()) + w * w.transpose();
}

ReferenceQpProblem MakeProblem(const MpcOptions& options, const Vec9& x0, std::vector<Vec9> x_ref = {Vec9::Zero()}) {
  const controllers::QuadrotorParams params;
  const controllers::ContinuousLinearModel continuous = controllers::LinearizeAtHover(params);
  const controllers::DiscreteLinearModel model = controllers::DiscretizeZoh(continuous.A_c, continuous.B_c, kPeriod);
  ReferenceQpProblem p;
  p.A = model.A;
  p.B = model.B;
  p.Q_f = CoupledTerminalWeight(options);
  p.hover_thrust_n = params.HoverThrustN();
  p.options = options;
  p.x0 = x0;
  p.x_ref = std::move(x_ref);
  return p;
}

ReferenceQpSolution SolveTimed(const ReferenceQpProblem& p) {
  const auto start = std::chrono::steady_clock::now();
  ReferenceQpSolution s = SolveReferenceQp(p);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << "  [reference_qp] N=" << p.options.horizon << " " << s.message << ", " << s.iterations
            << " iterations, " << ms << " ms\n";
  return s;
}

// The QP condensed onto the inputs U = [du_0; ...; du_{N-1}] (plus the 9
// slacks for kSoft), built with explicit matrix powers:
//   X = [x_1; ...; x_N] = Phi x_0 + Gamma U,  Phi_k = A^k,  Gamma_kj = A^{k-1-j} B.
// Cost 0.5 z^T H z + f^T z + const; rows G z <= h, E z = e.
struct Condensed {
  int n = 0;
  int nz = 0;  // 4N (+ 9)
  MatrixXd Phi, Gamma, W, H, G, E;
  VectorXd R, f, h, e;
  std::vector<std::string> row_names;

  explicit Condensed(const ReferenceQpProblem& p) {
    const MpcOptions& o = p.options;
    n = o.horizon;
    const bool soft = o.terminal == TerminalConstraint::kSoft;
    const int nu = 4 * n;
    nz = nu + (soft ? 9 : 0);

    Phi = MatrixXd::Zero(9 * n, 9);
    Gamma = MatrixXd::Zero(9 * n, nu);
    Mat9 power = Mat9::Identity();  // A^k
    std::vector<Mat9> powers;
    for (int k = 0; k <= n; ++k) {
      powers.push_back(power);
      power = power * p.A;
    }
    for (int k = 1; k <= n; ++k) {
      Phi.block(9 * (k - 1), 0, 9, 9) = powers[static_cast<std::size_t>(k)];
      for (int j = 0; j < k; ++j) {
        Gamma.block(9 * (k - 1), 4 * j, 9, 4) = powers[static_cast<std::size_t>(k - 1 - j)] * p.B;
      }
    }
    R = VectorXd(9 * n);
    for (int k = 1; k <= n; ++k) R.segment(9 * (k - 1), 9) = Ref(p, k);
    W = MatrixXd::Zero(9 * n, 9 * n);
    for (int k = 1; k < n; ++k) W.block(9 * (k - 1), 9 * (k - 1), 9, 9) = o.q_x.asDiagonal();
    W.block(9 * (n - 1), 9 * (n - 1), 9, 9) = 0.5 * (p.Q_f + p.Q_f.transpose());
    MatrixXd Ru = MatrixXd::Zero(nu, nu);
    for (int k = 0; k < n; ++k) Ru.block(4 * k, 4 * k, 4, 4) = o.q_u.asDiagonal();

    H = MatrixXd::Zero(nz, nz);
    H.topLeftCorner(nu, nu) = 2.0 * (Gamma.transpose() * W * Gamma + Ru);
    f = VectorXd::Zero(nz);
    f.head(nu) = 2.0 * Gamma.transpose() * W * (Phi * p.x0 - R);
    if (soft) f.tail(9).setConstant(o.soft_terminal_weight);

    // Inequalities, one per row of G.
    std::vector<VectorXd> rows;
    std::vector<double> rhs;
    auto add = [&](const VectorXd& g, double bound, std::string name) {
      rows.push_back(g);
      rhs.push_back(bound);
      row_names.push_back(std::move(name));
    };
    const double mg = p.hover_thrust_n;
    const double c = 0.25 * o.arm_length_m;
    for (int k = 0; k < n; ++k) {
      const std::string at = "[" + std::to_string(k) + "]";
      VectorXd g = VectorXd::Zero(nz);
      g[4 * k + 3] = 1.0;
      add(g, o.max_thrust_to_weight * mg - mg, "thrust_max" + at);
      add(-g, mg - o.min_thrust_n, "thrust_min" + at);
      g.setZero();
      g[4 * k + 2] = 1.0;
      add(g, o.yaw_torque_limit_nm, "yaw_torque_max" + at);
      add(-g, o.yaw_torque_limit_nm, "yaw_torque_min" + at);
      for (int j = 0; j < 2; ++j) {
        g.setZero();
        g[4 * k + j] = 1.0;
        g[4 * k + 3] = -c;  //  tau_j <= c (m g + du_3)
        add(g, c * mg, "torque_upper" + std::to_string(j) + at);
        g[4 * k + j] = -1.0;  // -tau_j <= c (m g + du_3)
        add(g, c * mg, "torque_lower" + std::to_string(j) + at);
      }
    }
    for (int k = 1; k <= n; ++k) {
      const std::string at = "[" + std::to_string(k) + "]";
      for (int i = 3; i <= 5; ++i) {
        const double limit = i == 5 ? o.yaw_limit_rad : o.tilt_limit_rad;
        const int r = 9 * (k - 1) + i;
        const double free = (Phi.row(r) * p.x0)(0);
        VectorXd g = VectorXd::Zero(nz);
        g.head(nu) = Gamma.row(r).transpose();
        add(g, limit - free, "angle_max" + std::to_string(i) + at);
        add(-g, limit + free, "angle_min" + std::to_string(i) + at);
      }
    }
    // Terminal error e_N = Gamma_N U + A^N x_0 - r_N.
    const MatrixXd GammaN = Gamma.bottomRows(9);
    const VectorXd freeN = Phi.bottomRows(9) * p.x0 - Ref(p, n);
    if (soft) {  // e_N - s <= 0, -e_N - s <= 0 (s >= 0 is implied, left out to keep the rows independent)
      for (int i = 0; i < 9; ++i) {
        VectorXd g = VectorXd::Zero(nz);
        g.head(nu) = GammaN.row(i).transpose();
        g[nu + i] = -1.0;
        add(g, -freeN[i], "soft_upper" + std::to_string(i));
        g.head(nu) *= -1.0;
        add(g, freeN[i], "soft_lower" + std::to_string(i));
      }
    }
    G = MatrixXd(static_cast<Eigen::Index>(rows.size()), nz);
    h = VectorXd(static_cast<Eigen::Index>(rows.size()));
    for (std::size_t r = 0; r < rows.size(); ++r) {
      G.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
      h[static_cast<Eigen::Index>(r)] = rhs[r];
    }
    if (o.terminal == TerminalConstraint::kEquality) {
      E = MatrixXd::Zero(9, nz);
      E.leftCols(nu) = GammaN;
      e = -freeN;
    } else {
      E = MatrixXd::Zero(0, nz);
      e = VectorXd::Zero(0);
    }
  }

  static const Vec9& Ref(const ReferenceQpProblem& p, int k) {
    return p.x_ref.size() == 1 ? p.x_ref[0] : p.x_ref[static_cast<std::size_t>(k)];
  }

  // z of a reference solution: stacked du, and for kSoft s = |x_N - r_N| from the rollout.
  VectorXd Pack(const ReferenceQpProblem& p, const ReferenceQpSolution& s) const {
    VectorXd z = VectorXd::Zero(nz);
    for (int k = 0; k < n; ++k) z.segment(4 * k, 4) = s.du[static_cast<std::size_t>(k)];
    if (nz > 4 * n) z.tail(9) = (Phi.bottomRows(9) * p.x0 + Gamma.bottomRows(9) * z.head(4 * n) - Ref(p, n)).cwiseAbs();
    return z;
  }
};

// Trajectory and cost of the problem statement, by a plain rollout.
std::vector<Vec9> Rollout(const ReferenceQpProblem& p, const std::vector<Vec4>& du) {
  std::vector<Vec9> x{p.x0};
  for (const Vec4& u : du) x.push_back(p.A * x.back() + p.B * u);
  return x;
}

double Cost(const ReferenceQpProblem& p, const std::vector<Vec4>& du) {
  const std::vector<Vec9> x = Rollout(p, du);
  const int n = p.options.horizon;
  double cost = 0.0;
  for (int k = 0; k < n; ++k) {
    const Vec9 err = x[static_cast<std::size_t>(k)] - Condensed::Ref(p, k);
    const Vec4& u = du[static_cast<std::size_t>(k)];
    cost += err.dot(p.options.q_x.cwiseProduct(err)) + u.dot(p.options.q_u.cwiseProduct(u));
  }
  const Vec9 err = x[static_cast<std::size_t>(n)] - Condensed::Ref(p, n);
  cost += err.dot(p.Q_f * err);
  if (p.options.terminal == TerminalConstraint::kSoft) cost += p.options.soft_terminal_weight * err.lpNorm<1>();
  return cost;
}

std::vector<Vec4> Unstack(const VectorXd& u, int n) {
  std::vector<Vec4> du;
  for (int k = 0; k < n; ++k) du.push_back(u.segment(4 * k, 4));
  return du;
}

// Unconstrained LQ (kRiccati): min ||W^1/2 (Gamma U + Phi x0 - R)||^2 + ||Ru^1/2 U||^2
// by Householder QR of the stacked weighted least-squares system.
VectorXd UnconstrainedLeastSquares(const ReferenceQpProblem& p, const Condensed& c) {
  const int n = c.n;
  const MpcOptions& o = p.options;
  MatrixXd sqrtW = MatrixXd::Zero(9 * n, 9 * n);
  for (int k = 1; k < n; ++k) sqrtW.block(9 * (k - 1), 9 * (k - 1), 9, 9) = o.q_x.cwiseSqrt().asDiagonal();
  const Eigen::LLT<Mat9> llt(0.5 * (p.Q_f + p.Q_f.transpose()));  // Q_f = L L^T, e^T Q_f e = ||L^T e||^2
  EXPECT_EQ(llt.info(), Eigen::Success);
  sqrtW.block(9 * (n - 1), 9 * (n - 1), 9, 9) = llt.matrixU().toDenseMatrix();
  MatrixXd M(13 * n, 4 * n);
  M.topRows(9 * n) = sqrtW * c.Gamma;
  M.bottomRows(4 * n).setZero();
  for (int k = 0; k < n; ++k) M.block(9 * n + 4 * k, 4 * k, 4, 4) = o.q_u.cwiseSqrt().asDiagonal();
  VectorXd b = VectorXd::Zero(13 * n);
  b.head(9 * n) = -sqrtW * (c.Phi * p.x0 - c.R);
  return M.householderQr().solve(b);
}

// Equality-terminal LQ: [H E^T; E 0] [U; mu] = [-f; e], full-pivoting LU.
VectorXd EqualityKktSolve(const Condensed& c, VectorXd* multipliers) {
  const Eigen::Index nz = c.nz, ne = c.E.rows();
  MatrixXd K = MatrixXd::Zero(nz + ne, nz + ne);
  K.topLeftCorner(nz, nz) = c.H;
  K.topRightCorner(nz, ne) = c.E.transpose();
  K.bottomLeftCorner(ne, nz) = c.E;
  VectorXd rhs(nz + ne);
  rhs << -c.f, c.e;
  const VectorXd sol = K.fullPivLu().solve(rhs);
  if (multipliers != nullptr) *multipliers = sol.tail(ne);
  return sol.head(nz);
}

// Lawson-Hanson NNLS: min ||M y - b|| s.t. y >= 0, active-set method.
VectorXd Nnls(const MatrixXd& M, const VectorXd& b) {
  const Eigen::Index n = M.cols();
  VectorXd y = VectorXd::Zero(n);
  std::vector<bool> passive(static_cast<std::size_t>(n), false);
  const double tol = 1e-13 * std::max(1.0, M.cwiseAbs().maxCoeff() * b.cwiseAbs().maxCoeff());
  auto solve_passive = [&]() {
    std::vector<Eigen::Index> idx;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (passive[static_cast<std::size_t>(j)]) idx.push_back(j);
    }
    MatrixXd Mp(M.rows(), static_cast<Eigen::Index>(idx.size()));
    for (std::size_t a = 0; a < idx.size(); ++a) Mp.col(static_cast<Eigen::Index>(a)) = M.col(idx[a]);
    const VectorXd zp = Mp.colPivHouseholderQr().solve(b);
    VectorXd z = VectorXd::Zero(n);
    for (std::size_t a = 0; a < idx.size(); ++a) z[idx[a]] = zp[static_cast<Eigen::Index>(a)];
    return z;
  };
  for (int outer = 0; outer < 10 * static_cast<int>(n) + 10; ++outer) {
    const VectorXd w = M.transpose() * (b - M * y);
    Eigen::Index best = -1;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (!passive[static_cast<std::size_t>(j)] && w[j] > tol && (best < 0 || w[j] > w[best])) best = j;
    }
    if (best < 0) break;
    passive[static_cast<std::size_t>(best)] = true;
    for (int inner = 0; inner <= static_cast<int>(n); ++inner) {
      const VectorXd z = solve_passive();
      double alpha = 1.0;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (passive[static_cast<std::size_t>(j)] && z[j] <= 0.0) {
          const double gap = y[j] - z[j];
          alpha = std::min(alpha, gap > 0.0 ? y[j] / gap : 0.0);
        }
      }
      y += alpha * (z - y);
      if (alpha >= 1.0) break;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (passive[static_cast<std::size_t>(j)] && y[j] <= 1e-15) {
          passive[static_cast<std::size_t>(j)] = false;
          y[j] = 0.0;
        }
      }
    }
  }
  return y;
}

// min ||J y - b|| with y.head(num_nonnegative) >= 0 and the rest (equality
// multipliers) free, written as y = [y_+; mu_+ - mu_-] for NNLS.
VectorXd SignConstrainedMultipliers(const MatrixXd& J, const VectorXd& b, Eigen::Index num_nonnegative) {
  const Eigen::Index nf = J.cols() - num_nonnegative;
  MatrixXd M(J.rows(), J.cols() + nf);
  M << J, -J.rightCols(nf);
  const VectorXd y = Nnls(M, b);
  VectorXd lambda = y.head(J.cols());
  lambda.tail(nf) -= y.tail(nf);
  return lambda;
}

struct KktReport {
  double max_violation = 0.0;        // max(G z - h)+ and |E z - e|
  double dynamics_residual = 0.0;    // reference x vs rollout of its du
  double stationarity_residual = 0.0;
  double min_inequality_multiplier = 0.0;
  double gradient_norm = 0.0;
  int num_active = 0;
  bool used_nnls = false;  // least-squares multipliers had a negative entry
  std::vector<std::string> active;
  VectorXd equality_multipliers;
};

// KKT conditions of the condensed QP at the reference's du: rows with slack
// below active_tol are active; their multipliers (and the equality rows')
// are the least-squares solution of H z + f + G_A^T lambda + E^T mu = 0.
KktReport CheckKkt(const ReferenceQpProblem& p, const ReferenceQpSolution& s, double active_tol = 1e-7) {
  const Condensed c(p);
  KktReport rep;
  const VectorXd z = c.Pack(p, s);
  const std::vector<Vec9> x = Rollout(p, s.du);
  for (std::size_t k = 0; k < x.size(); ++k) {
    rep.dynamics_residual = std::max(rep.dynamics_residual, (x[k] - s.x[k]).lpNorm<Eigen::Infinity>());
  }
  const VectorXd slack = c.h - c.G * z;
  rep.max_violation = std::max(0.0, -slack.minCoeff());
  if (c.E.rows() > 0) rep.max_violation = std::max(rep.max_violation, (c.E * z - c.e).lpNorm<Eigen::Infinity>());

  std::vector<Eigen::Index> active;
  for (Eigen::Index r = 0; r < slack.size(); ++r) {
    if (slack[r] < active_tol) {
      active.push_back(r);
      rep.active.push_back(c.row_names[static_cast<std::size_t>(r)]);
    }
  }
  rep.num_active = static_cast<int>(active.size());
  const Eigen::Index na = static_cast<Eigen::Index>(active.size()), ne = c.E.rows();
  MatrixXd J(c.nz, na + ne);  // columns: normals of active rows, then equality rows
  for (Eigen::Index a = 0; a < na; ++a) J.col(a) = c.G.row(active[static_cast<std::size_t>(a)]).transpose();
  if (ne > 0) J.rightCols(ne) = c.E.transpose();
  const VectorXd grad = c.H * z + c.f;
  rep.gradient_norm = grad.lpNorm<Eigen::Infinity>();
  VectorXd lambda = VectorXd::Zero(na + ne);
  if (na + ne > 0) lambda = J.colPivHouseholderQr().solve(-grad);
  if (na > 0 && lambda.head(na).minCoeff() < 0.0) {
    // Degenerate active set (dependent normals, e.g. zero thrust with both
    // torque-cone rows): the minimum-norm multipliers need not be the
    // nonnegative ones, so look for nonnegative ones directly.
    lambda = SignConstrainedMultipliers(J, -grad, na);
    rep.used_nnls = true;
  }
  rep.stationarity_residual = (grad + J * lambda).lpNorm<Eigen::Infinity>();
  rep.min_inequality_multiplier = na > 0 ? lambda.head(na).minCoeff() : 0.0;
  rep.equality_multipliers = lambda.tail(ne);
  return rep;
}

void ExpectTrajectoriesNear(const ReferenceQpSolution& s, const std::vector<Vec4>& du, const std::vector<Vec9>& x,
                            double tol) {
  ASSERT_EQ(s.du.size(), du.size());
  ASSERT_EQ(s.x.size(), x.size());
  double du_err = 0.0, x_err = 0.0;
  for (std::size_t k = 0; k < du.size(); ++k) du_err = std::max(du_err, (s.du[k] - du[k]).lpNorm<Eigen::Infinity>());
  for (std::size_t k = 0; k < x.size(); ++k) x_err = std::max(x_err, (s.x[k] - x[k]).lpNorm<Eigen::Infinity>());
  EXPECT_LE(du_err, tol);
  EXPECT_LE(x_err, tol);
  std::cout << "  [reference_qp] max |du - du_expected| = " << du_err << ", max |x - x_expected| = " << x_err << "\n";
}

// ---------------------------------------------------------------------------

TEST(ReferenceQpTest, RejectsMalformedProblems) {
  MpcOptions o;
  ReferenceQpProblem p = MakeProblem(o, Vec9::Zero());
  p.x_ref.assign(3, Vec9::Zero());
  ReferenceQpSolution s = SolveReferenceQp(p);
  EXPECT_EQ(s.status, Status::kFailed);
  EXPECT_NE(s.message.find("x_ref"), std::string::npos) << s.message;
  p = MakeProblem(o, Vec9::Zero());
  p.options.horizon = 0;
  EXPECT_EQ(SolveReferenceQp(p).status, Status::kFailed);
}

TEST(ReferenceQpTest, HoverIsOptimalAtHover) {
  const ReferenceQpProblem p = MakeProblem(MpcOptions{}, Vec9::Zero());
  const ReferenceQpSolution s = SolveTimed(p);
  ASSERT_EQ(s.status, Status::kSolved) << s.message;
  for (const Vec4& u : s.du) EXPECT_LE(u.lpNorm<Eigen::Infinity>(), 1e-10);
  EXPECT_LE(std::abs(s.objective), 1e-12);
}

// (1) No active inequality: the unconstrained LQ solution by dense least squares.
TEST(ReferenceQpTest, MatchesUnconstrainedLeastSquaresWhenNothingIsActive) {
  struct Case {
    int horizon;
    Vec9 x0;
    bool time_varying_reference;
  };
  const std::vector<Case> cases = {
      {10, 1e-3 * MakeState(1, -2, 0.5, 1, -1, 2, 3, -1, 0.5), false},
      {10, 1e-2 * MakeState(-0.3, 0.2, 1, -0.5, 0.4, 0.1, 0.2, 0.3, -0.4), true},
      {30, 1e-3 * MakeState(2, 1, -1, 0.2, 0.3, -0.5, 1, 1, 1), true},
  };
  for (const Case& tc : cases) {
    SCOPED_TRACE("horizon " + std::to_string(tc.horizon));
    MpcOptions o;
    o.horizon = tc.horizon;
    std::vector<Vec9> ref{Vec9::Zero()};
    if (tc.time_varying_reference) {
      ref.clear();
      for (int k = 0; k <= tc.horizon; ++k) {
        ref.push_back(1e-3 * MakeState(std::sin(0.3 * k), 0.5, -std::cos(0.2 * k), 0, 0, 0.1 * k / tc.horizon, 0, 0, 0));
      }
    }
    const ReferenceQpProblem p = MakeProblem(o, tc.x0, ref);
    const ReferenceQpSolution s = SolveTimed(p);
    ASSERT_EQ(s.status, Status::kSolved) << s.message;

    const Condensed c(p);
    const VectorXd u = UnconstrainedLeastSquares(p, c);
    const std::vector<Vec4> du = Unstack(u, tc.horizon);
    const std::vector<Vec9> x = Rollout(p, du);
    // The expected solution really has no active constraint (else the case proves nothing).
    ReferenceQpSolution expected;
    expected.du = du;
    expected.x = x;
    EXPECT_EQ(CheckKkt(p, expected, 1e-3).num_active, 0);

    ExpectTrajectoriesNear(s, du, x, 1e-8);
    EXPECT_NEAR(s.objective, Cost(p, du), 1e-9 * std::max(1.0, std::abs(s.objective)));
    EXPECT_NEAR(s.objective, Cost(p, s.du), 1e-12 * std::max(1.0, std::abs(s.objective)));
  }
}

// Equality terminal with nothing else active: the equality-constrained KKT solve.
TEST(ReferenceQpTest, MatchesEqualityKktSolveWhenOnlyTheTerminalIsActive) {
  MpcOptions o;
  o.terminal = TerminalConstraint::kEquality;
  const ReferenceQpProblem p = MakeProblem(o, 1e-3 * MakeState(1, -1, 0.5, 0.5, -0.5, 1, 1, -2, 1));
  const ReferenceQpSolution s = SolveTimed(p);
  ASSERT_EQ(s.status, Status::kSolved) << s.message;
  const Condensed c(p);
  const VectorXd u = EqualityKktSolve(c, nullptr);
  const std::vector<Vec4> du = Unstack(u, o.horizon);
  ExpectTrajectoriesNear(s, du, Rollout(p, du), 1e-8);
  EXPECT_LE(s.x.back().lpNorm<Eigen::Infinity>(), 1e-10);
}

// (2) Active constraints: KKT conditions of the condensed QP written here.
TEST(ReferenceQpTest, SatisfiesKktConditionsWithActiveConstraints) {
  struct Case {
    std::string name;
    MpcOptions options;
    Vec9 x0;
    std::vector<Vec9> ref;
    std::vector<std::string> must_be_active;  // row-name prefixes
  };
  std::vector<Case> cases;
  {
    Case c{"tilt and torques", MpcOptions{}, MakeState(3, -2, -4, 0.3, -0.25, 0.1, 2, -3, 1), {Vec9::Zero()}, {}};
    cases.push_back(c);
  }
  {
    Case c{"yaw torque", MpcOptions{}, MakeState(0, 0, 0, 0, 0, 0.3, 0, 0, -1), {Vec9::Zero()}, {"yaw_torque"}};
    cases.push_back(c);
  }
  {
    Case c{"low thrust, torque cone", MpcOptions{}, MakeState(0, 0, 3, 0.1, -0.1, 0, -3, 3, 0), {Vec9::Zero()},
           {"thrust_min", "torque"}};
    cases.push_back(c);
  }
  {
    MpcOptions o;
    o.horizon = 25;
    Case c{"long horizon, tracking", o, MakeState(1, 0, 0, 0, 0.3, 0, 0, 2, 0), {}, {"angle_max4"}};
    for (int k = 0; k <= o.horizon; ++k) c.ref.push_back(MakeState(-2, 1, 0.5 * std::sin(0.2 * k), 0, 0, 0, 0, 0, 0));
    cases.push_back(c);
  }
  {
    MpcOptions o;
    o.terminal = TerminalConstraint::kSoft;
    Case c{"soft terminal", o, MakeState(2, -1, 1, 0.2, 0.1, 0.2, 1, 1, -0.5), {Vec9::Zero()}, {"soft"}};
    cases.push_back(c);
  }
  {
    MpcOptions o;
    o.terminal = TerminalConstraint::kEquality;
    o.horizon = 40;
    Case c{"equality terminal with inequalities", o, MakeState(-1, 0, -0.5, 0, 0.3, 0.05, 0, 2, -0.2), {Vec9::Zero()},
           {"angle_max4"}};
    cases.push_back(c);
  }

  for (const Case& tc : cases) {
    SCOPED_TRACE(tc.name);
    const ReferenceQpProblem p = MakeProblem(tc.options, tc.x0, tc.ref);
    const ReferenceQpSolution s = SolveTimed(p);
    ASSERT_EQ(s.status, Status::kSolved) << s.message;
    ASSERT_EQ(s.du.size(), static_cast<std::size_t>(tc.options.horizon));
    ASSERT_EQ(s.x.size(), static_cast<std::size_t>(tc.options.horizon) + 1);
    const KktReport rep = CheckKkt(p, s);
    std::string active;
    for (const std::string& a : rep.active) active += a + " ";
    std::cout << "  [reference_qp] " << tc.name << ": " << rep.num_active << " active (" << active
              << "), stationarity " << rep.stationarity_residual << " (|grad| " << rep.gradient_norm
              << "), min multiplier " << rep.min_inequality_multiplier << (rep.used_nnls ? " (NNLS)" : "") << ", violation " << rep.max_violation << "\n";
    EXPECT_GT(rep.num_active, 0);
    for (const std::string& prefix : tc.must_be_active) {
      EXPECT_TRUE(std::any_of(rep.active.begin(), rep.active.end(),
                              [&](const std::string& a) { return a.rfind(prefix, 0) == 0; }))
          << prefix << " not active: " << active;
    }
    EXPECT_LE(rep.max_violation, 1e-8);
    EXPECT_LE(rep.dynamics_residual, 1e-8);
    EXPECT_LE(rep.stationarity_residual, 1e-8 * std::max(1.0, rep.gradient_norm));
    EXPECT_GE(rep.min_inequality_multiplier, -1e-8);
    EXPECT_NEAR(s.objective, Cost(p, s.du), 1e-12 * std::max(1.0, std::abs(s.objective)));
  }
}

// The KKT check above is not vacuous: a slightly perturbed optimum fails it.
TEST(ReferenceQpTest, KktCheckRejectsAPerturbedSolution) {
  const ReferenceQpProblem p = MakeProblem(MpcOptions{}, MakeState(0, 0, 0, 0, 0, 0.3, 0, 0, -1));
  ReferenceQpSolution s = SolveReferenceQp(p);
  ASSERT_EQ(s.status, Status::kSolved) << s.message;
  ASSERT_LE(CheckKkt(p, s).stationarity_residual, 1e-10);
  s.du[3][0] += 1e-5;  // a free input: stationarity breaks
  s.x = Rollout(p, s.du);
  const KktReport moved = CheckKkt(p, s);
  EXPECT_GT(moved.stationarity_residual, 1e-6);
  s = SolveReferenceQp(p);
  s.du[3][2] -= 1e-3;  // off the active yaw-torque bound, into the interior: the bound's multiplier is lost
  s.x = Rollout(p, s.du);
  const KktReport released = CheckKkt(p, s);
  EXPECT_GT(released.stationarity_residual, 1e-3);
}

// A time-varying reference whose terminal target lies outside the tilt box is
// still a well-posed QP (the box is on x, not on r).
TEST(ReferenceQpTest, ReferenceOutsideTheBoxIsFine) {
  MpcOptions o;
  std::vector<Vec9> ref(static_cast<std::size_t>(o.horizon) + 1, MakeState(0, 0, 0, 0.5, 0, 0, 0, 0, 0));
  const ReferenceQpProblem p = MakeProblem(o, MakeState(0, 0, 0, 0.3, 0, 0, 2, 0, 0), ref);
  const ReferenceQpSolution s = SolveTimed(p);
  ASSERT_EQ(s.status, Status::kSolved) << s.message;
  const KktReport rep = CheckKkt(p, s);
  EXPECT_GT(rep.num_active, 0);
  EXPECT_LE(rep.max_violation, 1e-8);
  EXPECT_LE(rep.stationarity_residual, 1e-8 * std::max(1.0, rep.gradient_norm));
  EXPECT_GE(rep.min_inequality_multiplier, -1e-8);
}

// (3) x_N = 0 from 1 m/s in 0.1 s needs ~10 m/s^2: far beyond the tilt box.
TEST(ReferenceQpTest, DetectsInfeasibleEqualityTerminal) {
  MpcOptions o;
  o.terminal = TerminalConstraint::kEquality;
  o.horizon = 10;
  for (int axis = 0; axis < 3; ++axis) {
    SCOPED_TRACE("velocity axis " + std::to_string(axis));
    Vec9 x0 = Vec9::Zero();
    x0[axis] = 1.0;
    const ReferenceQpSolution s = SolveTimed(MakeProblem(o, x0));
    EXPECT_EQ(s.status, Status::kInfeasible) << s.message;
  }
}

// (4) The soft terminal is an exact penalty: with rho above the equality
// multipliers it reproduces the equality solution.
TEST(ReferenceQpTest, SoftTerminalWithLargeWeightMatchesEquality) {
  struct Case {
    int horizon;
    Vec9 x0;
  };
  const std::vector<Case> cases = {
      {10, 1e-3 * MakeState(1, -1, 0.5, 0.5, -0.5, 1, 1, -2, 1)},
      {40, MakeState(-1, 0, -0.5, 0, 0.3, 0.05, 0, 2, -0.2)},  // with active inequalities
  };
  for (const Case& tc : cases) {
    SCOPED_TRACE("horizon " + std::to_string(tc.horizon));
    MpcOptions o;
    o.horizon = tc.horizon;
    o.terminal = TerminalConstraint::kEquality;
    const ReferenceQpProblem pe = MakeProblem(o, tc.x0);
    const ReferenceQpSolution se = SolveTimed(pe);
    ASSERT_EQ(se.status, Status::kSolved) << se.message;
    const KktReport rep = CheckKkt(pe, se);
    const double mu_max = rep.equality_multipliers.lpNorm<Eigen::Infinity>();

    o.terminal = TerminalConstraint::kSoft;
    o.soft_terminal_weight = std::max(1e4, 10.0 * mu_max);
    const ReferenceQpProblem ps = MakeProblem(o, tc.x0);
    const ReferenceQpSolution ss = SolveTimed(ps);
    ASSERT_EQ(ss.status, Status::kSolved) << ss.message;
    std::cout << "  [reference_qp] equality multipliers |mu|_inf = " << mu_max << ", rho = " << o.soft_terminal_weight
              << "\n";
    ExpectTrajectoriesNear(ss, se.du, se.x, 1e-7);
    EXPECT_LE(ss.x.back().lpNorm<Eigen::Infinity>(), 1e-9);
    EXPECT_NEAR(ss.objective, se.objective, 1e-8 * std::max(1.0, se.objective));
  }
}

// The DARE terminal weight the controller uses (riccati.h), as a realistic Q_f.
TEST(ReferenceQpTest, WorksWithTheDareTerminalWeight) {
  MpcOptions o;
  ReferenceQpProblem p = MakeProblem(o, MakeState(2, -1, 0, 0.2, 0.3, 0, 1, 2, 0));
  const controllers::DareResult dare = controllers::SolveDare(p.A, p.B, MatrixXd(o.q_x.asDiagonal()),
                                                              MatrixXd(o.q_u.asDiagonal()));
  ASSERT_EQ(dare.status, controllers::DareResult::Status::kConverged) << dare.message;
  p.Q_f = dare.P;
  const ReferenceQpSolution s = SolveTimed(p);
  ASSERT_EQ(s.status, Status::kSolved) << s.message;
  const KktReport rep = CheckKkt(p, s);
  std::cout << "  [reference_qp] DARE Q_f: " << rep.num_active << " active, stationarity "
            << rep.stationarity_residual << " (|grad| " << rep.gradient_norm << ")\n";
  EXPECT_LE(rep.max_violation, 1e-8);
  EXPECT_LE(rep.stationarity_residual, 1e-8 * std::max(1.0, rep.gradient_norm));
  EXPECT_GE(rep.min_inequality_multiplier, -1e-8);
}

}  // namespace
}  // namespace servobench::testing
