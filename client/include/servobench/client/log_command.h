// `servobench log info | messages | export`: PX4 ULog flight logs.
//
//   log info FILE.ulg [--json]            what pyulog's `ulog_info` prints (start time, duration,
//                                         dropouts, info messages, info-multiple counts, the topic
//                                         table), byte for byte; --json the same as one JSON object
//   log messages FILE.ulg                 the logged text messages ('L'), as pyulog's `ulog_messages`
//                                         prints them (without PX4 events)
//   log export FILE.ulg --csv OUT.csv [--mapping MAP.yaml] [--rate-hz R]
//                                         the signals identification needs, resampled onto one time
//                                         base, as servobench's flight-log CSV (estimation/ulog_export.h)
//
// The mapping YAML (parsed here, estimation/ takes the plain struct) names,
// per signal, the topic, multi instance and fields; see README.md "Flight
// logs" and ParseUlogExportMappingYaml.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "servobench/common/result.h"
#include "servobench/estimation/ulog.h"
#include "servobench/estimation/ulog_export.h"

namespace servobench::client {

// pyulog's ulog_info text (non-verbose).
[[nodiscard]] std::string FormatUlogInfoText(const estimation::UlogSummary& summary);
// The same content as JSON (plus msg ids, first/last timestamps, flags).
[[nodiscard]] nlohmann::json UlogInfoJson(const estimation::UlogSummary& summary);
// pyulog's ulog_messages text for the 'L' messages: "h:mm:ss LEVEL: message".
[[nodiscard]] std::string FormatUlogMessagesText(const estimation::UlogSummary& summary);

struct LogInfoOptions {
  std::filesystem::path file;
  bool json = false;
  bool allow_truncated = false;
};
// 0 on success, 2 when the file is not a readable ULog (message on stderr).
int LogInfoCommand(const LogInfoOptions& options);
int LogMessagesCommand(const LogInfoOptions& options);

// A mapping YAML over the defaults (UlogExportMapping{}): every key is
// optional; an unknown key, a wrong type or an invalid value is an error
// naming it ("mapping.yaml: motors.kind: must be normalized or pwm, got 'x'").
[[nodiscard]] Result<estimation::UlogExportMapping> ParseUlogExportMappingYaml(std::string_view text,
                                                                              std::string_view name);
[[nodiscard]] Result<estimation::UlogExportMapping> LoadUlogExportMapping(const std::filesystem::path& path);

struct LogExportOptions {
  std::filesystem::path file;
  std::filesystem::path csv;
  std::filesystem::path mapping;  // empty: the defaults
  std::optional<double> rate_hz;
  bool allow_truncated = false;
  bool quiet = false;
};
// 0 on success, 2 on bad input (file, mapping, missing topics), 1 when the CSV cannot be written.
int LogExportCommand(const LogExportOptions& options);

}  // namespace servobench::client
