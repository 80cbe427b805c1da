// `servobench bench mpc` reports the speed of solves; those numbers mean
// something only if every solve of the set is right. This test runs the
// standard set (20 seeds x 300 steps, riccati terminal) and checks each
// solution against Ipopt at tight tolerance.
#include "servobench/client/mpc_bench.h"

#include <gtest/gtest.h>

#include "reference_qp.h"

namespace servobench::client {
namespace {

bool UnderSanitizer() {
#if defined(__SANITIZE_ADDRESS__)
  return true;
#else
  return false;
#endif
}

TEST(MpcBench, EverySolveOfTheStandardSetMatchesIpopt) {
  MpcBenchConfig config;  // the standard set
  MpcBenchReport report;
  std::string error;
  ASSERT_TRUE(RunMpcBench(config, true, &report, &error)) << error;
  ASSERT_EQ(report.records.size(), 6000u);
  EXPECT_EQ(report.status_counts["solved"], 6000);
  EXPECT_GT(report.constrained_solves, 100) << "the set must exercise the constraints";

  const auto params = MpcBenchConfig::Vehicle();
  const auto lin = controllers::LinearizeAtHover(params);
  const auto model = controllers::DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  auto qp = controllers::MpcQp::Create(model, params, MpcBenchConfig::Options(config), &error);
  ASSERT_TRUE(qp) << error;
  // Under the sanitizers (10x slower) every constrained solve and every 25th other one.
  const bool subset = UnderSanitizer();
  double worst = 0.0;
  int compared = 0;
  for (size_t i = 0; i < report.records.size(); ++i) {
    const MpcBenchRecord& rec = report.records[i];
    if (subset && rec.iterations == 0 && i % 25 != 0) continue;
    testing::ReferenceQpProblem p;
    p.A = model.A;
    p.B = model.B;
    p.Q_f = qp->terminal_weight();
    p.hover_thrust_n = params.HoverThrustN();
    p.options = qp->options();
    p.x0 = rec.x0;
    p.x_ref = {controllers::State::Zero()};
    const testing::ReferenceQpSolution ref = testing::SolveReferenceQp(p);
    ASSERT_EQ(ref.status, testing::ReferenceQpSolution::Status::kSolved) << "solve " << i << ": " << ref.message;
    const double err = (rec.du0 - ref.du[0]).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    ++compared;
    EXPECT_LT(err, 1e-6) << "solve " << i << " (seed " << i / 300 << ", step " << i % 300 << ")";
    EXPECT_NEAR(rec.objective, ref.objective, 1e-8 * (1.0 + ref.objective)) << "solve " << i;
  }
  std::printf("compared %d solves with Ipopt, max |du0 - du0_ipopt| = %.2e\n", compared, worst);
}

// The JSON contract of `--json`: these names are what users' scripts read.
TEST(MpcBench, JsonCarriesTheDocumentedFields) {
  MpcBenchConfig config;
  config.seeds = 2;
  config.steps = 50;
  config.terminal = controllers::TerminalConstraint::kEquality;
  MpcBenchReport report;
  std::string error;
  ASSERT_TRUE(RunMpcBench(config, false, &report, &error)) << error;
  const nlohmann::json j = ToJson(report);
  for (const char* key : {"min", "p50", "mean", "p99", "max"}) {
    ASSERT_TRUE(j["solve_us"].contains(key)) << key;
    EXPECT_GT(j["solve_us"][key].get<double>(), 0.0) << key;
  }
  EXPECT_LE(j["solve_us"]["min"].get<double>(), j["solve_us"]["p50"].get<double>());
  EXPECT_LE(j["solve_us"]["p99"].get<double>(), j["solve_us"]["max"].get<double>());
  EXPECT_EQ(j["horizon"], 10);
  EXPECT_EQ(j["terminal"], "equality");
  EXPECT_TRUE(j.contains("iterations_mean"));
  int total = 0;
  for (const char* s : {"solved", "max_iterations", "infeasible", "numerical_error"}) total += j["status_counts"][s].get<int>();
  EXPECT_EQ(total, 100);
  // Large initial velocity errors make the paper's terminal equality infeasible.
  EXPECT_GT(j["status_counts"]["infeasible"].get<int>(), 0);
  EXPECT_EQ(j["fallbacks"].get<int>(), j["status_counts"]["infeasible"].get<int>());
}

TEST(MpcBench, RejectsBadConfigurationNamingTheOption) {
  MpcBenchConfig config;
  config.seeds = 0;
  MpcBenchReport report;
  std::string error;
  EXPECT_FALSE(RunMpcBench(config, false, &report, &error));
  EXPECT_EQ(error, "--seeds: must be in [1, 100000], got 0");
}

TEST(MpcBench, QuantilesUseNearestRank) {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(101 - i);
  const SolveStats s = ComputeStats(v);
  EXPECT_EQ(s.min, 1);
  EXPECT_EQ(s.p50, 50);
  EXPECT_EQ(s.p99, 99);
  EXPECT_EQ(s.max, 100);
  EXPECT_DOUBLE_EQ(s.mean, 50.5);
}

}  // namespace
}  // namespace servobench::client
