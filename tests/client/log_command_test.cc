// `servobench log`: the info text equals pyulog's ulog_info output byte for
// byte for both shipped real logs, the logged messages equal ulog_messages',
// the mapping YAML overrides the defaults and names bad keys, and export
// writes a flight-log CSV that the flight-log reader accepts.
#include "servobench/client/log_command.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "servobench/estimation/flight_log.h"
#include "files.h"
#include "test_paths.h"
#include "ulog_writer.h"

namespace servobench::client {
namespace {

namespace est = servobench::estimation;
using servobench::testing::ReadText;
const std::filesystem::path kDataDir = servobench::testing::SourceDir() / "tests" / "data" / "px4-ulog";

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line)) out.push_back(line);
  return out;
}

// The issue's acceptance test, in its strongest form: the whole text.
TEST(LogInfo, TextEqualsPyulogByteForByteForBothShippedLogs) {
  for (const char* name : {"sample_log_small", "sample_px4_events"}) {
    SCOPED_TRACE(name);
    const std::string reference = ReadText(kDataDir / (std::string(name) + "_info.txt"));
    ASSERT_FALSE(reference.empty()) << kDataDir;
    const est::UlogSummary s = est::SummarizeUlogFile(kDataDir / (std::string(name) + ".ulg"));
    ASSERT_TRUE(s.parse.ok()) << s.parse.error;
    EXPECT_EQ(FormatUlogInfoText(s), reference);
  }
}

TEST(LogInfo, JsonCarriesTheSameTable) {
  const est::UlogSummary s = est::SummarizeUlogFile(kDataDir / "sample_log_small.ulg");
  ASSERT_TRUE(s.parse.ok()) << s.parse.error;
  ASSERT_GE(s.topics.size(), 2u);  // topic [1] is read below
  const nlohmann::json j = UlogInfoJson(s);
  ASSERT_EQ(j["topics"].size(), s.topics.size());
  EXPECT_EQ(j["topics"][1]["name"], "actuator_controls_0");
  EXPECT_EQ(j["topics"][1]["data_points"], 1812);
  EXPECT_EQ(j["topics"][1]["message_size_bytes"], 48);
  EXPECT_EQ(j["topics"][1]["total_bytes"], 86976);
  EXPECT_EQ(j["dropouts"]["count"], 1);
  EXPECT_EQ(j["dropouts"]["max_ms"], 30);
  EXPECT_EQ(j["info"]["ver_hw"], "CUBEPILOT_CUBEORANGE");
  EXPECT_EQ(j["info_multiple"]["boot_console_output"], 1);
  EXPECT_EQ(j["parse"]["status"], "ok");
}

// ulog_messages: exactly for the log without events; for the PX4-events log
// every string message (those that are not also an event) appears in order.
TEST(LogMessages, LoggedMessagesEqualPyulog) {
  const est::UlogSummary small = est::SummarizeUlogFile(kDataDir / "sample_log_small.ulg");
  EXPECT_EQ(FormatUlogMessagesText(small), ReadText(kDataDir / "sample_log_small_messages.txt"));

  const est::UlogSummary events = est::SummarizeUlogFile(kDataDir / "sample_px4_events.ulg");
  const auto ours = Lines(FormatUlogMessagesText(events));
  const auto reference = Lines(ReadText(kDataDir / "sample_px4_events_messages.txt"));
  ASSERT_GE(ours.size(), 8u);
  std::size_t at = 0;
  for (const std::string& line : ours) {
    while (at < reference.size() && reference[at] != line) ++at;
    ASSERT_LT(at, reference.size()) << "not in the reference (in order): " << line;
    ++at;
  }
}

// A log with what pyulog's -v, -m, ulog_params and tagged messages show:
// info-multiple values with a continued one and escapes, a perf_ info,
// parameters changed in flight at two data timestamps, defaults of both
// kinds, a plain and a tagged logged message.
est::UlogSummary ParamsLog(bool default_flag = true) {
  servobench::testing::UlogWriter w;
  w.Header(1'000'000).FlagBits(default_flag ? 1 : 0, 0);
  w.Format("t:uint64_t timestamp;float x;");
  w.InfoString("ver_hw", "TEST").Info("int32_t perf_x", servobench::testing::UlogWriter::Pod(std::int32_t{5}));
  w.InfoMultiple(false, "char[6] boot", "line1\n").InfoMultiple(true, "char[4] boot", "it's");
  w.InfoMultiple(false, "char[3] boot", "x\ty").InfoMultiple(false, "char[3] perf_top", "top");
  w.ParamFloat("MC_ROLL_P", 6.5f).ParamInt("SYS_AUTOSTART", 4001).ParamFloat("A_GAIN", 0.1f);
  w.DefaultParamFloat(1, "MC_ROLL_P", 6.5f).DefaultParamFloat(2, "MC_ROLL_P", 7.0f);
  const auto sample = [](std::uint64_t t) {
    return servobench::testing::UlogWriter::Pod(t) + servobench::testing::UlogWriter::Pod(1.0f);
  };
  w.Subscribe(0, 1, "t").Data(1, sample(2'000'000));
  w.Logging('6', 2'100'000, "plain").TaggedLogging('4', 7, 2'200'000, "tagged one");
  w.ParamFloat("MC_ROLL_P", 7.25f).Data(1, sample(3'000'000));
  w.ParamFloat("MC_ROLL_P", 8.0f).ParamInt("SYS_AUTOSTART", 4002);
  const std::string& b = w.bytes();
  est::UlogSummary s = est::SummarizeUlog(std::span(reinterpret_cast<const std::uint8_t*>(b.data()), b.size()));
  EXPECT_TRUE(s.parse.ok()) << s.parse.error;
  return s;
}

// pyulog info.py: -v shows perf_ info and str() of each key's list of lists.
TEST(LogInfo, VerboseShowsEveryInfoMultipleValueAsPyulog) {
  const std::string text = FormatUlogInfoText(ParamsLog(), /*verbose=*/true);
  EXPECT_NE(text.find("Info Messages:\n perf_x: 5\n ver_hw: TEST\n"), std::string::npos) << text;
  EXPECT_NE(text.find("Info Multiple Messages:\n boot: [['line1\\n', \"it's\"], ['x\\ty']]\n perf_top: [['top']]\n\n"),
            std::string::npos)
      << text;
  const std::string brief = FormatUlogInfoText(ParamsLog());
  EXPECT_EQ(brief.find("perf_x"), std::string::npos);
  EXPECT_NE(brief.find("Info Multiple Messages: [boot: 2], [perf_top: 1]\n"), std::string::npos) << brief;
}

// pyulog info.py -m KEY [-n]: "# KEY i:" then the values joined.
TEST(LogInfo, MessageOptionPrintsOneKeyAsPyulog) {
  const est::UlogSummary s = ParamsLog();
  Result<std::string> joined = FormatUlogInfoMultipleMessage(s, "boot", false);
  ASSERT_TRUE(joined.ok());
  EXPECT_EQ(*joined, "# boot 0:\nline1\nit's\n# boot 1:\nx\ty\n");
  Result<std::string> lines = FormatUlogInfoMultipleMessage(s, "boot", true);
  ASSERT_TRUE(lines.ok());
  EXPECT_EQ(*lines, "# boot 0:\nline1\n\nit's\n# boot 1:\nx\ty\n");
  Result<std::string> missing = FormatUlogInfoMultipleMessage(s, "nope", false);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().message, "no info-multiple message 'nope' in this log; it has: boot, perf_top");
}

// pyulog messages.py prints 'L' only; ours adds the tagged 'C' ones in log order, same format.
TEST(LogMessages, TaggedMessagesAppearInLogOrder) {
  EXPECT_EQ(FormatUlogMessagesText(ParamsLog()), "0:00:02 INFO: plain\n0:00:02 WARNING: tagged one\n");
}

std::string Params(const est::UlogSummary& s, LogParamsOptions o) {
  Result<std::string> text = FormatUlogParams(s, o);
  EXPECT_TRUE(text.ok()) << (text.ok() ? "" : text.error().message);
  return text.ok() ? *text : "";
}

// Expected texts written from pyulog's params.py for this log: sorted names,
// str() of int and float values, changes in file order.
TEST(LogParams, EveryFormatEqualsPyulog) {
  const est::UlogSummary s = ParamsLog();
  LogParamsOptions o;
  EXPECT_EQ(Params(s, o), "A_GAIN,0.10000000149011612\nMC_ROLL_P,6.5,7.25,8.0\nSYS_AUTOSTART,4001,4002\n");
  o.initial = true;
  EXPECT_EQ(Params(s, o), "A_GAIN,0.10000000149011612\nMC_ROLL_P,6.5\nSYS_AUTOSTART,4001\n");
  o = {};
  o.timestamps = true;
  o.delimiter = ";";
  EXPECT_EQ(Params(s, o),
            "A_GAIN;0.10000000149011612\ntimestamp;0\nMC_ROLL_P;6.5;7.25;8.0\ntimestamp;0;2000000;3000000\n"
            "SYS_AUTOSTART;4001;4002\ntimestamp;0;3000000\n");
  o = {};
  o.format = "octave";
  EXPECT_EQ(Params(s, o),
            "# name A_GAIN\n# type: scalar\n0.10000000149011612\n"
            "# name MC_ROLL_P\n# type: matrix\n# rows: 1\n# columns: 3\n6.5 7.25 8.0 \n"
            "# name SYS_AUTOSTART\n# type: matrix\n# rows: 1\n# columns: 2\n4001 4002 \n");
  o.format = "qgc";
  EXPECT_EQ(Params(s, o), "1\t1\tA_GAIN\t0.10000000149011612\t9\n1\t1\tMC_ROLL_P\t6.5\t9\n1\t1\tSYS_AUTOSTART\t4001\t6\n");
}

TEST(LogParams, DefaultsComeFromTheirOwnBitAndNeedTheFlag) {
  LogParamsOptions o;
  o.defaults = "system";
  EXPECT_EQ(Params(ParamsLog(), o), "MC_ROLL_P,6.5\n");
  o.defaults = "current_setup";
  EXPECT_EQ(Params(ParamsLog(), o), "MC_ROLL_P,7.0\n");
  Result<std::string> no_flag = FormatUlogParams(ParamsLog(/*default_flag=*/false), o);
  ASSERT_FALSE(no_flag.ok());
  EXPECT_NE(no_flag.error().message.find("no default parameters"), std::string::npos);
}

TEST(LogInfo, JsonCarriesTheParameters) {
  const nlohmann::json j = UlogInfoJson(ParamsLog())["parameters"];
  EXPECT_EQ(j["initial"]["SYS_AUTOSTART"], 4001);
  EXPECT_EQ(j["initial"]["MC_ROLL_P"], 6.5);
  ASSERT_EQ(j["changed"].size(), 3u);
  EXPECT_EQ(j["changed"][0]["timestamp_us"], 2'000'000);
  EXPECT_EQ(j["changed"][0]["value"], 7.25);
  EXPECT_EQ(j["changed"][2]["name"], "SYS_AUTOSTART");
  EXPECT_EQ(j["defaults"]["current_setup"]["MC_ROLL_P"], 7.0);
}

TEST(LogExportMapping, YamlOverridesTheDefaults) {
  const auto m = ParseUlogExportMappingYaml(R"(
rate_hz: 250
motor_order: [1, 0, 3, 2]
motors: {topic: actuator_outputs, multi_id: 1, fields: ["output[4]", "output[5]", "output[6]", "output[7]"], kind: pwm}
velocity: ~
thrust_n_per_unit: 35
torque_nm_per_unit: [1.5, 1.5, 0.4]
pwm_min_us: 1050
pwm_max_us: 1950
angular_velocity:
  - {topic: vehicle_angular_velocity, fields: ["xyz[0]", "xyz[1]", "xyz[2]"]}
  - {topic: sensor_gyro, multi_id: 2, fields: [x, y, z], scale: [1, 1, 1]}
)",
                                            "map.yaml");
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->rate_hz, 250);
  EXPECT_EQ(m->motor_order, (std::array<int, 4>{1, 0, 3, 2}));
  ASSERT_EQ(m->motors.size(), 1u);
  EXPECT_EQ(m->motors[0].kind, est::UlogMotorKind::kPwm);
  EXPECT_EQ(m->motors[0].signal.multi_id, 1);
  EXPECT_EQ(m->motors[0].signal.fields[3], "output[7]");
  EXPECT_TRUE(m->velocity.empty());
  EXPECT_FALSE(m->position.empty());  // untouched default
  EXPECT_EQ(m->thrust_n_per_unit, 35);
  EXPECT_EQ(m->torque_nm_per_unit[2], 0.4);
  EXPECT_EQ(m->pwm_min_us, 1050);
  ASSERT_EQ(m->angular_velocity.size(), 2u);
  EXPECT_EQ(m->angular_velocity[1].topic, "sensor_gyro");
  EXPECT_EQ(m->angular_velocity[1].multi_id, 2);
  EXPECT_TRUE(ParseUlogExportMappingYaml("", "empty.yaml"));
}

TEST(LogExportMapping, BadYamlNamesTheKey) {
  struct Case {
    const char* yaml;
    const char* expect;
  };
  for (const Case& c : {Case{"rate: 5", "map.yaml: rate: unknown key"},
                        Case{"motors: {topic: a, fields: [a, b, c, d], kind: rpm}", "motors.kind: must be normalized or pwm"},
                        Case{"attitude: {fields: [a, b, c, d]}", "attitude.topic: required"},
                        Case{"attitude: {topic: x, fields: [a, b]}", "attitude[0].fields: needs 4 field(s), got 2"},
                        Case{"rate_hz: fast", "rate_hz: must be a number"},
                        Case{"motor_order: [0, 1, 2, 7]", "motor_order[3]: must be an integer in [0, 3]"},
                        Case{"angular_velocity: ~", "angular_velocity: needs at least one topic"},
                        Case{"rate_hz: [1", "map.yaml: "}}) {
    const auto m = ParseUlogExportMappingYaml(c.yaml, "map.yaml");
    ASSERT_FALSE(m) << c.yaml;
    EXPECT_NE(m.error().message.find(c.expect), std::string::npos) << c.yaml << " -> " << m.error().message;
  }
}

// The exported CSV is a valid flight log: the reader takes it back with the
// same rows and the motor columns.
TEST(LogExport, WritesAFlightLogTheReaderAccepts) {
  const auto csv = std::filesystem::temp_directory_path() / "servobench_log_export_test.csv";
  LogExportOptions options;
  options.file = kDataDir / "sample_px4_events.ulg";
  options.csv = csv;
  options.rate_hz = 50.0;
  options.quiet = true;
  ASSERT_EQ(LogExportCommand(options), 0);
  const est::FlightLogRead read = est::ReadFlightLogCsv(csv);
  ASSERT_TRUE(read.log) << read.error;
  EXPECT_TRUE(read.log->columns.motor_u);
  EXPECT_TRUE(read.log->columns.velocity);
  EXPECT_NEAR(static_cast<double>(read.log->samples.size()), 31.0 * 50, 5.0);
  std::filesystem::remove(csv);

  options.file = kDataDir / "README.md";
  EXPECT_EQ(LogExportCommand(options), 2);
}

}  // namespace
}  // namespace servobench::client
