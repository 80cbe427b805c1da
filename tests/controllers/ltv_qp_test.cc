// The LTV QP solver against a dense solve of the same problem: the condensed
// Hessian and gradient built by brute force (simulating unit inputs), the
// unconstrained optimum by a dense Cholesky solve, and constrained solutions
// checked by the KKT conditions of the dense problem (sufficient for a convex
// QP, with the multipliers the solver reports).
#include "servobench/controllers/ltv_qp.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "allocation_counter.h"

namespace servobench::controllers {
namespace {

constexpr int kN = 8;
constexpr int kNz = 13;

void RandomProblem(LtvQp& qp, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  auto rnd = [&](int r, int c) { return Eigen::MatrixXd(Eigen::MatrixXd::NullaryExpr(r, c, [&] { return n(rng); })); };
  const int nz = qp.num_states();
  for (int k = 0; k <= kN; ++k) {
    LtvStage& s = qp.stages()[k];
    s.A = Eigen::MatrixXd::Identity(nz, nz) + 0.15 * rnd(nz, nz);
    s.B = 0.3 * rnd(nz, kNu);
    s.c = 0.1 * rnd(nz, 1);
    const Eigen::MatrixXd M = rnd(nz, nz);
    s.Q = 0.2 * M.transpose() * M / nz;
    s.q = rnd(nz, 1);
    const Eigen::MatrixXd W = rnd(kNu, kNu);
    s.R = W.transpose() * W / kNu + Eigen::Matrix4d::Identity();
    s.r = 0.5 * rnd(kNu, 1);
    // The block structure LtvQpOptions::driven_states promises (as ltv_mpc's
    // vehicle and features): A = [[A11, 0], [A21, A22]], B = [B1; 0].
    if (const int b = qp.options().driven_states; b > 0) {
      s.A.topRightCorner(b, nz - b).setZero();
      s.B.bottomRows(nz - b).setZero();
      // LtvQpOptions::undriven_block: A22 block diagonal (ltv_mpc's points).
      if (const int d = qp.options().undriven_block; d > 0) {
        const Eigen::MatrixXd A22 = s.A.bottomRightCorner(nz - b, nz - b);
        s.A.bottomRightCorner(nz - b, nz - b).setZero();
        for (int j = 0; j < nz - b; j += d) s.A.block(b + j, b + j, d, d) = A22.block(j, j, d, d);
      }
    }
  }
  qp.z0() = rnd(nz, 1);
}

// Every solver test runs on dense stages, on the block structure, and on the
// block structure with a block-diagonal A22 (2 x 2 blocks, as ltv_mpc's).
struct Structure {
  int driven_states, undriven_block;
};
constexpr std::array<Structure, 3> kDrivenStates = {{{0, 0}, {9, 0}, {9, 2}}};
LtvQpOptions WithStructure(LtvQpOptions options, Structure structure) {
  options.driven_states = structure.driven_states;
  options.undriven_block = structure.undriven_block;
  return options;
}

struct Dense {
  Eigen::MatrixXd H;  // Hessian in v = [u_0; ...; u_{N-1}]
  Eigen::VectorXd f;
  std::vector<Eigen::MatrixXd> G;   // z_k = zbar_k + G_k v
  std::vector<Eigen::VectorXd> zbar;
};

std::vector<Eigen::VectorXd> Simulate(const LtvQp& qp, const Eigen::VectorXd& v) {
  std::vector<Eigen::VectorXd> z(kN + 1);
  z[0] = qp.z0();
  for (int k = 0; k < kN; ++k) {
    const LtvStage& s = qp.stages()[k];
    z[k + 1] = s.A * z[k] + s.B * v.segment<kNu>(kNu * k) + s.c;
  }
  return z;
}

Dense Condense(const LtvQp& qp) {
  const int nv = kNu * kN;
  Dense d;
  d.zbar = Simulate(qp, Eigen::VectorXd::Zero(nv));
  d.G.assign(kN + 1, Eigen::MatrixXd::Zero(qp.num_states(), nv));
  for (int i = 0; i < nv; ++i) {
    const std::vector<Eigen::VectorXd> z = Simulate(qp, Eigen::VectorXd::Unit(nv, i));
    for (int k = 0; k <= kN; ++k) d.G[k].col(i) = z[k] - d.zbar[k];
  }
  d.H = Eigen::MatrixXd::Zero(nv, nv);
  d.f = Eigen::VectorXd::Zero(nv);
  for (int k = 0; k <= kN; ++k) {
    const LtvStage& s = qp.stages()[k];
    const Eigen::MatrixXd Q = s.Q;
    d.H += d.G[k].transpose() * Q * d.G[k];
    d.f += d.G[k].transpose() * (Q * d.zbar[k] + Eigen::VectorXd(s.q));
    if (k < kN) {
      d.H.block<kNu, kNu>(kNu * k, kNu * k) += s.R;
      d.f.segment<kNu>(kNu * k) += s.r;
    }
  }
  return d;
}

Eigen::VectorXd Inputs(const LtvSolution& sol) {
  Eigen::VectorXd v(kNu * kN);
  for (int k = 0; k < kN; ++k) v.segment<kNu>(kNu * k) = sol.u[k];
  return v;
}

// Row normal in v and its constant: g = n^T v + e.
void RowAffine(const LtvRow& row, const Dense& d, Eigen::VectorXd& n, double& e) {
  n = Eigen::VectorXd::Zero(kNu * kN);
  e = row.constant;
  for (int i = 0; i < row.count; ++i) {
    if (row.on_input) {
      n[kNu * row.stage + row.index[i]] += row.coef[i];
    } else {
      n += row.coef[i] * d.G[row.stage].row(row.index[i]).transpose();
      e += row.coef[i] * d.zbar[row.stage][row.index[i]];
    }
  }
}

TEST(LtvQp, UnconstrainedMatchesDenseSolve) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 40; ++trial) {
    LtvQp qp(kNz, kN, 0, WithStructure({}, kDrivenStates[trial % 3]));
    RandomProblem(qp, rng);
    const LtvSolution& sol = qp.Solve();
    ASSERT_EQ(sol.status, LtvSolution::Status::kSolved);
    const Dense d = Condense(qp);
    const Eigen::VectorXd v = d.H.llt().solve(-d.f);
    EXPECT_LT((Inputs(sol) - v).norm(), 1e-8 * (1.0 + v.norm())) << trial;
    const std::vector<Eigen::VectorXd> z = Simulate(qp, v);
    for (int k = 0; k <= kN; ++k) EXPECT_LT((Eigen::VectorXd(sol.z[k]) - z[k]).norm(), 1e-8 * (1.0 + z[k].norm()));
  }
}

// The structured recursion (driven_states, undriven_block: zero blocks
// skipped, A11 and B1 through their nonzeros, P_k's symmetry) against the
// dense recursion (driven_states = 0) on the same structured problem: the
// same arithmetic up to the order of the sums, so the same solution to
// 1e-12 relative. On kNz = 13 and on ltv_mpc's size (17 states, N = 20),
// both compile-time sizes of the structured passes.
TEST(LtvQp, StructuredRecursionMatchesDenseRecursion) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    SCOPED_TRACE(trial);
    const int nz = trial % 2 == 0 ? kNz : kNx + 8;
    LtvQp structured(nz, kN, 0, WithStructure({}, kDrivenStates[2]));
    RandomProblem(structured, rng);
    LtvQp dense(nz, kN, 0, WithStructure({}, kDrivenStates[0]));
    dense.stages() = structured.stages();
    dense.z0() = structured.z0();
    const LtvSolution& a = structured.Solve();
    const LtvSolution& b = dense.Solve();
    ASSERT_EQ(a.status, LtvSolution::Status::kSolved);
    ASSERT_EQ(b.status, LtvSolution::Status::kSolved);
    EXPECT_LT((Inputs(a) - Inputs(b)).norm(), 1e-12 * Inputs(b).norm());
    for (int k = 0; k <= kN; ++k)
      EXPECT_LT((Eigen::VectorXd(a.z[k]) - Eigen::VectorXd(b.z[k])).norm(), 1e-12 * (1.0 + b.z[k].norm()));
    EXPECT_LT(std::abs(a.objective - b.objective), 1e-12 * (1.0 + std::abs(b.objective)));
  }
}

// KKT of the dense problem with the solver's working set and elastic rows.
void ExpectKkt(const LtvQp& qp, const LtvSolution& sol, double tol) {
  const Dense d = Condense(qp);
  const Eigen::VectorXd v = Inputs(sol);
  Eigen::VectorXd stationarity = d.H * v + d.f;
  std::vector<char> active(qp.rows().size(), 0), elastic(qp.rows().size(), 0);
  for (std::size_t j = 0; j < sol.active_rows.size(); ++j) {
    Eigen::VectorXd n;
    double e;
    RowAffine(qp.rows()[sol.active_rows[j]], d, n, e);
    EXPECT_GE(sol.active_multipliers[j], -tol);
    if (qp.rows()[sol.active_rows[j]].soft) {
      EXPECT_LE(sol.active_multipliers[j], qp.Rho(sol.active_rows[j]) + tol);
    }
    EXPECT_NEAR(n.dot(v) + e, 0.0, tol) << "active row " << sol.active_rows[j];
    stationarity -= sol.active_multipliers[j] * n;
    active[sol.active_rows[j]] = 1;
  }
  for (int r : sol.elastic_rows) {
    Eigen::VectorXd n;
    double e;
    RowAffine(qp.rows()[r], d, n, e);
    EXPECT_LE(n.dot(v) + e, tol) << "elastic row " << r;
    stationarity -= qp.Rho(r) * n;
    elastic[r] = 1;
  }
  EXPECT_LT(stationarity.norm(), tol * (1.0 + d.f.norm()));
  for (std::size_t r = 0; r < qp.rows().size(); ++r) {
    if (elastic[r]) continue;
    Eigen::VectorXd n;
    double e;
    RowAffine(qp.rows()[r], d, n, e);
    EXPECT_GE(n.dot(v) + e, -tol) << "row " << r;
  }
  EXPECT_EQ(sol.kkt_elastic_slack, 0);
}

// Input boxes |u_k[i]| <= b and state boxes |z_k[j]| <= b on a few entries,
// tight enough that the unconstrained optimum violates several.
void AddBoxRows(LtvQp& qp, double u_box, double z_box, bool soft_states) {
  qp.rows().clear();
  for (int k = 0; k < kN; ++k) {
    for (int i = 0; i < kNu; ++i) {
      for (double sign : {1.0, -1.0}) {
        LtvRow r;
        r.stage = k, r.on_input = true, r.index = {i, 0}, r.coef = {sign, 0.0}, r.constant = u_box;
        qp.rows().push_back(r);
      }
    }
    // A coupled row like |tau_x| <= c nu: c u[3] - u[0] + c b >= 0.
    LtvRow r;
    r.stage = k, r.on_input = true, r.count = 2, r.index = {0, 3}, r.coef = {-1.0, 0.25}, r.constant = 0.25 * u_box;
    qp.rows().push_back(r);
  }
  for (int k = 1; k <= kN; ++k) {
    for (int j : {9, 10, 11, 12}) {
      for (double sign : {1.0, -1.0}) {
        LtvRow r;
        r.stage = k, r.index = {j, 0}, r.coef = {sign, 0.0}, r.constant = z_box, r.soft = soft_states;
        qp.rows().push_back(r);
      }
    }
  }
}

// A random problem with soft state boxes and hard input boxes, tight enough
// that rows are active: the problem of the warm-start tests.
LtvQp SoftBoxProblem(int trial, std::mt19937& rng) {
  LtvQpOptions options;
  options.soft_weight = 5.0;
  LtvQp qp(kNz, kN, 400, WithStructure(options, kDrivenStates[trial % 3]));
  RandomProblem(qp, rng);
  AddBoxRows(qp, 0.8, 0.8, true);
  return qp;
}

TEST(LtvQp, HardRowsSatisfyDenseKkt) {
  std::mt19937 rng(2);
  int with_active = 0;
  for (int trial = 0; trial < 30; ++trial) {
    SCOPED_TRACE(trial);
    LtvQp qp(kNz, kN, 400, WithStructure({}, kDrivenStates[trial % 3]));
    RandomProblem(qp, rng);
    AddBoxRows(qp, 0.6, 3.0, false);
    const LtvSolution& sol = qp.Solve();
    if (sol.status == LtvSolution::Status::kInfeasible) continue;
    ASSERT_EQ(sol.status, LtvSolution::Status::kSolved) << ToString(sol.status);
    with_active += !sol.active_rows.empty();
    ExpectKkt(qp, sol, 1e-7);
  }
  EXPECT_GE(with_active, 15);
}

TEST(LtvQp, SoftRowsAreAnExactL1Penalty) {
  std::mt19937 rng(3);
  int with_elastic = 0;
  for (int trial = 0; trial < 30; ++trial) {
    LtvQpOptions options;
    options.soft_weight = 5.0;
    LtvQp qp(kNz, kN, 400, WithStructure(options, kDrivenStates[trial % 3]));
    RandomProblem(qp, rng);
    AddBoxRows(qp, 1.0, 0.5, true);
    // Every other soft row carries its own price (LtvRow::weight).
    for (std::size_t r = 0; r < qp.rows().size(); r += 2)
      if (qp.rows()[r].soft && trial % 3 != 0) qp.rows()[r].weight = 0.5 + 0.5 * static_cast<double>(r % 7);
    const LtvSolution& sol = qp.Solve();
    ASSERT_EQ(sol.status, LtvSolution::Status::kSolved) << ToString(sol.status);
    with_elastic += !sol.elastic_rows.empty();
    ExpectKkt(qp, sol, 1e-7);
  }
  EXPECT_GE(with_elastic, 10);
}

// With rho above the multipliers, the soft problem's solution is the hard one.
TEST(LtvQp, LargePenaltyRecoversTheHardSolution) {
  std::mt19937 rng(4);
  for (int trial = 0; trial < 10; ++trial) {
    LtvQpOptions soft_options;
    soft_options.soft_weight = 1e6;
    LtvQp hard(kNz, kN, 400, {}), soft(kNz, kN, 400, soft_options);
    std::mt19937 copy = rng;
    RandomProblem(hard, rng);
    RandomProblem(soft, copy);
    AddBoxRows(hard, 1.0, 2.0, false);
    AddBoxRows(soft, 1.0, 2.0, true);
    const LtvSolution& a = hard.Solve();
    if (a.status != LtvSolution::Status::kSolved) continue;
    const LtvSolution& b = soft.Solve();
    ASSERT_EQ(b.status, LtvSolution::Status::kSolved);
    EXPECT_TRUE(b.elastic_rows.empty());
    EXPECT_LT((Inputs(a) - Inputs(b)).norm(), 1e-8 * (1.0 + Inputs(a).norm()));
  }
}

// A working set large enough that LtvQp assembles the primal point by an
// affine pass with the multipliers as linear terms instead of the sum of
// the working set's directions (AssemblePrimal): still a KKT point of the
// dense problem.
TEST(LtvQp, LargeWorkingSetSatisfiesDenseKkt) {
  std::mt19937 rng(12);
  int large = 0;
  for (int trial = 0; trial < 12; ++trial) {
    SCOPED_TRACE(trial);
    LtvQpOptions options;
    options.soft_weight = trial % 2 == 0 ? 50.0 : 5.0;
    LtvQp qp(kNz, kN, 400, WithStructure(options, kDrivenStates[trial % 3]));
    RandomProblem(qp, rng);
    AddBoxRows(qp, 0.05, 0.05, true);
    const LtvSolution& sol = qp.Solve();
    ASSERT_EQ(sol.status, LtvSolution::Status::kSolved);
    ExpectKkt(qp, sol, 1e-7);
    // The sum costs m (nz (N + 1) + nu N), the pass N (2 nz^2 + 8 nz).
    large += static_cast<int>(sol.active_rows.size()) * (kNz * (kN + 1) + kNu * kN) > kN * (2 * kNz * kNz + 8 * kNz);
  }
  EXPECT_GE(large, 4);
}

// A warm start (LtvQp::initial_elastic) changes the iterations, not the
// solution: the flags of a solve, on a perturbed problem, give a KKT point
// in fewer iterations; random flags still give a KKT point.
TEST(LtvQp, WarmStartKeepsTheSolution) {
  std::mt19937 rng(6);
  std::uniform_int_distribution<int> flag(0, 3);
  int fewer = 0, with_warm_set = 0;
  for (int trial = 0; trial < 24; ++trial) {
    LtvQp qp = SoftBoxProblem(trial, rng);
    const LtvSolution& cold = qp.Solve();
    ASSERT_EQ(cold.status, LtvSolution::Status::kSolved);
    const int cold_iterations = cold.iterations;
    std::vector<char> flags;
    qp.WarmStartFlags(flags);
    for (char f : flags) with_warm_set += (f & kLtvWarmActive) != 0;
    qp.z0() += 1e-3 * Eigen::VectorXd::Ones(kNz);
    qp.initial_elastic() = flags;
    const LtvSolution& warm = qp.Solve();
    ASSERT_EQ(warm.status, LtvSolution::Status::kSolved);
    ExpectKkt(qp, warm, 1e-7);
    LtvQp fresh = qp;
    std::fill(fresh.initial_elastic().begin(), fresh.initial_elastic().end(), 0);
    const LtvSolution& reference = fresh.Solve();
    EXPECT_LT((Inputs(warm) - Inputs(reference)).norm(), 1e-8 * (1.0 + Inputs(reference).norm())) << trial;
    fewer += warm.iterations < cold_iterations;
    for (char& f : qp.initial_elastic()) f = static_cast<char>(flag(rng));
    const LtvSolution& random = qp.Solve();
    ASSERT_EQ(random.status, LtvSolution::Status::kSolved);
    ExpectKkt(qp, random, 1e-7);
  }
  EXPECT_GE(with_warm_set, 24);
  EXPECT_GE(fewer, 18);
}

// A warm working set that holds the solution's working set plus a few wrong
// rows (satisfied with slack at the solution): the warm start drops the row
// farthest outside its box one at a time and solves again, so that the rows
// whose multiplier came out negative only because of a wrong row stay in.
// The dual steps after the warm start (iterations minus the flagged rows)
// then repair the wrong rows' damage only now and then: none in 15 of these
// 24 trials, 33 in all. Dropping every row outside its box at once (the warm
// start until 2026-12-18) took 251 steps in all, and at least one in every
// trial; dropping the largest unscaled excess first, 52 (13 trials with none).
TEST(LtvQp, WarmStartDropsOnlyTheWrongRows) {
  std::mt19937 rng(21);
  int no_step = 0, steps = 0;
  for (int trial = 0; trial < 24; ++trial) {
    SCOPED_TRACE(trial);
    LtvQp qp = SoftBoxProblem(trial, rng);
    const LtvSolution& cold = qp.Solve();
    ASSERT_EQ(cold.status, LtvSolution::Status::kSolved);
    const Eigen::VectorXd reference = Inputs(cold);
    std::vector<char> flags;
    qp.WarmStartFlags(flags);
    std::vector<int> slack;
    for (std::size_t r = 0; r < flags.size(); ++r)
      if (flags[r] == 0 && qp.RowValue(static_cast<int>(r)) > 1e-3) slack.push_back(static_cast<int>(r));
    std::shuffle(slack.begin(), slack.end(), rng);
    for (std::size_t i = 0; i < slack.size() && i < 4; ++i) flags[static_cast<std::size_t>(slack[i])] = kLtvWarmActive;
    int flagged = 0;
    for (char f : flags) flagged += (f & kLtvWarmActive) != 0;
    qp.initial_elastic() = flags;
    const LtvSolution& warm = qp.Solve();
    ASSERT_EQ(warm.status, LtvSolution::Status::kSolved);
    ExpectKkt(qp, warm, 1e-7);
    EXPECT_LT((Inputs(warm) - reference).norm(), 1e-8 * (1.0 + reference.norm()));
    no_step += warm.iterations == flagged;
    steps += warm.iterations - flagged;
  }
  EXPECT_GE(no_step, 12);
  EXPECT_LE(steps, 80);
}

TEST(LtvQp, SolveAllocatesNothing) {
  std::mt19937 rng(5);
  LtvQp qp(kNz, kN, 400, WithStructure({}, kDrivenStates[2]));  // ltv_mpc's structure
  RandomProblem(qp, rng);
  AddBoxRows(qp, 0.6, 1.0, true);
  (void)qp.Solve();
  const long before = testing::HeapAllocations();
  for (int i = 0; i < 5; ++i) {
    RandomProblem(qp, rng);  // may allocate (test data): count only Solve
    const long start = testing::HeapAllocations();
    qp.WarmStartFlags(qp.initial_elastic());  // the last solve's working set and elastic rows
    const LtvSolution& sol = qp.Solve();
    EXPECT_EQ(testing::HeapAllocations(), start);
    EXPECT_FALSE(sol.active_rows.empty() && sol.elastic_rows.empty());
  }
  (void)before;
}

}  // namespace
}  // namespace servobench::controllers
