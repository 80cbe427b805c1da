// `servobench log params`: the parameters of a ULog as pyulog's `ulog_params`
// prints them, and the same as JSON for `log info --json`. See log_command.h.
#include <cstdio>
#include <fstream>

#include "servobench/client/log_command.h"

namespace servobench::client {

namespace est = servobench::estimation;

namespace {

using ParamMap = std::map<std::string, est::UlogParamValue>;

// csv: "NAME,initial[,changed...]" per parameter; with timestamps a second
// line "timestamp,0[,t_us...]".
void AppendCsv(const est::UlogSummary& s, const ParamMap& params, const LogParamsOptions& o, std::string* out) {
  const std::string& d = o.delimiter;
  for (const auto& [name, value] : params) {
    *out += name + d + value.text;
    if (o.timestamps || !o.initial) {
      for (const est::UlogParameterChange& c : s.changed_parameters) {
        if (c.name == name) *out += d + c.value.text;
      }
    }
    *out += "\n";
    if (!o.timestamps) continue;
    *out += "timestamp" + d + "0";
    for (const est::UlogParameterChange& c : s.changed_parameters) {
      if (c.name == name) *out += d + std::to_string(c.timestamp_us);
    }
    *out += "\n";
  }
}

// octave: a scalar per parameter, or a 1 x N matrix with its changes.
void AppendOctave(const est::UlogSummary& s, const ParamMap& params, const LogParamsOptions& o, std::string* out) {
  for (const auto& [name, value] : params) {
    std::vector<std::string> values = {value.text};
    if (!o.initial) {
      for (const est::UlogParameterChange& c : s.changed_parameters) {
        if (c.name == name) values.push_back(c.value.text);
      }
    }
    *out += "# name " + name;
    if (values.size() > 1) {
      *out += "\n# type: matrix\n# rows: 1\n# columns: " + std::to_string(values.size()) + "\n";
      for (const std::string& v : values) *out += v + " ";
    } else {
      *out += "\n# type: scalar\n" + values[0];
    }
    *out += "\n";
  }
}

// qgc: QGroundControl's parameter file, "sys comp NAME value type" with
// MAV_PARAM_TYPE 9 (REAL32) or 6 (INT32), tab separated.
void AppendQgc(const ParamMap& params, std::string* out) {
  for (const auto& [name, value] : params) {
    *out += "1\t1\t" + name + "\t" + value.text + "\t" + (value.is_float ? "9" : "6") + "\n";
  }
}

nlohmann::json ParamMapJson(const ParamMap& params) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [name, value] : params) {
    if (value.is_float) {
      j[name] = value.value;
    } else {
      j[name] = static_cast<std::int64_t>(value.value);
    }
  }
  return j;
}

}  // namespace

Result<std::string> FormatUlogParams(const est::UlogSummary& s, const LogParamsOptions& options) {
  LogParamsOptions o = options;
  const ParamMap* params = &s.initial_parameters;
  if (!o.defaults.empty()) {
    if (o.defaults != "system" && o.defaults != "current_setup") {
      return Error("--default must be system or current_setup, got '" + o.defaults + "'");
    }
    if (!s.flags.has_default_parameters()) {
      return Error("the log has no default parameters (flag bit DEFAULT_PARAMETERS is not set)");
    }
    params = &s.default_parameters[o.defaults == "system" ? 0 : 1];
    o.initial = true;  // pyulog: --default implies --initial
  }
  std::string out;
  if (o.format == "csv") {
    AppendCsv(s, *params, o, &out);
  } else if (o.format == "octave") {
    AppendOctave(s, *params, o, &out);
  } else if (o.format == "qgc") {
    AppendQgc(*params, &out);
  } else {
    return Error("--format must be csv, octave or qgc, got '" + o.format + "'");
  }
  return out;
}

nlohmann::json UlogParametersJson(const est::UlogSummary& s) {
  nlohmann::json changed = nlohmann::json::array();
  for (const est::UlogParameterChange& c : s.changed_parameters) {
    nlohmann::json value = c.value.is_float ? nlohmann::json(c.value.value)
                                            : nlohmann::json(static_cast<std::int64_t>(c.value.value));
    changed.push_back({{"timestamp_us", c.timestamp_us}, {"name", c.name}, {"value", value}});
  }
  return {{"initial", ParamMapJson(s.initial_parameters)},
          {"changed", changed},
          {"defaults", {{"system", ParamMapJson(s.default_parameters[0])},
                        {"current_setup", ParamMapJson(s.default_parameters[1])}}}};
}

int LogParamsCommand(const LogParamsOptions& options) {
  auto summary = ReadUlogSummary(options.log);
  if (!summary) return 2;
  Result<std::string> text = FormatUlogParams(*summary, options);
  if (!text.ok()) {
    std::fprintf(stderr, "error: %s: %s\n", options.log.file.string().c_str(), text.error().message.c_str());
    return 2;
  }
  if (options.output.empty()) {
    std::fwrite(text->data(), 1, text->size(), stdout);
    return 0;
  }
  std::ofstream out(options.output, std::ios::binary);
  out << *text;
  if (!out.flush()) {
    std::fprintf(stderr, "error: %s: cannot write\n", options.output.string().c_str());
    return 1;
  }
  return 0;
}

}  // namespace servobench::client
