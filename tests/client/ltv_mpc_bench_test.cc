// `servobench bench mpc --controller ibvs_ltv_mpc` reports the speed of the
// LTV MPC's QP solves; those numbers mean something only if every solve of
// the set is right. This test runs the standard set (2 cases x 5 seeds x 300
// ticks, N = 20) and checks each solve's first input and cost against Ipopt's
// solution of the same QP (tests/support/reference_ltv_qp.h: the soft rows as
// slacks with their exact penalty, the input set as hard rows).
//
// Ipopt takes a tenth of a second or more a solve (minutes for the set), so
// its solutions are kept in tests/data/ltv_mpc_bench_ipopt.csv: every solve
// of the set is compared with the stored one, and a live sample (every 150th
// solve and the first 10 with an image bound active) runs Ipopt again, so the
// file cannot drift from what Ipopt says. tools/regenerate_ipopt_reference.sh ltv_mpc writes the file anew.
#include "servobench/client/ltv_mpc_bench.h"

#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "files.h"
#include "reference_ltv_qp.h"
#include "test_paths.h"

namespace servobench::client {
namespace {

struct StoredSolve {
  double z0_fingerprint = 0.0;
  controllers::Input u0 = controllers::Input::Zero();
  double objective = 0.0;
};

constexpr double kInputTolerance = 1e-6;      // |u0 - u0_ipopt|, N m and N
constexpr double kObjectiveTolerance = 1e-9;  // relative to 1 + |objective|

std::filesystem::path StoredFile() {
  return servobench::testing::SourceDir() / "tests" / "data" / "ltv_mpc_bench_ipopt.csv";
}

// Columns: solve, case (0 lateral, 1 fov), seed, step, z0_fingerprint, u0_0..u0_3, objective.
std::vector<StoredSolve> ReadStored() {
  std::vector<StoredSolve> rows;
  for (const std::vector<double>& v : testing::ReadNumericCsv(StoredFile(), 10)) {
    rows.push_back({v[4], controllers::Input(v[5], v[6], v[7], v[8]), v[9]});
  }
  return rows;
}

double MaxDiff(const controllers::Input& a, const controllers::Input& b) { return (a - b).cwiseAbs().maxCoeff(); }

// Regeneration: Ipopt on every QP of the set, written as the stored file.
void Regenerate(const LtvMpcBenchConfig& config) {
  std::vector<std::pair<int, testing::ReferenceLtvSolution>> solved;
  auto run = RunLtvMpcBench(config, true, {}, [&](int i, const controllers::LtvQp& qp) {
    solved.emplace_back(i, testing::SolveReferenceLtvQp(qp));
  });
  ASSERT_TRUE(run) << run.error().message;
  std::ofstream out(StoredFile());
  out.precision(17);
  out << "solve,case,seed,step,z0_fingerprint,u0_0,u0_1,u0_2,u0_3,objective\n";
  for (const auto& [i, ref] : solved) {
    ASSERT_EQ(ref.status, testing::ReferenceLtvSolution::Status::kSolved) << "solve " << i << ": " << ref.message;
    const LtvMpcBenchRecord& rec = run->records[static_cast<std::size_t>(i)];
    out << i << ',' << static_cast<int>(rec.bench_case) << ',' << rec.seed << ',' << rec.step << ','
        << rec.z0_fingerprint << ',' << ref.u[0][0] << ',' << ref.u[0][1] << ',' << ref.u[0][2] << ',' << ref.u[0][3]
        << ',' << ref.objective << '\n';
  }
  ASSERT_TRUE(out.good()) << StoredFile();
  std::printf("wrote %zu Ipopt solutions to %s\n", solved.size(), StoredFile().c_str());
}

TEST(LtvMpcBench, EverySolveOfTheStandardSetMatchesIpopt) {
  const LtvMpcBenchConfig config;  // the standard set
  if (std::getenv("SERVOBENCH_REGENERATE_MPC_REFERENCE") != nullptr) Regenerate(config);
  const std::vector<StoredSolve> stored = ReadStored();
  ASSERT_EQ(stored.size(), 3000u) << "read " << StoredFile();

  // Live Ipopt on a sample, inside the run (the callback sees the QP).
  std::map<int, testing::ReferenceLtvSolution> live;
  int fov_live = 0;
  auto sample = [&](int i, const controllers::LtvQp& qp) {
    bool fov = false;
    for (int r : qp.solution().elastic_rows) fov = fov || qp.rows()[r].tag == 2;
    for (int r : qp.solution().active_rows) fov = fov || qp.rows()[r].tag == 2;
    if (i % 150 != 0 && !(fov && fov_live < 10)) return;
    fov_live += fov;
    live.emplace(i, testing::SolveReferenceLtvQp(qp));
  };
  auto run = RunLtvMpcBench(config, true, {}, sample);
  ASSERT_TRUE(run) << run.error().message;
  const LtvMpcBenchReport& report = *run;
  ASSERT_EQ(report.records.size(), stored.size());
  EXPECT_EQ(report.status_counts.at("solved"), report.solves);
  EXPECT_EQ(report.mismatches, 0) << "a re-solve must reproduce the controller's solve";
  EXPECT_GT(report.fov_active_solves, 20) << "the set must exercise the field-of-view rows";
  EXPECT_GT(report.constrained_solves, report.fov_active_solves);

  double worst_u = 0.0, worst_obj = 0.0;
  for (std::size_t i = 0; i < stored.size(); ++i) {
    const LtvMpcBenchRecord& rec = report.records[i];
    ASSERT_NEAR(rec.z0_fingerprint, stored[i].z0_fingerprint, 1e-9 * (1.0 + std::abs(stored[i].z0_fingerprint)))
        << "solve " << i << ": the standard set changed; run tools/regenerate_ipopt_reference.sh ltv_mpc";
    const double du = MaxDiff(rec.u0, stored[i].u0);
    const double dobj = std::abs(rec.objective - stored[i].objective) / (1.0 + std::abs(stored[i].objective));
    worst_u = std::max(worst_u, du);
    worst_obj = std::max(worst_obj, dobj);
    EXPECT_LT(du, kInputTolerance) << "solve " << i << " (" << ToString(rec.bench_case) << ", seed " << rec.seed
                                   << ", step " << rec.step << ")";
    EXPECT_LT(dobj, kObjectiveTolerance) << "solve " << i;
  }
  ASSERT_GE(fov_live, 10);
  for (const auto& [i, now] : live) {
    ASSERT_EQ(now.status, testing::ReferenceLtvSolution::Status::kSolved) << "solve " << i << ": " << now.message;
    EXPECT_LT(now.max_hard_violation, 1e-9) << "solve " << i;
    EXPECT_LT(MaxDiff(now.u[0], stored[static_cast<std::size_t>(i)].u0), kInputTolerance)
        << "stored solution " << i << " is not Ipopt's";
  }
  std::printf("compared %zu solves with stored Ipopt solutions: max |u0 - u0_ipopt| = %.2e, max relative cost "
              "difference %.2e; %zu live (%d with image bounds active); %d solves with image bounds active\n",
              stored.size(), worst_u, worst_obj, live.size(), fov_live, report.fov_active_solves);
}

// The JSON contract of `bench mpc --controller ibvs_ltv_mpc --json`: these
// names are what users' scripts read.
TEST(LtvMpcBench, JsonCarriesTheDocumentedFields) {
  LtvMpcBenchConfig config;
  config.seeds = 1;
  config.steps = 40;
  auto run = RunLtvMpcBench(config, false);
  ASSERT_TRUE(run) << run.error().message;
  const nlohmann::json j = ToJson(*run);
  EXPECT_EQ(j["controller"], "ibvs_ltv_mpc");
  EXPECT_EQ(j["horizon"], 20);
  EXPECT_EQ(j["solves"], 80);
  for (const char* block : {"solve_us", "tick_us"}) {
    for (const char* key : {"min", "p50", "mean", "p99", "max"}) {
      ASSERT_TRUE(j[block].contains(key)) << block << "." << key;
      EXPECT_GT(j[block][key].get<double>(), 0.0) << block << "." << key;
    }
  }
  int total = 0;
  for (const char* s : {"solved", "max_iterations", "infeasible", "numerical_error"}) total += j["status_counts"][s].get<int>();
  EXPECT_EQ(total, 80);
  for (const char* key : {"iterations_mean", "constrained_solves", "fov_active_solves", "mismatches"})
    EXPECT_TRUE(j.contains(key)) << key;
  // The iterations histogram: every solve in one bin, the unconstrained ones in "0".
  ASSERT_TRUE(j.contains("iterations_histogram"));
  int binned = 0;
  for (const auto& [range, count] : j["iterations_histogram"].items()) binned += count.get<int>();
  EXPECT_EQ(binned, 80);
  EXPECT_EQ(j["iterations_histogram"]["0"].get<int>(), 80 - run->constrained_solves);
  EXPECT_TRUE(j["iterations_histogram"].contains("256+"));
}

TEST(LtvMpcBench, RejectsBadConfigurationNamingTheOption) {
  LtvMpcBenchConfig config;
  config.horizon = 0;
  auto run = RunLtvMpcBench(config, false);
  ASSERT_FALSE(run);
  EXPECT_EQ(run.error().message, "--horizon: must be in [1, 200] for ibvs_ltv_mpc, got 0");
}

}  // namespace
}  // namespace servobench::client
