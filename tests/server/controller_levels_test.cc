// Controllers of every command level through the episode runner: test
// types registered in the global registry fly a hover at each level, a
// velocity command moves the vehicle as far as it should, and a bad command
// ends the vehicle with controller_error naming the field and the tick.
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "servobench/controllers/controller.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/scenario/scenario.h"
#include "result_value.h"

namespace servobench::server {
namespace {

namespace ctl = servobench::controllers;

// A controller that returns `fn(observation, setup)` at a fixed level.
class FnController final : public ctl::Controller {
 public:
  using Fn = std::function<Eigen::Vector4d(const ctl::Observation&, const ctl::ControllerSetup&)>;
  FnController(ctl::CommandLevel level, Fn fn) : fn_(std::move(fn)) { command_.level = level; }
  Status Reset(const ctl::ControllerSetup& setup) override {
    setup_ = setup;
    return {};
  }
  const ctl::Command& Step(const ctl::Observation& obs) override {
    command_.value = fn_(obs, setup_);
    return command_;
  }

 private:
  Fn fn_;
  ctl::ControllerSetup setup_;
  ctl::Command command_;
};

// Registers `name` once (the registry is global to the test binary).
void RegisterOnce(const std::string& name, ctl::CommandLevel level, FnController::Fn fn,
                  std::optional<ctl::CommandLevel> declared = std::nullopt) {
  if (ctl::ControllerRegistry::Global().Find(name) != nullptr) return;
  ctl::ControllerType t;
  t.name = name;
  t.summary = "test";
  t.level = declared.value_or(level);
  t.create = [level, fn](const ctl::ControllerConfig&) -> Result<std::unique_ptr<ctl::Controller>> {
    return std::unique_ptr<ctl::Controller>(std::make_unique<FnController>(level, fn));
  };
  ASSERT_TRUE(ctl::ControllerRegistry::Global().Register(std::move(t)));
}

Scenario Hover(const std::string& type, double duration_s = 2.0) {
  const std::string yaml = R"(
name: levels
world: {physics_rate_hz: 1000, control_rate_hz: 100}
targets: [{name: t0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}]
vehicles:
  - name: v
    estimate_noise: {velocity_mps: 0, attitude_deg: 0, body_rates_dps: 0}
    controller: {type: )" + type + R"(}
    mission: [{name: hold, duration_s: )" + std::to_string(duration_s) + R"(, goal: {distance_m: 1.3}}]
)";
  ScenarioLoad load = ParseScenario(yaml);
  if (!load.scenario) throw std::runtime_error(load.error);
  return *load.scenario;
}

double Drift(const VehicleRecording& r) { return (r.ticks.back().p_W_m - r.ticks.front().p_W_m).norm(); }

TEST(ControllerLevels, EveryLevelHoldsAHover) {
  RegisterOnce("test_rotors", ctl::CommandLevel::kRotorThrusts,
               [](const ctl::Observation&, const ctl::ControllerSetup& s) {
                 return Eigen::Vector4d::Constant(s.believed.HoverThrustN() / 4.0);
               });
  RegisterOnce("test_attitude", ctl::CommandLevel::kAttitudeThrust,
               [](const ctl::Observation&, const ctl::ControllerSetup& s) {
                 return Eigen::Vector4d(0, 0, 0, s.believed.HoverThrustN());
               });
  RegisterOnce("test_velocity", ctl::CommandLevel::kVelocity,
               [](const ctl::Observation&, const ctl::ControllerSetup&) { return Eigen::Vector4d::Zero(); });
  RegisterOnce("test_wrench", ctl::CommandLevel::kWrench, [](const ctl::Observation&, const ctl::ControllerSetup& s) {
    return Eigen::Vector4d(0, 0, 0, s.believed.HoverThrustN());
  });
  for (const char* type : {"test_rotors", "test_attitude", "test_velocity", "test_wrench"}) {
    const Scenario s = Hover(type);
    const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
    const VehicleRecording& v = rec.vehicles.at(0);
    EXPECT_EQ(v.controller, type);
    EXPECT_TRUE(v.controller_fault.empty()) << type << ": " << v.controller_fault_message;
    EXPECT_FALSE(v.crashed) << type;
    EXPECT_LT(Drift(v), 0.01) << type;
    EXPECT_EQ(v.commands_clipped, 0) << type;
    const RunMetrics m = ComputeMetrics(rec, s.metrics);
    EXPECT_EQ(m.vehicles.at(0).status, "converged") << type << ": " << m.vehicles[0].reason;
  }
}

// 0.2 m/s forward for 2 s through the MPC inner loop: the vehicle moves
// 0.4 m less the inner loop's lag (a few tenths of a second).
TEST(ControllerLevels, AVelocityCommandMovesTheVehicle) {
  RegisterOnce("test_forward", ctl::CommandLevel::kVelocity,
               [](const ctl::Observation&, const ctl::ControllerSetup&) { return Eigen::Vector4d(0.2, 0, 0, 0); });
  const Scenario s = Hover("test_forward");
  const VehicleRecording v = servobench::testing::ValueOrFail(RunEpisode(s)).vehicles.at(0);
  const Eigen::Vector3d d = v.ticks.back().p_W_m - v.ticks.front().p_W_m;
  EXPECT_GT(d.x(), 0.3);
  EXPECT_LT(d.x(), 0.4);
  EXPECT_LT(std::abs(d.y()) + std::abs(d.z()), 0.01);
  EXPECT_NEAR(v.ticks.back().v_W_mps.x(), 0.2, 0.01);
  EXPECT_EQ(v.command_level, "velocity");
}

TEST(ControllerLevels, ABadCommandIsAControllerErrorNamingTheFieldAndTick) {
  RegisterOnce("test_nan_at_half_second", ctl::CommandLevel::kWrench,
               [](const ctl::Observation& o, const ctl::ControllerSetup& s) {
                 const double nan = std::numeric_limits<double>::quiet_NaN();
                 return Eigen::Vector4d(0, 0, 0, o.tick == 50 ? nan : s.believed.HoverThrustN());
               });
  RegisterOnce("test_wrong_level", ctl::CommandLevel::kVelocity,
               [](const ctl::Observation&, const ctl::ControllerSetup&) { return Eigen::Vector4d::Zero(); },
               ctl::CommandLevel::kAttitudeThrust);
  {
    const Scenario s = Hover("test_nan_at_half_second");
    const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
    const VehicleRecording& v = rec.vehicles.at(0);
    EXPECT_EQ(v.controller_fault, "controller_error");
    EXPECT_EQ(v.controller_fault_message, "command.thrust_n: must be finite, got nan (tick 50)");
    for (const TickRecord& r : v.ticks) EXPECT_TRUE(r.rotor_cmd_n.allFinite());
    const RunMetrics m = ComputeMetrics(rec, s.metrics);
    EXPECT_EQ(m.vehicles.at(0).status, "controller_error");
    EXPECT_EQ(m.vehicles[0].reason,
              "controller_error at t = 0.50 s: command.thrust_n: must be finite, got nan (tick 50)");
  }
  {
    const Scenario s = Hover("test_wrong_level");
    const VehicleRecording v = servobench::testing::ValueOrFail(RunEpisode(s)).vehicles.at(0);
    EXPECT_EQ(v.controller_fault_message,
              "command: level velocity, but the controller declared attitude_thrust (tick 0)");
  }
}

// Out-of-range commands are clipped and counted, not fatal.
TEST(ControllerLevels, OutOfRangeCommandsAreClippedAndCounted) {
  RegisterOnce("test_too_steep", ctl::CommandLevel::kAttitudeThrust,
               [](const ctl::Observation& o, const ctl::ControllerSetup& s) {
                 return Eigen::Vector4d(o.tick < 10 ? 1.0 : 0.0, 0, 0, s.believed.HoverThrustN());
               });
  const Scenario s = Hover("test_too_steep", 0.5);
  const VehicleRecording v = servobench::testing::ValueOrFail(RunEpisode(s)).vehicles.at(0);
  EXPECT_EQ(v.commands_clipped, 10);
  EXPECT_TRUE(v.controller_fault.empty());
}

TEST(ControllerLevels, RemoteWithoutAServerIsBadInput) {
  Scenario s = Hover("ibvs_mpc");
  s.vehicles[0].controller.type = "remote";
  s.vehicles[0].controller.remote_command = ctl::CommandLevel::kWrench;
  EXPECT_EQ(testing::ErrorText(RunEpisode(s), "ran"),
            "vehicles[0].controller.type: remote controllers fly only on servobench-server, driven by a client "
            "(docs/controllers.md)");
}

}  // namespace
}  // namespace servobench::server
