// `servobench log info | messages | export`: see log_command.h.
#include "servobench/client/log_command.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include <unistd.h>

#include <yaml-cpp/yaml.h>

#include "servobench/client/identify_command.h"
#include "servobench/estimation/flight_log.h"

namespace servobench::client {

namespace est = servobench::estimation;

namespace {

// pyulog's "{:d}:{:02d}:{:02d}" of int(t_us / 1e6).
std::string HoursMinutesSeconds(double t_us) {
  const auto total = static_cast<long long>(t_us / 1e6);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", total / 3600, (total / 60) % 60, total % 60);
  return buf;
}

void Appendf(std::string* out, const char* fmt, auto... args) {
  char buf[512];
  const int n = std::snprintf(buf, sizeof buf, fmt, args...);
  if (n < 0) return;
  if (static_cast<std::size_t>(n) < sizeof buf) {
    out->append(buf, static_cast<std::size_t>(n));
    return;
  }
  std::string big(static_cast<std::size_t>(n) + 1, '\0');
  std::snprintf(big.data(), big.size(), fmt, args...);
  big.pop_back();
  *out += big;
}


// --- mapping YAML ------------------------------------------------------------

struct MappingError {
  std::string message;
};

[[noreturn]] void Bad(const std::string& path, const std::string& what) { throw MappingError{path + ": " + what}; }

void CheckKeys(const YAML::Node& node, const std::string& path, std::initializer_list<const char*> allowed) {
  if (!node.IsMap()) Bad(path, "must be a mapping");
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      Bad(path.empty() ? key : path + "." + key, "unknown key (known: " + list + ")");
    }
  }
}

double Number(const YAML::Node& node, const std::string& path) {
  if (!node.IsScalar()) Bad(path, "must be a number");
  try {
    return node.as<double>();
  } catch (const YAML::Exception&) {
    Bad(path, "must be a number, got '" + node.Scalar() + "'");
  }
}

est::UlogSignalSource Source(const YAML::Node& node, const std::string& path, bool motors, est::UlogMotorKind* kind) {
  if (motors) {
    CheckKeys(node, path, {"topic", "multi_id", "fields", "scale", "kind"});
  } else {
    CheckKeys(node, path, {"topic", "multi_id", "fields", "scale"});
  }
  est::UlogSignalSource s;
  if (!node["topic"] || !node["topic"].IsScalar()) Bad(path + ".topic", "required (the topic name)");
  s.topic = node["topic"].as<std::string>();
  if (node["multi_id"]) {
    const double m = Number(node["multi_id"], path + ".multi_id");
    if (!(m >= 0 && m <= 255 && m == std::floor(m))) Bad(path + ".multi_id", "must be an integer in [0, 255]");
    s.multi_id = static_cast<std::uint8_t>(m);
  }
  if (!node["fields"] || !node["fields"].IsSequence()) {
    Bad(path + ".fields", "required: a list of field names, e.g. [\"xyz[0]\", \"xyz[1]\", \"xyz[2]\"]");
  }
  for (std::size_t i = 0; i < node["fields"].size(); ++i) {
    if (!node["fields"][i].IsScalar()) Bad(path + ".fields[" + std::to_string(i) + "]", "must be a field name");
    s.fields.push_back(node["fields"][i].as<std::string>());
  }
  if (node["scale"]) {
    if (!node["scale"].IsSequence()) Bad(path + ".scale", "must be a list of numbers, one per field");
    for (std::size_t i = 0; i < node["scale"].size(); ++i) {
      s.scale.push_back(Number(node["scale"][i], path + ".scale[" + std::to_string(i) + "]"));
    }
  }
  if (motors) {
    *kind = est::UlogMotorKind::kNormalized;
    if (node["kind"]) {
      const std::string k = node["kind"].as<std::string>();
      if (k == "pwm") {
        *kind = est::UlogMotorKind::kPwm;
      } else if (k != "normalized") {
        Bad(path + ".kind", "must be normalized or pwm, got '" + k + "'");
      }
    }
  }
  return s;
}

// A signal: one source (a mapping), candidates (a list), or null (none).
template <typename Out>
void Signal(const YAML::Node& root, const char* key, Out* out, bool motors) {
  const YAML::Node node = root[key];
  if (!node) return;
  out->clear();
  if (node.IsNull()) return;
  auto one = [&](const YAML::Node& n, const std::string& path) {
    est::UlogMotorKind kind = est::UlogMotorKind::kNormalized;
    est::UlogSignalSource s = Source(n, path, motors, &kind);
    if constexpr (std::is_same_v<typename Out::value_type, est::UlogMotorSource>) {
      out->push_back({s, kind});
    } else {
      out->push_back(s);
    }
  };
  if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) one(node[i], std::string(key) + "[" + std::to_string(i) + "]");
  } else {
    one(node, key);
  }
}

void PrintProgress(std::uint64_t done, std::uint64_t total) {
  std::fprintf(stderr, "\r  reading %.0f / %.0f MB (%.0f%%)", static_cast<double>(done) / 1e6,
               static_cast<double>(total) / 1e6, total > 0 ? 100.0 * static_cast<double>(done) / static_cast<double>(total) : 100.0);
  if (done >= total) std::fprintf(stderr, "\r\033[K");
}

}  // namespace

std::optional<est::UlogSummary> ReadUlogSummary(const LogInfoOptions& options) {
  est::UlogParseOptions parse;
  parse.allow_truncated_end = options.allow_truncated;
  est::UlogSummary summary = est::SummarizeUlogFile(options.file, parse);
  if (!summary.parse.ok()) {
    std::fprintf(stderr, "error: %s\n", summary.parse.error.c_str());
    if (summary.parse.error.find("truncated file") != std::string::npos) {
      std::fprintf(stderr, "       (--allow-truncated reads everything before the cut)\n");
    }
    return std::nullopt;
  }
  if (summary.parse.status == est::UlogParseStatus::kTruncated) {
    std::fprintf(stderr, "warning: %s; everything before the cut is shown\n", summary.parse.error.c_str());
  }
  return summary;
}

namespace {

// pyulog -v: str() of the list of lists, i.e. repr() of each value.
std::string PythonListRepr(const std::vector<std::vector<est::UlogInfoValue>>& messages) {
  std::string out = "[";
  for (std::size_t m = 0; m < messages.size(); ++m) {
    out += m == 0 ? "[" : ", [";
    for (std::size_t v = 0; v < messages[m].size(); ++v) {
      if (v > 0) out += ", ";
      const est::UlogInfoValue& value = messages[m][v];
      out += value.text ? est::PythonStrRepr(value.value) : value.value;
    }
    out += "]";
  }
  return out + "]";
}

void AppendInfoMultiple(const est::UlogSummary& s, bool verbose, std::string* out) {
  if (s.info_multiple.empty()) return;
  if (verbose) {
    *out += "Info Multiple Messages:\n";
    for (const auto& [key, messages] : s.info_multiple) *out += " " + key + ": " + PythonListRepr(messages) + "\n";
    return;
  }
  *out += "Info Multiple Messages: ";
  bool first = true;
  for (const auto& [key, messages] : s.info_multiple) {
    if (!first) *out += ", ";
    first = false;
    *out += "[" + key + ": " + std::to_string(messages.size()) + "]";
  }
  *out += "\n";
}

}  // namespace

std::string FormatUlogInfoText(const est::UlogSummary& s, bool verbose) {
  std::string out;
  const double start = static_cast<double>(s.header.start_timestamp_us);
  const double duration = static_cast<double>(s.last_timestamp_us - s.header.start_timestamp_us);
  out += "Logging start time: " + HoursMinutesSeconds(start) + ", duration: " + HoursMinutesSeconds(duration) + "\n";
  if (s.dropouts_ms.empty()) {
    out += "No Dropouts\n";
  } else {
    std::uint64_t sum = 0;
    std::uint16_t max = 0;
    for (std::uint16_t d : s.dropouts_ms) {
      sum += d;
      max = std::max(max, d);
    }
    Appendf(&out, "Dropouts: count: %zu, total duration: %.1f s, max: %u ms, mean: %lld ms\n", s.dropouts_ms.size(),
            static_cast<double>(sum) / 1000.0, static_cast<unsigned>(max),
            static_cast<long long>(static_cast<double>(sum) / static_cast<double>(s.dropouts_ms.size())));
  }
  out += "Info Messages:\n";
  for (const auto& [key, value] : s.info) {
    if (!verbose && key.rfind("perf_", 0) == 0) continue;
    out += " " + key + ": " + value + "\n";
  }
  AppendInfoMultiple(s, verbose, &out);
  out += "\n";
  Appendf(&out, "%-41s %-7s, %-10s\n", "Name (multi id, message size in bytes)", "number of data points", "total bytes");
  for (const est::UlogTopicSummary& t : s.topics) {
    const std::string name_id =
        t.name + " (" + std::to_string(t.multi_id) + ", " + std::to_string(t.message_size_bytes) + ")";
    Appendf(&out, " %-40s %7llu %10llu\n", name_id.c_str(), static_cast<unsigned long long>(t.data_points),
            static_cast<unsigned long long>(t.data_points * t.message_size_bytes));
  }
  return out;
}

Result<std::string> FormatUlogInfoMultipleMessage(const est::UlogSummary& s, std::string_view key, bool newline) {
  const auto it = s.info_multiple.find(std::string(key));
  if (it == s.info_multiple.end()) {
    std::string known;
    for (const auto& [k, messages] : s.info_multiple) known += (known.empty() ? "" : ", ") + k;
    return Error("no info-multiple message '" + std::string(key) + "' in this log" +
                 (known.empty() ? std::string(" (it has none)") : "; it has: " + known));
  }
  std::string out;
  for (std::size_t i = 0; i < it->second.size(); ++i) {
    out += "# " + it->first + " " + std::to_string(i) + ":\n";
    for (std::size_t v = 0; v < it->second[i].size(); ++v) {
      if (newline && v > 0) out += "\n";
      out += it->second[i][v].value;
    }
    out += "\n";
  }
  return out;
}

nlohmann::json UlogInfoJson(const est::UlogSummary& s) {
  nlohmann::json j;
  j["version"] = s.header.version;
  j["start_timestamp_us"] = s.header.start_timestamp_us;
  j["last_timestamp_us"] = s.last_timestamp_us;
  j["duration_s"] = static_cast<double>(s.last_timestamp_us - s.header.start_timestamp_us) * 1e-6;
  std::uint64_t sum = 0;
  std::uint16_t max = 0;
  for (std::uint16_t d : s.dropouts_ms) {
    sum += d;
    max = std::max(max, d);
  }
  j["dropouts"] = {{"count", s.dropouts_ms.size()},
                   {"total_duration_s", static_cast<double>(sum) / 1000.0},
                   {"max_ms", max},
                   {"mean_ms", s.dropouts_ms.empty() ? 0.0 : static_cast<double>(sum) / static_cast<double>(s.dropouts_ms.size())},
                   {"durations_ms", s.dropouts_ms}};
  nlohmann::json info = nlohmann::json::object();
  for (const auto& [k, v] : s.info) info[k] = v;
  j["info"] = info;
  nlohmann::json multiple = nlohmann::json::object();
  for (const auto& [k, v] : s.info_multiple) multiple[k] = v.size();
  j["info_multiple"] = multiple;
  j["parameters"] = UlogParametersJson(s);
  std::map<std::string, double> numeric;
  for (const auto& [name, value] : s.initial_parameters) numeric[name] = value.value;
  const est::Px4Geometry geometry = est::GeometryFromPx4Parameters(numeric);
  j["geometry"] = {{"source", geometry.note}};
  if (geometry.geometry) j["geometry"]["rotors"] = GeometryJson(*geometry.geometry);
  j["flags"] = {{"compat_flags", s.flags.compat_flags},
                {"incompat_flags", s.flags.incompat_flags},
                {"appended_offsets", s.flags.appended_offsets}};
  nlohmann::json topics = nlohmann::json::array();
  for (const est::UlogTopicSummary& t : s.topics) {
    topics.push_back({{"name", t.name},
                      {"multi_id", t.multi_id},
                      {"msg_id", t.msg_id},
                      {"message_size_bytes", t.message_size_bytes},
                      {"data_points", t.data_points},
                      {"total_bytes", t.data_points * t.message_size_bytes},
                      {"first_timestamp_us", t.first_timestamp_us},
                      {"last_timestamp_us", t.last_timestamp_us}});
  }
  j["topics"] = topics;
  nlohmann::json messages = nlohmann::json::array();
  for (const est::UlogLogging& m : s.logged_messages) {
    // Kept as bytes; dump with error_handler_t::replace for non-UTF-8 text.
    nlohmann::json e = {{"timestamp_us", m.timestamp_us},
                        {"level", std::string(est::UlogLogLevelName(m.log_level))},
                        {"message", m.message}};
    if (m.tagged) e["tag"] = m.tag;
    messages.push_back(e);
  }
  j["logged_messages"] = messages;
  j["parse"] = {{"status", s.parse.status == est::UlogParseStatus::kOk ? "ok" : "truncated"},
                {"bytes", s.parse.bytes},
                {"messages", s.parse.messages},
                {"data_messages", s.parse.data_messages},
                {"unknown_messages", s.parse.unknown_messages}};
  if (!s.parse.error.empty()) j["parse"]["error"] = s.parse.error;
  return j;
}

std::string FormatUlogMessagesText(const est::UlogSummary& s) {
  std::string out;
  // PX4 also emits each event as a string ending in a tab; pyulog shows the
  // event instead and drops the string (events themselves are not decoded here).
  auto sys = s.info.find("sys_name");
  const bool px4 = sys != s.info.end() && sys->second == "PX4";
  for (const est::UlogLogging& m : s.logged_messages) {
    if (px4 && !m.message.empty() && m.message.back() == '\t') continue;
    out += HoursMinutesSeconds(static_cast<double>(m.timestamp_us)) + " " +
           std::string(est::UlogLogLevelName(m.log_level)) + ": " + m.message + "\n";
  }
  return out;
}

int LogInfoCommand(const LogInfoOptions& options) {
  auto summary = ReadUlogSummary(options);
  if (!summary) return 2;
  if (!options.message.empty()) {
    Result<std::string> text = FormatUlogInfoMultipleMessage(*summary, options.message, options.newline);
    if (!text.ok()) {
      std::fprintf(stderr, "error: %s: %s\n", options.file.string().c_str(), text.error().message.c_str());
      return 2;
    }
    std::fwrite(text->data(), 1, text->size(), stdout);
    return 0;
  }
  if (options.json) {
    std::string text = UlogInfoJson(*summary).dump(2, ' ', false, nlohmann::json::error_handler_t::replace);
    std::fwrite(text.data(), 1, text.size(), stdout);
    std::fputc('\n', stdout);
  } else {
    const std::string text = FormatUlogInfoText(*summary, options.verbose);
    std::fwrite(text.data(), 1, text.size(), stdout);
  }
  return 0;
}

int LogMessagesCommand(const LogInfoOptions& options) {
  auto summary = ReadUlogSummary(options);
  if (!summary) return 2;
  const std::string text = FormatUlogMessagesText(*summary);
  std::fwrite(text.data(), 1, text.size(), stdout);
  return 0;
}

namespace {

void ReadTorqueUnits(const YAML::Node& t, est::UlogExportMapping& m) {
  if (t.IsScalar()) {
    m.torque_nm_per_unit.fill(Number(t, "torque_nm_per_unit"));
  } else if (t.IsSequence() && t.size() == 3) {
    for (std::size_t i = 0; i < 3; ++i) {
      m.torque_nm_per_unit[i] = Number(t[i], "torque_nm_per_unit[" + std::to_string(i) + "]");
    }
  } else {
    Bad("torque_nm_per_unit", "must be a number or a list of 3 numbers (x, y, z)");
  }
}

void ReadMotorOrder(const YAML::Node& o, est::UlogExportMapping& m) {
  if (!o.IsSequence() || o.size() != 4) Bad("motor_order", "must be a list of 4 PX4 motor indices (0-based)");
  for (std::size_t i = 0; i < 4; ++i) {
    const double v = Number(o[i], "motor_order[" + std::to_string(i) + "]");
    if (!(v >= 0 && v <= 3 && v == std::floor(v))) {
      Bad("motor_order[" + std::to_string(i) + "]", "must be an integer in [0, 3]");
    }
    m.motor_order[i] = static_cast<int>(v);
  }
}

// The keys of a mapping document over m's values; throws MappingError or YAML::Exception.
void ReadMapping(const YAML::Node& root, est::UlogExportMapping& m) {
  CheckKeys(root, "", {"angular_velocity", "specific_force", "attitude", "velocity", "position", "motors", "thrust",
                       "torque", "land_detected", "thrust_n_per_unit", "torque_nm_per_unit", "motor_order", "pwm_min_us",
                       "pwm_max_us", "rate_hz", "max_gap_s", "max_hold_s", "convert_frames"});
  Signal(root, "angular_velocity", &m.angular_velocity, false);
  Signal(root, "specific_force", &m.specific_force, false);
  Signal(root, "attitude", &m.attitude, false);
  Signal(root, "velocity", &m.velocity, false);
  Signal(root, "position", &m.position, false);
  Signal(root, "motors", &m.motors, true);
  Signal(root, "thrust", &m.thrust, false);
  Signal(root, "torque", &m.torque, false);
  Signal(root, "land_detected", &m.land_detected, false);
  if (root["thrust_n_per_unit"]) m.thrust_n_per_unit = Number(root["thrust_n_per_unit"], "thrust_n_per_unit");
  if (const YAML::Node t = root["torque_nm_per_unit"]) ReadTorqueUnits(t, m);
  if (const YAML::Node o = root["motor_order"]) ReadMotorOrder(o, m);
  if (root["pwm_min_us"]) m.pwm_min_us = Number(root["pwm_min_us"], "pwm_min_us");
  if (root["pwm_max_us"]) m.pwm_max_us = Number(root["pwm_max_us"], "pwm_max_us");
  if (root["rate_hz"]) m.rate_hz = Number(root["rate_hz"], "rate_hz");
  if (root["max_gap_s"]) m.max_gap_s = Number(root["max_gap_s"], "max_gap_s");
  if (root["max_hold_s"]) m.max_hold_s = Number(root["max_hold_s"], "max_hold_s");
  if (const YAML::Node c = root["convert_frames"]) {
    try {
      m.convert_frames = c.as<bool>();
    } catch (const YAML::Exception&) {
      Bad("convert_frames", "must be true or false");
    }
  }
}

}  // namespace

Result<est::UlogExportMapping> ParseUlogExportMappingYaml(std::string_view text, std::string_view name) {
  est::UlogExportMapping m;
  try {
    const YAML::Node root = YAML::Load(std::string(text));
    if (!root || root.IsNull()) return m;  // empty file: the defaults
    ReadMapping(root, m);
  } catch (const MappingError& e) {
    return Error(std::string(name) + ": " + e.message);
  } catch (const YAML::Exception& e) {
    return Error(std::string(name) + ": " + e.what());
  }
  if (Status invalid = m.Validate(); !invalid) return Error(std::string(name) + ": " + invalid.error().message);
  return m;
}

Result<est::UlogExportMapping> LoadUlogExportMapping(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return Error(path.string() + ": cannot read the file");
  std::stringstream text;
  text << in.rdbuf();
  return ParseUlogExportMappingYaml(text.str(), path.string());
}

int LogExportCommand(const LogExportOptions& options) {
  est::UlogExportMapping mapping;
  if (!options.mapping.empty()) {
    auto loaded = LoadUlogExportMapping(options.mapping);
    if (!loaded) {
      std::fprintf(stderr, "error: --mapping %s\n", loaded.error().message.c_str());
      return 2;
    }
    mapping = *loaded;
  }
  if (options.rate_hz) mapping.rate_hz = *options.rate_hz;
  est::UlogParseOptions parse;
  parse.allow_truncated_end = options.allow_truncated;
  if (!options.quiet && isatty(STDERR_FILENO)) parse.progress = PrintProgress;
  est::UlogExportReport report;
  auto log = est::ExportUlog(options.file, mapping, &report, parse);
  if (!log) {
    std::fprintf(stderr, "error: %s\n", log.error().message.c_str());
    return 2;
  }
  if (Status write_error = est::WriteFlightLogCsv(*log, options.csv); !write_error) {
    std::fprintf(stderr, "error: %s\n", write_error.error().message.c_str());
    return 1;
  }
  // The rotor geometry next to the CSV, for `identify --geometry` (identify FILE.ulg reads it itself).
  std::filesystem::path geometry_file = options.csv;
  geometry_file.replace_extension(".geometry.yaml");
  if (report.geometry) {
    std::ofstream g(geometry_file);
    g << GeometryYaml(*report.geometry, options.file.filename().string() + ": " + report.geometry_note);
    if (!g.flush()) {
      std::fprintf(stderr, "error: %s: cannot write\n", geometry_file.string().c_str());
      return 1;
    }
  }
  if (!options.quiet) {
    std::printf("%s -> %s: %zu rows at %g Hz over log time [%.3f, %.3f] s (%.3f s)\n", options.file.string().c_str(),
                options.csv.string().c_str(), report.ticks, mapping.rate_hz, report.t0_log_s, report.t1_log_s,
                report.t1_log_s - report.t0_log_s);
    auto line = [](const char* what, const std::string& source, const char* how) {
      if (!source.empty()) std::printf("  %-17s %s  (%s)\n", what, source.c_str(), how);
    };
    line("angular velocity", report.angular_velocity, "linear, FRD -> FLU");
    line("specific force", report.specific_force, "linear, FRD -> FLU");
    line("attitude", report.attitude, "slerp, NED/FRD -> NWU/FLU");
    line("velocity", report.velocity, "linear, NED -> NWU");
    line("position", report.position, "linear, NED -> NWU");
    line("motors", report.motors, "hold, -> motor<i>_u");
    line("thrust", report.thrust, "hold, -> thrust_cmd_n");
    line("torque", report.torque, "hold, FRD -> FLU, -> tau_*_cmd_nm");
    line("ground contact", report.land_detected, "hold from each change, -> on_ground");
    if (!report.motors.empty() && report.pwm_max_us[0] > 0) {
      std::printf("  PWM range (us)    ");
      for (int j = 0; j < 4; ++j) std::printf(" m%d %g-%g", j + 1, report.pwm_min_us[static_cast<std::size_t>(j)], report.pwm_max_us[static_cast<std::size_t>(j)]);
      std::printf("\n");
    }
    if (report.dropped_gap + report.dropped_hold + report.dropped_nonfinite > 0) {
      std::printf("  dropped ticks     %zu (gap > %g s), %zu (command older than %g s), %zu (non-finite)\n",
                  report.dropped_gap, mapping.max_gap_s, report.dropped_hold, mapping.max_hold_s,
                  report.dropped_nonfinite);
    }
    for (const std::string& note : report.notes) std::printf("  note: %s\n", note.c_str());
    if (report.geometry) {
      std::printf("  rotor geometry    %s -> %s\n", report.geometry_note.c_str(), geometry_file.string().c_str());
    } else {
      std::printf("  rotor geometry    not written: %s\n", report.geometry_note.c_str());
    }
  }
  return 0;
}

}  // namespace servobench::client
