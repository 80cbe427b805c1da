// Scenario loading: the shipped scenarios load and keep their targets in
// view, and every kind of bad input is an error naming the YAML path.
// The belief: scenario_belief_test.cc; geometry and replicate:
// scenario_geometry_test.cc.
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

#include "scenario_yaml.h"

namespace servobench::server {
namespace {

using namespace scenario_testing;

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
            "vehicles[0].controller.type: unknown controller type 'ibvs_lqr'; registered: ibvs_ltv_mpc, ibvs_mpc, "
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


}  // namespace
}  // namespace servobench::server
