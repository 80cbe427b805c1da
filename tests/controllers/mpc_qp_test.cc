#include "servobench/controllers/mpc_qp.h"

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "allocation_counter.h"
#include "result_value.h"


namespace servobench::controllers {
namespace {

struct QpSetup {
  QuadrotorParams params;
  DiscreteLinearModel model;
  MpcOptions options;
};

QpSetup PaperSetup(int horizon = 10, TerminalConstraint terminal = TerminalConstraint::kRiccati) {
  QpSetup s;
  const auto lin = LinearizeAtHover(s.params);
  s.model = DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  s.options.horizon = horizon;
  s.options.terminal = terminal;
  return s;
}

std::shared_ptr<const MpcQp> Make(const QpSetup& s) {
  return testing::ValueOrFail(MpcQp::Create(s.model, s.params, s.options));
}

// An independent dense formulation of (27)-(28) in the stacked inputs U,
// written from the problem statement with explicit matrix powers:
// cost(U) = U^T H U + 2 f^T U + c, rows G U >= b, equalities E U = e.
struct DenseQp {
  Eigen::MatrixXd H, G, E;
  Eigen::VectorXd f, b, e;
  Eigen::MatrixXd Phi_N;  // x_N = Phi x0 + Gamma_N U
};

DenseQp BuildDense(const QpSetup& s, const MatrixA& Q_f, const State& x0, const std::vector<State>& ref) {
  const int N = s.options.horizon, n = 4 * N;
  const Eigen::MatrixXd A = s.model.A, B = s.model.B;
  auto r = [&](int k) { return ref.size() == 1 ? ref[0] : ref[k]; };
  std::vector<Eigen::MatrixXd> Apow(N + 1);
  Apow[0] = Eigen::MatrixXd::Identity(9, 9);
  for (int k = 1; k <= N; ++k) Apow[k] = Apow[k - 1] * A;
  DenseQp d;
  d.H = Eigen::MatrixXd::Zero(n, n);
  d.f = Eigen::VectorXd::Zero(n);
  const Eigen::MatrixXd Qx = s.options.q_x.asDiagonal();
  std::vector<Eigen::MatrixXd> Gam(N + 1, Eigen::MatrixXd::Zero(9, n));
  for (int k = 1; k <= N; ++k) {
    for (int j = 0; j < k; ++j) Gam[k].block(0, 4 * j, 9, 4) = Apow[k - 1 - j] * B;
    const Eigen::MatrixXd Qk = (k == N) ? Eigen::MatrixXd(Q_f) : Qx;
    d.H += Gam[k].transpose() * Qk * Gam[k];
    d.f += Gam[k].transpose() * Qk * (Apow[k] * x0 - r(k));
  }
  for (int k = 0; k < N; ++k) d.H.block(4 * k, 4 * k, 4, 4) += Eigen::MatrixXd(s.options.q_u.asDiagonal());
  const double mg = s.params.HoverThrustN(), c = s.options.arm_length_m / 4;
  std::vector<Eigen::VectorXd> rows;
  std::vector<double> bounds;
  auto add = [&](const Eigen::VectorXd& g, double bound) {
    rows.push_back(g);
    bounds.push_back(bound);
  };
  for (int k = 0; k < N; ++k) {
    auto e = [&](int i) {
      Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
      v[4 * k + i] = 1;
      return v;
    };
    add(e(3), s.options.min_thrust_n - mg);
    add(-e(3), -(s.options.max_thrust_to_weight * mg - mg));
    add(e(2), -s.options.yaw_torque_limit_nm);
    add(-e(2), -s.options.yaw_torque_limit_nm);
    for (int axis = 0; axis < 2; ++axis) {
      add(c * e(3) - e(axis), -c * mg);
      add(c * e(3) + e(axis), -c * mg);
    }
  }
  for (int k = 1; k <= N; ++k) {
    const Eigen::VectorXd free = Apow[k] * x0;
    for (int a = 0; a < 3; ++a) {
      const double lim = a < 2 ? s.options.tilt_limit_rad : s.options.yaw_limit_rad;
      add(Gam[k].row(3 + a).transpose(), -lim - free[3 + a]);
      add(-Gam[k].row(3 + a).transpose(), -lim + free[3 + a]);
    }
  }
  d.G.resize(rows.size(), n);
  d.b.resize(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    d.G.row(i) = rows[i].transpose();
    d.b[i] = bounds[i];
  }
  d.E = Gam[N];
  d.e = r(N) - Apow[N] * x0;
  return d;
}

Eigen::VectorXd Stack(const std::vector<Input>& du) {
  Eigen::VectorXd U(4 * du.size());
  for (size_t k = 0; k < du.size(); ++k) U.segment<4>(4 * k) = du[k];
  return U;
}

// KKT of the dense QP at U, for inequality rows and (optionally) the
// terminal equalities: primal feasibility, and multipliers recovered by
// least squares on the active rows must be >= 0 with a small stationarity
// residual. Independent of the solver's own multipliers.
void ExpectKkt(const DenseQp& d, const Eigen::VectorXd& U, bool with_equality, double tol) {
  const Eigen::VectorXd g = d.G * U - d.b;
  ASSERT_GT(g.minCoeff(), -tol) << "primal infeasible";
  std::vector<int> active;
  for (int i = 0; i < g.size(); ++i) {
    if (g[i] < 1e-7) active.push_back(i);
  }
  const int ne = with_equality ? 9 : 0;
  if (with_equality) {
    ASSERT_LT((d.E * U - d.e).cwiseAbs().maxCoeff(), tol);
  }
  Eigen::MatrixXd Nm(U.size(), active.size() + ne);
  for (size_t j = 0; j < active.size(); ++j) Nm.col(j) = d.G.row(active[j]).transpose();
  if (with_equality) Nm.rightCols(ne) = d.E.transpose();
  const Eigen::VectorXd grad = 2 * (d.H * U + d.f);
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(Nm.cols());
  if (Nm.cols() > 0) lambda = Nm.completeOrthogonalDecomposition().solve(grad);
  const double residual = (grad - Nm * lambda).norm() / (1 + grad.norm());
  EXPECT_LT(residual, 1e-7) << "stationarity";
  for (size_t j = 0; j < active.size(); ++j) EXPECT_GT(lambda[j], -1e-6) << "multiplier of row " << active[j];
}

// Every option that would make the QP meaningless must be rejected with a
// message naming the field, never an abort.
TEST(MpcQp, RejectsInvalidOptionsNamingTheField) {
  struct Case {
    void (*mutate)(MpcOptions&);
    const char* field;
  };
  const Case cases[] = {
      {[](MpcOptions& o) { o.horizon = 0; }, "mpc.horizon"},
      {[](MpcOptions& o) { o.q_x[3] = 0.0; }, "mpc.q_x[3]"},
      {[](MpcOptions& o) { o.q_u[0] = -1.0; }, "mpc.q_u[0]"},
      {[](MpcOptions& o) { o.tilt_limit_rad = -0.1; }, "mpc.tilt_limit_rad"},
      {[](MpcOptions& o) { o.max_thrust_to_weight = 0.9; }, "mpc.max_thrust_to_weight"},
      {[](MpcOptions& o) { o.arm_length_m = 0.0; }, "mpc.arm_length_m"},
      {[](MpcOptions& o) { o.min_thrust_n = 100.0; }, "mpc.min_thrust_n"},
      {[](MpcOptions& o) { o.soft_terminal_weight = 0.0; }, "mpc.soft_terminal_weight"},
  };
  for (const Case& c : cases) {
    QpSetup s = PaperSetup();
    c.mutate(s.options);
    const auto refused = MpcQp::Create(s.model, s.params, s.options);
    ASSERT_FALSE(refused) << c.field;
    EXPECT_EQ(refused.error().message.rfind(c.field, 0), 0u) << "got: " << refused.error().message;
    EXPECT_EQ(refused.error().code_as<SetupFailure>(), SetupFailure::kInvalidOptions) << c.field;
  }
  QpSetup s = PaperSetup();
  s.params.mass_kg = -1.0;
  const auto refused = MpcQp::Create(s.model, s.params, s.options);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message, "mass_kg: must be > 0 and finite, got -1");
}

// With no active constraint the answer is the unconstrained least-squares
// optimum; compare with a dense solve built independently.
TEST(MpcQp, UnconstrainedSolveMatchesDenseSolveWithTimeVaryingReference) {
  for (int N : {1, 10, 25}) {
    const QpSetup s = PaperSetup(N);
    auto qp = Make(s);
    MpcWorkspace ws(*qp);
    State x0 = State::Zero();
    x0 << 0.02, -0.01, 0.03, 0.001, -0.002, 0.0, 0.01, 0.0, -0.01;
    std::vector<State> ref(N + 1);
    for (int k = 0; k <= N; ++k) {
      ref[k].setZero();
      ref[k][0] = 0.01 * std::sin(0.3 * k);
      ref[k][2] = -0.01;
    }
    const MpcSolution& sol = qp->Solve(x0, ref, ws);
    ASSERT_EQ(sol.status, MpcSolution::Status::kSolved);
    EXPECT_EQ(sol.iterations, 0);
    const DenseQp d = BuildDense(s, qp->terminal_weight(), x0, ref);
    const Eigen::VectorXd U = -d.H.ldlt().solve(d.f);
    EXPECT_LT((Stack(sol.du) - U).cwiseAbs().maxCoeff(), 1e-9) << "N = " << N;
    // Predicted states follow the model.
    for (int k = 0; k < N; ++k) EXPECT_LT((sol.x[k + 1] - (s.model.A * sol.x[k] + s.model.B * sol.du[k])).norm(), 1e-12);
  }
}

// Closed loop from large velocity errors activates torque, thrust and tilt
// rows; every solution must satisfy KKT of the independent dense QP.
TEST(MpcQp, ConstrainedSolutionsSatisfyKktOfIndependentDenseQp) {
  const QpSetup s = PaperSetup(10);
  auto qp = Make(s);
  MpcWorkspace ws(*qp);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uni(-1.5, 1.5);
  const State hover = State::Zero();
  int constrained = 0;
  for (int trial = 0; trial < 60; ++trial) {
    State x0 = State::Zero();
    for (int i = 0; i < 3; ++i) x0[i] = uni(rng);
    for (int i = 3; i < 5; ++i) x0[i] = 0.2 * uni(rng);
    for (int i = 6; i < 9; ++i) x0[i] = uni(rng);
    ws.Reset();
    const MpcSolution& sol = qp->Solve(x0, {&hover, 1}, ws);
    ASSERT_EQ(sol.status, MpcSolution::Status::kSolved) << sol.message;
    if (sol.iterations > 0) ++constrained;
    ExpectKkt(BuildDense(s, qp->terminal_weight(), x0, {hover}), Stack(sol.du), false, 1e-8);
  }
  EXPECT_GT(constrained, 40) << "the instances must exercise the constraints";
}

// The paper's terminal equality (29) is infeasible for all but tiny
// velocity errors at N = 10; the solver must say so, fast, never NaN.
TEST(MpcQp, EqualityTerminalReportsInfeasibleAndSolvesTinyErrors) {
  const QpSetup s = PaperSetup(10, TerminalConstraint::kEquality);
  auto qp = Make(s);
  MpcWorkspace ws(*qp);
  const State hover = State::Zero();
  State x0 = State::Zero();
  x0[0] = 0.1;
  const MpcSolution& bad = qp->Solve(x0, {&hover, 1}, ws);
  EXPECT_EQ(bad.status, MpcSolution::Status::kInfeasible);
  EXPECT_LT(bad.iterations, 100);
  x0[0] = 0.002;
  ws.Reset();
  const MpcSolution& good = qp->Solve(x0, {&hover, 1}, ws);
  ASSERT_EQ(good.status, MpcSolution::Status::kSolved) << good.message;
  EXPECT_LT(good.terminal_violation, 1e-9);
  ExpectKkt(BuildDense(s, qp->terminal_weight(), x0, {hover}), Stack(good.du), true, 1e-8);
}

// Far from the target the equality is out of reach of the input box; the
// O(N) certificate must prove it with no active-set work, and the verdict
// must be a real one (Ipopt agrees: mpc_qp_reference_test).
TEST(MpcQp, EqualityInfeasibilityIsProvenByCertificateWithoutIterations) {
  auto qp = Make(PaperSetup(10, TerminalConstraint::kEquality));
  MpcWorkspace ws(*qp);
  const State hover = State::Zero();
  for (int axis = 0; axis < 3; ++axis) {
    State x0 = State::Zero();
    // Lateral: tilt must come and go within 0.1 s; vertical: climbing at
    // 2 m/s cannot stop in 0.1 s even at zero thrust (-g).
    x0[axis] = axis < 2 ? 0.5 : 2.0;
    const MpcSolution& sol = qp->Solve(x0, {&hover, 1}, ws);
    EXPECT_EQ(sol.status, MpcSolution::Status::kInfeasible);
    EXPECT_EQ(sol.iterations, 0);
    EXPECT_NE(std::string(sol.message).find("Farkas"), std::string::npos);
    for (const Input& du : sol.du) EXPECT_TRUE(du.allFinite());
  }
}

// An exact penalty reproduces the equality solution whenever that is feasible.
TEST(MpcQp, SoftTerminalEqualsEqualityWhenFeasible) {
  const QpSetup se = PaperSetup(10, TerminalConstraint::kEquality);
  const QpSetup ss = PaperSetup(10, TerminalConstraint::kSoft);
  auto qe = Make(se);
  auto qs = Make(ss);
  MpcWorkspace we(*qe), wsoft(*qs);
  const State hover = State::Zero();
  State x0 = State::Zero();
  x0[1] = 0.003;
  x0[2] = -0.004;
  const MpcSolution& e = qe->Solve(x0, {&hover, 1}, we);
  const MpcSolution& so = qs->Solve(x0, {&hover, 1}, wsoft);
  ASSERT_EQ(e.status, MpcSolution::Status::kSolved);
  ASSERT_EQ(so.status, MpcSolution::Status::kSolved) << so.message;
  EXPECT_LT((Stack(e.du) - Stack(so.du)).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_LT(so.terminal_violation, 1e-8);
  // And where the equality is infeasible, soft still returns a feasible plan.
  x0[0] = 0.5;
  const MpcSolution& far = qs->Solve(x0, {&hover, 1}, wsoft);
  ASSERT_EQ(far.status, MpcSolution::Status::kSolved) << far.message;
  const double far_objective = far.objective;
  const DenseQp d = BuildDense(ss, qs->terminal_weight(), x0, {hover});
  EXPECT_GT((d.G * Stack(far.du) - d.b).minCoeff(), -1e-8) << "soft plan violates an inequality";
  // The riccati-terminal optimum is feasible for the soft problem, so it
  // cannot have a lower soft cost (27) + rho ||x_N - x*||_1.
  auto qr = Make(PaperSetup(10, TerminalConstraint::kRiccati));
  MpcWorkspace wr(*qr);
  const MpcSolution& ric = qr->Solve(x0, {&hover, 1}, wr);
  ASSERT_EQ(ric.status, MpcSolution::Status::kSolved);
  const double ric_soft_cost = ric.objective + ss.options.soft_terminal_weight * (ric.x[10] - hover).cwiseAbs().sum();
  EXPECT_LE(far_objective, ric_soft_cost + 1e-9);
}

// Warm start must pay off across a closed loop: fewer active-set changes.
TEST(MpcQp, WarmStartLowersIterationsInClosedLoop) {
  long total[2] = {0, 0};
  for (int warm = 0; warm < 2; ++warm) {
    QpSetup s = PaperSetup(10);
    s.options.warm_start = warm == 1;
    auto qp = Make(s);
    const State hover = State::Zero();
    for (int seed = 0; seed < 10; ++seed) {
      MpcWorkspace ws(*qp);
      std::mt19937_64 rng(seed);
      std::uniform_real_distribution<double> uni(-1.0, 1.0);
      State x = State::Zero();
      for (int i = 0; i < 3; ++i) x[i] = uni(rng);
      for (int step = 0; step < 150; ++step) {
        const MpcSolution& sol = qp->Solve(x, {&hover, 1}, ws);
        ASSERT_EQ(sol.status, MpcSolution::Status::kSolved);
        total[warm] += sol.iterations;
        x = s.model.A * x + s.model.B * sol.du[0];
      }
    }
  }
  EXPECT_LT(total[1], total[0]) << "cold " << total[0] << " warm " << total[1];
}

// All memory is allocated at setup: a solve, constrained or not, allocates nothing.
TEST(MpcQp, SolveDoesNotAllocate) {
  for (TerminalConstraint t : {TerminalConstraint::kRiccati, TerminalConstraint::kEquality, TerminalConstraint::kSoft}) {
    auto qp = Make(PaperSetup(10, t));
    MpcWorkspace ws(*qp);
    const State hover = State::Zero();
    State x0 = State::Zero();
    x0.head<3>().setConstant(1.0);
    const long before = servobench::testing::HeapAllocations();
    qp->Solve(x0, {&hover, 1}, ws);
    x0.head<3>().setConstant(0.001);
    qp->Solve(x0, {&hover, 1}, ws);
    EXPECT_EQ(servobench::testing::HeapAllocations() - before, 0) << ToString(t);
  }
}

// Non-finite input is a status, not a crash or a NaN command.
TEST(MpcQp, NonFiniteStateIsNumericalError) {
  auto qp = Make(PaperSetup());
  MpcWorkspace ws(*qp);
  const State hover = State::Zero();
  State x0 = State::Zero();
  x0[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(qp->Solve(x0, {&hover, 1}, ws).status, MpcSolution::Status::kNumericalError);
}

// NaN and Inf anywhere in the state or the reference (one stage or all N + 1):
// a status, no NaN in the returned plan, and the next good solve is unharmed.
TEST(MpcQp, NonFiniteStateOrReferenceIsNumericalErrorAndLeavesNoNaN) {
  auto qp = Make(PaperSetup());
  MpcWorkspace ws(*qp);
  const int N = qp->horizon();
  const State good = State::Constant(0.01);
  const double bad_values[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity()};
  const MpcSolution reference_solution = qp->Solve(good, {&good, 1}, ws);
  ASSERT_EQ(reference_solution.status, MpcSolution::Status::kSolved);
  const Input du0 = reference_solution.du[0];
  for (const double bad : bad_values) {
    for (int i = 0; i < kNx; ++i) {
      State x0 = good;
      x0[i] = bad;
      const MpcSolution& a = qp->Solve(x0, {&good, 1}, ws);
      EXPECT_EQ(a.status, MpcSolution::Status::kNumericalError) << "x0[" << i << "] = " << bad;
      for (const Input& u : a.du) EXPECT_TRUE(u.allFinite()) << "x0[" << i << "] = " << bad;
      State r = good;
      r[i] = bad;
      EXPECT_EQ(qp->Solve(good, {&r, 1}, ws).status, MpcSolution::Status::kNumericalError) << "x_ref[" << i << "]";
      std::vector<State> refs(static_cast<std::size_t>(N + 1), good);
      refs[static_cast<std::size_t>(N)] = r;
      EXPECT_EQ(qp->Solve(good, refs, ws).status, MpcSolution::Status::kNumericalError) << "x_ref[N][" << i << "]";
    }
  }
  const MpcSolution& again = qp->Solve(good, {&good, 1}, ws);
  ASSERT_EQ(again.status, MpcSolution::Status::kSolved);
  EXPECT_EQ(again.du[0], du0);
}

}  // namespace
}  // namespace servobench::controllers
