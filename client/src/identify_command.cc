#include "servobench/client/identify_command.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/motor_fit.h"
#include "servobench/estimation/ulog_export.h"

namespace servobench::client {
namespace {

namespace se = servobench::estimation;
namespace fs = std::filesystem;
using nlohmann::json;

std::string Shortest(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

void EmitYaml(YAML::Emitter& out, const json& j, bool flow) {
  if (j.is_object()) {
    if (flow) out << YAML::Flow;
    out << YAML::BeginMap;
    for (const auto& [key, value] : j.items()) {
      out << YAML::Key << key << YAML::Value;
      // Small leaves inline: parameters and number lists.
      const bool leaf_map = value.is_object() && std::all_of(value.begin(), value.end(), [](const json& x) {
                              return x.is_primitive();
                            });
      EmitYaml(out, value, flow || (leaf_map && key != "rotors" && value.size() <= 6));
    }
    out << YAML::EndMap;
  } else if (j.is_array()) {
    out << YAML::Flow << YAML::BeginSeq;
    for (const auto& x : j) EmitYaml(out, x, true);
    out << YAML::EndSeq;
  } else if (j.is_number_float()) {
    out << Shortest(j.get<double>());
  } else if (j.is_number()) {
    out << j.dump();
  } else if (j.is_boolean()) {
    out << (j.get<bool>() ? "true" : "false");
  } else if (j.is_null()) {
    out << YAML::Null;
  } else {
    out << YAML::DoubleQuoted << j.get<std::string>();
  }
}

json Quality(const se::FitQuality& q) {
  return {{"segment_s", {q.start_s, q.end_s}},
          {"rows", q.rows},
          {"windows", q.windows},
          {"rms_specific_force_mps2", q.rms_specific_force_mps2},
          {"r2_specific_force", q.r2_specific_force},
          {"rms_angular_accel_radps2", q.rms_angular_accel_radps2},
          {"r2_angular_accel", q.r2_angular_accel}};
}

// JSON cannot hold NaN/inf: null there.
json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

Result<se::TimeInterval> ParseWindow(std::string_view text) {
  const auto fail = [&] {
    return Error("--window " + std::string(text) + ": must be T0:T1, two times in seconds of the log's t_s with T0 < T1");
  };
  const std::size_t colon = text.find(':');
  if (colon == std::string_view::npos) return fail();
  se::TimeInterval w;
  const std::string_view a = text.substr(0, colon), b = text.substr(colon + 1);
  const auto ra = std::from_chars(a.data(), a.data() + a.size(), w.start_s);
  const auto rb = std::from_chars(b.data(), b.data() + b.size(), w.end_s);
  if (a.empty() || b.empty() || ra.ec != std::errc() || ra.ptr != a.data() + a.size() || rb.ec != std::errc() ||
      rb.ptr != b.data() + b.size() || !std::isfinite(w.start_s) || !std::isfinite(w.end_s) || !(w.end_s > w.start_s)) {
    return fail();
  }
  return w;
}

json GeometryJson(const se::RotorGeometry& g) {
  json out = {{"yaw_moment_per_thrust_m", g.yaw_moment_per_thrust_m}};
  if (g.layout == se::RotorLayout::kList) {
    out["list"] = json::array();
    for (std::size_t i = 0; i < 4; ++i) {
      json rotor = {{"position_m", {g.positions_m[i].x(), g.positions_m[i].y(), g.positions_m[i].z()}},
                    {"spin", g.spin[i] > 0 ? "cw" : "ccw"}};
      if (g.rotor_yaw_moment_per_thrust_m[i]) rotor["yaw_moment_per_thrust_m"] = *g.rotor_yaw_moment_per_thrust_m[i];
      if (g.rotor_max_thrust_n[i]) rotor["max_thrust_n"] = *g.rotor_max_thrust_n[i];
      out["list"].push_back(rotor);
    }
  } else {
    out["layout"] = g.layout == se::RotorLayout::kX ? "x" : "plus";
    out["arm_length_m"] = g.arm_length_m;
  }
  return out;
}

namespace {

// One rotor of `list:`: {position_m: [x, y, z], spin: cw|ccw, yaw_moment_per_thrust_m: c_i, max_thrust_n: f}
// (the scenario's rotors.list[j] keys); its c_i, or NaN when it gives none.
Result<double> ReadListRotor(const YAML::Node& node, const std::string& where, se::RotorGeometry& g, std::size_t i) {
  if (!node.IsMap()) return Error(where + ": must be a map {position_m: [x, y, z], spin: cw|ccw, yaw_moment_per_thrust_m: c}");
  double c = std::nan("");
  g.rotor_yaw_moment_per_thrust_m[i].reset();
  g.rotor_max_thrust_n[i].reset();
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (key == "position_m") {
      if (!kv.second.IsSequence() || kv.second.size() != 3) return Error(where + ".position_m: must be [x, y, z] (m, body FLU)");
      for (int a = 0; a < 3; ++a) g.positions_m[i][a] = kv.second[static_cast<std::size_t>(a)].as<double>();
    } else if (key == "spin") {
      const std::string v = kv.second.as<std::string>();
      if (v != "cw" && v != "ccw") return Error(where + ".spin: must be cw or ccw (seen from above), got '" + v + "'");
      g.spin[i] = v == "cw" ? 1.0 : -1.0;
    } else if (key == "yaw_moment_per_thrust_m") {
      c = kv.second.as<double>();
      g.rotor_yaw_moment_per_thrust_m[i] = c;
    } else if (key == "max_thrust_n") {
      g.rotor_max_thrust_n[i] = kv.second.as<double>();  // checked by Validate; the fit does not use it
    } else if (key != "min_thrust_n") {
      return Error(where + "." + key +
                   ": unknown key (accepted: position_m, spin, yaw_moment_per_thrust_m, max_thrust_n)");
    }
  }
  if (!node["position_m"] || !node["spin"]) return Error(where + ": needs position_m and spin");
  return c;
}

// `list:` of exactly 4 rotors; the common c is their mean when they give
// one and the file gives no common value (the fit scales the common c and
// keeps the rotors' ratios c_i / c).
Status ReadRotorList(const YAML::Node& list, const std::string& prefix, bool common_given, se::RotorGeometry& g) {
  if (!list.IsSequence() || list.size() != 4) {
    return Error(prefix + "list: must be a list of 4 rotors (identification models quadrotors), got " +
                 std::to_string(list.IsSequence() ? list.size() : 0));
  }
  g.layout = se::RotorLayout::kList;
  double c_sum = 0.0;
  int c_count = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    Result<double> c = ReadListRotor(list[i], prefix + "list[" + std::to_string(i) + "]", g, i);
    if (!c) return c.error();
    if (!std::isnan(*c)) {
      c_sum += *c;
      ++c_count;
    }
  }
  if (c_count > 0 && !common_given) g.yaw_moment_per_thrust_m = c_sum / c_count;
  return {};
}

}  // namespace

Result<se::RotorGeometry> ReadGeometryFile(const fs::path& path) {
  se::RotorGeometry g;
  auto fail = [&](const std::string& message) -> Result<se::RotorGeometry> {
    return Error("--geometry " + path.string() + ": " + message);
  };
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    return fail(e.what());
  }
  if (!root.IsMap()) return fail("must be a map with the scenario's rotor keys (layout, arm_length_m, yaw_moment_per_thrust_m, list)");
  YAML::Node rotors = root["rotors"] ? root["rotors"] : root;
  const std::string prefix = root["rotors"] ? "rotors." : "";
  if (!rotors.IsMap()) return fail(prefix + ": must be a map");
  static const std::set<std::string> kIgnored = {"time_constant_s", "min_thrust_n", "max_thrust_n", "thrust_scale",
                                                 "thrust_offset_n", "source"};
  try {
    for (const auto& kv : rotors) {
      const std::string key = kv.first.as<std::string>();
      if (key == "layout") {
        const std::string v = kv.second.as<std::string>();
        if (v == "x") g.layout = se::RotorLayout::kX;
        else if (v == "plus" || v == "+") g.layout = se::RotorLayout::kPlus;
        else return fail(prefix + "layout: must be x or plus (or give list:), got '" + v + "'");
      } else if (key == "arm_length_m") {
        g.arm_length_m = kv.second.as<double>();
      } else if (key == "yaw_moment_per_thrust_m") {
        g.yaw_moment_per_thrust_m = kv.second.as<double>();
      } else if (key == "list") {
        continue;  // read below, after the common c
      } else if (!kIgnored.count(key) && !(prefix.empty() && key == "rotors")) {
        return fail(prefix + key + ": unknown key (accepted: layout, arm_length_m, yaw_moment_per_thrust_m, list)");
      }
    }
    if (rotors["list"]) {
      if (rotors["layout"]) return fail(prefix + "list: give either layout or list, not both");
      if (Status list = ReadRotorList(rotors["list"], prefix, static_cast<bool>(rotors["yaw_moment_per_thrust_m"]), g); !list) return fail(list.error().message);
    }
  } catch (const YAML::Exception& e) {
    return fail(prefix + ": " + e.what());
  }
  if (Status err = g.Validate(prefix); !err) return fail(err.error().message);
  return g;
}

std::string GeometryYaml(const se::RotorGeometry& g, std::string_view source) {
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "rotors" << YAML::Value << YAML::BeginMap;
  if (!source.empty()) out << YAML::Key << "source" << YAML::Value << std::string(source);
  if (g.layout == se::RotorLayout::kList) {
    out << YAML::Key << "list" << YAML::Value << YAML::BeginSeq;
    for (std::size_t i = 0; i < 4; ++i) {
      out << YAML::Flow << YAML::BeginMap << YAML::Key << "position_m" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (int a = 0; a < 3; ++a) out << Shortest(g.positions_m[i][a]);
      out << YAML::EndSeq << YAML::Key << "spin" << YAML::Value << (g.spin[i] > 0 ? "cw" : "ccw");
      if (g.rotor_yaw_moment_per_thrust_m[i])
        out << YAML::Key << "yaw_moment_per_thrust_m" << YAML::Value << Shortest(*g.rotor_yaw_moment_per_thrust_m[i]);
      if (g.rotor_max_thrust_n[i])
        out << YAML::Key << "max_thrust_n" << YAML::Value << Shortest(*g.rotor_max_thrust_n[i]);
      out << YAML::EndMap;
    }
    out << YAML::EndSeq;
  } else {
    out << YAML::Key << "layout" << YAML::Value << (g.layout == se::RotorLayout::kX ? "x" : "plus");
    out << YAML::Key << "arm_length_m" << YAML::Value << Shortest(g.arm_length_m);
  }
  out << YAML::Key << "yaw_moment_per_thrust_m" << YAML::Value << Shortest(g.yaw_moment_per_thrust_m);
  out << YAML::EndMap << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

json IdentifiedModelJson(const se::IdentificationResult& r, const se::IdentificationOptions& options,
                         const std::string& log_name) {
  json model;
  model["description"] = "identified by servobench identify from " + log_name;
  model["mass_kg"] = options.mass_kg;
  model["inertia_kgm2"] = {r.at(se::ParameterId::kInertiaX).value, r.at(se::ParameterId::kInertiaY).value,
                           r.at(se::ParameterId::kInertiaZ).value};
  json rotors = json::object();
  if (r.actuator != se::ActuatorSignal::kMotorThrottle) {
    rotors["thrust_scale"] = r.at(se::ParameterId::kThrustScale).value;
    rotors["thrust_offset_n"] = r.at(se::ParameterId::kThrustOffset).value;
  }
  if (r.at(se::ParameterId::kTimeConstant).identifiable)
    rotors["time_constant_s"] = r.at(se::ParameterId::kTimeConstant).value;
  if (r.at(se::ParameterId::kYawMomentPerThrust).identifiable)
    rotors["yaw_moment_per_thrust_m"] = r.at(se::ParameterId::kYawMomentPerThrust).value;
  if (!rotors.empty()) model["rotors"] = rotors;

  json id;
  id["log"] = log_name;
  id["status"] = std::string(se::ToString(r.status));
  id["actuator"] = std::string(se::ToString(r.actuator));
  if (r.actuator == se::ActuatorSignal::kMotorThrottle) {
    id["throttle_mapping"] = "thrust_n = thrust_offset_n + thrust_scale (u - u0) + thrust_quad_n (u - u0)^2";
    id["throttle_center_u0"] = r.throttle_center;
  }
  json params = json::object();
  for (const auto& p : r.parameters) {
    if (!p.estimated && p.id == se::ParameterId::kThrustQuad) continue;
    json e = {{"value", p.value},
              {"std", p.std},
              {"relative_std", p.relative_std},
              {"identifiable", p.identifiable},
              {"prior", p.prior}};
    if (!p.note.empty()) e["note"] = p.note;
    params[std::string(se::ToString(p.id))] = e;
  }
  id["parameters"] = params;
  id["training"] = Quality(r.training);
  id["validation"] = Quality(r.validation);
  json intervals = json::array();
  for (const se::TimeInterval& i : r.intervals.intervals) intervals.push_back({i.start_s, i.end_s});
  id["intervals"] = {{"source", std::string(se::ToString(r.intervals.source))},
                     {"fitted_s", intervals},
                     {"excluded_s", r.intervals.excluded_s}};
  id["channel_sigma"] = {{"specific_force_mps2", {r.channel_sigma[0], r.channel_sigma[1], r.channel_sigma[2]}},
                         {"angular_accel_radps2", {r.channel_sigma[3], r.channel_sigma[4], r.channel_sigma[5]}}};
  id["information_condition"] = Finite(r.condition);
  id["covariance_inflation"] = r.covariance_inflation;
  id["geometry"] = GeometryJson(options.geometry);
  id["solve_time_s"] = r.solve_time_s;
  model["identification"] = id;
  return model;
}

std::string IdentifiedModelYaml(const json& model) {
  YAML::Emitter out;
  EmitYaml(out, model, false);
  return std::string(out.c_str()) + "\n";
}

namespace {

// The identification options of the command line; an error (already
// printed) on a bad option or geometry file.
Result<se::IdentificationOptions> MakeOptions(const IdentifyCommandOptions& o) {
  se::IdentificationOptions options;
  options.mass_kg = o.mass_kg;
  options.validation_fraction = o.validation_fraction;
  for (const std::string& text : o.windows) {
    Result<se::TimeInterval> window = ParseWindow(text);
    if (!window) {
      std::fprintf(stderr, "error: %s\n", window.error().message.c_str());
      return window.error();
    }
    options.interval.windows.push_back(*window);
  }
  if (o.prior_inertia_kgm2) options.prior_inertia_kgm2 = *o.prior_inertia_kgm2;
  if (o.actuator == "auto") options.actuator = se::ActuatorSignal::kAuto;
  else if (o.actuator == "rotor_cmd_n") options.actuator = se::ActuatorSignal::kRotorCommand;
  else if (o.actuator == "motor_u") options.actuator = se::ActuatorSignal::kMotorThrottle;
  else if (o.actuator == "wrench_cmd") options.actuator = se::ActuatorSignal::kWrenchCommand;
  else {
    std::fprintf(stderr, "error: --actuator: must be auto, rotor_cmd_n, motor_u or wrench_cmd; got '%s'\n",
                 o.actuator.c_str());
    return Error("--actuator");
  }
  if (!o.geometry.empty()) {
    auto g = ReadGeometryFile(o.geometry);
    if (!g) {
      std::fprintf(stderr, "error: %s\n", g.error().message.c_str());
      return g.error();
    }
    options.geometry = *g;
  }
  if (Status err = options.Validate(); !err) {
    std::string msg = err.error().message;
    if (msg.rfind("mass_kg", 0) == 0) msg = "--mass-kg" + msg.substr(7);
    std::fprintf(stderr, "error: %s\n", msg.c_str());
    return Error(msg);
  }
  return options;
}

// The flight log (a .ulg through the default export mapping); an error
// (already printed) when it cannot be read. A .ulg's CA_ROTOR* geometry goes
// to *log_geometry (nullopt otherwise), with where it came from in *note.
Result<se::FlightLog> LoadLog(const IdentifyCommandOptions& o, std::optional<se::RotorGeometry>* log_geometry,
                              std::string* note) {
  std::string ext = o.log.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".ulg") {
    // The default mapping (current PX4 topic names; estimation/ulog_export.h).
    // For another mapping: `servobench log export --mapping`, then identify the CSV.
    se::UlogExportReport report;
    auto exported = se::ExportUlog(o.log, se::UlogExportMapping{}, &report);
    if (!exported) {
      std::fprintf(stderr, "error: %s\n", exported.error().message.c_str());
      return exported;
    }
    if (!o.quiet) {
      std::printf("PX4 ULog %s: %zu ticks (motors: %s, angular velocity: %s, specific force: %s)\n",
                  o.log.string().c_str(), report.ticks, report.motors.empty() ? "-" : report.motors.c_str(),
                  report.angular_velocity.c_str(), report.specific_force.c_str());
    }
    *log_geometry = report.geometry;
    *note = report.geometry_note;
    return exported;
  }
  se::FlightLogRead read = se::ReadFlightLogCsv(o.log);
  if (!read.log) {
    std::fprintf(stderr, "error: %s\n", read.error.c_str());
    return Error(read.error);
  }
  return std::move(*read.log);
}

void PrintIntervals(const se::FlightIntervals& f) {
  std::printf("fitted intervals (%s):", std::string(se::ToString(f.source)).c_str());
  for (const se::TimeInterval& i : f.intervals) std::printf(" [%.2f, %.2f]", i.start_s, i.end_s);
  if (f.excluded_s > 0.0) std::printf("; %.2f s of the log left out (on the ground or outside --window)", f.excluded_s);
  std::printf("\n");
}

void PrintParameters(const se::IdentificationResult& r) {
  std::printf("\n%-26s %14s %12s %9s  %s\n", "parameter", "value", "std", "rel_std", "identifiable");
  for (const auto& p : r.parameters) {
    if (!p.estimated && p.id == se::ParameterId::kThrustQuad) continue;
    const std::string name(se::ToString(p.id));
    if (p.identifiable) {
      std::printf("%-26s %14.6g %12.3g %8.3f%%  yes%s%s\n", name.c_str(), p.value, p.std, 100.0 * p.relative_std,
                  p.note.empty() ? "" : ", ",
                  p.note.c_str());
    } else {
      std::printf("%-26s %14.6g %12s %9s  no: %s\n", name.c_str(), p.value, "-", "-",
                  p.note.empty() ? "kept the prior" : p.note.c_str());
    }
  }
}

void PrintReport(const IdentifyCommandOptions& o, const se::FlightLog& log, const se::IdentificationOptions& options,
                 const se::IdentificationResult& r) {
  std::printf("servobench identify: %s (%zu rows, %.1f s), mass %.4g kg, actuator %s, %s\n", o.log.string().c_str(),
              log.samples.size(), log.samples.back().t_s - log.samples.front().t_s, options.mass_kg,
              std::string(se::ToString(r.actuator)).c_str(), std::string(se::ToString(r.status)).c_str());
  if (r.actuator == se::ActuatorSignal::kMotorThrottle)
    std::printf("throttle mapping: thrust = offset + scale (u - %.4f) + quad (u - %.4f)^2\n", r.throttle_center,
                r.throttle_center);
  PrintIntervals(r.intervals);
  PrintParameters(r);
  std::printf("\n%-11s %16s %7s %8s %7s %17s %8s\n", "fit", "segment_s", "rows", "rms_f", "r2_f", "rms_wdot", "r2_wdot");
  for (const auto& [name, q] : {std::pair<const char*, const se::FitQuality&>{"training", r.training},
                                std::pair<const char*, const se::FitQuality&>{"validation", r.validation}}) {
    std::printf("%-11s [%6.1f, %6.1f] %7d %8.4f %7.4f %17.4f %8.4f\n", name, q.start_s, q.end_s, q.rows,
                q.rms_specific_force_mps2, q.r2_specific_force, q.rms_angular_accel_radps2, q.r2_angular_accel);
  }
  std::printf("(rel_std: std / |value|, for thrust_offset_n and linear_drag_ns_per_m std / (m g / 4) and "
              "std / (0.1 m); identifiable when <= %.0f%%)\n",
              100.0 * options.max_relative_std);
  std::printf("(rms_f in m/s^2, rms_wdot in rad/s^2; %d Ceres solves, %d iterations, %.0f ms)\n", r.solves,
              r.iterations, 1e3 * r.solve_time_s);
  bool any_missing = false;
  for (const auto& p : r.parameters) any_missing = any_missing || (p.estimated && !p.identifiable);
  if (any_missing)
    std::printf("note: parameters this log does not identify keep their prior in the model; fly a manoeuvre "
                "that excites them (scenarios/identify_excitation.yaml shows one)\n");
}

bool WriteText(const fs::path& path, const std::string& text, const char* option) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  std::ofstream f(path);
  f << text;
  f.close();
  if (!f) {
    std::fprintf(stderr, "error: %s %s: cannot write the file\n", option, path.string().c_str());
    return false;
  }
  return true;
}

}  // namespace

namespace {

void PrintMotor(const se::MotorFitResult& m) {
  std::printf("\n%s, thrust = offset + scale (u - %.4g) + quad (u - %.4g)^2\n", m.message.c_str(), m.command_center,
              m.command_center);
  for (int j = 0; j < se::kNumMotorParameters; ++j) {
    const auto& p = m.parameters[static_cast<std::size_t>(j)];
    const std::string name(se::ToString(static_cast<se::MotorParameterId>(j)));
    if (p.identifiable)
      std::printf("motor %-20s %14.6g %12.3g %8.3f%%  yes\n", name.c_str(), p.value, p.std, 100.0 * p.relative_std);
    else
      std::printf("motor %-20s %14.6g %12s %9s  no: %s\n", name.c_str(), p.value, "-", "-", p.note.c_str());
  }
}

// Why the model gets rotors.lag_compensation or not (empty: it does). The
// compensator (controllers/rotor_lag_compensation.h) models the speed lag
// with T_up and T_down about the curve's centre u0, in the newtons of the
// believed linear map: so only for a speed-lag fit of a rotor-command or
// wrench log (a throttle log's model has no such map) whose two time
// constants the log identifies. A lag with a time constant the log does
// not pin down would correct the wrench by a bias guessed from its prior.
std::string LagCompensationWithheld(const se::MotorFitResult& m, const se::IdentificationResult& r) {
  if (m.lag != se::MotorLag::kSpeed) return "the motor fit has the thrust lag; the compensation models the speed lag";
  if (r.actuator == se::ActuatorSignal::kMotorThrottle)
    return "a throttle log: the model has no thrust map in newtons for the compensation to work in";
  for (const se::MotorParameterId id : {se::MotorParameterId::kTimeConstantUp, se::MotorParameterId::kTimeConstantDown}) {
    if (!m.at(id).identifiable) return std::string(se::ToString(id)) + " is not identified by this log";
  }
  return "";
}

void AddMotor(const se::MotorFitResult& m, const se::IdentificationResult& r, json& model) {
  json params = json::object();
  for (int j = 0; j < se::kNumMotorParameters; ++j) {
    const auto& p = m.parameters[static_cast<std::size_t>(j)];
    json e = {{"value", p.value}, {"std", p.std}, {"relative_std", p.relative_std}, {"identifiable", p.identifiable},
              {"prior", p.prior}};
    if (!p.note.empty()) e["note"] = p.note;
    params[std::string(se::ToString(static_cast<se::MotorParameterId>(j)))] = e;
  }
  model["identification"]["motor"] = {{"lag", m.lag == se::MotorLag::kSpeed ? "speed" : "thrust"},
                                      {"command_center_u0", m.command_center},
                                      {"mapping", "thrust_n = thrust_offset_n + thrust_scale (u - u0) + thrust_quad_n (u - u0)^2"},
                                      {"parameters", params},
                                      {"r2_specific_force_z", m.r2_specific_force_z},
                                      {"covariance_inflation", m.covariance_inflation}};
  if (r.actuator != se::ActuatorSignal::kMotorThrottle) {
    const double slope = m.at(se::MotorParameterId::kScale).value;
    model["rotors"]["thrust_scale"] = slope;
    model["rotors"]["thrust_offset_n"] = m.hover_thrust_n - slope * m.command_center;
  }
  const std::string withheld = LagCompensationWithheld(m, r);
  model["identification"]["motor"]["lag_compensation"] = withheld.empty() ? "written to rotors.lag_compensation"
                                                                          : "not written: " + withheld;
  if (!withheld.empty()) return;
  model["rotors"]["lag_compensation"] = {
      {"time_constant_up_s", m.at(se::MotorParameterId::kTimeConstantUp).value},
      {"time_constant_down_s", m.at(se::MotorParameterId::kTimeConstantDown).value},
      {"thrust_quad_n_per_n2", m.at(se::MotorParameterId::kQuad).value},
      {"command_center_n", m.command_center}};
}

}  // namespace

int IdentifyCommand(const IdentifyCommandOptions& o) {
  Result<se::IdentificationOptions> options = MakeOptions(o);
  if (!options) return 2;
  std::optional<se::RotorGeometry> log_geometry;
  std::string geometry_note;
  const Result<se::FlightLog> log = LoadLog(o, &log_geometry, &geometry_note);
  if (!log) return 2;
  // The geometry: --geometry, else the log's (a .ulg with CA_ROTOR*), else the default x frame.
  if (o.geometry.empty() && log_geometry) options->geometry = *log_geometry;
  if (!o.quiet) {
    const std::string from = !o.geometry.empty() ? "--geometry " + o.geometry.string()
                             : log_geometry      ? geometry_note
                                                 : "the default x frame, 0.25 m arms" +
                                                       (geometry_note.empty() ? std::string() : " (" + geometry_note + ")");
    std::printf("rotor geometry: %s\n", from.c_str());
  }

  const se::IdentificationResult r = se::Identify(*log, *options);
  if (r.status == se::IdentificationResult::Status::kInvalidInput ||
      r.status == se::IdentificationResult::Status::kNoExcitation ||
      r.status == se::IdentificationResult::Status::kModelMismatch) {
    std::fprintf(stderr, "error: %s: %s\n", o.log.string().c_str(), r.message.c_str());
    return 2;
  }
  if (!o.quiet) PrintReport(o, *log, *options, r);

  json model = IdentifiedModelJson(r, *options, o.log.string());
  if (o.motor_lag != "none") {
    se::MotorFitOptions motor_options;
    motor_options.lag = o.motor_lag == "speed" ? se::MotorLag::kSpeed : se::MotorLag::kThrust;
    const se::MotorFitResult m = se::FitMotor(*log, *options, r, motor_options);
    if (!m.ok()) {
      std::fprintf(stderr, "error: %s: %s\n", o.log.string().c_str(), m.message.c_str());
      return 2;
    }
    AddMotor(m, r, model);
    if (!o.quiet) {
      PrintMotor(m);
      std::printf("lag compensation: %s\n", model["identification"]["motor"]["lag_compensation"].get<std::string>().c_str());
    }
  }
  if (!o.model.empty()) {
    if (!WriteText(o.model, IdentifiedModelYaml(model), "-o")) return 1;
    if (!o.quiet) std::printf("model: %s\n", o.model.string().c_str());
  }
  if (!o.json.empty()) {
    if (!WriteText(o.json, model.dump(2) + "\n", "--json")) return 1;
  }
  return 0;
}

}  // namespace servobench::client
