// `servobench identify` (client/identify_command.h): the model file it writes
// is the contract the scenario loader reads, so its keys and values
// are checked on a log of known truth; bad input must be exit code 2 with a
// message, never a crash; and end to end on a log of the real simulator.
#include "result_value.h"
#include "servobench/client/identify_command.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "servobench/estimation/flight_log.h"
#include "simulated_flight.h"
#include "servobench/client/run_command.h"
#include "files.h"
#include "test_paths.h"

using servobench::testing::IsOk;

namespace fs = std::filesystem;
namespace sc = servobench::client;
namespace se = servobench::estimation;

namespace {

using servobench::testing::FreshDir;

double Rel(double est, double truth) { return std::abs(est / truth - 1.0); }

}  // namespace

TEST(IdentifyCommand, WritesModelFileWithContractKeys) {
  const fs::path dir = FreshDir("model", /*create=*/true);
  servobench::testing::Truth truth;
  servobench::testing::Flight flight;
  flight.duration_s = 30;
  const se::FlightLog log = servobench::testing::Simulate(truth, flight);
  ASSERT_TRUE(IsOk(se::WriteFlightLogCsv(log, dir / "log.csv")));

  sc::IdentifyCommandOptions o;
  o.log = dir / "log.csv";
  o.mass_kg = truth.mass_kg;
  o.model = dir / "out" / "model.yaml";
  o.json = dir / "model.json";
  o.quiet = true;
  ASSERT_EQ(sc::IdentifyCommand(o), 0);

  const YAML::Node m = YAML::LoadFile(o.model.string());
  EXPECT_EQ(m["mass_kg"].as<double>(), truth.mass_kg);
  ASSERT_EQ(m["inertia_kgm2"].size(), 3u);
  for (int a = 0; a < 3; ++a) EXPECT_LT(Rel(m["inertia_kgm2"][a].as<double>(), truth.inertia[a]), 0.05) << a;
  EXPECT_LT(Rel(m["rotors"]["thrust_scale"].as<double>(), truth.scale), 0.003);
  EXPECT_NEAR(m["rotors"]["thrust_offset_n"].as<double>(), truth.offset_n, 0.02);
  EXPECT_LT(Rel(m["rotors"]["time_constant_s"].as<double>(), truth.time_constant_s), 0.15);
  EXPECT_TRUE(m["description"].IsScalar());
  const YAML::Node id = m["identification"];
  ASSERT_TRUE(id.IsMap());
  EXPECT_EQ(id["log"].as<std::string>(), o.log.string());
  EXPECT_TRUE(id["parameters"]["thrust_scale"]["identifiable"].as<bool>());
  EXPECT_GT(id["parameters"]["thrust_scale"]["std"].as<double>(), 0.0);
  ASSERT_EQ(id["validation"]["segment_s"].size(), 2u);
  EXPECT_GT(id["validation"]["r2_specific_force"].as<double>(), 0.9);
  EXPECT_GT(id["validation"]["r2_angular_accel"].as<double>(), 0.9);
  // The yaw coefficient is not separable from M_z in this flight: omitted from rotors.
  EXPECT_FALSE(id["parameters"]["yaw_moment_per_thrust_m"]["identifiable"].as<bool>());
  EXPECT_FALSE(m["rotors"]["yaw_moment_per_thrust_m"]);

  // --json holds the same document.
  std::ifstream jf(o.json);
  const nlohmann::json j = nlohmann::json::parse(jf);
  EXPECT_EQ(j["rotors"]["thrust_scale"].get<double>(), m["rotors"]["thrust_scale"].as<double>());
  EXPECT_EQ(j["inertia_kgm2"][1].get<double>(), m["inertia_kgm2"][1].as<double>());
  fs::remove_all(dir);
}

// rotors.lag_compensation is written only for a speed-lag fit whose two time
// constants the log identifies; otherwise the report says why it is not.
TEST(IdentifyCommand, LagCompensationOnlyForAnIdentifiedSpeedLag) {
  const fs::path dir = FreshDir("lag_compensation", /*create=*/true);
  servobench::testing::Truth truth;
  servobench::testing::Flight flight;
  flight.duration_s = 30;
  ASSERT_TRUE(IsOk(se::WriteFlightLogCsv(servobench::testing::Simulate(truth, flight), dir / "log.csv")));
  sc::IdentifyCommandOptions o;
  o.log = dir / "log.csv";
  o.mass_kg = truth.mass_kg;
  o.model = dir / "model.yaml";
  o.quiet = true;
  o.motor_lag = "thrust";
  ASSERT_EQ(sc::IdentifyCommand(o), 0);
  YAML::Node m = YAML::LoadFile(o.model.string());
  EXPECT_FALSE(m["rotors"]["lag_compensation"]);
  EXPECT_EQ(m["identification"]["motor"]["lag_compensation"].as<std::string>(),
            "not written: the motor fit has the thrust lag; the compensation models the speed lag");
  o.motor_lag = "speed";
  ASSERT_EQ(sc::IdentifyCommand(o), 0);
  m = YAML::LoadFile(o.model.string());
  const YAML::Node fit = m["identification"]["motor"]["parameters"];
  const bool both = fit["time_constant_up_s"]["identifiable"].as<bool>() &&
                    fit["time_constant_down_s"]["identifiable"].as<bool>();
  const YAML::Node lag = m["rotors"]["lag_compensation"];
  EXPECT_EQ(static_cast<bool>(lag), both);
  if (both) {
    EXPECT_EQ(lag["time_constant_up_s"].as<double>(), fit["time_constant_up_s"]["value"].as<double>());
    EXPECT_EQ(lag["time_constant_down_s"].as<double>(), fit["time_constant_down_s"]["value"].as<double>());
    EXPECT_EQ(lag["thrust_quad_n_per_n2"].as<double>(), fit["thrust_quad_n"]["value"].as<double>());
    EXPECT_EQ(lag["command_center_n"].as<double>(), m["identification"]["motor"]["command_center_u0"].as<double>());
  } else {
    EXPECT_EQ(m["identification"]["motor"]["lag_compensation"].as<std::string>().rfind("not written: ", 0), 0u);
  }
  fs::remove_all(dir);
}

// A real PX4 SITL log with time on the ground before take-off and after
// landing (tests/data/px4-ulog): identification fits only the airborne part
// its vehicle_land_detected marks (the whole log gave training R^2 = -284
// and exit 2), says so, identifies the thrust mapping and honestly not the
// inertia of this barely excited flight.
TEST(IdentifyCommand, PX4LogWithGroundTimeUsesTheAirbornePart) {
  const fs::path dir = FreshDir("px4_events", /*create=*/true);
  sc::IdentifyCommandOptions o;
  o.log = servobench::testing::SourceDir() / "tests" / "data" / "px4-ulog" / "sample_px4_events.ulg";
  o.mass_kg = 1.5;
  o.json = dir / "model.json";
  o.quiet = true;
  ASSERT_EQ(sc::IdentifyCommand(o), 0);
  std::ifstream jf(o.json);
  const nlohmann::json id = nlohmann::json::parse(jf)["identification"];
  EXPECT_EQ(id["intervals"]["source"], "on_ground column");
  ASSERT_EQ(id["intervals"]["fitted_s"].size(), 1u);
  const double start = id["intervals"]["fitted_s"][0][0], end = id["intervals"]["fitted_s"][0][1];
  EXPECT_GT(start, 17.0);  // the detector reports take-off at 16.8 s, at spin-up; lift-off is later
  EXPECT_LT(end, 27.4);    // touch-down at 27.4 s
  EXPECT_GT(id["intervals"]["excluded_s"].get<double>(), 20.0);
  EXPECT_TRUE(id["parameters"]["thrust_scale"]["identifiable"].get<bool>());
  EXPECT_TRUE(id["parameters"]["thrust_offset_n"]["identifiable"].get<bool>());
  EXPECT_FALSE(id["parameters"]["inertia_x_kgm2"]["identifiable"].get<bool>());
  EXPECT_GT(id["training"]["r2_specific_force"].get<double>(), 0.9);
  // --window by hand: exactly that interval.
  o.windows = {"19:26"};
  ASSERT_EQ(sc::IdentifyCommand(o), 0);
  std::ifstream jw(o.json);
  const nlohmann::json w = nlohmann::json::parse(jw)["identification"]["intervals"];
  EXPECT_EQ(w["source"], "--window");
  EXPECT_EQ(w["fitted_s"][0][0], 19.0);
  EXPECT_EQ(w["fitted_s"][0][1], 26.0);
  o.windows = {"26"};
  EXPECT_EQ(sc::IdentifyCommand(o), 2);
  fs::remove_all(dir);
}

TEST(IdentifyCommand, ParseWindowNamesTheBadText) {
  const auto ok = sc::ParseWindow("1.5:20");
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->start_s, 1.5);
  EXPECT_EQ(ok->end_s, 20.0);
  for (const char* bad : {"20", "5:1", "a:2", "1:", ":2", "1:2x", "nan:3"}) {
    const auto r = sc::ParseWindow(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().message,
              "--window " + std::string(bad) + ": must be T0:T1, two times in seconds of the log's t_s with T0 < T1");
  }
}

// A rotor list in a geometry file reads back what GeometryYaml wrote.
TEST(IdentifyCommand, GeometryFileRotorListRoundTrips) {
  se::RotorGeometry g;
  g.layout = se::RotorLayout::kList;
  g.positions_m = {Eigen::Vector3d(0.15, -0.25, 0), Eigen::Vector3d(-0.15, 0.19, 0.01), Eigen::Vector3d(0.15, 0.25, 0),
                   Eigen::Vector3d(-0.15, -0.19, 0)};
  g.yaw_moment_per_thrust_m = 0.05;
  const fs::path dir = FreshDir("geometry_list", /*create=*/true);
  {
    std::ofstream f(dir / "g.yaml");
    f << sc::GeometryYaml(g, "test");
  }
  const auto back = sc::ReadGeometryFile(dir / "g.yaml");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->layout, se::RotorLayout::kList);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(back->positions_m[i], g.positions_m[i]) << i;
  EXPECT_EQ(back->spin, g.spin);
  EXPECT_EQ(back->yaw_moment_per_thrust_m, 0.05);
  {
    std::ofstream f(dir / "three.yaml");
    f << "rotors: {list: [{position_m: [0.1, 0, 0], spin: cw}, {position_m: [0, 0.1, 0], spin: ccw}, "
         "{position_m: [-0.1, 0, 0], spin: cw}]}\n";
  }
  const auto three = sc::ReadGeometryFile(dir / "three.yaml");
  ASSERT_FALSE(three.ok());
  EXPECT_NE(three.error().message.find("rotors.list: must be a list of 4 rotors"), std::string::npos)
      << three.error().message;
  {
    std::ofstream f(dir / "spin.yaml");
    f << "list: [{position_m: [0.1, 0, 0], spin: up}]\n";
  }
  const auto spin = sc::ReadGeometryFile(dir / "spin.yaml");
  ASSERT_FALSE(spin.ok());
  fs::remove_all(dir);
}

TEST(IdentifyCommand, BadInputIsExitCode2) {
  const fs::path dir = FreshDir("bad", /*create=*/true);
  servobench::testing::Truth truth;
  servobench::testing::Flight flight;
  flight.duration_s = 1.5;
  ASSERT_TRUE(IsOk(se::WriteFlightLogCsv(servobench::testing::Simulate(truth, flight), dir / "short.csv")));
  sc::IdentifyCommandOptions o;
  o.mass_kg = 1.73;
  o.quiet = true;
  o.model = dir / "model.yaml";

  o.log = dir / "short.csv";  // too short
  EXPECT_EQ(sc::IdentifyCommand(o), 2);
  EXPECT_FALSE(fs::exists(o.model));

  {
    std::ofstream f(dir / "missing.csv");  // no specific force columns
    f << "t_s,q_w,q_x,q_y,q_z,omega_x_radps,omega_y_radps,omega_z_radps\n0,1,0,0,0,0,0,0\n";
  }
  o.log = dir / "missing.csv";
  EXPECT_EQ(sc::IdentifyCommand(o), 2);

  {
    std::ofstream f(dir / "flight.ulg");
    f << "not a ulog";
  }
  o.log = dir / "flight.ulg";
  EXPECT_EQ(sc::IdentifyCommand(o), 2);

  o.log = dir / "short.csv";
  o.mass_kg = 0.0;
  EXPECT_EQ(sc::IdentifyCommand(o), 2);
  o.mass_kg = 1.73;

  {
    std::ofstream f(dir / "geometry.yaml");
    f << "rotors: {layout: h, arm_length_m: 0.25}\n";
  }
  const auto bad_layout = sc::ReadGeometryFile(dir / "geometry.yaml");
  ASSERT_FALSE(bad_layout.ok());
  EXPECT_NE(bad_layout.error().message.find("rotors.layout"), std::string::npos) << bad_layout.error().message;
  o.geometry = dir / "geometry.yaml";
  EXPECT_EQ(sc::IdentifyCommand(o), 2);
  fs::remove_all(dir);
}

TEST(IdentifyCommand, ReadsGeometryFromScenarioRotorKeys) {
  const fs::path dir = FreshDir("geometry", /*create=*/true);
  {
    std::ofstream f(dir / "g.yaml");
    f << "rotors: {layout: plus, arm_length_m: 0.2, yaw_moment_per_thrust_m: 0.02, time_constant_s: 0.03}\n";
  }
  const auto g = sc::ReadGeometryFile(dir / "g.yaml");
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_EQ(g->layout, se::RotorLayout::kPlus);
  EXPECT_EQ(g->arm_length_m, 0.2);
  EXPECT_EQ(g->yaw_moment_per_thrust_m, 0.02);
  {
    std::ofstream f(dir / "bad.yaml");
    f << "layout: x\narm_lenght_m: 0.2\n";
  }
  const auto bad = sc::ReadGeometryFile(dir / "bad.yaml");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("arm_lenght_m"), std::string::npos) << bad.error().message;
  fs::remove_all(dir);
}

// End to end on the real simulator (Bullet, the mixer, the episode's log
// timing): paper_real's vehicle flown by its IBVS-MPC, logged, identified.
// scenarios/identify_excitation.yaml when it exists, else a short stand-in
// written here (setpoint steps up/down, left/right and yaw).
TEST(IdentifyCommand, EndToEndOnTheSimulatorsLog) {
  const fs::path dir = FreshDir("e2e", /*create=*/true);
  fs::path scenario = servobench::testing::SourceDir() / "scenarios" / "identify_excitation.yaml";
  if (!fs::exists(scenario)) {
    std::ifstream in(servobench::testing::SourceDir() / "scenarios" / "paper_real.yaml");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    const auto a = text.find("\nmission:");
    const auto b = text.find("\nvehicles:");
    ASSERT_NE(a, std::string::npos);
    ASSERT_NE(b, std::string::npos);
    const std::string mission = R"(
mission:
  - {name: hold, duration_s: 2, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: up, duration_s: 3, goal: {distance_m: 1.3, left_m: 0, up_m: 0.3, yaw_deg: 0}}
  - {name: left, duration_s: 3, goal: {distance_m: 1.3, left_m: 0.3, up_m: 0.3, yaw_deg: 10}}
  - {name: down, duration_s: 3, goal: {distance_m: 1.3, left_m: 0.3, up_m: -0.1, yaw_deg: -10}}
  - {name: right, duration_s: 3, goal: {distance_m: 1.3, left_m: -0.2, up_m: 0.1, yaw_deg: 10}}
  - {name: back, duration_s: 3, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: up2, duration_s: 3, goal: {distance_m: 1.3, left_m: 0.2, up_m: 0.3, yaw_deg: -10}}
)";
    text = text.substr(0, a) + mission + text.substr(b);
    scenario = dir / "excitation.yaml";
    std::ofstream(scenario) << text;
  }
  sc::RunCommandOptions run;
  run.scenario = scenario;
  run.log = dir / "log.csv";
  run.quiet = true;
  ASSERT_EQ(sc::RunScenarioCommand(run), 0);

  sc::IdentifyCommandOptions o;
  o.log = run.log;
  o.mass_kg = 1.73;
  o.model = dir / "model.yaml";
  o.quiet = false;  // the table goes to the test log
  ASSERT_EQ(sc::IdentifyCommand(o), 0);
  const YAML::Node m = YAML::LoadFile(o.model.string());
  // paper_real's truth: scale 0.97, offset 0, inertia [0.045, 0.044, 0.088].
  // The steady state depends on the thrust at the hover command (docs/architecture.md, "No integral action"):
  // within 0.3%; the scale itself within 3 reported sigma.
  const YAML::Node params = m["identification"]["parameters"];
  const double scale = m["rotors"]["thrust_scale"].as<double>();
  const double offset = m["rotors"]["thrust_offset_n"].as<double>();
  const double hover_cmd = 1.73 * 9.81 / 4;
  EXPECT_LT(Rel(scale * hover_cmd + offset, 0.97 * hover_cmd), 0.003) << scale << " " << offset;
  EXPECT_LE(std::abs(scale - 0.97), 3 * params["thrust_scale"]["std"].as<double>()) << scale;
  const double truth_J[3] = {0.045, 0.044, 0.088};
  const char* names[3] = {"inertia_x_kgm2", "inertia_y_kgm2", "inertia_z_kgm2"};
  const bool excitation = scenario.filename() == "identify_excitation.yaml";
  for (int a = 0; a < 3; ++a) {
    // The shipped excitation flight must identify every inertia within 5%;
    // the stand-in may honestly report one not identifiable (at its prior).
    if (excitation || params[names[a]]["identifiable"].as<bool>()) {
      EXPECT_TRUE(params[names[a]]["identifiable"].as<bool>()) << names[a];
      EXPECT_LT(Rel(m["inertia_kgm2"][a].as<double>(), truth_J[a]), 0.05) << names[a];
    } else {
      EXPECT_EQ(m["inertia_kgm2"][a].as<double>(), params[names[a]]["prior"].as<double>());
    }
  }
  fs::remove_all(dir);
}
