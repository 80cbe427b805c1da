// The structured solver against an independent general-purpose one (Ipopt,
// tests/support/reference_qp.h) on random instances with active
// constraints, for all three terminal formulations.
#include <random>

#include <gtest/gtest.h>

#include "reference_qp.h"
#include "servobench/controllers/mpc_qp.h"
#include "result_value.h"
#include "sanitized.h"

namespace servobench::controllers {
namespace {

using testing::ReferenceQpProblem;
using testing::ReferenceQpSolution;
using testing::SolveReferenceQp;

// Instances per test: the full set in Release; a quarter of it under
// AddressSanitizer, where every Ipopt solve costs about 7 times as much and
// the point is the memory checks of the same code paths.
constexpr int Instances(int full) { return testing::kSanitized ? full / 4 : full; }

struct Instance {
  State x0;
  std::vector<State> ref;
};

Instance RandomInstance(std::mt19937_64& rng, int N, double scale, bool time_varying) {
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  Instance in;
  in.x0.setZero();
  for (int i = 0; i < 3; ++i) in.x0[i] = scale * uni(rng);
  for (int i = 3; i < 6; ++i) in.x0[i] = 0.15 * scale * uni(rng);
  for (int i = 6; i < 9; ++i) in.x0[i] = 0.5 * scale * uni(rng);
  const int n_ref = time_varying ? N + 1 : 1;
  State base = State::Zero();
  for (int i = 0; i < 3; ++i) base[i] = 0.3 * scale * uni(rng);
  for (int k = 0; k < n_ref; ++k) {
    State r = base;
    if (time_varying) r[0] += 0.2 * scale * std::sin(0.5 * k);
    in.ref.push_back(r);
  }
  return in;
}

struct Tally {
  int compared = 0, constrained = 0, infeasible = 0, reference_failed = 0;
  double max_du_error = 0.0;
};

void CompareOne(const MpcQp& qp, const QuadrotorParams& params, const Instance& in, MpcWorkspace& ws, Tally* tally) {
  ws.Reset();
  const MpcSolution& sol = qp.Solve(in.x0, in.ref, ws);
  ReferenceQpProblem p;
  p.A = qp.model().A;
  p.B = qp.model().B;
  p.Q_f = qp.terminal_weight();
  p.hover_thrust_n = params.HoverThrustN();
  p.options = qp.options();
  p.x0 = in.x0;
  p.x_ref = in.ref;
  const ReferenceQpSolution ref = SolveReferenceQp(p);
  ++tally->compared;
  if (ref.status == ReferenceQpSolution::Status::kInfeasible) {
    EXPECT_EQ(sol.status, MpcSolution::Status::kInfeasible) << "Ipopt: infeasible; ours: " << ToString(sol.status);
    ++tally->infeasible;
    return;
  }
  if (ref.status == ReferenceQpSolution::Status::kFailed) {
    // Ipopt gives no verdict on some borderline instances; count them.
    std::printf("reference gave no verdict (%s); ours: %s\n", ref.message.c_str(), std::string(ToString(sol.status)).c_str());
    ++tally->reference_failed;
    return;
  }
  ASSERT_EQ(sol.status, MpcSolution::Status::kSolved) << sol.message;
  if (sol.iterations > 0) ++tally->constrained;
  double err = 0.0;
  for (int k = 0; k < qp.horizon(); ++k) err = std::max(err, (sol.du[k] - ref.du[k]).cwiseAbs().maxCoeff());
  tally->max_du_error = std::max(tally->max_du_error, err);
  EXPECT_LT(err, 1e-6) << "x0 = " << in.x0.transpose();
  EXPECT_NEAR(sol.objective, ref.objective, 1e-7 * (1.0 + std::abs(ref.objective)));
}

std::shared_ptr<const MpcQp> Make(int N, TerminalConstraint terminal, QuadrotorParams* params) {
  const auto lin = LinearizeAtHover(*params);
  MpcOptions options;
  options.horizon = N;
  options.terminal = terminal;
  return testing::ValueOrFail(MpcQp::Create(DiscretizeZoh(lin.A_c, lin.B_c, 0.01), *params, options));
}

// 240 instances with the cost-only terminal, most with active torque,
// thrust or tilt rows, constant and time-varying references.
TEST(MpcQpReference, RiccatiTerminalAgreesWithIpoptOnRandomConstrainedInstances) {
  QuadrotorParams params;
  Tally tally;
  for (int N : {5, 10, 20}) {
    auto qp = Make(N, TerminalConstraint::kRiccati, &params);
    MpcWorkspace ws(*qp);
    std::mt19937_64 rng(100 + N);
    for (int i = 0; i < Instances(80); ++i) CompareOne(*qp, params, RandomInstance(rng, N, 1.5, i % 2 == 1), ws, &tally);
  }
  EXPECT_EQ(tally.compared, 3 * Instances(80));
  EXPECT_EQ(tally.reference_failed, 0);
  EXPECT_GE(6 * tally.constrained, 5 * tally.compared) << "instances must exercise the constraints";
  std::printf("riccati: %d compared, %d constrained, max |du - du_ipopt| = %.2e\n", tally.compared, tally.constrained,
              tally.max_du_error);
}

// Soft terminal: an L1 exact penalty, non-smooth at the solution.
TEST(MpcQpReference, SoftTerminalAgreesWithIpopt) {
  QuadrotorParams params;
  Tally tally;
  auto qp = Make(10, TerminalConstraint::kSoft, &params);
  MpcWorkspace ws(*qp);
  std::mt19937_64 rng(5);
  for (int i = 0; i < Instances(60); ++i)
    CompareOne(*qp, params, RandomInstance(rng, 10, i % 3 == 0 ? 0.01 : 0.8, false), ws, &tally);
  EXPECT_EQ(tally.compared, Instances(60));
  EXPECT_EQ(tally.reference_failed, 0);
  std::printf("soft: %d compared, max |du - du_ipopt| = %.2e\n", tally.compared, tally.max_du_error);
}

// Equality terminal (29): the verdict (feasible or not) must agree with
// Ipopt's, and feasible solutions must agree.
TEST(MpcQpReference, EqualityTerminalVerdictAndSolutionAgreeWithIpopt) {
  QuadrotorParams params;
  Tally tally;
  auto qp = Make(10, TerminalConstraint::kEquality, &params);
  MpcWorkspace ws(*qp);
  std::mt19937_64 rng(11);
  for (int i = 0; i < Instances(60); ++i) {
    const double scale = i % 2 == 0 ? 0.003 : 0.2;
    CompareOne(*qp, params, RandomInstance(rng, 10, scale, false), ws, &tally);
  }
  EXPECT_LE(tally.reference_failed, 3);
  EXPECT_GT(6 * tally.infeasible, tally.compared);
  EXPECT_LT(tally.infeasible, tally.compared);
  std::printf("equality: %d compared, %d infeasible, max |du - du_ipopt| = %.2e\n", tally.compared, tally.infeasible,
              tally.max_du_error);
}

}  // namespace
}  // namespace servobench::controllers
