// `servobench log info | messages | params | export`: PX4 ULog flight logs.
//
//   log info FILE.ulg [--json]            what pyulog's `ulog_info` prints (start time, duration,
//                                         dropouts, info messages, info-multiple counts, the topic
//                                         table), byte for byte; --json the same as one JSON object
//   log info FILE.ulg -v | -m KEY [-n]    pyulog's verbose output / one info-multiple key's values
//   log messages FILE.ulg                 the logged text messages ('L' and tagged 'C'), as pyulog's
//                                         `ulog_messages` prints them (without PX4 events)
//   log params FILE.ulg [--format csv|octave|qgc] [--initial] [--timestamps] [--default system|current_setup]
//                                         the parameters, as pyulog's `ulog_params` prints them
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

// pyulog's ulog_info text; `verbose` is its -v (perf_ info messages shown,
// each info-multiple key with all its values as a Python list of lists).
[[nodiscard]] std::string FormatUlogInfoText(const estimation::UlogSummary& summary, bool verbose = false);
// pyulog's `ulog_info -m KEY [-n]`: "# KEY i:" and then the values of the
// i-th message of that key joined (with newlines when `newline`). A key the
// log does not have is an error that lists the keys it has.
[[nodiscard]] Result<std::string> FormatUlogInfoMultipleMessage(const estimation::UlogSummary& summary,
                                                                std::string_view key, bool newline);
// The same content as JSON (plus msg ids, first/last timestamps, flags,
// logged messages and the parameters: UlogParametersJson).
[[nodiscard]] nlohmann::json UlogInfoJson(const estimation::UlogSummary& summary);
// pyulog's ulog_messages text, "h:mm:ss LEVEL: message", for the logged
// ('L') and the tagged logged ('C') messages in log order.
[[nodiscard]] std::string FormatUlogMessagesText(const estimation::UlogSummary& summary);

struct LogInfoOptions {
  std::filesystem::path file;
  bool json = false;
  bool allow_truncated = false;
  bool verbose = false;
  std::string message;  // non-empty: print that info-multiple key's values (pyulog -m)
  bool newline = false;  // with `message`: one value per line (pyulog -n)
};
// Reads the whole log; on failure prints the error (naming the offset) on
// stderr and returns nullopt; a cut log with allow_truncated warns.
[[nodiscard]] std::optional<estimation::UlogSummary> ReadUlogSummary(const LogInfoOptions& options);
// 0 on success, 2 when the file is not a readable ULog (message on stderr).
int LogInfoCommand(const LogInfoOptions& options);
int LogMessagesCommand(const LogInfoOptions& options);

// `log params` (pyulog's ulog_params, same options and output).
struct LogParamsOptions {
  LogInfoOptions log;             // file, allow_truncated
  std::string format = "csv";     // csv | octave | qgc
  std::string delimiter = ",";    // csv
  bool initial = false;           // only the initial values, not the in-flight changes
  bool timestamps = false;        // csv: a "timestamp" line under each parameter
  std::string defaults;           // "", "system" or "current_setup": the log's defaults instead (implies initial)
  std::filesystem::path output;   // empty: stdout
};
// The parameters text: csv "NAME,initial[,changed...]" (sorted by name),
// octave "# name / # type: scalar|matrix", or qgc "1<TAB>1<TAB>NAME<TAB>value<TAB>9|6".
[[nodiscard]] Result<std::string> FormatUlogParams(const estimation::UlogSummary& summary,
                                                   const LogParamsOptions& options);
// {"initial": {NAME: value}, "changed": [{timestamp_us, name, value}],
//  "defaults": {"system": {...}, "current_setup": {...}}}; int32 parameters
// as integers, float ones as the exact double of the float.
[[nodiscard]] nlohmann::json UlogParametersJson(const estimation::UlogSummary& summary);
// 0 on success, 2 on a bad log or option, 1 when the output cannot be written.
int LogParamsCommand(const LogParamsOptions& options);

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
