// The suite's controller override (controller_override.h) and suite files
// (suite.h): what the rewritten scenario loads as, Monte Carlo variants
// dropped, and the exact messages for a bad TYPE, bad PARAMS and an unknown
// type (the loader's), and for suite files.
#include "servobench/server/scenario/controller_override.h"

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/scenario/suite.h"
#include "servobench/server/scenario/text_file.h"
#include "test_paths.h"
#include "result_value.h"

namespace servobench::server {
namespace {

using controllers::Params;

// Two quadrotors (one without a controller section) and a kinematic camera.
const char* const kScenario = R"(# a comment the rewrite drops
seed: 5
targets:
  - {name: t0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
  - {name: t1, side_m: 0.3, position_m: [1.3, 6, 1.5]}
  - {name: t2, side_m: 0.3, position_m: [1.3, 12, 1.5]}
mission:
  - {duration_s: 1, goal: {distance_m: 1.3}}
vehicles:
  - name: mpc15
    target: t0
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.7}
      mpc: {horizon: 15, terminal: soft}
  - name: bare
    target: t1
  - name: cam
    target: t2
    model: kinematic
    controller: {ibvs: {gain: 0.9, depth: desired}}
)";

ControllerChoice Choice(const std::string& text) {
  Result<ControllerChoice> c = ParseControllerChoice(text);
  EXPECT_TRUE(c) << c.error().message;
  return c ? *c : ControllerChoice{};
}

Scenario Load(const std::string& yaml) {
  ScenarioLoad load = ParseScenario(yaml);
  EXPECT_TRUE(load.scenario) << load.error << "\n" << yaml;
  return load.scenario ? *load.scenario : Scenario{};
}

TEST(ControllerOverrideTest, ParsesTypeAndParams) {
  ControllerChoice c = Choice("ibvs_pid");
  EXPECT_EQ(c.type, "ibvs_pid");
  EXPECT_EQ(c.params, "");
  EXPECT_EQ(c.label, "ibvs_pid");
  c = Choice("ibvs_pd:{gain: 0.8, name: a:b}");
  EXPECT_EQ(c.type, "ibvs_pd");
  EXPECT_EQ(c.params, "{gain: 0.8, name: a:b}");  // split at the first ':'
  EXPECT_EQ(c.label, "ibvs_pd:{gain: 0.8, name: a:b}");
  EXPECT_EQ(Choice("x2_:{}").params, "{}");
}

TEST(ControllerOverrideTest, BadTypeOrParamsAreErrorsNamingThem) {
  auto error = [](const std::string& text) {
    const Result<ControllerChoice> c = ParseControllerChoice(text);
    return c ? std::string("(accepted)") : c.error().message;
  };
  EXPECT_EQ(error("ibvs pd"),
            "'ibvs pd': TYPE must be a controller type name ([a-z0-9_], starting with a letter), got 'ibvs pd'");
  EXPECT_EQ(error(":{gain: 1}"),
            "':{gain: 1}': TYPE must be a controller type name ([a-z0-9_], starting with a letter), got ''");
  EXPECT_EQ(error("Ibvs"), "'Ibvs': TYPE must be a controller type name ([a-z0-9_], starting with a letter), got 'Ibvs'");
  EXPECT_EQ(error("ibvs_pd:{gain: 0.8"),
            "'ibvs_pd:{gain: 0.8': params '{gain: 0.8': YAML syntax error at line 1, column 1: end of map flow not "
            "found");
  EXPECT_EQ(error("ibvs_pd:[1, 2]"),
            "'ibvs_pd:[1, 2]': params '[1, 2]': expected a YAML map such as {gain: 0.8}, got a list");
  EXPECT_EQ(error("ibvs_pd:0.8"), "'ibvs_pd:0.8': params '0.8': expected a YAML map such as {gain: 0.8}, got '0.8'");
  EXPECT_EQ(error("ibvs_pd:"), "'ibvs_pd:': params '': empty; write TYPE alone or TYPE:{key: value, ...}");
  // OverrideController checks a choice made by hand the same way.
  const Result<std::string> r = OverrideController(kScenario, ControllerChoice{"ibvs_pd", "{gain: [1", "ibvs_pd:{gain: [1"});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "controller ibvs_pd:{gain: [1: params '{gain: [1': YAML syntax error at line 1, column 1: end of sequence "
            "flow not found");
}

TEST(ControllerOverrideTest, ReplacesTypeAndParamsOfEveryQuadrotorAndKeepsTheRest) {
  const Result<std::string> yaml = OverrideController(kScenario, Choice("ibvs_pid"), "from_stem");
  ASSERT_TRUE(yaml) << yaml.error().message;
  EXPECT_EQ(yaml->find("# a comment"), std::string::npos);  // re-emitted
  const Scenario s = Load(*yaml);
  EXPECT_EQ(s.name, "from_stem");  // no name: in the text
  EXPECT_EQ(s.seed, 5u);
  ASSERT_EQ(s.vehicles.size(), 3u);
  EXPECT_EQ(s.vehicles[0].controller.type, "ibvs_pid");
  EXPECT_EQ(s.vehicles[0].controller.options.type, controllers::VisualServoType::kIbvsPid);
  // The other controller keys stay: they configure servobench's own loops.
  EXPECT_EQ(s.vehicles[0].controller.options.mpc.horizon, 15);
  EXPECT_EQ(s.vehicles[0].controller.options.mpc.terminal, controllers::TerminalConstraint::kSoft);
  EXPECT_DOUBLE_EQ(s.vehicles[0].controller.options.ibvs.gain, 0.7);
  EXPECT_TRUE(s.vehicles[0].controller.params.is_null());
  // A vehicle without a controller section gets one.
  EXPECT_EQ(s.vehicles[1].controller.type, "ibvs_pid");
  // Kinematic: as written (the loader's default type, its own ibvs options).
  EXPECT_EQ(s.vehicles[2].kind, VehicleKind::kKinematic);
  EXPECT_EQ(s.vehicles[2].controller.type, "ibvs_mpc");
  EXPECT_DOUBLE_EQ(s.vehicles[2].controller.options.ibvs.gain, 0.9);

  // A name in the text wins over the default.
  const Result<std::string> named = OverrideController(std::string("name: mine\n") + kScenario, Choice("ibvs_mpc"), "x");
  ASSERT_TRUE(named) << named.error().message;
  EXPECT_EQ(Load(*named).name, "mine");
}

TEST(ControllerOverrideTest, ParamsReplacedWhereGivenAndRemovedWhereNot) {
  // A registered type that takes params, for the test: validate accepts {gain: number}.
  static const bool registered = [] {
    controllers::ControllerType t;
    t.name = "override_test_type";
    t.summary = "test";
    t.level = controllers::CommandLevel::kVelocity;
    t.validate = [](const Params& p) -> Status {
      double gain = 0.0;
      controllers::ParamReader r(p, {"gain"});
      r.Number("gain", gain);
      return r.status();
    };
    t.create = [](const controllers::ControllerConfig&) -> Result<std::unique_ptr<controllers::Controller>> {
      return Error("not flown in this test");
    };
    return controllers::ControllerRegistry::Global().Register(std::move(t)).ok();
  }();
  ASSERT_TRUE(registered);
  std::string with_params = kScenario;
  with_params.replace(with_params.find("      type: ibvs_mpc\n"), 21, "      type: override_test_type\n      params: {gain: 3}\n");
  ASSERT_NE(with_params, kScenario);
  Result<std::string> yaml = OverrideController(with_params, Choice("override_test_type:{gain: 0.25}"));
  ASSERT_TRUE(yaml) << yaml.error().message;
  Scenario s = Load(*yaml);
  const Params expected = Params::Map({{"gain", Params::Scalar("0.25")}});
  EXPECT_EQ(s.vehicles[0].controller.type, "override_test_type");
  EXPECT_EQ(s.vehicles[0].controller.params, expected);
  EXPECT_EQ(s.vehicles[1].controller.params, expected);
  EXPECT_TRUE(s.vehicles[2].controller.params.is_null());
  // Back to a built-in: the old params go (a built-in takes none).
  yaml = OverrideController(with_params, Choice("ibvs_mpc"));
  ASSERT_TRUE(yaml) << yaml.error().message;
  s = Load(*yaml);
  EXPECT_EQ(s.vehicles[0].controller.type, "ibvs_mpc");
  EXPECT_TRUE(s.vehicles[0].controller.params.is_null());
  // Params that the type refuses: the loader's message, with the YAML path.
  yaml = OverrideController(kScenario, Choice("override_test_type:{gain: fast}"));
  ASSERT_TRUE(yaml) << yaml.error().message;
  EXPECT_EQ(ParseScenario(*yaml).error, "vehicles[0].controller.params.gain: expected a number, got 'fast'");
}

TEST(ControllerOverrideTest, UnknownTypeIsTheLoadersError) {
  const Result<std::string> yaml = OverrideController(kScenario, Choice("ibvs_lqr"));
  ASSERT_TRUE(yaml) << yaml.error().message;
  const std::string error = ParseScenario(*yaml).error;
  EXPECT_EQ(error.substr(0, error.find("; registered: ")),
            "vehicles[0].controller.type: unknown controller type 'ibvs_lqr'");
  EXPECT_NE(error.find("ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid"), std::string::npos) << error;
  // A built-in given params it does not take.
  const Result<std::string> params = OverrideController(kScenario, Choice("ibvs_pid:{gain: 1}"));
  ASSERT_TRUE(params) << params.error().message;
  EXPECT_EQ(ParseScenario(*params).error,
            "vehicles[0].controller.params: the built-in type ibvs_pid takes no params; its options are the "
            "controller's ibvs, reference, mpc, pid and offset_free sections");
}

TEST(ControllerOverrideTest, MonteCarloKeepsItsTrialsAndDropsItsVariants) {
  const std::filesystem::path file = servobench::testing::SourceDir() / "scenarios/mc_robustness.yaml";
  const Result<std::string> text = ReadTextFile(file);
  ASSERT_TRUE(text) << text.error().message;
  const MonteCarloLoad original = ParseMonteCarlo(*text, file.parent_path());
  ASSERT_TRUE(original.spec) << original.error;
  ASSERT_EQ(original.spec->variants.size(), 6u);
  EXPECT_TRUE(HasMonteCarloSection(*text));

  const Result<std::string> yaml = OverrideController(*text, Choice("ibvs_mpc_offset_free"));
  ASSERT_TRUE(yaml) << yaml.error().message;
  EXPECT_TRUE(HasMonteCarloSection(*yaml));
  const MonteCarloLoad mc = ParseMonteCarlo(*yaml, file.parent_path());
  ASSERT_TRUE(mc.spec) << mc.error;
  EXPECT_TRUE(mc.spec->variants.empty());
  EXPECT_EQ(mc.spec->VariantName(0), "baseline");
  EXPECT_EQ(mc.spec->trials, original.spec->trials);
  EXPECT_EQ(mc.spec->base_seed, original.spec->base_seed);
  EXPECT_EQ(mc.spec->parameters.size(), original.spec->parameters.size());
  // Trial 7 is the same draw, flown with the new controller.
  const TrialScenario t = servobench::testing::ValueOrFail(ExpandTrial(*mc.spec, mc.base_yaml, 7, 0));
  const TrialScenario t0 = servobench::testing::ValueOrFail(ExpandTrial(*original.spec, original.base_yaml, 7, 0));
  ASSERT_EQ(t.sampled.size(), t0.sampled.size());
  for (std::size_t i = 0; i < t.sampled.size(); ++i) EXPECT_EQ(t.sampled[i].value, t0.sampled[i].value);
  const ScenarioLoad trial = ParseScenario(t.yaml);
  ASSERT_TRUE(trial.scenario) << trial.error;
  EXPECT_EQ(trial.scenario->vehicles[0].controller.type, "ibvs_mpc_offset_free");
  EXPECT_EQ(trial.scenario->vehicles[0].controller.options.mpc.horizon, 10);  // the scenario's mpc: stays

  // Without a montecarlo: section a scenario stays a run.
  EXPECT_FALSE(HasMonteCarloSection(kScenario));
  EXPECT_FALSE(HasMonteCarloSection("variants: [{name: a}]\nvehicles: []\n"));
  EXPECT_FALSE(HasMonteCarloSection("[montecarlo]"));
}

TEST(ControllerOverrideTest, TextThatIsNoScenarioIsLeftToTheLoader) {
  for (const std::string text : {"vehicles: [", "- a list", "just words"}) {
    const Result<std::string> yaml = OverrideController(text, Choice("ibvs_mpc"));
    ASSERT_TRUE(yaml) << yaml.error().message;
    EXPECT_EQ(*yaml, text);
  }
  // A controller that is not a map: the loader says so.
  const Result<std::string> yaml = OverrideController(
      "targets: [{side_m: 0.3, position_m: [1.3, 0, 1.5]}]\nvehicles: [{controller: 3, mission: [{duration_s: 1}]}]\n",
      Choice("ibvs_pid"));
  ASSERT_TRUE(yaml) << yaml.error().message;
  EXPECT_EQ(ParseScenario(*yaml).error, "vehicles[0].controller: expected a map, got '3'");
}

TEST(SuiteFileTest, DefaultSuiteLoads) {
  const std::filesystem::path file = servobench::testing::SourceDir() / "scenarios/suites/default.yaml";
  const Result<Suite> suite = LoadSuiteFile(file);
  ASSERT_TRUE(suite) << suite.error().message;
  EXPECT_EQ(suite->name, "default");
  ASSERT_EQ(suite->controllers.size(), 4u);
  EXPECT_EQ(suite->controllers[0].label, "ibvs_mpc");
  EXPECT_EQ(suite->controllers[1].label, "ibvs_pid");
  EXPECT_EQ(suite->controllers[2].label, "ibvs_mpc_offset_free");
  EXPECT_EQ(suite->controllers[3].label, "ibvs_ltv_mpc");
  ASSERT_EQ(suite->scenarios.size(), 5u);
  const std::filesystem::path scenarios = (file.parent_path() / "..").lexically_normal();
  const char* names[] = {"paper_sim", "paper_real", "multi_vehicle", "kinematic", "mc_robustness"};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(suite->scenarios[i].file, scenarios / (std::string(names[i]) + ".yaml"));
    EXPECT_TRUE(std::filesystem::exists(suite->scenarios[i].file)) << suite->scenarios[i].file;
  }
  EXPECT_EQ(suite->scenarios[4].trials, 200);
  EXPECT_FALSE(suite->scenarios[0].trials);
}

TEST(SuiteFileTest, FormsAndErrors) {
  const Result<Suite> suite = ParseSuite(
      "controllers:\n  - ibvs_mpc\n  - \"ibvs_pd:{gain: 0.8}\"\n  - {type: ibvs_pd, params: {gain: 0.5}}\n"
      "scenarios:\n  - a.yaml\n  - {file: /abs/b.yaml, trials: 4, name: bee}\n",
      "/suites");
  ASSERT_TRUE(suite) << suite.error().message;
  EXPECT_EQ(suite->name, "suite");
  ASSERT_EQ(suite->controllers.size(), 3u);
  EXPECT_EQ(suite->controllers[1].params, "{gain: 0.8}");
  EXPECT_EQ(suite->controllers[2].type, "ibvs_pd");
  EXPECT_EQ(suite->controllers[2].params, "{gain: 0.5}");
  EXPECT_EQ(suite->controllers[2].label, "ibvs_pd:{gain: 0.5}");
  EXPECT_EQ(suite->scenarios[0].file, std::filesystem::path("/suites/a.yaml"));
  EXPECT_EQ(suite->scenarios[1].file, std::filesystem::path("/abs/b.yaml"));
  EXPECT_EQ(suite->scenarios[1].name, "bee");
  EXPECT_EQ(suite->scenarios[1].trials, 4);

  auto error = [](const std::string& yaml) {
    const Result<Suite> s = ParseSuite(yaml, "/d");
    return s ? std::string("(accepted)") : s.error().message;
  };
  EXPECT_EQ(error("scenarios: [a.yaml]\n"), "controllers: missing required field");
  EXPECT_EQ(error("controllers: []\nscenarios: [a.yaml]\n"),
            "controllers: must have at least 1 controller, got 0");
  EXPECT_EQ(error("controllers: [ibvs_mpc]\nscenarios: [a.yaml]\nvariants: []\n"),
            "variants: unknown key; accepted: name, description, controllers, scenarios");
  EXPECT_EQ(error("controllers: [ibvs_mpc, ibvs_mpc]\nscenarios: [a.yaml]\n"),
            "controllers[1]: duplicate controller 'ibvs_mpc'");
  EXPECT_EQ(error("controllers: [\"ibvs_pd:{gain\"]\nscenarios: [a.yaml]\n"),
            "controllers[0]: 'ibvs_pd:{gain': params '{gain': YAML syntax error at line 1, column 1: end of map flow "
            "not found");
  EXPECT_EQ(error("controllers: [{params: {gain: 1}}]\nscenarios: [a.yaml]\n"), "controllers[0].type: missing required field");
  EXPECT_EQ(error("controllers: [[ibvs_mpc]]\nscenarios: [a.yaml]\n"),
            "controllers[0]: expected TYPE, \"TYPE:{params}\" or {type: TYPE, params: {...}}, got a list");
  EXPECT_EQ(error("controllers: [ibvs_mpc]\nscenarios: [{file: a.yaml, trials: 0}]\n"),
            "scenarios[0].trials: must be in [1, 10000000], got 0");
  EXPECT_EQ(error("controllers: [ibvs_mpc]\nscenarios: [{trials: 3}]\n"), "scenarios[0].file: missing required field");
  EXPECT_EQ(error("controllers: [ibvs_mpc]\nscenarios: [{file: a.yaml, seed: 3}]\n"),
            "scenarios[0].seed: unknown key; accepted: file, name, trials");
  EXPECT_EQ(error("controllers: [ibvs_mpc]\nscenarios:\n"), "scenarios: expected a list of scenario files, got null");
  EXPECT_EQ(error("controllers: [ibvs_mpc\n"), "YAML syntax error at line 2, column 1: end of sequence flow not found");
  const Result<Suite> missing = LoadSuiteFile("/nonexistent/s.yaml");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().message, "/nonexistent/s.yaml: cannot read file: No such file or directory");
}

}  // namespace
}  // namespace servobench::server
