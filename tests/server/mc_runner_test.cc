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
#include "result_value.h"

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

// `servobench run --trial t` must replay a trial of the Saltelli design
// too: the batch and the trial alone agree, seeds and values follow the
// design (the A side of a base sample shares its noise seed).
TEST(McRunnerTest, SaltelliTrialsReplayAlone) {
  std::string yaml = Shipped("mc_robustness.yaml");
  const std::string trials = "  trials: 200\n";
  ASSERT_NE(yaml.find(trials), std::string::npos);
  yaml.replace(yaml.find(trials), trials.size(), "  design: sobol_saltelli\n  base_samples: 2\n");
  MonteCarloLoad mc = ParseMonteCarlo(yaml);
  ASSERT_TRUE(mc.spec) << mc.error;
  ASSERT_EQ(mc.spec->sampled_paths.size(), 14u);
  EXPECT_EQ(mc.spec->trials, 2 * 16);
  // The design: trial 1 is AB_0^(1), field 0 from B_0, the rest and the noise seed from A_0.
  const TrialScenario a0 = servobench::testing::ValueOrFail(ExpandTrial(*mc.spec, mc.base_yaml, 0, 0)), ab = servobench::testing::ValueOrFail(ExpandTrial(*mc.spec, mc.base_yaml, 1, 0));
  const TrialScenario b0 = servobench::testing::ValueOrFail(ExpandTrial(*mc.spec, mc.base_yaml, 15, 0));
  EXPECT_EQ(a0.seed, mc.spec->base_seed);
  EXPECT_EQ(ab.seed, mc.spec->base_seed);
  EXPECT_EQ(b0.seed, mc.spec->base_seed + 1);
  EXPECT_EQ(ab.sampled[0].value, b0.sampled[0].value);
  for (std::size_t i = 1; i < 14; ++i) EXPECT_EQ(ab.sampled[i].value, a0.sampled[i].value) << i;
  McRunOptions o;
  o.first_trial = 1;
  o.trials = 1;
  o.jobs = 2;
  const McRunResult r = RunMonteCarlo(*mc.spec, mc.base_yaml, "mc", o);
  EXPECT_EQ(r.summary.design, "sobol_saltelli");
  const int variants = static_cast<int>(mc.spec->variants.size());
  ASSERT_EQ(r.outcomes.size(), static_cast<std::size_t>(variants));
  EXPECT_EQ(r.outcomes[0].trial, 1);
  EXPECT_EQ(r.outcomes[0].seed, ab.seed);
  ExpectSameOutcomes({r.outcomes.back()}, {RunTrial(*mc.spec, mc.base_yaml, 1, variants - 1)});
  // One trial completes no base sample: no indices, and the summary says why.
  EXPECT_EQ(r.summary.per_variant[0].sensitivity[0].skipped, "too_few");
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
