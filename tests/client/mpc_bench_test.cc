// `servobench bench mpc` reports the speed of solves; those numbers mean
// something only if every solve of the set is right. This test runs the
// standard set (20 seeds x 300 steps, riccati terminal) and checks each
// solution against Ipopt at tight tolerance.
//
// Ipopt takes about 20 ms a solve (2 minutes for the set, 10x that under the
// sanitizers), so its solutions are kept in tests/data/mpc_bench_ipopt.csv:
// every solve of the set is compared with the stored one, and a spot check
// of every 100th solve (and of the first constrained ones) runs Ipopt live, so
// the file cannot drift from what Ipopt says. tools/regenerate_ipopt_reference.sh mpc
// writes the file anew (after a change of the standard set or of the QP).
#include "servobench/client/mpc_bench.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "files.h"
#include "reference_qp.h"
#include "test_paths.h"
#include "result_value.h"

namespace servobench::client {
namespace {

// One stored Ipopt solution: a fingerprint of the initial state (so that a
// changed standard set is caught), the first input and the objective.
struct StoredSolve {
  double x0_fingerprint = 0.0;
  controllers::Input du0 = controllers::Input::Zero();
  double objective = 0.0;
};

double Fingerprint(const controllers::State& x0) {
  double f = 0.0;
  for (int k = 0; k < x0.size(); ++k) f += (k + 1) * x0[k];
  return f;
}

std::filesystem::path StoredFile() { return servobench::testing::SourceDir() / "tests" / "data" / "mpc_bench_ipopt.csv"; }

// Columns: solve, x0_fingerprint, du0_0..du0_3, objective (shortest round-trip numbers).
std::vector<StoredSolve> ReadStored() {
  std::vector<StoredSolve> rows;
  for (const std::vector<double>& v : testing::ReadNumericCsv(StoredFile(), 7)) {
    rows.push_back({v[1], controllers::Input(v[2], v[3], v[4], v[5]), v[6]});
  }
  return rows;
}

struct IpoptSetup {
  controllers::DiscreteLinearModel model;
  std::shared_ptr<const controllers::MpcQp> qp;
  double hover_thrust_n = 0.0;
};

testing::ReferenceQpSolution SolveWithIpopt(const IpoptSetup& setup, const controllers::State& x0) {
  testing::ReferenceQpProblem p;
  p.A = setup.model.A;
  p.B = setup.model.B;
  p.Q_f = setup.qp->terminal_weight();
  p.hover_thrust_n = setup.hover_thrust_n;
  p.options = setup.qp->options();
  p.x0 = x0;
  p.x_ref = {controllers::State::Zero()};
  return testing::SolveReferenceQp(p);
}

TEST(MpcBench, EverySolveOfTheStandardSetMatchesIpopt) {
  MpcBenchConfig config;  // the standard set
  auto run = RunMpcBench(config, true);
  ASSERT_TRUE(run) << run.error().message;
  MpcBenchReport report = std::move(run).value();
  ASSERT_EQ(report.records.size(), 6000u);
  EXPECT_EQ(report.status_counts["solved"], 6000);
  EXPECT_GT(report.constrained_solves, 100) << "the set must exercise the constraints";

  const auto params = MpcBenchConfig::Vehicle();
  const auto lin = controllers::LinearizeAtHover(params);
  IpoptSetup setup;
  setup.model = controllers::DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  setup.qp = testing::ValueOrFail(controllers::MpcQp::Create(setup.model, params, MpcBenchConfig::Options(config)));
  ASSERT_TRUE(setup.qp);
  setup.hover_thrust_n = params.HoverThrustN();

  if (std::getenv("SERVOBENCH_REGENERATE_MPC_REFERENCE") != nullptr) {
    std::ofstream out(StoredFile());
    out.precision(17);
    out << "solve,x0_fingerprint,du0_0,du0_1,du0_2,du0_3,objective\n";
    for (std::size_t i = 0; i < report.records.size(); ++i) {
      const testing::ReferenceQpSolution ref = SolveWithIpopt(setup, report.records[i].x0);
      ASSERT_EQ(ref.status, testing::ReferenceQpSolution::Status::kSolved) << "solve " << i << ": " << ref.message;
      out << i << ',' << Fingerprint(report.records[i].x0) << ',' << ref.du[0][0] << ',' << ref.du[0][1] << ','
          << ref.du[0][2] << ',' << ref.du[0][3] << ',' << ref.objective << '\n';
    }
    ASSERT_TRUE(out.good()) << StoredFile();
    std::printf("wrote %zu Ipopt solutions to %s\n", report.records.size(), StoredFile().c_str());
  }

  const std::vector<StoredSolve> stored = ReadStored();
  ASSERT_EQ(stored.size(), report.records.size()) << "read " << StoredFile();
  double worst = 0.0;
  int live = 0, constrained_live = 0;
  for (std::size_t i = 0; i < report.records.size(); ++i) {
    const MpcBenchRecord& rec = report.records[i];
    const StoredSolve& ref = stored[i];
    ASSERT_NEAR(Fingerprint(rec.x0), ref.x0_fingerprint, 1e-12 * (1.0 + std::abs(ref.x0_fingerprint)))
        << "solve " << i << ": the standard set changed; run tools/regenerate_ipopt_reference.sh mpc";
    const double err = (rec.du0 - ref.du0).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_LT(err, 1e-6) << "solve " << i << " (seed " << i / 300 << ", step " << i % 300 << ")";
    EXPECT_NEAR(rec.objective, ref.objective, 1e-8 * (1.0 + ref.objective)) << "solve " << i;
    // Live: every 100th solve and the first 20 constrained ones.
    const bool spot = i % 100 == 0 || (rec.iterations > 0 && constrained_live < 20);
    if (!spot) continue;
    const testing::ReferenceQpSolution now = SolveWithIpopt(setup, rec.x0);
    ASSERT_EQ(now.status, testing::ReferenceQpSolution::Status::kSolved) << "solve " << i << ": " << now.message;
    EXPECT_LT((now.du[0] - ref.du0).cwiseAbs().maxCoeff(), 1e-7) << "stored solution " << i << " is not Ipopt's";
    ++live;
    if (rec.iterations > 0) ++constrained_live;
  }
  EXPECT_GE(constrained_live, 20);  // every 100th solve may be constrained too
  std::printf("compared %zu solves with stored Ipopt solutions (max |du0 - du0_ipopt| = %.2e), %d of them live\n",
              report.records.size(), worst, live);
}

// The JSON contract of `--json`: these names are what users' scripts read.
TEST(MpcBench, JsonCarriesTheDocumentedFields) {
  MpcBenchConfig config;
  config.seeds = 2;
  config.steps = 50;
  config.terminal = controllers::TerminalConstraint::kEquality;
  auto run = RunMpcBench(config, false);
  ASSERT_TRUE(run) << run.error().message;
  const nlohmann::json j = ToJson(*run);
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
  auto run = RunMpcBench(config, false);
  ASSERT_FALSE(run);
  EXPECT_EQ(run.error().message, "--seeds: must be in [1, 100000], got 0");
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
