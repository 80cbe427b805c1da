// The metrics of a run as JSON (the result contract) and back.
#include "servobench/server/report/metrics_json.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

namespace servobench::server {
namespace {

nlohmann::json JsonNum(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }
}  // namespace

nlohmann::json ToJson(const RunMetrics& metrics) {
  using nlohmann::json;
  json vehicles = json::array();
  for (const VehicleMetrics& v : metrics.vehicles) {
    json segments = json::array();
    for (const SegmentMetrics& s : v.segments) {
      segments.push_back(json{
          {"name", s.name},
          {"status", s.status},
          {"reason", s.reason},
          {"duration_s", JsonNum(s.duration_s)},
          {"settle_time_s", s.settle_time_s ? JsonNum(*s.settle_time_s) : json(nullptr)},
          {"steady_state_px", JsonNum(s.steady_state_px)},
          {"feature_rms_px", JsonNum(s.feature_rms_px)},
          {"initial_feature_rms_px", JsonNum(s.initial_feature_rms_px)},
          {"final_feature_rms_px", JsonNum(s.final_feature_rms_px)},
          {"overshoot_m", JsonNum(s.overshoot_m)},
          {"max_tilt_deg", JsonNum(s.max_tilt_deg)},
          {"min_altitude_m", JsonNum(s.min_altitude_m)},
          {"max_speed_mps", JsonNum(s.max_speed_mps)},
          {"constraint_violations", s.constraint_violations},
          {"features_lost_steps", s.features_lost_steps},
          {"mixer_saturated_steps", s.mixer_saturated_steps},
      });
    }
    const SolverMetrics& sv = v.solver;
    json solve_us = nullptr;
    if (sv.count > 0) {
      solve_us = json{{"min", JsonNum(sv.solve_us.min)},
                      {"p50", JsonNum(sv.solve_us.p50)},
                      {"mean", JsonNum(sv.solve_us.mean)},
                      {"p99", JsonNum(sv.solve_us.p99)},
                      {"max", JsonNum(sv.solve_us.max)}};
    }
    vehicles.push_back(json{
        {"name", v.name},
        {"controller", v.controller},
        {"kind", v.kind},
        {"status", v.status},
        {"reason", v.reason},
        {"features_lost_steps", v.features_lost_steps},
        {"max_tilt_deg", JsonNum(v.max_tilt_deg)},
        {"solver",
         json{{"count", sv.count},
              {"solve_us", solve_us},
              {"iterations_mean", sv.count > 0 ? JsonNum(sv.iterations_mean) : json(nullptr)},
              {"infeasible", sv.infeasible},
              {"fallbacks", sv.fallbacks}}},
        {"segments", std::move(segments)},
    });
  }
  return json{
      {"scenario", metrics.scenario},
      {"seed", metrics.seed},
      {"sim_time_s", JsonNum(metrics.sim_time_s)},
      {"wall_time_s", JsonNum(metrics.wall_time_s)},
      {"realtime_factor", JsonNum(metrics.realtime_factor)},
      {"threads", metrics.threads},
      {"vehicles", std::move(vehicles)},
  };
}

namespace {

// null (a non-finite number in ToJson) reads back as NaN.
double NumFrom(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : std::numeric_limits<double>::quiet_NaN();
}
std::int64_t IntFrom(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number_integer() ? it->get<std::int64_t>() : 0;
}
std::string StrFrom(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

}  // namespace

RunMetrics MetricsFromJson(const nlohmann::json& j) {
  RunMetrics m;
  if (!j.is_object()) return m;
  m.scenario = StrFrom(j, "scenario");
  if (j.contains("seed") && j["seed"].is_number_unsigned()) m.seed = j["seed"].get<std::uint64_t>();
  m.sim_time_s = NumFrom(j, "sim_time_s");
  m.wall_time_s = NumFrom(j, "wall_time_s");
  m.realtime_factor = NumFrom(j, "realtime_factor");
  m.threads = static_cast<int>(IntFrom(j, "threads"));
  if (!j.contains("vehicles") || !j["vehicles"].is_array()) return m;
  for (const auto& jv : j["vehicles"]) {
    VehicleMetrics v;
    v.name = StrFrom(jv, "name");
    v.controller = StrFrom(jv, "controller");
    v.kind = StrFrom(jv, "kind");
    v.status = StrFrom(jv, "status");
    v.reason = StrFrom(jv, "reason");
    v.features_lost_steps = IntFrom(jv, "features_lost_steps");
    v.max_tilt_deg = NumFrom(jv, "max_tilt_deg");
    if (jv.contains("solver") && jv["solver"].is_object()) {
      const auto& js = jv["solver"];
      v.solver.count = IntFrom(js, "count");
      v.solver.infeasible = IntFrom(js, "infeasible");
      v.solver.fallbacks = IntFrom(js, "fallbacks");
      v.solver.iterations_mean = NumFrom(js, "iterations_mean");
      if (js.contains("solve_us") && js["solve_us"].is_object()) {
        const auto& ju = js["solve_us"];
        v.solver.solve_us = {NumFrom(ju, "min"), NumFrom(ju, "p50"), NumFrom(ju, "mean"), NumFrom(ju, "p99"),
                             NumFrom(ju, "max")};
      }
    }
    if (jv.contains("segments") && jv["segments"].is_array()) {
      for (const auto& jg : jv["segments"]) {
        SegmentMetrics g;
        g.name = StrFrom(jg, "name");
        g.status = StrFrom(jg, "status");
        g.reason = StrFrom(jg, "reason");
        g.duration_s = NumFrom(jg, "duration_s");
        if (jg.contains("settle_time_s") && jg["settle_time_s"].is_number()) g.settle_time_s = jg["settle_time_s"].get<double>();
        g.steady_state_px = NumFrom(jg, "steady_state_px");
        g.feature_rms_px = NumFrom(jg, "feature_rms_px");
        g.initial_feature_rms_px = NumFrom(jg, "initial_feature_rms_px");
        g.final_feature_rms_px = NumFrom(jg, "final_feature_rms_px");
        g.overshoot_m = NumFrom(jg, "overshoot_m");
        g.max_tilt_deg = NumFrom(jg, "max_tilt_deg");
        g.min_altitude_m = NumFrom(jg, "min_altitude_m");
        g.max_speed_mps = NumFrom(jg, "max_speed_mps");
        g.constraint_violations = IntFrom(jg, "constraint_violations");
        g.features_lost_steps = IntFrom(jg, "features_lost_steps");
        g.mixer_saturated_steps = IntFrom(jg, "mixer_saturated_steps");
        v.segments.push_back(std::move(g));
      }
    }
    m.vehicles.push_back(std::move(v));
  }
  return m;
}

}  // namespace servobench::server
