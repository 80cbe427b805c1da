// The lockstep messages (server/lockstep/lockstep.h): every number the server
// writes reads back on the client as the same double, bit for bit (what
// makes a remote flight identical to an in-process one), and what the client
// writes reads back through the server's request parser.
#include "servobench/server/lockstep/lockstep.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/protocol/protocol.h"

namespace servobench::server::lockstep {
namespace {

using nlohmann::json;
namespace ctl = servobench::controllers;

std::uint64_t Bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// Doubles that are hard to print: random bit patterns, subnormals, extremes, integers, signed zero.
std::vector<double> HardDoubles() {
  std::vector<double> out = {0.0,
                             -0.0,
                             1.0,
                             -1.0,
                             0.1,
                             14.715,
                             1e20,
                             1e21,
                             1e22,
                             1e23,
                             9007199254740993.0,
                             1152921504606846976.0,
                             18446744073709551616.0,
                             5e-324,
                             2.2250738585072014e-308,
                             2.225073858507201e-308,
                             std::numeric_limits<double>::max(),
                             std::numeric_limits<double>::lowest(),
                             std::numeric_limits<double>::min(),
                             std::numeric_limits<double>::epsilon(),
                             1.0 / 3.0,
                             0.30000000000000004};
  std::mt19937_64 rng(12345);
  while (out.size() < 20000) {
    const double x = std::bit_cast<double>(rng());
    if (std::isfinite(x)) out.push_back(x);
  }
  std::uniform_real_distribution<double> near(-10.0, 10.0);
  for (int i = 0; i < 20000; ++i) out.push_back(near(rng));
  return out;
}

TEST(LockstepNumbers, EveryFiniteDoubleReadsBackBitForBit) {
  for (const double x : HardDoubles()) {
    std::string text;
    AppendNumber(text, x);
    const json parsed = json::parse(text);
    ASSERT_TRUE(parsed.is_number_float()) << text;  // never an integer: -0.0 keeps its sign
    ASSERT_EQ(Bits(parsed.get<double>()), Bits(x)) << text;
  }
  std::string text;
  AppendNumber(text, 1.0);
  EXPECT_EQ(text, "1.0");
  text.clear();
  AppendNumber(text, -0.0);
  EXPECT_EQ(text, "-0.0");
  text.clear();
  AppendNumber(text, 0.1);
  EXPECT_EQ(text, "0.1");  // shortest
}

TEST(LockstepNumbers, NlohmannDumpAlsoRoundTripsSoRepliesAreExactToo) {
  // The server's other replies (metrics) go through nlohmann's dump: it too
  // prints a double that reads back exactly.
  for (const double x : HardDoubles()) {
    const std::string text = json(x).dump();
    ASSERT_EQ(Bits(json::parse(text).get<double>()), Bits(x)) << text;
  }
}

TEST(LockstepNumbers, NonFiniteIsNullAndReadsBackAsNaN) {
  for (const double x : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                         -std::numeric_limits<double>::infinity()}) {
    std::string text;
    AppendNumber(text, x);
    EXPECT_EQ(text, "null");
  }
}

ctl::ControllerSetup OddSetup() {
  ctl::ControllerSetup s;
  s.believed.mass_kg = 1.4999999999999998;
  s.believed.inertia_kgm2 = {0.034, 0.046000000000000006, 5e-324};
  s.believed.gravity_mps2 = 9.81;
  s.mount.R_BC << 0, 0, 1, -1, 0, 0, 0, -1, -0.0;
  s.mount.p_BC_m = {0.1, -0.0, 1e-17};
  s.intrinsics = {700.0000000000001, 699.9, 640.5, 360.25, 1280, 720};
  s.control_period_s = 0.01;
  s.num_points = 2;
  s.goal = {{{0.1, -0.2}, 1.3}, {{1.0 / 3.0, 2.0 / 3.0}, 1.8000000000000003}};
  s.goal_yaw_rad = -1.1102230246251565e-16;
  return s;
}

TEST(LockstepMessages, ControllerStartReadsBackExactly) {
  const ctl::ControllerSetup setup = OddSetup();
  const StartVehicle vehicles[] = {{3, "uav \"3\"", ctl::CommandLevel::kVelocity, &setup}};
  EventWriter writer(json("s-1"), "j-000001-ab");
  std::string line;
  writer.ControllerStart(line, 7, 2, vehicles);
  ASSERT_EQ(line.back(), '\n');
  const json message = json::parse(line);
  EXPECT_EQ(message["type"], "controller_start");
  EXPECT_EQ(message["id"], "s-1");
  const Result<ControllerStart> start = ReadControllerStart(message);
  ASSERT_TRUE(start) << start.error().message;
  EXPECT_EQ(start->job_id, "j-000001-ab");
  EXPECT_EQ(start->trial, 7);
  EXPECT_EQ(start->variant, std::optional<int>(2));
  ASSERT_EQ(start->vehicles.size(), 1u);
  const ControllerStart::Vehicle& v = start->vehicles[0];
  EXPECT_EQ(v.index, 3);
  EXPECT_EQ(v.name, "uav \"3\"");
  EXPECT_EQ(v.level, ctl::CommandLevel::kVelocity);
  EXPECT_EQ(Bits(v.setup.believed.mass_kg), Bits(setup.believed.mass_kg));
  for (int i = 0; i < 3; ++i) EXPECT_EQ(Bits(v.setup.believed.inertia_kgm2(i)), Bits(setup.believed.inertia_kgm2(i)));
  for (int i = 0; i < 9; ++i) EXPECT_EQ(Bits(v.setup.mount.R_BC.data()[i]), Bits(setup.mount.R_BC.data()[i])) << i;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(Bits(v.setup.mount.p_BC_m(i)), Bits(setup.mount.p_BC_m(i)));
  EXPECT_EQ(Bits(v.setup.intrinsics.fx_px), Bits(setup.intrinsics.fx_px));
  EXPECT_EQ(v.setup.intrinsics.width_px, 1280);
  EXPECT_EQ(v.setup.intrinsics.height_px, 720);
  EXPECT_EQ(v.setup.num_points, 2);
  ASSERT_EQ(v.setup.goal.size(), 2u);
  EXPECT_EQ(Bits(v.setup.goal[1].s.y()), Bits(2.0 / 3.0));
  EXPECT_EQ(Bits(v.setup.goal[1].depth_m), Bits(1.8000000000000003));
  EXPECT_EQ(Bits(v.setup.goal_yaw_rad), Bits(setup.goal_yaw_rad));

  line.clear();
  writer.ControllerStart(line, 0, std::nullopt, vehicles);
  EXPECT_FALSE(json::parse(line).contains("variant"));
}

TEST(LockstepMessages, ObserveReadsBackExactly) {
  std::vector<ctl::FeatureSample> features(2);
  features[0] = {{612.25, 300.0000000000001}, {-0.04, 1e-300}, 1.3, true};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  features[1] = {{nan, nan}, {nan, nan}, nan, false};  // out of view
  const std::vector<ctl::FeatureGoal> desired = {{{0.1, 0.2}, 1.3}, {{-0.0, 0.3}, 1.4}};
  ctl::Observation o;
  o.tick = 41;
  o.time_s = 0.41000000000000003;
  o.features = features;
  o.desired = desired;
  o.segment = 2;
  o.goal_changed = true;
  o.goal_yaw_rad = 0.5;
  o.p_W_m = {0.1, 0.2, 1.5000000000000002};
  o.v_W_mps = {-0.0, 1e-20, 3.0};
  o.q_WB = Eigen::Quaterniond(0.9999999999999999, 1e-9, -2e-9, 0.1);
  o.rpy_rad = {0.01, -0.02, 0.2};
  o.omega_B_radps = {1, 2, 3};
  o.specific_force_B_mps2 = {0.0, 0.0, 9.81};
  o.last_command = {ctl::CommandLevel::kAttitudeThrust, {0.1, 0.2, 0.3, 14.715}};
  const ctl::Observation* observations[] = {&o};
  const int indices[] = {5};
  EventWriter writer(json(42), "j");
  std::string line;
  writer.Observe(line, 1, 41, o.time_s, indices, observations);
  const json message = json::parse(line);
  EXPECT_EQ(message["type"], "observe");
  EXPECT_EQ(message["id"], 42);

  ControllerStart start;
  start.vehicles.resize(1);
  start.vehicles[0].index = 5;
  start.vehicles[0].level = ctl::CommandLevel::kAttitudeThrust;
  ObserveReader reader;
  reader.SetLevels(start);
  for (int twice = 0; twice < 2; ++twice) {  // the second read reuses the storage
    ASSERT_TRUE(reader.Read(message));
    EXPECT_EQ(reader.trial(), 1);
    EXPECT_EQ(reader.tick(), 41);
    ASSERT_EQ(reader.size(), 1u);
    EXPECT_EQ(reader.index(0), 5);
    const ctl::Observation& r = reader.observation(0);
    EXPECT_EQ(r.tick, 41);
    EXPECT_EQ(Bits(r.time_s), Bits(o.time_s));
    ASSERT_EQ(r.features.size(), 2u);
    EXPECT_EQ(Bits(r.features[0].pixel_px.y()), Bits(300.0000000000001));
    EXPECT_EQ(Bits(r.features[0].normalized.y()), Bits(1e-300));
    EXPECT_TRUE(r.features[0].valid);
    EXPECT_TRUE(std::isnan(r.features[1].pixel_px.x()));
    EXPECT_TRUE(std::isnan(r.features[1].depth_m));
    EXPECT_FALSE(r.features[1].valid);
    ASSERT_EQ(r.desired.size(), 2u);
    EXPECT_EQ(Bits(r.desired[1].s.x()), Bits(-0.0));
    EXPECT_EQ(r.segment, 2);
    EXPECT_TRUE(r.goal_changed);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(Bits(r.p_W_m(i)), Bits(o.p_W_m(i)));
      EXPECT_EQ(Bits(r.v_W_mps(i)), Bits(o.v_W_mps(i)));
      EXPECT_EQ(Bits(r.rpy_rad(i)), Bits(o.rpy_rad(i)));
      EXPECT_EQ(Bits(r.specific_force_B_mps2(i)), Bits(o.specific_force_B_mps2(i)));
    }
    for (int i = 0; i < 4; ++i) EXPECT_EQ(Bits(r.q_WB.coeffs()(i)), Bits(o.q_WB.coeffs()(i)));
    EXPECT_EQ(r.last_command.level, ctl::CommandLevel::kAttitudeThrust);
    EXPECT_EQ(r.last_command.value, o.last_command.value);
  }
}

// Every field of two readers' observations, bit for bit.
void ExpectSame(const ObserveReader& a, const ObserveReader& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.trial(), b.trial());
  EXPECT_EQ(a.tick(), b.tick());
  EXPECT_EQ(Bits(a.time_s()), Bits(b.time_s()));
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.index(i), b.index(i));
    const ctl::Observation& x = a.observation(i);
    const ctl::Observation& y = b.observation(i);
    ASSERT_EQ(x.features.size(), y.features.size());
    for (std::size_t k = 0; k < x.features.size(); ++k) {
      for (int j = 0; j < 2; ++j) {
        EXPECT_EQ(Bits(x.features[k].pixel_px(j)), Bits(y.features[k].pixel_px(j)));
        EXPECT_EQ(Bits(x.features[k].normalized(j)), Bits(y.features[k].normalized(j)));
      }
      EXPECT_EQ(Bits(x.features[k].depth_m), Bits(y.features[k].depth_m));
      EXPECT_EQ(x.features[k].valid, y.features[k].valid);
    }
    ASSERT_EQ(x.desired.size(), y.desired.size());
    for (std::size_t k = 0; k < x.desired.size(); ++k) {
      EXPECT_EQ(Bits(x.desired[k].s.x()), Bits(y.desired[k].s.x()));
      EXPECT_EQ(Bits(x.desired[k].depth_m), Bits(y.desired[k].depth_m));
    }
    EXPECT_EQ(x.segment, y.segment);
    EXPECT_EQ(x.goal_changed, y.goal_changed);
    EXPECT_EQ(Bits(x.goal_yaw_rad), Bits(y.goal_yaw_rad));
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(Bits(x.p_W_m(j)), Bits(y.p_W_m(j)));
      EXPECT_EQ(Bits(x.v_W_mps(j)), Bits(y.v_W_mps(j)));
      EXPECT_EQ(Bits(x.rpy_rad(j)), Bits(y.rpy_rad(j)));
      EXPECT_EQ(Bits(x.omega_B_radps(j)), Bits(y.omega_B_radps(j)));
      EXPECT_EQ(Bits(x.specific_force_B_mps2(j)), Bits(y.specific_force_B_mps2(j)));
    }
    for (int j = 0; j < 4; ++j) {
      EXPECT_EQ(Bits(x.q_WB.coeffs()(j)), Bits(y.q_WB.coeffs()(j)));
      EXPECT_EQ(Bits(x.last_command.value(j)), Bits(y.last_command.value(j)));
    }
    EXPECT_EQ(x.last_command.level, y.last_command.level);
  }
}

TEST(LockstepMessages, TheFastObservePathReadsWhatTheServerWritesAsTheJsonPathDoes) {
  std::mt19937_64 rng(7);
  const std::vector<double> hard = HardDoubles();
  std::uniform_int_distribution<std::size_t> pick(0, hard.size() - 1);
  const auto any = [&] { return hard[pick(rng)]; };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int round = 0; round < 50; ++round) {
    const int vehicles = 1 + round % 4;
    std::vector<std::vector<ctl::FeatureSample>> features(static_cast<std::size_t>(vehicles));
    std::vector<std::vector<ctl::FeatureGoal>> desired(static_cast<std::size_t>(vehicles));
    std::vector<ctl::Observation> obs(static_cast<std::size_t>(vehicles));
    std::vector<const ctl::Observation*> pointers;
    std::vector<int> indices;
    for (int v = 0; v < vehicles; ++v) {
      const auto u = static_cast<std::size_t>(v);
      for (int k = 0; k < round % 5; ++k) {
        const bool valid = k % 3 != 2;
        features[u].push_back({{valid ? any() : nan, any()}, {any(), any()}, valid ? any() : nan, valid});
        desired[u].push_back({{any(), any()}, any()});
      }
      ctl::Observation& o = obs[u];
      o.tick = round;
      o.time_s = any();
      o.features = features[u];
      o.desired = desired[u];
      o.segment = round % 3;
      o.goal_changed = round % 2 == 0;
      o.goal_yaw_rad = any();
      o.p_W_m = {any(), any(), any()};
      o.v_W_mps = {any(), -0.0, any()};
      o.q_WB = Eigen::Quaterniond(any(), any(), any(), any());
      o.rpy_rad = {any(), any(), any()};
      o.omega_B_radps = {any(), any(), any()};
      o.specific_force_B_mps2 = {any(), any(), any()};
      o.last_command.value = {any(), any(), any(), any()};
      pointers.push_back(&o);
      indices.push_back(2 * v + 1);
    }
    std::string line;
    EventWriter(round % 2 ? json("s\"x") : json(-5), "j-\u00e9").Observe(line, round, round, obs[0].time_s, indices,
                                                                     pointers);
    line.pop_back();
    ObserveReader fast;
    ObserveReader slow;
    ASSERT_TRUE(fast.ReadLine(line)) << line.substr(0, 300);
    ASSERT_TRUE(slow.Read(json::parse(line)));
    ExpectSame(fast, slow);
  }
}

TEST(LockstepMessages, TheFastObservePathLeavesAnyOtherLayoutToTheJsonPath) {
  ctl::Observation o;
  const ctl::Observation* pointers[] = {&o};
  const int indices[] = {0};
  std::string line;
  EventWriter(json(1), "j").Observe(line, 0, 3, 0.03, indices, pointers);
  line.pop_back();
  ObserveReader reader;
  ASSERT_TRUE(reader.ReadLine(line));
  const auto replaced = [&line](const std::string& from, const std::string& to) {
    std::string s = line;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  for (const std::string& other : {
           replaced("\"tick\":3", "\"tick\": 3"),                    // whitespace
           replaced("\"tick\":3", "\"tick\":03"),                    // not JSON
           replaced("\"tick\":3", "\"tick\":3.0"),                   // not an integer
           replaced("\"time_s\":0.03", "\"time_s\":.03"),            // not JSON
           replaced("\"time_s\":0.03", "\"time_s\":inf"),            // not JSON
           replaced("\"time_s\":0.03", "\"time_s\":1e999"),          // out of range: the JSON path reports it
           replaced("\"segment\":0", "\"segment\":-1"),              // out of range
           line + " ",                                                // trailing bytes
           line.substr(0, line.size() - 1),                           // truncated
       }) {
    ObserveReader r;
    EXPECT_FALSE(r.ReadLine(other)) << other;
  }
  // Another key order is still an observe: the JSON path reads it.
  json reordered = json::parse(line);
  const std::string dumped = reordered.dump();  // nlohmann sorts the keys
  ObserveReader r;
  EXPECT_FALSE(r.ReadLine(dumped));
  EXPECT_TRUE(r.Read(reordered));
  EXPECT_EQ(r.tick(), 3);
}

TEST(LockstepMessages, TheClientsCommandParsesOnTheServer) {
  const ctl::Command commands[] = {{ctl::CommandLevel::kWrench, {0.1, -0.0, 5e-324, 14.715}},
                                   {ctl::CommandLevel::kWrench, {1.0 / 3.0, 2, 3, 4}}};
  std::string line;
  AppendCommand(line, json(17), "j-1", 4, 17, commands);
  ASSERT_EQ(line.back(), '\n');
  line.pop_back();
  auto parsed = protocol::ParseRequest(line);
  ASSERT_TRUE(std::holds_alternative<protocol::Request>(parsed)) << std::get<protocol::RequestError>(parsed).message;
  const auto& request = std::get<protocol::Request>(parsed);
  EXPECT_EQ(request.id, json(17));
  const auto& c = std::get<protocol::CommandRequest>(request.body);
  EXPECT_EQ(c.job_id, "j-1");
  EXPECT_EQ(c.trial, 4);
  EXPECT_EQ(c.tick, 17);
  ASSERT_EQ(c.commands.size(), 2u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(Bits(c.commands[0][static_cast<std::size_t>(k)]), Bits(commands[0].value(k)));
    EXPECT_EQ(Bits(c.commands[1][static_cast<std::size_t>(k)]), Bits(commands[1].value(k)));
  }
}

TEST(LockstepMessages, TheServersFastCommandPathReadsWhatParseRequestReads) {
  const std::vector<double> hard = HardDoubles();
  for (std::size_t start = 0; start + 8 <= 4000; start += 8) {
    const ctl::Command commands[] = {{ctl::CommandLevel::kWrench, {hard[start], hard[start + 1], hard[start + 2], hard[start + 3]}},
                                     {ctl::CommandLevel::kWrench, {hard[start + 4], hard[start + 5], hard[start + 6], hard[start + 7]}}};
    std::string line;
    AppendCommand(line, start % 16 ? json(static_cast<std::int64_t>(start) - 100) : json("c-1"), "j-000001-ab", 2,
                  static_cast<std::int64_t>(start), commands);
    line.pop_back();
    protocol::Request fast;
    ASSERT_TRUE(ReadCommandLine(line, fast)) << line;
    auto parsed = protocol::ParseRequest(line);
    ASSERT_TRUE(std::holds_alternative<protocol::Request>(parsed));
    const auto& general = std::get<protocol::Request>(parsed);
    EXPECT_EQ(protocol::ToJson(fast), protocol::ToJson(general));
    const auto& a = std::get<protocol::CommandRequest>(fast.body).commands;
    const auto& b = std::get<protocol::CommandRequest>(general.body).commands;
    ASSERT_EQ(a.size(), 2u);
    for (std::size_t i = 0; i < 2; ++i)
      for (std::size_t k = 0; k < 4; ++k) ASSERT_EQ(Bits(a[i][k]), Bits(b[i][k])) << line;
  }
  // An integer token is an integer to the JSON parser: "-0" is +0.0 on both paths.
  protocol::Request zero;
  ASSERT_TRUE(ReadCommandLine(R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[-0,0,-0.0,1]]})", zero));
  const auto& z = std::get<protocol::CommandRequest>(zero.body).commands[0];
  EXPECT_FALSE(std::signbit(z[0]));
  EXPECT_TRUE(std::signbit(z[2]));
  // Everything else is left to ParseRequest (and its messages).
  for (const char* other : {
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[0,0,0,null]]})",
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[0,0,0,"x"]]})",
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[0,0,0]]})",
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[0,0,0,1,2]]})",
           R"({"type":"command","id":1,"job_id":"j","tick":0,"trial":0,"commands":[]})",
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[],"x":1})",
           R"({"type":"command","id":1,"job_id":"","trial":0,"tick":0,"commands":[]})",
           R"({"type":"command","id":1,"job_id":"j\\n","trial":0,"tick":0,"commands":[]})",
           R"({"type":"command","id":1.5,"job_id":"j","trial":0,"tick":0,"commands":[]})",
           R"({"type":"command","id":1,"job_id":"j","trial":-1,"tick":0,"commands":[]})",
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[1e400,0,0,0]]})",
           R"({"type":"command", "id":1,"job_id":"j","trial":0,"tick":0,"commands":[]})",
           R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[]} )",
       }) {
    protocol::Request r;
    EXPECT_FALSE(ReadCommandLine(other, r)) << other;
  }
}

TEST(LockstepMessages, BadEventsAreErrorsNamingTheField) {
  const ctl::ControllerSetup setup = OddSetup();
  const StartVehicle vehicles[] = {{0, "uav0", ctl::CommandLevel::kWrench, &setup}};
  std::string line;
  EventWriter(json(1), "j").ControllerStart(line, 0, std::nullopt, vehicles);
  json start = json::parse(line);
  start["vehicles"][0]["setup"]["mass_kg"] = "x";
  Result<ControllerStart> r = ReadControllerStart(start);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "controller_start.vehicles[0].setup.mass_kg: expected a number, got \"x\"");
  start = json::parse(line);
  start["vehicles"][0]["setup"].erase("goal");
  r = ReadControllerStart(start);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "controller_start.vehicles[0].setup.goal: missing required field");
  start = json::parse(line);
  start["vehicles"][0]["command"] = "thrust";
  r = ReadControllerStart(start);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "controller_start.vehicles[0].command: expected wrench, rotor_thrusts, attitude_thrust or velocity, got "
            "\"thrust\"");

  ObserveReader reader;
  json observe = {{"type", "observe"}, {"trial", 0}, {"tick", 0}, {"time_s", 0.0},
                  {"vehicles", {{{"index", 0}, {"features", json::array()}, {"desired", json::array()}}}}};
  const Status s = reader.Read(observe);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().message, "observe.vehicles[0].segment: missing required field");
}

}  // namespace
}  // namespace servobench::server::lockstep
