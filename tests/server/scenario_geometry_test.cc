// Scenario loading, geometry: the goal-pose convention the README
// documents, target frames, camera mounts, and `replicate` grids.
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
