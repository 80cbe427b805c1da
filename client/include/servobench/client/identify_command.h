// `servobench identify LOG.(csv|ulg) --mass-kg M [--geometry FILE] [--json FILE] -o MODEL.yaml`:
// identify the thrust mapping, inertia, rotor time constant, yaw moment
// coefficient and drag from a flight log (estimation/identification.h; a
// PX4 .ulg is converted with ExportUlog's default mapping), print
// each parameter with its standard deviation and whether the log identifies
// it, and the fit quality on the training and the held-out segment; write the
// identified model in the format a scenario accepts as a vehicle's
// `controller.model` (scenarios/README.md), and optionally the same as JSON.
//
// The model file :
//   description, mass_kg (the given mass), inertia_kgm2 (identified, else the
//   prior), rotors: {thrust_scale, thrust_offset_n (rotor-command logs only;
//   a throttle log's quadratic mapping is reported only under identification),
//   time_constant_s and yaw_moment_per_thrust_m (only when identified);
//   with --motor-lag: the fitted curve's tangent at u0 as thrust_scale and
//   thrust_offset_n, and with --motor-lag speed lag_compensation {T_up,
//   T_down, quadratic term, u0} only when the log identifies both time
//   constants and the log is not a throttle log (identification.motor.
//   lag_compensation says whether it was written and why not)},
//   identification: {log, actuator, parameters: {name: {value, std,
//   identifiable, note}}, training and validation: {segment_s, rms_*, r2_*},
//   channel_sigma, ...}.
//
// Geometry file (--geometry): YAML with the scenario's rotor keys, either at
// the top level or under `rotors:` (a scenario vehicle's block works):
//   layout: x | plus, arm_length_m, yaw_moment_per_thrust_m (the prior of c).
// The scenario's other rotor keys (time_constant_s, min/max_thrust_n,
// thrust_scale, thrust_offset_n) are accepted and ignored. Default: x layout,
// 0.25 m arms, c = 0.016 m (paper_real).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "servobench/common/result.h"
#include "servobench/estimation/identification.h"

namespace servobench::client {

struct IdentifyCommandOptions {
  std::filesystem::path log;
  double mass_kg = 0.0;
  std::filesystem::path geometry;  // empty: the default geometry
  std::filesystem::path json;      // empty: none
  std::filesystem::path model;     // -o; empty: none (print only)
  std::optional<Eigen::Vector3d> prior_inertia_kgm2;
  std::string actuator = "auto";   // auto | rotor_cmd_n | motor_u | wrench_cmd
  double validation_fraction = 0.2;
  std::vector<std::string> windows;  // --window T0:T1 (t_s of the log), repeatable; empty: automatic
  std::string motor_lag = "none";  // none | thrust | speed: run the motor stage (estimation/motor_fit.h)
  bool quiet = false;
};

// "T0:T1" -> the interval; an error naming the text otherwise.
[[nodiscard]] Result<estimation::TimeInterval> ParseWindow(std::string_view text);

// Reads a geometry file; an error naming the file and key otherwise. Keys
// (top level or under rotors:): layout x|plus + arm_length_m, or
// list: [{position_m: [x, y, z], spin: cw|ccw, yaw_moment_per_thrust_m: c} x 4];
// yaw_moment_per_thrust_m (common; the mean of the rotors' when they give one).
[[nodiscard]] Result<estimation::RotorGeometry> ReadGeometryFile(const std::filesystem::path& path);
// The same keys as a file ReadGeometryFile reads back (`source` is a comment-like key it ignores).
[[nodiscard]] std::string GeometryYaml(const estimation::RotorGeometry& geometry, std::string_view source = "");
// The geometry as JSON (the identification report's `geometry`).
[[nodiscard]] nlohmann::json GeometryJson(const estimation::RotorGeometry& geometry);

// The model document (the YAML's and the JSON's content).
[[nodiscard]] nlohmann::json IdentifiedModelJson(const estimation::IdentificationResult& result,
                                                 const estimation::IdentificationOptions& options,
                                                 const std::string& log_name);
// The same as YAML text (numbers in shortest round-trip form).
[[nodiscard]] std::string IdentifiedModelYaml(const nlohmann::json& model);

// Exit code: 0 identified (some parameters may be not identifiable: listed),
// 2 bad input (unreadable log, missing columns, too short, no excitation,
// bad options), 1 an output could not be written.
int IdentifyCommand(const IdentifyCommandOptions& options);

}  // namespace servobench::client
