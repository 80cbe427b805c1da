// Monte Carlo sections and trial expansion (server/montecarlo.h).
#include "servobench/server/scenario/montecarlo.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "servobench/server/scenario/scenario.h"
#include "test_paths.h"
#include "result_value.h"

namespace servobench::server {
namespace {

// Each test states why its property matters in its first comment.

// A small valid scenario; `extra` is appended (the sections under test).
std::string Tiny(const std::string& extra, int vehicles = 1) {
  std::string s = R"(name: tiny
seed: 5
targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}
mission:
  - {name: hold, duration_s: 1, goal: {distance_m: 1.3}}
vehicles:
)";
  for (int i = 0; i < vehicles; ++i) {
    s += "  - name: uav" + std::to_string(i) + R"(
    target: tag0
    initial: {position_m: [0, )" + std::to_string(2 * i) + R"(, 1.5]}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.07]}
    rotors: {thrust_scale: 1.0, time_constant_s: 0.02}
    camera: {pixel_noise_px: 0.5, latency_ms: 10}
    controller:
      type: ibvs_mpc
      mpc: {horizon: 10, terminal: riccati}
)";
  }
  return s + extra;
}

std::string ErrorOf(const std::string& yaml) {
  const MonteCarloLoad load = ParseMonteCarlo(yaml);
  EXPECT_FALSE(load.spec.has_value()) << "expected an error for:\n" << yaml;
  return load.error;
}

MonteCarloSpec SpecOf(const std::string& yaml, std::string* base = nullptr) {
  const MonteCarloLoad load = ParseMonteCarlo(yaml);
  EXPECT_TRUE(load.spec.has_value()) << load.error;
  if (base) *base = load.base_yaml;
  return load.spec.value_or(MonteCarloSpec{});
}

// Errors are the user's only guide to a typo in a long file: they must name the field.
TEST(MonteCarloParse, ErrorsNameThePath) {
  EXPECT_EQ(ErrorOf(Tiny("montecarlo: {trails: 3}\n")),
            "montecarlo.trails: unknown key; accepted: design, base_samples, trials, base_seed, success_px, parameters");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.mass_kg', distribution: uniform, "
                         "low: 0, high: 1}\n    - {path: 'vehicles[0].body.mass_kg', distribution: uniform, low: 0, "
                         "high: 1}\n    - {path: 'vehicles[0].body.mass_kg', distribution: gauss, sigma: 1}\n")),
            "montecarlo.parameters[2].distribution: unknown value 'gauss'; accepted: uniform, normal, lognormal");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.mas_kg', distribution: normal, "
                         "sigma: 1}\n")),
            "montecarlo.parameters[0].path: 'vehicles[0].body.mas_kg' not in the scenario: vehicles[0].body has no "
            "key 'mas_kg' (a randomized field must be written with its nominal value)");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[3].body.mass_kg', distribution: normal, "
                         "sigma: 1}\n")),
            "montecarlo.parameters[0].path: 'vehicles[3].body.mass_kg' not in the scenario: vehicles has 1 element, "
            "no index 3");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].name', distribution: normal, "
                         "sigma: 1}\n")),
            "montecarlo.parameters[0].path: 'vehicles[0].name' is not a number, got 'uav0'");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.inertia_kgm2', distribution: "
                         "normal, sigma: 1}\n")),
            "montecarlo.parameters[0].path: 'vehicles[0].body.inertia_kgm2' is a list; name one element "
            "(vehicles[0].body.inertia_kgm2[0]) or every element (vehicles[0].body.inertia_kgm2[*])");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo: {trials: 0}\n")), "montecarlo.trials: must be in [1, 100000000], got 0");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.mass_kg', distribution: normal, "
                         "sigma: -1}\n")),
            "montecarlo.parameters[0].sigma: must be >= 0, got -1");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.mass_kg', distribution: normal, "
                         "sigma: 1, min: 2, max: 1}\n")),
            "montecarlo.parameters[0].max: must be >= min = 2, got 1");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.mass_kg', distribution: "
                         "uniform, sigma: 1}\n")),
            "montecarlo.parameters[0].sigma: not a parameter of distribution uniform");
  EXPECT_EQ(ErrorOf(Tiny("montecarlo:\n  parameters:\n    - {path: 'vehicles[0].body.mass_kg', distribution: "
                         "uniform, low: 1}\n")),
            "montecarlo.parameters[0].high: missing required field (distribution uniform)");
  EXPECT_EQ(ErrorOf(Tiny("variants:\n  - {name: a}\n  - {name: a}\n")), "variants[1].name: duplicate variant name 'a'");
  EXPECT_EQ(ErrorOf(Tiny("variants:\n  - {name: a, vehicles: [1]}\n")),
            "variants[0].vehicles[0]: must be in [0, 0] (an index into vehicles), got 1");
}

// A variant's override is checked by the real loader, and the error says which variant broke.
TEST(MonteCarloParse, BadVariantOverrideIsCaughtByTheLoaderAndNamesTheVariant) {
  EXPECT_EQ(ErrorOf(Tiny("variants:\n  - {name: ok}\n  - name: lqr\n    controller: {type: ibvs_lqr}\n")),
            "variants[1] 'lqr', trial 0: vehicles[0].controller.type: unknown controller type 'ibvs_lqr'; "
            "registered: ibvs_ltv_mpc, ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid, remote (a plugin's types need --plugin LIB.so, "
            "or --plugin-dir on the server)");
  EXPECT_EQ(ErrorOf(Tiny("variants:\n  - name: typo\n    controller: {mpc: {horizn: 20}}\n")).substr(0, 57),
            "variants[0] 'typo', trial 0: vehicles[0].controller.mpc.h");
}

// The loader rejects unknown top-level keys, so the sections must not reach it.
TEST(MonteCarloParse, BaseYamlHasNoSectionsAndLoads) {
  std::string base;
  const MonteCarloSpec spec = SpecOf(Tiny("montecarlo: {trials: 7, base_seed: 40}\nvariants:\n  - {name: a}\n"), &base);
  EXPECT_EQ(spec.trials, 7);
  EXPECT_EQ(spec.base_seed, 40u);
  EXPECT_EQ(base.find("montecarlo"), std::string::npos);
  EXPECT_EQ(base.find("variants"), std::string::npos);
  EXPECT_TRUE(ParseScenario(base).scenario.has_value()) << ParseScenario(base).error;
  // Without the sections: defaults, base_seed from the scenario seed, one baseline variant.
  const MonteCarloSpec plain = SpecOf(Tiny(""));
  EXPECT_EQ(plain.base_seed, 5u);
  EXPECT_EQ(plain.VariantCount(), 1);
  EXPECT_EQ(plain.VariantName(0), "baseline");
}

// Any trial must be replayable alone, and variants compared on the same draws.
TEST(MonteCarloExpand, DeterministicAndPairedAcrossVariants) {
  std::string base;
  const MonteCarloSpec spec = SpecOf(Tiny(R"(montecarlo:
  base_seed: 100
  parameters:
    - {path: "vehicles[0].body.mass_kg", distribution: normal, relative: true, sigma: 0.1}
    - {path: "vehicles[0].initial.position_m[1]", distribution: uniform, low: -0.1, high: 0.1}
variants:
  - {name: n10}
  - {name: n20, controller: {mpc: {horizon: 20}}}
)"),
                                     &base);
  const TrialScenario a = servobench::testing::ValueOrFail(ExpandTrial(spec, base, 3, 0));
  const TrialScenario again = servobench::testing::ValueOrFail(ExpandTrial(spec, base, 3, 0));
  const TrialScenario other = servobench::testing::ValueOrFail(ExpandTrial(spec, base, 4, 0));
  const TrialScenario b = servobench::testing::ValueOrFail(ExpandTrial(spec, base, 3, 1));
  EXPECT_EQ(a.yaml, again.yaml);
  EXPECT_NE(a.yaml, other.yaml);
  EXPECT_EQ(a.seed, 103u);
  ASSERT_EQ(a.sampled.size(), 2u);
  ASSERT_EQ(b.sampled.size(), 2u);
  for (std::size_t i = 0; i < a.sampled.size(); ++i) {
    EXPECT_EQ(a.sampled[i].path, b.sampled[i].path);
    EXPECT_EQ(a.sampled[i].value, b.sampled[i].value);
  }
  EXPECT_NE(a.sampled[0].value, other.sampled[0].value);

  const ScenarioLoad la = ParseScenario(a.yaml);
  const ScenarioLoad lb = ParseScenario(b.yaml);
  ASSERT_TRUE(la.scenario) << la.error;
  ASSERT_TRUE(lb.scenario) << lb.error;
  EXPECT_EQ(la.scenario->seed, 103u);
  EXPECT_EQ(la.scenario->vehicles[0].controller.options.mpc.horizon, 10);
  EXPECT_EQ(lb.scenario->vehicles[0].controller.options.mpc.horizon, 20);
  // The sampled value is in the scenario bit for bit (the text round-trips).
  EXPECT_EQ(a.sampled[0].path, "vehicles[0].body.mass_kg");
  EXPECT_EQ(a.sampled[0].nominal, 1.5);
  EXPECT_EQ(la.scenario->vehicles[0].truth.body.mass_kg, a.sampled[0].value);
  EXPECT_EQ(lb.scenario->vehicles[0].truth.body.mass_kg, a.sampled[0].value);
  EXPECT_EQ(la.scenario->vehicles[0].initial.p_W_m.y(), a.sampled[1].value);
}

// Trial i must give the same values on any machine and after any refactor:
// std::mt19937_64 is fully specified by the standard and the transforms are
// ours, so the first draws of seed 1 are pinned.
TEST(MonteCarloSampler, DrawsArePinned) {
  std::mt19937_64 rng(1);
  EXPECT_EQ(Uniform01(rng), 0.13387664401253263);
  EXPECT_DOUBLE_EQ(StandardNormal(rng), -0.51633441868505159);
}

// The sampler is the statistics of every study: its moments must be right.
TEST(MonteCarloSampler, UniformAndNormalMoments) {
  std::mt19937_64 rng(7);
  const int n = 200000;
  double sum = 0, lo = 1, hi = 0;
  for (int i = 0; i < n; ++i) {
    const double u = Uniform01(rng);
    sum += u;
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, 1.0);
  EXPECT_NEAR(sum / n, 0.5, 3 * std::sqrt(1.0 / 12 / n));

  double s1 = 0, s2 = 0;
  for (int i = 0; i < n; ++i) {
    const double z = StandardNormal(rng);
    s1 += z;
    s2 += z * z;
  }
  const double mean = s1 / n, var = s2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 3 / std::sqrt(n));
  EXPECT_NEAR(var, 1.0, 3 * std::sqrt(2.0 / n));
}

// Each option (relative, clamp, step) changes what a field means; check each one's law.
TEST(MonteCarloSampler, DistributionsRelativeAbsoluteClampStep) {
  std::mt19937_64 rng(11);
  const int n = 40000;
  ParameterSpec u{"x", Distribution::kUniform, false, -1.0, 3.0, {}, {}, {}};
  ParameterSpec ur = u;
  ur.relative = true;
  ur.a = -0.1;
  ur.b = 0.1;
  ParameterSpec g{"x", Distribution::kNormal, false, 0.5, 2.0, {}, {}, {}};
  ParameterSpec gr = g;
  gr.relative = true;
  gr.a = 0.0;
  gr.b = 0.05;
  ParameterSpec ln{"x", Distribution::kLogNormal, true, std::log(1.2), 0.3, {}, {}, {}};
  ParameterSpec clamp = g;
  clamp.min = 9.5;
  clamp.max = 10.5;
  ParameterSpec step{"x", Distribution::kUniform, false, 0.0, 10.0, {}, {}, 10.0};
  double su = 0, sur = 0, sg = 0, sg2 = 0, sgr = 0, sgr2 = 0;
  int ln_below = 0, clamped_lo = 0, twenty = 0;
  double ulo = 1e9, uhi = -1e9, urlo = 1e9, urhi = -1e9;
  for (int i = 0; i < n; ++i) {
    const double vu = DrawParameter(u, 10.0, rng);
    su += vu;
    ulo = std::min(ulo, vu);
    uhi = std::max(uhi, vu);
    const double vur = DrawParameter(ur, 2.0, rng);
    sur += vur;
    urlo = std::min(urlo, vur);
    urhi = std::max(urhi, vur);
    const double vg = DrawParameter(g, 10.0, rng);
    sg += vg;
    sg2 += vg * vg;
    const double vgr = DrawParameter(gr, 4.0, rng);
    sgr += vgr;
    sgr2 += vgr * vgr;
    if (DrawParameter(ln, 2.0, rng) < 2.0 * 1.2) ++ln_below;
    const double vc = DrawParameter(clamp, 10.0, rng);
    ASSERT_GE(vc, 9.5);
    ASSERT_LE(vc, 10.5);
    if (vc == 9.5) ++clamped_lo;
    const double vs = DrawParameter(step, 10.0, rng);
    ASSERT_TRUE(vs == 10.0 || vs == 20.0) << vs;
    if (vs == 20.0) ++twenty;
  }
  // uniform absolute: nominal + U[-1, 3] -> [9, 13], mean 11, sd 4/sqrt(12)
  EXPECT_GE(ulo, 9.0);
  EXPECT_LE(uhi, 13.0);
  EXPECT_NEAR(su / n, 11.0, 3 * (4 / std::sqrt(12.0)) / std::sqrt(n));
  // uniform relative: 2 (1 + U[-0.1, 0.1]) -> [1.8, 2.2]
  EXPECT_GE(urlo, 1.8);
  EXPECT_LE(urhi, 2.2);
  EXPECT_NEAR(sur / n, 2.0, 3 * (0.4 / std::sqrt(12.0)) / std::sqrt(n));
  // normal absolute: 10 + N(0.5, 2^2)
  const double mg = sg / n;
  EXPECT_NEAR(mg, 10.5, 3 * 2.0 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sg2 / n - mg * mg), 2.0, 3 * 2.0 / std::sqrt(2.0 * n));
  // normal relative: 4 (1 + N(0, 0.05^2)) -> sd 0.2
  const double mgr = sgr / n;
  EXPECT_NEAR(mgr, 4.0, 3 * 0.2 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sgr2 / n - mgr * mgr), 0.2, 3 * 0.2 / std::sqrt(2.0 * n));
  // lognormal: median nominal exp(mu)
  EXPECT_NEAR(static_cast<double>(ln_below) / n, 0.5, 3 * 0.5 / std::sqrt(n));
  // clamp: P(N(10.5, 4) < 9.5) = Phi(-0.5) = 0.3085
  EXPECT_NEAR(static_cast<double>(clamped_lo) / n, 0.3085, 3 * std::sqrt(0.3085 * 0.6915 / n));
  // step: 10 + U[0, 10] rounded to 10 -> 20 half of the time
  EXPECT_NEAR(static_cast<double>(twenty) / n, 0.5, 3 * 0.5 / std::sqrt(n));
}

// '*' must give each vehicle its own draw (a fleet is not one vehicle copied).
TEST(MonteCarloExpand, WildcardDrawsEveryVehicleIndependentlyInOrder) {
  std::string base;
  const MonteCarloSpec spec = SpecOf(Tiny(R"(montecarlo:
  parameters:
    - {path: "vehicles[*].body.mass_kg", distribution: uniform, relative: true, low: -0.2, high: 0.2}
    - {path: "vehicles[*].body.inertia_kgm2[*]", distribution: uniform, relative: true, low: -0.1, high: 0.1}
    - {path: "vehicles[1].camera.latency_ms", distribution: uniform, low: 0, high: 10, step: 10}
)",
                                          3),
                                     &base);
  const TrialScenario t = servobench::testing::ValueOrFail(ExpandTrial(spec, base, 0, 0));
  ASSERT_EQ(t.sampled.size(), 3u + 9u + 1u);
  EXPECT_EQ(t.sampled[0].path, "vehicles[0].body.mass_kg");
  EXPECT_EQ(t.sampled[2].path, "vehicles[2].body.mass_kg");
  EXPECT_EQ(t.sampled[3].path, "vehicles[0].body.inertia_kgm2[0]");
  EXPECT_EQ(t.sampled[11].path, "vehicles[2].body.inertia_kgm2[2]");
  EXPECT_EQ(t.sampled[12].path, "vehicles[1].camera.latency_ms");
  std::set<double> masses{t.sampled[0].value, t.sampled[1].value, t.sampled[2].value};
  EXPECT_EQ(masses.size(), 3u);
  const ScenarioLoad load = ParseScenario(t.yaml);
  ASSERT_TRUE(load.scenario) << load.error;
  for (int v = 0; v < 3; ++v) {
    const auto& spec_v = load.scenario->vehicles[static_cast<std::size_t>(v)];
    EXPECT_EQ(spec_v.truth.body.mass_kg, t.sampled[static_cast<std::size_t>(v)].value);
    EXPECT_EQ(spec_v.controller.model.mass_kg, spec_v.truth.body.mass_kg);  // belief follows the (sampled) truth
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(spec_v.truth.body.inertia_kgm2[k], t.sampled[static_cast<std::size_t>(3 + 3 * v + k)].value);
  }
  const double latency = t.sampled[12].value;
  EXPECT_TRUE(latency == 10.0 || latency == 20.0);
  EXPECT_EQ(load.scenario->vehicles[1].camera.latency_ticks, static_cast<int>(latency / 10.0));
}

// yaml-cpp shares an aliased node between its uses: each use must still get its own draw.
TEST(MonteCarloExpand, AliasedMapsDrawIndependently) {
  const std::string yaml = R"(targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}
mission:
  - {duration_s: 1, goal: {distance_m: 1.3}}
vehicles:
  - {name: a, initial: {position_m: [0, 0, 1.5]}, body: &body {mass_kg: 1.5}}
  - {name: b, initial: {position_m: [0, 2, 1.5]}, body: *body}
montecarlo:
  parameters:
    - {path: "vehicles[*].body.mass_kg", distribution: normal, sigma: 0.1}
)";
  std::string base;
  const MonteCarloSpec spec = SpecOf(yaml, &base);
  const TrialScenario t = servobench::testing::ValueOrFail(ExpandTrial(spec, base, 0, 0));
  const ScenarioLoad load = ParseScenario(t.yaml);
  ASSERT_TRUE(load.scenario) << load.error;
  ASSERT_EQ(t.sampled.size(), 2u);
  EXPECT_NE(t.sampled[0].value, t.sampled[1].value);
  EXPECT_EQ(load.scenario->vehicles[0].truth.body.mass_kg, t.sampled[0].value);
  EXPECT_EQ(load.scenario->vehicles[1].truth.body.mass_kg, t.sampled[1].value);
}

// An override applied to one vehicle leaves the others as written.
TEST(MonteCarloExpand, VariantOverrideMergesIntoTheNamedVehicles) {
  std::string base;
  const MonteCarloSpec spec = SpecOf(Tiny(R"(variants:
  - {name: pid1, vehicles: [1], controller: {type: ibvs_pid}}
  - {name: soft, controller: {mpc: {terminal: soft}}}
)",
                                          2),
                                     &base);
  const ScenarioLoad pid = ParseScenario(servobench::testing::ValueOrFail(ExpandTrial(spec, base, 0, 0)).yaml);
  ASSERT_TRUE(pid.scenario) << pid.error;
  EXPECT_EQ(pid.scenario->vehicles[0].controller.options.type, controllers::VisualServoType::kIbvsMpc);
  EXPECT_EQ(pid.scenario->vehicles[1].controller.options.type, controllers::VisualServoType::kIbvsPid);
  const ScenarioLoad soft = ParseScenario(servobench::testing::ValueOrFail(ExpandTrial(spec, base, 0, 1)).yaml);
  ASSERT_TRUE(soft.scenario) << soft.error;
  for (const auto& v : soft.scenario->vehicles) {
    EXPECT_EQ(v.controller.options.mpc.terminal, controllers::TerminalConstraint::kSoft);
    EXPECT_EQ(v.controller.options.mpc.horizon, 10);  // merged, not replaced
  }
  using servobench::testing::ErrorText;
  EXPECT_EQ(ErrorText(ExpandTrial(spec, base, 0, 2), "expanded"), "variant must be in [0, 1], got 2");
  EXPECT_EQ(ErrorText(ExpandTrial(spec, base, -1, 0), "expanded"), "trial must be >= 0, got -1");
}

// A Monte Carlo scenario's trials are expanded and parsed later, on a worker
// or a server, where no file may be read: the loader reads the model files
// (of vehicles and of variants) once and the trials carry their content.
TEST(MonteCarloScenario, ModelFilesAreInlinedIntoTheTrials) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("servobench_mc_model_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "base.yaml") << "mass_kg: 1.55\n";
  std::ofstream(dir / "identified.yaml") << "mass_kg: 1.45\nrotors: {thrust_scale: 0.97}\n";
  std::string text = Tiny(R"(variants:
  - {name: base_model}
  - {name: identified, controller: {model: identified.yaml}}
montecarlo:
  trials: 4
  parameters:
    - {path: "vehicles[0].body.mass_kg", distribution: uniform, low: 1.4, high: 1.6}
)");
  text.replace(text.find("      type: ibvs_mpc\n"), 0, "      model: base.yaml\n");
  EXPECT_NE(ParseMonteCarlo(text).error.find("got the file name 'base.yaml'"), std::string::npos)
      << ParseMonteCarlo(text).error;
  const MonteCarloLoad load = ParseMonteCarlo(text, dir);
  ASSERT_TRUE(load.spec) << load.error;
  EXPECT_EQ(load.base_yaml.find("base.yaml"), std::string::npos) << load.base_yaml;
  const double mass[] = {1.55, 1.45};
  for (int v = 0; v < 2; ++v) {
    for (int trial : {0, 3}) {
      const ScenarioLoad s = ParseScenario(servobench::testing::ValueOrFail(ExpandTrial(*load.spec, load.base_yaml, trial, v)).yaml);  // no file access
      ASSERT_TRUE(s.scenario) << v << " " << trial << ": " << s.error;
      EXPECT_DOUBLE_EQ(s.scenario->vehicles[0].controller.model.mass_kg, mass[v]);
      EXPECT_DOUBLE_EQ(s.scenario->vehicles[0].controller.model.mixer.thrust_scale, v == 0 ? 1.0 : 0.97);
    }
  }
  // An error inside a model file still names the file.
  std::ofstream(dir / "identified.yaml") << "mas_kg: 1.45\n";
  EXPECT_NE(ParseMonteCarlo(text, dir).error.find("controller.model(identified.yaml).mas_kg: unknown key"),
            std::string::npos)
      << ParseMonteCarlo(text, dir).error;
  std::filesystem::remove_all(dir);
}

// The shipped scenario is a test input: it must parse and every variant must load.
TEST(MonteCarloScenario, ShippedRobustnessScenarioLoadsForEveryVariant) {
  const std::filesystem::path file = servobench::testing::SourceDir() / "scenarios/mc_robustness.yaml";
  const MonteCarloLoad load = LoadMonteCarloFile(file);
  ASSERT_TRUE(load.spec) << load.error;
  const MonteCarloSpec& spec = *load.spec;
  EXPECT_EQ(spec.trials, 200);
  ASSERT_GE(spec.VariantCount(), 3);
  EXPECT_EQ(spec.VariantName(0), "mpc_n10");
  std::vector<SampledValue> first;
  for (int v = 0; v < spec.VariantCount(); ++v) {
    for (int trial : {0, 1, 199}) {
      const TrialScenario t = servobench::testing::ValueOrFail(ExpandTrial(spec, load.base_yaml, trial, v));
      const ScenarioLoad s = ParseScenario(t.yaml, file.parent_path());
      ASSERT_TRUE(s.scenario) << spec.VariantName(v) << " trial " << trial << ": " << s.error;
      EXPECT_EQ(s.scenario->name, "mc_robustness");
      EXPECT_EQ(s.scenario->seed, 1u + static_cast<std::uint64_t>(trial));
      const auto& truth = s.scenario->vehicles[0].truth;
      EXPECT_GE(truth.body.mass_kg, 1.5 * 0.85);
      EXPECT_LE(truth.body.mass_kg, 1.5 * 1.15);
      EXPECT_GT(s.scenario->vehicles[0].camera.latency_ticks, 0);
      if (trial == 0 && v == 0) first = t.sampled;
      if (trial == 0) {
        ASSERT_EQ(t.sampled.size(), first.size());
        for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(t.sampled[i].value, first[i].value);
      }
    }
  }
  const ScenarioLoad pid = ParseScenario(servobench::testing::ValueOrFail(ExpandTrial(spec, load.base_yaml, 0, 3)).yaml);
  ASSERT_TRUE(pid.scenario) << pid.error;
  EXPECT_EQ(pid.scenario->vehicles[0].controller.options.type, controllers::VisualServoType::kIbvsPid);
}

}  // namespace
}  // namespace servobench::server
