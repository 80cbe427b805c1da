// Scenario loading: the shipped scenarios load and keep their targets in
// view, every kind of bad input is an error naming the YAML path, the
// believed model defaults to the truth (mismatch is an explicit override),
// and the goal-pose convention is the one the README documents.
#include "servobench/server/scenario/scenario.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <set>
#include <string>
#include <unistd.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "test_paths.h"

namespace servobench::server {
namespace {

constexpr double kPi = std::numbers::pi;

// SourceDir(), not __FILE__: a compiler cache with a base directory makes
// __FILE__ relative to the build tree.
std::filesystem::path ScenarioDir() { return servobench::testing::SourceDir() / "scenarios"; }

const char* const kShipped[] = {"paper_sim",  "paper_real",         "multi_vehicle",          "kinematic",
                                "swarm_100", "identify_excitation", "paper_real_offset_free",
                                "paper_real_rendered", "detection_range"};

Scenario LoadOk(const std::string& yaml, const std::filesystem::path& base_dir = {}) {
  ScenarioLoad load = ParseScenario(yaml, base_dir);
  EXPECT_TRUE(load.scenario.has_value()) << load.error;
  if (!load.scenario) return Scenario{};
  return *load.scenario;
}

std::string LoadError(const std::string& yaml, const std::filesystem::path& base_dir = {}) {
  ScenarioLoad load = ParseScenario(yaml, base_dir);
  EXPECT_FALSE(load.scenario.has_value()) << "expected an error for:\n" << yaml;
  return load.error;
}

// Two vehicles on one target; `v0` / `v1` are extra lines of each vehicle
// (indented 4 spaces), `top` extra top-level lines.
std::string Minimal(const std::string& v0 = "", const std::string& v1 = "", const std::string& top = "") {
  return "name: minimal\n" + top +
         "targets:\n"
         "  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
         "mission:\n"
         "  - {duration_s: 5, goal: {distance_m: 1.3}}\n"
         "vehicles:\n"
         "  - name: a\n"
         "    target: tag0\n" +
         v0 +
         "  - name: b\n"
         "    target: tag0\n" +
         v1;
}

// --------------------------------------------------------------- shipped

// The shipped scenarios are the project's reference runs and test inputs:
// each must load without error.
TEST(ScenarioTest, EveryShippedScenarioLoads) {
  for (const char* name : kShipped) {
    const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / (std::string(name) + ".yaml"));
    ASSERT_TRUE(load.scenario.has_value()) << name << ": " << load.error;
    EXPECT_EQ(load.scenario->name, name);
    EXPECT_FALSE(load.scenario->vehicles.empty());
    EXPECT_GT(load.scenario->DurationS(), 0.0);
  }
}

// Issue 7: the identification flight is the paper_real vehicle (the model
// identified from it is meant for paper_real), with an excitation on every
// channel; the offset-free variant changes only the controller type.
TEST(ScenarioTest, IdentificationAndOffsetFreeScenariosFlyThePaperRealVehicle) {
  const auto load = [](const char* name) {
    ScenarioLoad l = LoadScenarioFile(ScenarioDir() / name);
    EXPECT_TRUE(l.scenario) << name << ": " << l.error;
    return l.scenario ? l.scenario->vehicles.at(0) : VehicleSpec{};
  };
  const VehicleSpec real = load("paper_real.yaml");
  for (const char* name : {"identify_excitation.yaml", "paper_real_offset_free.yaml"}) {
    const VehicleSpec v = load(name);
    EXPECT_DOUBLE_EQ(v.truth.body.mass_kg, real.truth.body.mass_kg) << name;
    EXPECT_EQ(v.truth.body.inertia_kgm2, real.truth.body.inertia_kgm2) << name;
    EXPECT_DOUBLE_EQ(v.truth.rotor.thrust_scale, 0.97) << name;
    EXPECT_DOUBLE_EQ(v.truth.rotor.time_constant_s, real.truth.rotor.time_constant_s) << name;
    EXPECT_EQ(v.controller.model.inertia_kgm2, real.controller.model.inertia_kgm2) << name;
    EXPECT_DOUBLE_EQ(v.controller.model.mixer.thrust_scale, 1.0) << name;  // the nominal belief
  }
  const VehicleSpec x = load("identify_excitation.yaml");
  ASSERT_TRUE(x.controller.excitation.has_value());
  EXPECT_GT(x.controller.excitation->thrust_rms_n, 0.0);
  EXPECT_GT(x.controller.excitation->torque_rms_nm.minCoeff(), 0.0);
  EXPECT_EQ(load("paper_real_offset_free.yaml").controller.options.type, controllers::VisualServoType::kIbvsMpcOffsetFree);
  EXPECT_FALSE(real.controller.excitation.has_value());
}

// Sec. IV-A: the paper's vehicle, verbatim, and a controller that knows it.
TEST(ScenarioTest, PaperSimIsThePapersSimulation) {
  const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / "paper_sim.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const Scenario& s = *load.scenario;
  ASSERT_EQ(s.vehicles.size(), 1u);
  const VehicleSpec& v = s.vehicles[0];
  EXPECT_DOUBLE_EQ(v.truth.body.mass_kg, 1.5);
  EXPECT_TRUE(v.truth.body.inertia_kgm2.isApprox(Eigen::Vector3d(0.034, 0.046, 0.098)));
  EXPECT_TRUE(v.truth.body.allow_nonphysical_inertia);
  EXPECT_DOUBLE_EQ(v.truth.rotor_geometry.arm_length_m, 0.25);
  EXPECT_DOUBLE_EQ(v.truth.rotor.thrust_scale, 1.0);
  EXPECT_EQ(v.camera.pixel_noise_px, 0.0);
  EXPECT_EQ(v.camera.latency_ticks, 0);
  EXPECT_EQ(v.controller.options.type, controllers::VisualServoType::kIbvsMpc);
  EXPECT_EQ(v.controller.options.mpc.horizon, 10);
  EXPECT_EQ(v.controller.options.mpc.terminal, controllers::TerminalConstraint::kRiccati);
  EXPECT_NEAR(v.controller.options.mpc.tilt_limit_rad, kPi / 9, 1e-12);
  EXPECT_DOUBLE_EQ(v.controller.options.ibvs.gain, 0.5);
  EXPECT_EQ(v.controller.options.ibvs.depth, controllers::DepthMode::kCurrent);
  EXPECT_EQ(v.controller.model.source, "truth");
  EXPECT_DOUBLE_EQ(v.controller.model.mass_kg, 1.5);
  EXPECT_NEAR(v.controller.options.mpc.max_thrust_to_weight, 4.0, 1e-9);
  ASSERT_EQ(v.mission.size(), 4u);
  EXPECT_DOUBLE_EQ(s.DurationS(), 80.0);
  // Starts at the first goal: 1.3 m in front of the target.
  EXPECT_NEAR((v.initial.p_W_m - Eigen::Vector3d(0, 0, 1.5)).norm(), 0.0, 1e-12);
}

// Sec. IV-B: the mismatch is written as believed != truth, 10-15% on the
// inertia and 3% on the thrust mapping.
TEST(ScenarioTest, PaperRealWritesTheMismatch) {
  const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / "paper_real.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const VehicleSpec& v = load.scenario->vehicles.at(0);
  EXPECT_DOUBLE_EQ(v.controller.model.mass_kg, 1.73);
  EXPECT_TRUE(v.controller.model.inertia_kgm2.isApprox(Eigen::Vector3d(0.04, 0.04, 0.1)));
  for (int i = 0; i < 3; ++i) {
    const double off = std::abs(v.truth.body.inertia_kgm2[i] / v.controller.model.inertia_kgm2[i] - 1.0);
    EXPECT_GE(off, 0.10 - 1e-9) << i;
    EXPECT_LE(off, 0.15 + 1e-9) << i;
  }
  EXPECT_DOUBLE_EQ(v.truth.rotor.thrust_scale, 0.97);
}

TEST(ScenarioTest, KinematicUsesDesiredDepth) {
  const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / "kinematic.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  EXPECT_EQ(load.scenario->vehicles.at(0).kind, VehicleKind::kKinematic);
  EXPECT_EQ(load.scenario->vehicles.at(0).controller.options.ibvs.depth, controllers::DepthMode::kDesired);
}

// Issue 4: >= 4 vehicles with different parameters and their own targets.
TEST(ScenarioTest, MultiVehicleHasDistinctVehiclesAndTargets) {
  const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / "multi_vehicle.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const Scenario& s = *load.scenario;
  ASSERT_GE(s.vehicles.size(), 4u);
  std::set<int> targets;
  std::set<double> masses;
  for (const auto& v : s.vehicles) {
    targets.insert(v.target_index);
    masses.insert(v.truth.body.mass_kg);
  }
  EXPECT_EQ(targets.size(), s.vehicles.size());
  EXPECT_GE(masses.size(), 4u);
}

// Scale scenario: 100 vehicles, each with its own target, far enough apart
// (>= 3 m between any two initial positions) not to collide.
TEST(ScenarioTest, Swarm100HasOneHundredSeparatedVehicles) {
  const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / "swarm_100.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const Scenario& s = *load.scenario;
  ASSERT_EQ(s.vehicles.size(), 100u);
  std::set<int> targets;
  std::set<std::string> names;
  double min_distance = 1e9;
  for (std::size_t i = 0; i < s.vehicles.size(); ++i) {
    targets.insert(s.vehicles[i].target_index);
    names.insert(s.vehicles[i].name);
    for (std::size_t j = i + 1; j < s.vehicles.size(); ++j)
      min_distance = std::min(min_distance, (s.vehicles[i].initial.p_W_m - s.vehicles[j].initial.p_W_m).norm());
  }
  EXPECT_EQ(targets.size(), 100u);
  EXPECT_EQ(names.size(), 100u);
  EXPECT_GE(min_distance, 3.0);
  EXPECT_EQ(s.vehicles[0].name, "uav_00");
  EXPECT_EQ(s.vehicles[99].name, "uav_99");
}

// docs/architecture.md, "Mission geometry": every goal of every shipped scenario, and the
// initial pose, must see all target points inside the image with a margin,
// or s* is undefined and the vehicle loses its target.
TEST(ScenarioTest, ShippedGoalsKeepTheTargetInsideTheImage) {
  constexpr double kMarginPx = 40.0;
  for (const char* name : kShipped) {
    const ScenarioLoad load = LoadScenarioFile(ScenarioDir() / (std::string(name) + ".yaml"));
    ASSERT_TRUE(load.scenario) << load.error;
    for (const auto& v : load.scenario->vehicles) {
      const physics::Target& target = load.scenario->targets.at(static_cast<std::size_t>(v.target_index)).target;
      const physics::CameraModel camera(v.camera);
      const std::vector<Eigen::Vector3d> points = target.PointsW();
      std::vector<std::pair<std::string, GoalPose>> poses;
      poses.emplace_back("initial", GoalPose{v.initial.p_W_m, v.initial.q_WB});
      for (const auto& seg : v.mission) poses.emplace_back(seg.name, GoalPoseFor(target, seg.goal));
      for (const auto& [label, pose] : poses) {
        physics::VehicleState state;
        state.p_W_m = pose.p_W_m;
        state.q_WB = pose.q_WB;
        std::vector<physics::FeatureObservation> obs;
        camera.Observe(state, points, obs);
        ASSERT_EQ(obs.size(), points.size());
        for (std::size_t i = 0; i < obs.size(); ++i) {
          const std::string where = std::string(name) + " " + v.name + " " + label + " point " + std::to_string(i);
          ASSERT_TRUE(obs[i].visible()) << where;
          EXPECT_GE(obs[i].pixel_px.x(), kMarginPx) << where;
          EXPECT_LE(obs[i].pixel_px.x(), v.camera.intrinsics.width_px - kMarginPx) << where;
          EXPECT_GE(obs[i].pixel_px.y(), kMarginPx) << where;
          EXPECT_LE(obs[i].pixel_px.y(), v.camera.intrinsics.height_px - kMarginPx) << where;
        }
      }
    }
  }
}

// A goal from which the target is not fully in view has no goal image: the
// loader refuses it and names the segment (the mission-geometry mistake of
// moving towards the target first, then sideways).
TEST(ScenarioTest, AGoalWithTheTargetOutOfViewIsALoadError) {
  const std::string mission_top =
      "mission:\n"
      "  - {name: closer, duration_s: 5, goal: {distance_m: 0.5}}\n"
      "  - {name: left, duration_s: 5, goal: {distance_m: 0.5, left_m: 0.5}}\n";
  std::string yaml = Minimal();
  yaml.replace(yaml.find("mission:\n  - {duration_s: 5, goal: {distance_m: 1.3}}\n"),
               std::string("mission:\n  - {duration_s: 5, goal: {distance_m: 1.3}}\n").size(), mission_top);
  const std::string error = LoadError(yaml);
  EXPECT_EQ(error.rfind("mission[1].goal: segment 'left' of vehicle 'a': target point ", 0), 0u) << error;
  EXPECT_NE(error.find("every point must be at least 20 px inside the 1280 x 720 image"), std::string::npos) << error;
  // Behind the camera (the target is 1.3 m ahead; the goal 2 m to the side and closer).
  const std::string behind = LoadError(Minimal("    mission: [{name: far_left, duration_s: 5, goal: {distance_m: 0.2, left_m: 3}}]\n"));
  EXPECT_EQ(behind.rfind("vehicles[0].mission[0].goal: segment 'far_left' of vehicle 'a': target point ", 0), 0u)
      << behind;
  // 25 px from the border is accepted, so a margin is what is checked, not "anything near the edge".
  EXPECT_TRUE(ParseScenario(Minimal()).scenario.has_value());
}

// --------------------------------------------------------------- errors
// A typo must never fall back to a default, and every error names the YAML
// path the user wrote.

TEST(ScenarioTest, MinimalScenarioLoadsWithDefaults) {
  const Scenario s = LoadOk(Minimal());
  ASSERT_EQ(s.vehicles.size(), 2u);
  EXPECT_EQ(s.vehicles[1].name, "b");
  EXPECT_DOUBLE_EQ(s.world.physics_step_s, 0.001);
  EXPECT_DOUBLE_EQ(s.world.control_period_s, 0.01);
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(s.vehicles[0].mission.at(0).name, "segment0");
  EXPECT_DOUBLE_EQ(s.vehicles[0].camera.frame_rate_hz, 100.0);
}

TEST(ScenarioTest, RejectsUnknownKeyListingAcceptedKeys) {
  EXPECT_EQ(LoadError(Minimal("    body: {mas_kg: 1.5}\n")),
            "vehicles[0].body.mas_kg: unknown key; accepted: mass_kg, inertia_kgm2, allow_nonphysical_inertia, "
            "linear_drag_ns_per_m, collision_half_extents_m");
  EXPECT_EQ(LoadError(Minimal("", "", "seeed: 3\n")),
            "seeed: unknown key; accepted: name, description, seed, threads, world, metrics, targets, mission, "
            "vehicles");
}

TEST(ScenarioTest, RejectsWrongType) {
  EXPECT_EQ(LoadError(Minimal("    body: {mass_kg: abc}\n")), "vehicles[0].body.mass_kg: expected a number, got 'abc'");
  EXPECT_EQ(LoadError(Minimal("    body: {mass_kg: [1, 2]}\n")),
            "vehicles[0].body.mass_kg: expected a number, got a list");
  EXPECT_EQ(LoadError(Minimal("    body: 3\n")), "vehicles[0].body: expected a map, got '3'");
  EXPECT_EQ(LoadError(Minimal("    body: {allow_nonphysical_inertia: maybe}\n")),
            "vehicles[0].body.allow_nonphysical_inertia: expected true or false, got 'maybe'");
  EXPECT_EQ(LoadError(Minimal("    controller: {mpc: {horizon: 2.5}}\n")),
            "vehicles[0].controller.mpc.horizon: expected an integer, got '2.5'");
}

TEST(ScenarioTest, RejectsNegativeMassWithThePath) {
  EXPECT_EQ(LoadError(Minimal("", "    body: {mass_kg: -1}\n")), "vehicles[1].body.mass_kg: must be > 0, got -1");
}

TEST(ScenarioTest, RejectsOutOfRangeValuesFromTheStructsValidate) {
  EXPECT_EQ(LoadError(Minimal("    controller: {mpc: {horizon: 0}}\n")),
            "vehicles[0].controller.mpc.horizon: must be in [1, 1000], got 0");
  EXPECT_EQ(LoadError(Minimal("    body: {inertia_kgm2: [0.03, -0.04, 0.05]}\n")),
            "vehicles[0].body.inertia_kgm2[1]: must be > 0, got -0.04");
  EXPECT_EQ(LoadError(Minimal("    rotors: {arm_length_m: 0}\n")),
            "vehicles[0].rotors.arm_length_m: must be > 0, got 0");
  EXPECT_EQ(LoadError(Minimal("    camera: {dropout_probability: 2}\n")),
            "vehicles[0].camera.dropout_probability: must be in [0, 1], got 2");
  const std::string tilt = LoadError(Minimal("    controller: {mpc: {tilt_limit_deg: 90}}\n"));
  EXPECT_EQ(tilt, "vehicles[0].controller.mpc.tilt_limit_deg: must be in (0, 85.9437) degrees (1.5 rad), got 90");
  const std::string triangle = LoadError(Minimal("    body: {inertia_kgm2: [0.034, 0.046, 0.098]}\n"));
  EXPECT_EQ(triangle.rfind("vehicles[0].body.inertia_kgm2: violates the triangle inequality", 0), 0u) << triangle;
  const std::string hover = LoadError(Minimal("    rotors: {max_thrust_n: 3}\n"));
  EXPECT_EQ(hover.rfind("vehicles[0].rotors.max_thrust_n: the vehicle cannot hover", 0), 0u) << hover;
  const std::string rate = LoadError(Minimal("    camera: {rate_hz: 30}\n"));
  EXPECT_EQ(rate.rfind("vehicles[0].camera.rate_hz: the frame period must be a whole number", 0), 0u) << rate;
}

// controller.type names a registry entry or `remote`; the keys that belong
// to other kinds of controller are refused with the reason.
TEST(ScenarioTest, ControllerTypeParamsCommandAndInnerLoop) {
  EXPECT_EQ(LoadError(Minimal("    controller: {type: remote}\n")),
            "vehicles[0].controller.command: missing required field for type remote; accepted: wrench, "
            "rotor_thrusts, attitude_thrust, velocity");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: remote, command: torque}\n")),
            "vehicles[0].controller.command: unknown value 'torque'; accepted: wrench, rotor_thrusts, "
            "attitude_thrust, velocity");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: remote, command: wrench, params: {gain: 1}}\n")),
            "vehicles[0].controller.params: type remote takes no params (the client has its own)");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: ibvs_mpc, command: wrench}\n")),
            "vehicles[0].controller.command: only for type remote (a controller type declares its own command level)");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: ibvs_mpc, params: {gain: 1}}\n")),
            "vehicles[0].controller.params: the built-in type ibvs_mpc takes no params; its options are the "
            "controller's ibvs, reference, mpc, pid and offset_free sections");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: ibvs_pid, inner_loop: mpc}\n")),
            "vehicles[0].controller.inner_loop: only for plugin and remote controllers (ibvs_pid is its own loop)");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: remote, command: velocity, inner_loop: lqr}\n")),
            "vehicles[0].controller.inner_loop: unknown value 'lqr'; accepted: mpc, pid");
  const Scenario s = LoadOk(Minimal("    controller: {type: remote, command: velocity, inner_loop: pid}\n"));
  const ControllerSpec& c = s.vehicles[0].controller;
  EXPECT_EQ(c.type, "remote");
  EXPECT_EQ(c.remote_command, controllers::CommandLevel::kVelocity);
  EXPECT_EQ(c.options.type, controllers::VisualServoType::kIbvsPid);
  EXPECT_EQ(s.vehicles[1].controller.type, "ibvs_mpc");
  EXPECT_FALSE(s.vehicles[1].controller.remote_command);
  EXPECT_TRUE(s.vehicles[1].controller.params.is_null());
}

TEST(ScenarioTest, RejectsBadEnumListingAcceptedValues) {
  EXPECT_EQ(LoadError(Minimal("    controller: {type: ibvs_lqr}\n")),
            "vehicles[0].controller.type: unknown controller type 'ibvs_lqr'; registered: ibvs_mpc, "
            "ibvs_mpc_offset_free, ibvs_pid, remote (a plugin's types need --plugin LIB.so, or --plugin-dir on the "
            "server)");
  EXPECT_EQ(LoadError(Minimal("    controller: {mpc: {terminal: hard}}\n")),
            "vehicles[0].controller.mpc.terminal: unknown value 'hard'; accepted: riccati, equality, soft");
  EXPECT_EQ(LoadError(Minimal("    controller: {ibvs: {depth: median}}\n")),
            "vehicles[0].controller.ibvs.depth: unknown value 'median'; accepted: current, desired, mean");
}

TEST(ScenarioTest, RejectsWrongVectorLength) {
  EXPECT_EQ(LoadError(Minimal("    body: {inertia_kgm2: [0.03, 0.04]}\n")),
            "vehicles[0].body.inertia_kgm2: expected a list of 3 numbers, got 2 elements");
  EXPECT_EQ(LoadError(Minimal("    controller: {mpc: {q_x: [1, 2, 3]}}\n")),
            "vehicles[0].controller.mpc.q_x: expected a list of 9 numbers, got 3 elements");
  EXPECT_EQ(LoadError(Minimal("    body: {inertia_kgm2: [0.03, x, 0.05]}\n")),
            "vehicles[0].body.inertia_kgm2[1]: expected a number, got 'x'");
}

TEST(ScenarioTest, RejectsUnknownTarget) {
  const std::string yaml = Minimal();
  std::string bad = yaml;
  bad.replace(bad.rfind("target: tag0"), 12, "target: tag9");
  EXPECT_EQ(LoadError(bad), "vehicles[1].target: unknown target 'tag9'; targets: tag0");
  bad = yaml;
  bad.replace(bad.rfind("target: tag0"), 12, "target: 3");
  EXPECT_EQ(LoadError(bad), "vehicles[1].target: target index must be in [0, 0], got 3");
}

TEST(ScenarioTest, RejectsMissingRequiredFields) {
  EXPECT_EQ(LoadError("targets:\n  - {side_m: 0.3}\nvehicles:\n  - {name: a}\n"),
            "targets[0].position_m: missing required field");
  EXPECT_EQ(LoadError("targets:\n  - {side_m: 0.3, position_m: [1, 0, 1]}\n"), "vehicles: missing required field");
  EXPECT_EQ(LoadError("targets:\n  - {side_m: 0.3, position_m: [1, 0, 1]}\nvehicles:\n  - {name: a}\n"),
            "vehicles[0].mission: missing required field (give a top-level `mission` or one per vehicle)");
  EXPECT_EQ(LoadError(Minimal("", "", "").replace(Minimal().find("duration_s: 5, "), 15, "")),
            "mission[0].duration_s: missing required field");
}

TEST(ScenarioTest, RejectsLatencyThatIsNotAWholeNumberOfControlPeriods) {
  EXPECT_EQ(LoadError(Minimal("    camera: {latency_ms: 15}\n")),
            "vehicles[0].camera.latency_ms: must be a whole number of control periods (10 ms), got 15");
  const Scenario s = LoadOk(Minimal("    camera: {latency_ms: 30}\n"));
  EXPECT_EQ(s.vehicles[0].camera.latency_ticks, 3);
}

TEST(ScenarioTest, ReportsYamlSyntaxErrorsWithLineAndColumn) {
  const std::string error = LoadError("name: x\ntargets:\n  - {name: tag0, side_m: 0.3\nvehicles: []\n");
  EXPECT_EQ(error.rfind("YAML syntax error at line ", 0), 0u) << error;
  EXPECT_NE(error.find("column"), std::string::npos) << error;
  const std::string tabs = LoadError("name: x\ntargets: [\n");
  EXPECT_EQ(tabs.rfind("YAML syntax error at line 3", 0), 0u) << tabs;
}

TEST(ScenarioTest, RejectsEmptyLists) {
  EXPECT_EQ(LoadError("targets:\n  - {side_m: 0.3, position_m: [1, 0, 1]}\nvehicles: []\n"),
            "vehicles: must have at least 1 vehicle, got 0");
  EXPECT_EQ(LoadError("targets: []\nvehicles: []\n"), "targets: must have at least 1 target, got 0");
  EXPECT_EQ(LoadError(""),
            "the scenario is empty; it must be a YAML map with at least `targets` and `vehicles` (scenarios/README.md)");
}

TEST(ScenarioTest, RejectsDuplicateKeysAndNames) {
  EXPECT_EQ(LoadError(Minimal("    body: {mass_kg: 1.5, mass_kg: 2}\n")), "vehicles[0].body.mass_kg: duplicate key");
  std::string dup = Minimal();
  dup.replace(dup.find("- name: b"), 9, "- name: a");
  EXPECT_EQ(LoadError(dup), "vehicles[1].name: duplicate name 'a' (also vehicles[0])");
}

TEST(ScenarioTest, WorldRatesAreConvertedAndChecked) {
  const Scenario s = LoadOk(Minimal("", "", "world: {physics_rate_hz: 2000, control_rate_hz: 50}\n"));
  EXPECT_DOUBLE_EQ(s.world.physics_step_s, 0.0005);
  EXPECT_DOUBLE_EQ(s.world.control_period_s, 0.02);
  EXPECT_DOUBLE_EQ(s.vehicles[0].camera.frame_rate_hz, 50.0);
  EXPECT_EQ(LoadError(Minimal("", "", "world: {physics_rate_hz: 150}\n")),
            "world.physics_rate_hz: must be a whole multiple (>= 1) of control_rate_hz = 100, got 150");
}

TEST(ScenarioTest, SeedIsAFullUint64) {
  EXPECT_EQ(LoadOk(Minimal("", "", "seed: 18446744073709551615\n")).seed, 18446744073709551615ull);
  EXPECT_EQ(LoadError(Minimal("", "", "seed: -1\n")), "seed: expected an integer in [0, 2^64 - 1], got '-1'");
}

TEST(ScenarioTest, AnglesAreDegreesInYamlAndRadiansInside) {
  const Scenario s = LoadOk(Minimal(
      "    camera: {mount: {rpy_deg: [0, 10, 0], position_m: [0.1, 0, 0]}}\n"
      "    estimate_noise: {attitude_deg: 1, body_rates_dps: 2}\n"
      "    controller: {mpc: {tilt_limit_deg: 15}}\n"));
  const VehicleSpec& v = s.vehicles[0];
  EXPECT_NEAR(v.controller.options.mpc.tilt_limit_rad, 15 * kPi / 180, 1e-12);
  EXPECT_NEAR(v.estimate_noise.attitude_sigma_rad, kPi / 180, 1e-12);
  EXPECT_NEAR(v.estimate_noise.body_rate_sigma_radps, 2 * kPi / 180, 1e-12);
  // Positive mount pitch tilts the optical axis (z_C) down: z_C in B = (cos 10, 0, -sin 10).
  const Eigen::Vector3d axis_B = v.camera.R_BC.col(2);
  EXPECT_TRUE(axis_B.isApprox(Eigen::Vector3d(std::cos(10 * kPi / 180), 0, -std::sin(10 * kPi / 180)), 1e-12));
  EXPECT_TRUE(v.camera.p_BC_m.isApprox(Eigen::Vector3d(0.1, 0, 0)));
  // No rotation: the forward-looking default.
  EXPECT_TRUE(s.vehicles[1].camera.R_BC.isApprox(physics::ForwardLookingR_BC()));
}

TEST(ScenarioTest, FeatureCountsMustFitTheTarget) {
  EXPECT_EQ(LoadError(Minimal("    controller: {ibvs: {min_features: 5}}\n")),
            "vehicles[0].controller.ibvs.min_features: must be <= the number of target points (4), got 5");
  EXPECT_EQ(LoadError(Minimal("    controller: {ibvs: {min_features: 2}}\n")),
            "vehicles[0].controller.ibvs.min_features: must be >= 3 (6 DoF need at least 3 points), got 2");
  const Scenario s = LoadOk(Minimal("    controller: {ibvs: {adaptive_gain: {at_zero: 2, at_infinity: 0.4}}}\n"));
  EXPECT_TRUE(s.vehicles[0].controller.options.ibvs.adaptive_gain);
  EXPECT_DOUBLE_EQ(s.vehicles[0].controller.options.ibvs.gain_at_zero, 2.0);
  EXPECT_FALSE(s.vehicles[1].controller.options.ibvs.adaptive_gain);
}

TEST(ScenarioTest, PidOptionsAreReadWithDegreesConverted) {
  const Scenario s = LoadOk(Minimal(
      "    controller:\n"
      "      type: ibvs_pid\n"
      "      pid: {velocity_kp: [3, 3, 5], model_lag_s: [0.05, 0.05, 0.02], max_rate_dps: 90, tilt_limit_deg: 15}\n"));
  const controllers::CascadedPidOptions& pid = s.vehicles[0].controller.options.pid;
  EXPECT_EQ(s.vehicles[0].controller.options.type, controllers::VisualServoType::kIbvsPid);
  EXPECT_TRUE(pid.velocity_kp.isApprox(Eigen::Vector3d(3, 3, 5)));
  EXPECT_TRUE(pid.model_lag_s.isApprox(Eigen::Vector3d(0.05, 0.05, 0.02)));
  EXPECT_NEAR(pid.max_rate_radps, kPi / 2, 1e-12);
  EXPECT_NEAR(pid.tilt_limit_rad, 15 * kPi / 180, 1e-12);
  EXPECT_EQ(LoadError(Minimal("    controller: {pid: {velocity_kd: [1, 1, 1]}}\n")).rfind(
                "vehicles[0].controller.pid.velocity_kd: unknown key; accepted: velocity_kp,", 0),
            0u);
}

// The README's complete example is documentation users copy: it must load.
TEST(ScenarioTest, ReadmeExampleLoads) {
  std::ifstream in(ScenarioDir() / "README.md");
  ASSERT_TRUE(in);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t heading = text.find("## A complete small example");
  ASSERT_NE(heading, std::string::npos);
  const std::size_t begin = text.find("```yaml\n", heading);
  ASSERT_NE(begin, std::string::npos);
  const std::size_t end = text.find("```", begin + 8);
  ASSERT_NE(end, std::string::npos);
  const Scenario s = LoadOk(text.substr(begin + 8, end - begin - 8));
  ASSERT_EQ(s.vehicles.size(), 1u);
  EXPECT_DOUBLE_EQ(s.vehicles[0].controller.model.mass_kg, 1.55);
  EXPECT_EQ(s.vehicles[0].camera.latency_ticks, 2);
}

// --------------------------------------------------------------- belief

// Model mismatch is written only by overriding controller.model; without it
// the controller believes the truth in every field.
TEST(ScenarioTest, BelievedModelDefaultsToTheTruth) {
  const Scenario s = LoadOk(Minimal(
      "    body: {mass_kg: 1.2, inertia_kgm2: [0.02, 0.03, 0.04]}\n"
      "    rotors: {layout: plus, arm_length_m: 0.2, yaw_moment_per_thrust_m: 0.02, min_thrust_n: 0.5, "
      "max_thrust_n: 7}\n"
      "    camera: {fx_px: 650, cy_px: 350, distortion: [0.1, 0, 0, 0, 0], mount: {rpy_deg: [0, 5, 0]}}\n"));
  const VehicleSpec& v = s.vehicles[0];
  const BelievedModel& b = v.controller.model;
  EXPECT_EQ(b.source, "truth");
  EXPECT_DOUBLE_EQ(b.mass_kg, 1.2);
  EXPECT_TRUE(b.inertia_kgm2.isApprox(Eigen::Vector3d(0.02, 0.03, 0.04)));
  EXPECT_EQ(b.mixer.geometry.layout, physics::RotorLayout::kPlus);
  EXPECT_DOUBLE_EQ(b.mixer.geometry.arm_length_m, 0.2);
  EXPECT_DOUBLE_EQ(b.mixer.geometry.yaw_moment_per_thrust_m, 0.02);
  EXPECT_DOUBLE_EQ(b.mixer.min_rotor_thrust_n, 0.5);
  EXPECT_DOUBLE_EQ(b.mixer.max_rotor_thrust_n, 7.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.fx_px, 650.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.cy_px, 350.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.distortion[0], 0.1);
  EXPECT_TRUE(b.mount.R_BC.isApprox(v.camera.R_BC));
  // The world mixes with the believed geometry; the MPC's limits follow the belief.
  EXPECT_DOUBLE_EQ(v.truth.mixer.geometry.arm_length_m, 0.2);
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.arm_length_m, 0.2);
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.min_thrust_n, 2.0);
  EXPECT_NEAR(v.controller.options.mpc.max_thrust_to_weight, 4 * 7.0 / (1.2 * 9.81), 1e-12);
  EXPECT_DOUBLE_EQ(v.controller.options.pid.arm_length_m, 0.2);
  // Capped at the MPC default when the rotors could do more.
  EXPECT_DOUBLE_EQ(s.vehicles[1].controller.options.mpc.max_thrust_to_weight, 4.0 * 9.0 / (1.5 * 9.81) < 4.0
                                                                          ? 4.0 * 9.0 / (1.5 * 9.81)
                                                                          : 4.0);
}

TEST(ScenarioTest, BelievedModelOverridesWriteMismatch) {
  const Scenario s = LoadOk(Minimal(
      "    controller:\n"
      "      mpc: {max_thrust_to_weight: 3, arm_length_m: 0.22}\n"
      "      model:\n"
      "        mass_kg: 1.73\n"
      "        inertia_kgm2: [0.04, 0.04, 0.1]\n"
      "        rotors: {arm_length_m: 0.3, max_thrust_n: 12}\n"
      "        camera: {fx_px: 710, mount: {position_m: [0.05, 0, 0]}}\n"));
  const VehicleSpec& v = s.vehicles[0];
  const BelievedModel& b = v.controller.model;
  EXPECT_EQ(b.source, "scenario");
  EXPECT_DOUBLE_EQ(b.mass_kg, 1.73);
  EXPECT_DOUBLE_EQ(v.truth.body.mass_kg, 1.5);  // the truth is untouched
  EXPECT_TRUE(b.inertia_kgm2.isApprox(Eigen::Vector3d(0.04, 0.04, 0.1)));  // no triangle check on beliefs
  EXPECT_DOUBLE_EQ(b.mixer.geometry.arm_length_m, 0.3);
  EXPECT_DOUBLE_EQ(v.truth.rotor_geometry.arm_length_m, 0.25);
  EXPECT_DOUBLE_EQ(v.truth.mixer.geometry.arm_length_m, 0.3);
  EXPECT_DOUBLE_EQ(b.mixer.max_rotor_thrust_n, 12.0);
  EXPECT_DOUBLE_EQ(v.truth.rotor.max_thrust_n, 9.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.fx_px, 710.0);
  EXPECT_DOUBLE_EQ(v.camera.intrinsics.fx_px, 700.0);
  EXPECT_TRUE(b.mount.p_BC_m.isApprox(Eigen::Vector3d(0.05, 0, 0)));
  EXPECT_TRUE(v.camera.p_BC_m.isZero());
  // Explicit MPC limits win over the belief-derived defaults.
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.max_thrust_to_weight, 3.0);
  EXPECT_DOUBLE_EQ(v.controller.options.mpc.arm_length_m, 0.22);
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {mass_kg: 5}}\n"))
                .rfind("vehicles[0].controller.model.rotors.max_thrust_n: the believed rotors cannot hover", 0),
            0u);
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("servobench_scenario_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  void Write(const std::string& name, const std::string& text) const { std::ofstream(path_ / name) << text; }
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Issue 7 writes identified models to files; a scenario refers to one by a
// path relative to the scenario file.
TEST(ScenarioTest, ModelFileIsResolvedRelativeToTheScenario) {
  const TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/identified.yaml",
            "description: identified from flight 3\nmass_kg: 1.7\ninertia_kgm2: [0.041, 0.039, 0.09]\n"
            "rotors: {max_thrust_n: 11}\n");
  dir.Write("bad.yaml", "mas_kg: 1.7\n");
  dir.Write("scenario.yaml", Minimal("    controller: {model: models/identified.yaml}\n"));
  const ScenarioLoad load = LoadScenarioFile(dir.path() / "scenario.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const BelievedModel& b = load.scenario->vehicles[0].controller.model;
  EXPECT_DOUBLE_EQ(b.mass_kg, 1.7);
  EXPECT_TRUE(b.inertia_kgm2.isApprox(Eigen::Vector3d(0.041, 0.039, 0.09)));
  EXPECT_DOUBLE_EQ(b.mixer.max_rotor_thrust_n, 11.0);
  EXPECT_DOUBLE_EQ(b.intrinsics.fx_px, 700.0);  // not in the file: the truth
  EXPECT_EQ(b.source, (dir.path() / "models/identified.yaml").lexically_normal().string());
  EXPECT_EQ(load.scenario->source_path, dir.path() / "scenario.yaml");
  EXPECT_EQ(load.scenario->vehicles[1].controller.model.source, "truth");

  const ScenarioLoad bad = ParseScenario(Minimal("    controller: {model: bad.yaml}\n"), dir.path());
  EXPECT_EQ(bad.error,
            "vehicles[0].controller.model(bad.yaml).mas_kg: unknown key; accepted: description, mass_kg, "
            "inertia_kgm2, rotors, camera, identification");
  const ScenarioLoad missing = ParseScenario(Minimal("    controller: {model: none.yaml}\n"), dir.path());
  EXPECT_EQ(missing.error, "vehicles[0].controller.model: cannot read file '" + (dir.path() / "none.yaml").string() +
                               "'");
}

// A server opens no file a client names: parsed without a file
// directory, a model file name is refused without touching the file system;
// InlineFileReferences gives the self-contained text, which parses to the
// same belief as the scenario with its file.
TEST(ScenarioTest, FileReferencesAreRefusedWithoutADirectoryAndInlinedForIt) {
  const TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/identified.yaml",
            "description: identified\nmass_kg: 1.7\ninertia_kgm2: [0.041, 0.039, 0.09]\n"
            "rotors: {thrust_scale: 0.97, thrust_offset_n: 0.01, time_constant_s: 0.03}\n"
            "identification: {log: flight.csv}\n");
  const std::string yaml = "# with a model file\n" + Minimal("    controller: {model: models/identified.yaml}\n",
                                                             "    controller: {model: {mass_kg: 1.6}}\n");
  EXPECT_EQ(ParseScenario(yaml).error,
            "vehicles[0].controller.model: expected a map here, got the file name 'models/identified.yaml' (a server "
            "opens no file a client names; `servobench submit` sends model files inline)");
  EXPECT_EQ(ParseScenario(Minimal("    controller: {model: /dev/zero}\n")).error.rfind(
                "vehicles[0].controller.model: expected a map here, got the file name '/dev/zero'", 0),
            0u);

  const InlinedScenario inlined = InlineFileReferences(yaml, dir.path());
  ASSERT_TRUE(inlined.yaml) << inlined.error;
  EXPECT_EQ(inlined.files, 1);
  const ScenarioLoad self_contained = ParseScenario(*inlined.yaml);
  ASSERT_TRUE(self_contained.scenario) << self_contained.error << "\n" << *inlined.yaml;
  const ScenarioLoad with_file = ParseScenario(yaml, dir.path());
  ASSERT_TRUE(with_file.scenario) << with_file.error;
  ASSERT_EQ(self_contained.scenario->vehicles.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const BelievedModel& a = self_contained.scenario->vehicles[i].controller.model;
    const BelievedModel& b = with_file.scenario->vehicles[i].controller.model;
    EXPECT_EQ(a.description, b.description) << i;
    EXPECT_EQ(a.mass_kg, b.mass_kg) << i;
    EXPECT_EQ(a.inertia_kgm2, b.inertia_kgm2) << i;
    EXPECT_EQ(a.mixer.thrust_scale, b.mixer.thrust_scale) << i;
    EXPECT_EQ(a.mixer.thrust_offset_n, b.mixer.thrust_offset_n) << i;
    EXPECT_EQ(a.rotor_time_constant_s, b.rotor_time_constant_s) << i;
  }
  EXPECT_DOUBLE_EQ(self_contained.scenario->vehicles[0].controller.model.mixer.thrust_scale, 0.97);
  EXPECT_DOUBLE_EQ(self_contained.scenario->vehicles[1].controller.model.mass_kg, 1.6);

  // Without references the text comes back as written, comments and all.
  const std::string plain = "# no files\n" + Minimal();
  const InlinedScenario same = InlineFileReferences(plain, dir.path());
  ASSERT_TRUE(same.yaml);
  EXPECT_EQ(same.files, 0);
  EXPECT_EQ(*same.yaml, plain);
  // A file that cannot be read names the entry and the path.
  const InlinedScenario missing = InlineFileReferences(Minimal("", "    controller: {model: none.yaml}\n"), dir.path());
  EXPECT_FALSE(missing.yaml);
  EXPECT_EQ(missing.error, "vehicles[1].controller.model: cannot read file '" + (dir.path() / "none.yaml").string() +
                               "'");
  dir.Write("list.yaml", "[1, 2]\n");
  EXPECT_EQ(InlineFileReferences(Minimal("    controller: {model: list.yaml}\n"), dir.path()).error,
            "vehicles[0].controller.model: model file '" + (dir.path() / "list.yaml").string() +
                "' must hold a map, got a list");
}

// Issue 7: the file `servobench identify` writes (contract: thrust mapping,
// rotor lag, provenance) is accepted as a model, and its believed thrust
// mapping reaches the mixer; without it the belief stays 1:1 whatever the truth.
TEST(ScenarioTest, IdentifiedModelFileSetsTheBelievedThrustMapping) {
  const TempDir dir;
  dir.Write("model.yaml",
            "description: identified by servobench identify from flights/excitation.csv\n"
            "mass_kg: 1.73\n"
            "inertia_kgm2: [0.0451, 0.0439, 0.0881]\n"
            "rotors:\n"
            "  thrust_scale: 0.9702\n"
            "  thrust_offset_n: 0.001\n"
            "  time_constant_s: 0.0301\n"
            "  yaw_moment_per_thrust_m: 0.016\n"
            "identification:\n"
            "  log: flights/excitation.csv\n"
            "  parameters: {thrust_scale: {value: 0.9702, std: 0.0004, identifiable: true}}\n"
            "  validation: {segment_s: [48, 60], r2_specific_force: 0.99}\n");
  dir.Write("scenario.yaml", Minimal("    rotors: {thrust_scale: 0.97, max_thrust_n: 9}\n"
                                     "    controller: {model: model.yaml}\n",
                                     "    rotors: {thrust_scale: 0.97}\n"));
  const ScenarioLoad load = LoadScenarioFile(dir.path() / "scenario.yaml");
  ASSERT_TRUE(load.scenario) << load.error;
  const VehicleSpec& v = load.scenario->vehicles[0];
  EXPECT_EQ(v.controller.model.description, "identified by servobench identify from flights/excitation.csv");
  EXPECT_DOUBLE_EQ(v.controller.model.mixer.thrust_scale, 0.9702);
  EXPECT_DOUBLE_EQ(v.controller.model.mixer.thrust_offset_n, 0.001);
  EXPECT_DOUBLE_EQ(v.truth.mixer.thrust_scale, 0.9702);  // the world's mixer inverts the belief
  ASSERT_TRUE(v.controller.model.rotor_time_constant_s.has_value());
  EXPECT_DOUBLE_EQ(*v.controller.model.rotor_time_constant_s, 0.0301);
  EXPECT_DOUBLE_EQ(v.truth.rotor.thrust_scale, 0.97);
  // No model: the belief is 1:1, not the truth's 0.97.
  const VehicleSpec& w = load.scenario->vehicles[1];
  EXPECT_DOUBLE_EQ(w.truth.rotor.thrust_scale, 0.97);
  EXPECT_DOUBLE_EQ(w.controller.model.mixer.thrust_scale, 1.0);
  EXPECT_DOUBLE_EQ(w.controller.model.mixer.thrust_offset_n, 0.0);
  EXPECT_FALSE(w.controller.model.rotor_time_constant_s.has_value());
}

TEST(ScenarioTest, ImplausibleBelievedThrustMappingIsAnErrorNamingTheField) {
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {thrust_scale: 0.1}}}\n")),
            "vehicles[0].controller.model.rotors.thrust_scale: must be in (0.2, 5], got 0.1");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {thrust_scale: 6}}}\n")),
            "vehicles[0].controller.model.rotors.thrust_scale: must be in (0.2, 5], got 6");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {thrust_offset_n: -12}}}\n")),
            "vehicles[0].controller.model.rotors.thrust_offset_n: must be finite with |offset| < "
            "max_rotor_thrust_n = 9, got -12");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {rotors: {time_constant_s: -0.01}}}\n")),
            "vehicles[0].controller.model.rotors.time_constant_s: must be in [0, 1], got -0.01");
  EXPECT_EQ(LoadError(Minimal("    controller: {model: {identification: 3}}\n")),
            "vehicles[0].controller.model.identification: expected a map (provenance of an identified model), "
            "got '3'");
}

// The offset-free MPC and the excitation are controller options with
// strict ranges, like every other option.
TEST(ScenarioTest, OffsetFreeAndExcitationOptionsAreParsedAndChecked) {
  const Scenario s = LoadOk(Minimal(
      "    controller:\n"
      "      type: ibvs_mpc_offset_free\n"
      "      offset_free: {observer_time_constant_s: 0.5, max_disturbance_mps2: 2}\n"
      "      excitation: {torque_rms_nm: [0.03, 0.03, 0.01], thrust_rms_n: 0.8, min_frequency_hz: 0.3,\n"
      "                   max_frequency_hz: 6, components: 5, start_s: 2, end_s: 40, ramp_s: 1.5}\n"));
  const ControllerSpec& c = s.vehicles[0].controller;
  EXPECT_EQ(c.options.type, controllers::VisualServoType::kIbvsMpcOffsetFree);
  EXPECT_DOUBLE_EQ(c.options.offset_free.observer_time_constant_s, 0.5);
  EXPECT_DOUBLE_EQ(c.options.offset_free.max_disturbance_mps2, 2.0);
  ASSERT_TRUE(c.excitation.has_value());
  EXPECT_TRUE(c.excitation->torque_rms_nm.isApprox(Eigen::Vector3d(0.03, 0.03, 0.01)));
  EXPECT_DOUBLE_EQ(c.excitation->thrust_rms_n, 0.8);
  EXPECT_EQ(c.excitation->components, 5);
  EXPECT_DOUBLE_EQ(c.excitation->end_s, 40.0);
  EXPECT_FALSE(s.vehicles[1].controller.excitation.has_value());

  EXPECT_EQ(LoadError(Minimal("    controller: {offset_free: {observer_time_constant_s: 0.5}}\n")),
            "vehicles[0].controller.offset_free: only for type ibvs_mpc_offset_free");
  EXPECT_EQ(LoadError(Minimal("    controller: {type: ibvs_mpc_offset_free, offset_free: "
                              "{observer_time_constant_s: 0.01}}\n")),
            "vehicles[0].controller.offset_free.observer_time_constant_s: must be in [2 h = 0.02, 100] s, got 0.01");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {max_frequency_hz: 40}}\n")),
            "vehicles[0].controller.excitation.max_frequency_hz: must be in (min_frequency_hz = 0.2, 25] (a quarter "
            "of the control rate), got 40");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {torque_rms_nm: [0.1, -1, 0]}}\n")),
            "vehicles[0].controller.excitation.torque_rms_nm[1]: must be >= 0, got -1");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {start_s: 10, end_s: 11, ramp_s: 1}}\n")),
            "vehicles[0].controller.excitation.ramp_s: must be <= (end_s - start_s) / 2, got 1");
  EXPECT_EQ(LoadError(Minimal("    controller: {excitation: {amplitude: 1}}\n")).substr(0, 52),
            "vehicles[0].controller.excitation.amplitude: unknown");
}

TEST(ScenarioTest, UnreadableScenarioFileIsAnErrorNamingThePath) {
  const ScenarioLoad load = LoadScenarioFile("/nonexistent/servobench.yaml");
  EXPECT_FALSE(load.scenario);
  EXPECT_EQ(load.error, "/nonexistent/servobench.yaml: cannot read file");
}

// --------------------------------------------------------------- geometry

// The README's convention: distance along the target normal, left = the
// viewer's +y_B, up = world z, body level and facing the target, then yaw_deg.
TEST(ScenarioTest, GoalPoseForFollowsTheViewConvention) {
  // Target facing -x (normal_yaw 180): the viewer looks along +x.
  const physics::Target t180 = physics::MakeSquareTarget(0.3, {1.3, 0, 1.5}, physics::FacingOrientation({1, 0, 0}));
  GoalPose p = GoalPoseFor(t180, {1.3, 0, 0, 0});
  EXPECT_TRUE(p.p_W_m.isApprox(Eigen::Vector3d(0, 0, 1.5), 1e-12));
  EXPECT_TRUE(p.q_WB.isApprox(Eigen::Quaterniond::Identity(), 1e-12));
  p = GoalPoseFor(t180, {1.8, 0.5, 0.25, 0});
  EXPECT_TRUE(p.p_W_m.isApprox(Eigen::Vector3d(-0.5, 0.5, 1.75), 1e-12));

  // Target facing +y (normal_yaw 90): the viewer looks along -y, so yaw -90
  // deg and its left (+y_B) is world +x.
  const physics::Target t90 = physics::MakeSquareTarget(0.3, {5, 2, 1}, physics::FacingOrientation({0, -1, 0}));
  p = GoalPoseFor(t90, {2.0, 0.5, -0.2, 10});
  EXPECT_TRUE(p.p_W_m.isApprox(Eigen::Vector3d(5.5, 4.0, 0.8), 1e-12));
  const Eigen::Vector3d rpy = physics::EulerZyxFromQuaternion(p.q_WB);
  EXPECT_NEAR(rpy[0], 0.0, 1e-12);
  EXPECT_NEAR(rpy[1], 0.0, 1e-12);
  EXPECT_NEAR(rpy[2], (-90.0 + 10.0) * kPi / 180.0, 1e-12);
}

// From a goal with zero left/up/yaw, the target centre lies on the optical
// axis of the default camera at the goal distance, whatever way it faces;
// left/up offsets move it right/down in the image.
TEST(ScenarioTest, GoalPoseCentresTheTargetOnTheOpticalAxis) {
  physics::CameraParams params;
  const physics::CameraModel camera(params);
  for (double normal_yaw_deg : {-170.0, -45.0, 0.0, 30.0, 90.0, 180.0}) {
    const double a = normal_yaw_deg * kPi / 180;
    const Eigen::Vector3d n(std::cos(a), std::sin(a), 0);
    const physics::Target t = physics::MakeSquareTarget(0.3, {1, -2, 1.5}, physics::FacingOrientation(-n));
    const GoalPose pose = GoalPoseFor(t, {1.5, 0, 0, 0});
    physics::VehicleState state;
    state.p_W_m = pose.p_W_m;
    state.q_WB = pose.q_WB;
    const Eigen::Vector3d centre_C = camera.PointInCamera(state, t.p_WT_m);
    EXPECT_TRUE(centre_C.isApprox(Eigen::Vector3d(0, 0, 1.5), 1e-9)) << normal_yaw_deg << ": " << centre_C.transpose();
    const GoalPose moved = GoalPoseFor(t, {1.5, 0.2, 0.1, 0});
    state.p_W_m = moved.p_W_m;
    state.q_WB = moved.q_WB;
    const Eigen::Vector3d moved_C = camera.PointInCamera(state, t.p_WT_m);
    EXPECT_TRUE(moved_C.isApprox(Eigen::Vector3d(0.2, 0.1, 1.5), 1e-9)) << normal_yaw_deg << ": " << moved_C.transpose();
  }
}

TEST(ScenarioTest, InitialPoseDefaultsToTheFirstGoalOrAnExplicitPose) {
  const Scenario s = LoadOk(Minimal(
      "    initial: {position_m: [0.1, 0.2, 1.4], rpy_deg: [0, 0, 30], velocity_mps: [0.1, 0, 0]}\n",
      "    initial: {goal: {distance_m: 1.6, left_m: 0.1}}\n"));
  const VehicleSpec& a = s.vehicles[0];
  EXPECT_TRUE(a.initial.p_W_m.isApprox(Eigen::Vector3d(0.1, 0.2, 1.4)));
  EXPECT_NEAR(physics::EulerZyxFromQuaternion(a.initial.q_WB)[2], kPi / 6, 1e-12);
  EXPECT_TRUE(a.initial.v_W_mps.isApprox(Eigen::Vector3d(0.1, 0, 0)));
  EXPECT_TRUE(s.vehicles[1].initial.p_W_m.isApprox(Eigen::Vector3d(-0.3, 0.1, 1.5), 1e-12));
  EXPECT_EQ(LoadError(Minimal("    initial: {goal: {distance_m: 1}, position_m: [0, 0, 1]}\n")),
            "vehicles[0].initial.goal: give either goal or position_m, not both");
  // Neither: hover at the first segment's goal.
  const Scenario d = LoadOk(Minimal());
  EXPECT_TRUE(d.vehicles[0].initial.p_W_m.isApprox(Eigen::Vector3d(0, 0, 1.5), 1e-12));
}

TEST(ScenarioTest, PointsTargetsUseTheirNormalYaw) {
  const Scenario s = LoadOk(
      "targets:\n"
      "  - {name: p, type: points, points_m: [[0.1, 0.1, 0], [-0.1, 0.1, 0], [-0.1, -0.1, 0], [0.1, -0.1, 0], "
      "[0, 0.05, 0]], position_m: [0, 3, 1], normal_yaw_deg: -90}\n"
      "mission: [{duration_s: 1, goal: {distance_m: 1}}]\n"
      "vehicles: [{name: a}]\n");
  ASSERT_EQ(s.targets.at(0).target.points_T_m.size(), 5u);
  EXPECT_TRUE((s.targets[0].target.q_WT * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  EXPECT_TRUE(s.vehicles[0].initial.p_W_m.isApprox(Eigen::Vector3d(0, 2, 1), 1e-12));
  EXPECT_EQ(LoadError("targets:\n  - {type: points, points_m: [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], "
                      "position_m: [0, 0, 1]}\nvehicles: [{name: a}]\n"),
            "targets[0].points_m: points are collinear, need a planar non-collinear set");
}

// --------------------------------------------------------------- replicate

// `replicate` expands one vehicle entry into a grid of (vehicle, own target)
// pairs: each instance has its own shifted target and a unique name.
TEST(ScenarioTest, ReplicateExpandsAGridOfVehiclesWithOwnTargets) {
  const Scenario s = LoadOk(
      "targets:\n  - {name: tag, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
      "mission: [{duration_s: 1, goal: {distance_m: 1.3}}]\n"
      "vehicles:\n"
      "  - {name: solo, target: tag}\n"
      "  - {name: u, target: tag, replicate: {count: [2, 3, 1], spacing_m: [4, 5, 0]}}\n");
  ASSERT_EQ(s.vehicles.size(), 7u);
  ASSERT_EQ(s.targets.size(), 7u);
  EXPECT_EQ(s.vehicles[0].target_index, 0);
  for (int k = 0; k < 6; ++k) {
    const VehicleSpec& v = s.vehicles[static_cast<std::size_t>(1 + k)];
    EXPECT_EQ(v.name, "u_" + std::to_string(k));
    const TargetSpec& t = s.targets.at(static_cast<std::size_t>(v.target_index));
    EXPECT_EQ(t.name, "tag_" + std::to_string(k));
    const Eigen::Vector3d offset(4.0 * (k / 3), 5.0 * (k % 3), 0);
    EXPECT_TRUE(t.target.p_WT_m.isApprox(Eigen::Vector3d(1.3, 0, 1.5) + offset, 1e-12)) << k;
    EXPECT_TRUE(v.initial.p_W_m.isApprox(Eigen::Vector3d(0, 0, 1.5) + offset, 1e-12)) << k;
  }
  EXPECT_EQ(LoadError(Minimal("    replicate: {count: [2, 1, 1], spacing_m: [0, 0, 0]}\n")),
            "vehicles[0].replicate.spacing_m[0]: must be > 0 where count > 1 (vehicles would coincide), got 0");
  EXPECT_EQ(LoadError(Minimal("    replicate: {count: [0, 1, 1], spacing_m: [1, 1, 1]}\n")),
            "vehicles[0].replicate.count[0]: must be an integer in [1, 1000], got 0");
}

// Found by fuzzing / the bad-input catalogue: inputs of a few
// hundred bytes that made the loader (and a server that loads submitted
// scenarios on its I/O thread) spend minutes and gigabytes.
TEST(ScenarioTest, RejectsAliasesThatExpandBeyondTheNodeLimit) {
  // "Billion laughs": eight levels of ten aliases each are 10^8 nodes.
  std::string yaml = "l0: &l0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 8; ++i) {
    std::string prev = "*l";
    prev += std::to_string(i - 1);
    std::string line = "l";
    line += std::to_string(i);
    line += ": &l";
    line += std::to_string(i);
    line += " [";
    for (int k = 0; k < 10; ++k) {
      if (k > 0) line += ", ";
      line += prev;
    }
    yaml += line;
    yaml += "]\n";
  }
  EXPECT_EQ(LoadError(yaml),
            "the YAML expands to more than 100000 nodes (an alias *name counts as a full copy of its anchor); "
            "write the content out or use replicate");
}

TEST(ScenarioTest, RejectsMoreThanTenThousandVehiclesBeforeExpandingThem) {
  // Each entry alone is within replicate's own cap; together they are not.
  std::string yaml =
      "targets:\n  - {name: tag, side_m: 0.3, position_m: [1.3, 0, 1.5]}\n"
      "mission: [{duration_s: 1}]\n"
      "vehicles:\n  - &v {target: tag, replicate: {count: [100, 100, 1], spacing_m: [2, 2, 0]}}\n";
  for (int i = 0; i < 9; ++i) yaml += "  - *v\n";
  EXPECT_EQ(LoadError(yaml),
            "vehicles[1].replicate.count: the scenario would have 20000 vehicles with this entry; at most 10000 in all");
}

TEST(ScenarioTest, ModelFileMustBeASmallRegularFileAndIsNeverQuoted) {
  // A scenario sent to a server may name any path the server can read: a
  // device must not hang the loader, and the error must not echo the file.
  EXPECT_EQ(LoadError(Minimal("    controller: {model: /dev/zero}\n")),
            "vehicles[0].controller.model: '/dev/zero' is not a regular file");
  const auto dir = std::filesystem::temp_directory_path() / ("scenario_test_model_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  { std::ofstream(dir / "secret.yaml") << "hunter2\n"; }
  const std::string error = LoadError(Minimal("    controller: {model: secret.yaml}\n"), dir);
  EXPECT_EQ(error, "vehicles[0].controller.model: model file '" + (dir / "secret.yaml").string() +
                       "' must hold a map, got a scalar");
  EXPECT_EQ(error.find("hunter2"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(ScenarioTest, DeepNestingSaysSoInsteadOfBadFile) {
  // yaml-cpp stops at 500 levels with the message "bad file".
  const std::string yaml = "a: " + std::string(600, '[') + std::string(600, ']') + "\n";
  EXPECT_EQ(LoadError(yaml),
            "YAML syntax error at line 1, column 1204: lists/maps nested deeper than 500 levels (the YAML reader's limit)");
}

TEST(ScenarioTest, HugeNumbersNameTheRange) {
  EXPECT_EQ(LoadError(Minimal("    body: {mass_kg: 1e400}\n")),
            "vehicles[0].body.mass_kg: must be finite, got 1e400 (beyond the range of a double, about 1.8e308)");
  EXPECT_EQ(LoadError(Minimal("    controller: {mpc: {horizon: 99999999999}}\n")),
            "vehicles[0].controller.mpc.horizon: must be an integer in [-2147483648, 2147483647], got 99999999999");
}

}  // namespace
}  // namespace servobench::server
