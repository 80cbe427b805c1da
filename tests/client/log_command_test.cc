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
