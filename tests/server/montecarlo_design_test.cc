// The Saltelli design of a Monte Carlo study (scenario/saltelli_design.h,
// `design: sobol_saltelli` in montecarlo.h): the trial layout, the seeds,
// the section's keys and the trials it expands.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/scenario/saltelli_design.h"
#include "servobench/server/scenario/scenario.h"
#include "result_value.h"

namespace servobench::server {
namespace {

std::string Tiny(const std::string& montecarlo) {
  return R"(name: tiny
seed: 5
targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}
mission:
  - {name: hold, duration_s: 1, goal: {distance_m: 1.3}}
vehicles:
  - name: uav0
    target: tag0
    initial: {position_m: [0, 0, 1.5]}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.07], allow_nonphysical_inertia: true}
    rotors: {thrust_scale: 1.0, time_constant_s: 0.02}
    camera: {pixel_noise_px: 0.5, latency_ms: 10}
    controller: {type: ibvs_mpc, mpc: {horizon: 10, terminal: riccati}}
)" + montecarlo;
}

const std::string kFields = R"(  parameters:
    - {path: "vehicles[*].body.mass_kg", distribution: uniform, relative: true, low: -0.1, high: 0.1}
    - {path: "vehicles[0].body.inertia_kgm2[*]", distribution: normal, relative: true, sigma: 0.05}
    - {path: "vehicles[0].rotors.time_constant_s", distribution: lognormal, sigma: 0.2}
    - {path: "vehicles[0].camera.latency_ms", distribution: uniform, low: 0, high: 10, step: 10}
variants:
  - {name: n10}
  - {name: n20, controller: {mpc: {horizon: 20}}}
)";

std::string Sobol(const std::string& keys) { return Tiny("montecarlo:\n  design: sobol_saltelli\n" + keys + kFields); }

// The estimators read a trial's role from its number: the layout must be
// SALib's (A, AB_1..AB_k, B per base sample).
TEST(SaltelliDesign, TrialLayoutAndSeeds) {
  const int k = 3;
  const SaltelliCell a = SaltelliCellOf(10, k);  // base sample 2, r = 0
  EXPECT_EQ(a.base_sample, 2);
  EXPECT_EQ(a.role, SaltelliRole::kA);
  const SaltelliCell ab = SaltelliCellOf(12, k);
  EXPECT_EQ(ab.role, SaltelliRole::kAB);
  EXPECT_EQ(ab.column, 1);
  const SaltelliCell b = SaltelliCellOf(14, k);
  EXPECT_EQ(b.base_sample, 2);
  EXPECT_EQ(b.role, SaltelliRole::kB);
  // The A side shares its noise, B has its own.
  EXPECT_EQ(SaltelliSeed(100, 10, k), 104u);
  EXPECT_EQ(SaltelliSeed(100, 13, k), 104u);
  EXPECT_EQ(SaltelliSeed(100, 14, k), 105u);
  EXPECT_EQ(SaltelliSeed(100, 15, k), 106u);
  EXPECT_THROW((void)SaltelliCellOf(-1, k), std::invalid_argument);
}

// AB^(i) must differ from A in field i only, and take it from B: that is
// what makes f(A) - f(AB^(i)) the effect of field i.
TEST(SaltelliDesign, AbPointsMixAandB) {
  const int k = 5;
  const Result<SaltelliDesign> design = SaltelliDesign::Create(k, 3);
  ASSERT_TRUE(design);
  for (std::int64_t j = 0; j < 40; ++j) {
    const std::int64_t t0 = j * (k + 2);
    const std::vector<double> a = design->UnitPoint(t0), b = design->UnitPoint(t0 + k + 1);
    for (int i = 0; i < k; ++i) {
      EXPECT_NE(a[static_cast<std::size_t>(i)], b[static_cast<std::size_t>(i)]);
      const std::vector<double> ab = design->UnitPoint(t0 + 1 + i);
      for (int c = 0; c < k; ++c)
        EXPECT_EQ(ab[static_cast<std::size_t>(c)], c == i ? b[static_cast<std::size_t>(c)] : a[static_cast<std::size_t>(c)]);
    }
  }
  EXPECT_FALSE(SaltelliDesign::Create(0, 1));
  EXPECT_FALSE(SaltelliDesign::Create(kSobolMaxDimensions / 2 + 1, 1));
}

// The cost printed before a run is N (k + 2) per variant.
TEST(MonteCarloDesign, SectionKeysAndCost) {
  const MonteCarloLoad load = ParseMonteCarlo(Sobol("  base_samples: 8\n"));
  ASSERT_TRUE(load.spec) << load.error;
  const MonteCarloSpec& spec = *load.spec;
  EXPECT_EQ(spec.design, McDesign::kSobolSaltelli);
  const std::vector<std::string> paths = {"vehicles[0].body.mass_kg", "vehicles[0].body.inertia_kgm2[0]",
                                          "vehicles[0].body.inertia_kgm2[1]", "vehicles[0].body.inertia_kgm2[2]",
                                          "vehicles[0].rotors.time_constant_s", "vehicles[0].camera.latency_ms"};
  EXPECT_EQ(spec.sampled_paths, paths);
  EXPECT_EQ(spec.base_samples, 8);
  EXPECT_EQ(spec.trials, 8 * 8);
  EXPECT_EQ(DescribeDesign(spec, spec.trials),
            "design sobol_saltelli: 8 base samples x (k + 2) = 8 x 8 (k = 6 sampled fields): 64 trials x 2 variants = "
            "128 runs");
  EXPECT_EQ(DescribeDesign(spec, 20),
            "design sobol_saltelli: 2 base samples x (k + 2) = 2 x 8 (k = 6 sampled fields): 20 trials x 2 variants = "
            "40 runs; the last 4 trials complete no base sample and do not enter the indices");
  EXPECT_EQ(ParseMonteCarlo(Sobol("")).spec->base_samples, 64);  // the default
  const MonteCarloLoad random = ParseMonteCarlo(Tiny("montecarlo:\n  trials: 7\n" + kFields));
  ASSERT_TRUE(random.spec);
  EXPECT_EQ(random.spec->design, McDesign::kRandom);
  EXPECT_EQ(random.spec->sampled_paths, paths);
  EXPECT_EQ(DescribeDesign(*random.spec, 7), "design random: 7 trials x 2 variants = 14 runs");

  auto error = [](const std::string& yaml) {
    const MonteCarloLoad l = ParseMonteCarlo(yaml);
    EXPECT_FALSE(l.spec);
    return l.error;
  };
  EXPECT_EQ(error(Sobol("  trials: 100\n")),
            "montecarlo.trials: not used with design sobol_saltelli, which runs base_samples (k + 2) trials for k "
            "sampled fields; set base_samples instead");
  EXPECT_EQ(error(Sobol("  base_samples: 1\n")),
            "montecarlo.base_samples: must be in [2, 12500000] (base_samples (k + 2) <= 1e8 trials, k = 6), got 1");
  EXPECT_EQ(error(Tiny("montecarlo:\n  design: sobol\n")),
            "montecarlo.design: unknown value 'sobol'; accepted: random, sobol_saltelli");
  EXPECT_EQ(error(Tiny("montecarlo:\n  base_samples: 8\n")), "montecarlo.base_samples: only with design: sobol_saltelli");
  EXPECT_EQ(error(Tiny("montecarlo:\n  design: sobol_saltelli\n")),
            "montecarlo.design: sobol_saltelli needs at least one parameter");
}

// Each field of a Saltelli trial is its distribution's quantile at the
// design's unit value; the noise seed follows the design; every variant
// sees the same values; and a trial expands the same whenever asked
// (servobench run --trial replays it).
TEST(MonteCarloDesign, TrialsFollowTheDesign) {
  const MonteCarloLoad load = ParseMonteCarlo(Sobol("  base_samples: 16\n"));
  ASSERT_TRUE(load.spec) << load.error;
  const MonteCarloSpec& spec = *load.spec;
  const int k = 6;
  const std::size_t kOwner[] = {0, 1, 1, 1, 2, 3};  // the parameter each field comes from
  const Result<SaltelliDesign> design = SaltelliDesign::Create(k, spec.base_seed);
  ASSERT_TRUE(design);
  std::set<double> latencies;
  for (int t = 0; t < spec.trials; ++t) {
    const TrialScenario trial = servobench::testing::ValueOrFail(ExpandTrial(spec, load.base_yaml, t, 0));
    ASSERT_EQ(trial.sampled.size(), static_cast<std::size_t>(k));
    EXPECT_EQ(trial.seed, SaltelliSeed(spec.base_seed, t, k));
    const std::vector<double> u = design->UnitPoint(t);
    EXPECT_DOUBLE_EQ(trial.sampled[0].value, 1.5 * (1.0 + (-0.1 + 0.2 * u[0])));
    for (std::size_t i = 0; i < static_cast<std::size_t>(k); ++i) {
      const ParameterSpec& owner = spec.parameters[kOwner[i]];
      EXPECT_EQ(trial.sampled[i].value, ParameterAtQuantile(owner, trial.sampled[i].nominal, u[i]));
    }
    latencies.insert(trial.sampled[5].value);
    EXPECT_EQ(servobench::testing::ValueOrFail(ExpandTrial(spec, load.base_yaml, t, 1)).sampled.size(), trial.sampled.size());
    for (std::size_t i = 0; i < trial.sampled.size(); ++i)
      EXPECT_EQ(servobench::testing::ValueOrFail(ExpandTrial(spec, load.base_yaml, t, 1)).sampled[i].value, trial.sampled[i].value);
    EXPECT_EQ(servobench::testing::ValueOrFail(ExpandTrial(spec, load.base_yaml, t, 0)).yaml, trial.yaml);
    const ScenarioLoad loaded = ParseScenario(trial.yaml);
    EXPECT_TRUE(loaded.scenario.has_value()) << t << ": " << loaded.error;
  }
  EXPECT_EQ(latencies, (std::set<double>{10.0, 20.0}));  // rounded to the step
  // The quantiles of the three distributions at known points.
  ParameterSpec normal{"x", Distribution::kNormal, true, 0.0, 0.1, std::nullopt, std::nullopt, std::nullopt};
  EXPECT_NEAR(ParameterAtQuantile(normal, 2.0, 0.975), 2.0 * (1.0 + 0.1 * 1.959963984540054), 1e-14);
  ParameterSpec lognormal{"x", Distribution::kLogNormal, true, 0.0, 0.2, std::nullopt, 0.03, std::nullopt};
  EXPECT_NEAR(ParameterAtQuantile(lognormal, 0.02, 0.5), 0.02, 1e-17);
  EXPECT_EQ(ParameterAtQuantile(lognormal, 0.02, 0.999999), 0.03);  // clamped
}

}  // namespace
}  // namespace servobench::server
