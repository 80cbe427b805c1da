// The Monte Carlo runner: outcomes independent of the number of jobs, a
// trial replayed alone equals its run inside the batch, memory per trial
// small (outcomes only), cancellation.
#include <nlohmann/json.hpp>

#include "servobench/server/engine/mc_runner.h"

#include <atomic>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/scenario/scenario.h"
#include "test_paths.h"

namespace servobench::server {
namespace {

std::string Shipped(const std::string& name) {
  std::ifstream in(servobench::testing::SourceDir() / "scenarios" / name);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

// Outcomes compared on everything but the wall-clock solve times.
void ExpectSameOutcomes(const std::vector<TrialOutcome>& a, const std::vector<TrialOutcome>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].trial, b[i].trial);
    EXPECT_EQ(a[i].variant, b[i].variant);
    EXPECT_EQ(a[i].seed, b[i].seed);
    EXPECT_EQ(a[i].success, b[i].success);
    EXPECT_EQ(a[i].status, b[i].status);
    // Bit for bit, NaN included.
    EXPECT_EQ(std::isnan(a[i].steady_state_px) ? 0.0 : a[i].steady_state_px,
              std::isnan(b[i].steady_state_px) ? 0.0 : b[i].steady_state_px);
    EXPECT_EQ(std::isnan(a[i].settle_time_s) ? -1.0 : a[i].settle_time_s,
              std::isnan(b[i].settle_time_s) ? -1.0 : b[i].settle_time_s);
    EXPECT_EQ(a[i].max_tilt_deg, b[i].max_tilt_deg);
    EXPECT_EQ(a[i].fallbacks, b[i].fallbacks);
    EXPECT_EQ(a[i].sampled, b[i].sampled);
  }
}

TEST(McRunnerTest, OutcomesDoNotDependOnJobsAndATrialReplaysAlone) {
  MonteCarloLoad mc = ParseMonteCarlo(Shipped("mc_robustness.yaml"));
  ASSERT_TRUE(mc.spec) << mc.error;
  McRunOptions one;
  one.trials = 4;
  one.jobs = 1;
  McRunOptions two = one;
  two.jobs = 2;
  int progress_calls = 0;
  two.progress = [&](int done, int total, int) {
    ++progress_calls;
    EXPECT_LE(done, total);
  };
  const McRunResult r1 = RunMonteCarlo(*mc.spec, mc.base_yaml, "mc", one);
  const McRunResult r2 = RunMonteCarlo(*mc.spec, mc.base_yaml, "mc", two);
  const int variants = std::max<int>(1, static_cast<int>(mc.spec->variants.size()));
  ASSERT_EQ(r1.outcomes.size(), static_cast<std::size_t>(4 * variants));
  ExpectSameOutcomes(r1.outcomes, r2.outcomes);
  EXPECT_GE(progress_calls, 1);
  // Trial 3 of the last variant, alone.
  const TrialOutcome alone = RunTrial(*mc.spec, mc.base_yaml, 3, variants - 1);
  const TrialOutcome& in_batch = r1.outcomes.back();
  ExpectSameOutcomes({in_batch}, {alone});
  // Different trials really differ (the draws are not all the same).
  EXPECT_NE(r1.outcomes[0].sampled, r1.outcomes[1].sampled);
}

TEST(McRunnerTest, CancelStopsEarly) {
  MonteCarloLoad mc = ParseMonteCarlo(Shipped("mc_robustness.yaml"));
  ASSERT_TRUE(mc.spec) << mc.error;
  std::atomic<bool> cancel{false};
  McRunOptions o;
  o.trials = 50;
  o.jobs = 1;
  o.cancel = &cancel;
  o.progress = [&](int done, int, int) {
    if (done >= 1) cancel = true;
  };
  const McRunResult r = RunMonteCarlo(*mc.spec, mc.base_yaml, "mc", o);
  EXPECT_TRUE(r.cancelled);
  EXPECT_LT(r.outcomes.size(), 50u);
}

}  // namespace
}  // namespace servobench::server
