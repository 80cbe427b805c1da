// The metrics of a run as JSON (the result contract) and back.
#include "servobench/server/report/metrics_json.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "json_fields.h"

namespace servobench::server {
namespace {

using internal::JsonField;
using internal::JsonNumber;
using internal::ReadJsonFields;
using internal::WriteJsonFields;

// The names of the result contract (docs/architecture.md, "Metrics").
constexpr JsonField<RunMetrics> kRunFields[] = {
    {"scenario", &RunMetrics::scenario},       {"seed", &RunMetrics::seed},
    {"sim_time_s", &RunMetrics::sim_time_s},   {"wall_time_s", &RunMetrics::wall_time_s},
    {"realtime_factor", &RunMetrics::realtime_factor}, {"threads", &RunMetrics::threads},
};
constexpr JsonField<VehicleMetrics> kVehicleFields[] = {
    {"name", &VehicleMetrics::name},
    {"controller", &VehicleMetrics::controller},
    {"command_level", &VehicleMetrics::command_level},
    {"kind", &VehicleMetrics::kind},
    {"status", &VehicleMetrics::status},
    {"reason", &VehicleMetrics::reason},
    {"features_lost_steps", &VehicleMetrics::features_lost_steps},
    {"commands_clipped", &VehicleMetrics::commands_clipped},
    {"max_tilt_deg", &VehicleMetrics::max_tilt_deg},
};
// solve_us and iterations_mean are null without a solve (count 0): below.
constexpr JsonField<SolverMetrics> kSolverFields[] = {
    {"count", &SolverMetrics::count},
    {"infeasible", &SolverMetrics::infeasible},
    {"fallbacks", &SolverMetrics::fallbacks},
};
constexpr JsonField<SolveTimeStats> kSolveTimeFields[] = {
    {"min", &SolveTimeStats::min}, {"p50", &SolveTimeStats::p50}, {"mean", &SolveTimeStats::mean},
    {"p99", &SolveTimeStats::p99}, {"max", &SolveTimeStats::max},
};
constexpr JsonField<SegmentMetrics> kSegmentFields[] = {
    {"name", &SegmentMetrics::name},
    {"status", &SegmentMetrics::status},
    {"reason", &SegmentMetrics::reason},
    {"duration_s", &SegmentMetrics::duration_s},
    {"settle_time_s", &SegmentMetrics::settle_time_s},
    {"steady_state_px", &SegmentMetrics::steady_state_px},
    {"feature_rms_px", &SegmentMetrics::feature_rms_px},
    {"initial_feature_rms_px", &SegmentMetrics::initial_feature_rms_px},
    {"final_feature_rms_px", &SegmentMetrics::final_feature_rms_px},
    {"overshoot_m", &SegmentMetrics::overshoot_m},
    {"max_tilt_deg", &SegmentMetrics::max_tilt_deg},
    {"min_altitude_m", &SegmentMetrics::min_altitude_m},
    {"max_speed_mps", &SegmentMetrics::max_speed_mps},
    {"constraint_violations", &SegmentMetrics::constraint_violations},
    {"features_lost_steps", &SegmentMetrics::features_lost_steps},
    {"mixer_saturated_steps", &SegmentMetrics::mixer_saturated_steps},
};

constexpr JsonField<DetectionMetrics> kDetectionFields[] = {
    {"frames", &DetectionMetrics::frames},
    {"detected", &DetectionMetrics::detected},
    {"frames_lost", &DetectionMetrics::frames_lost},
    {"fallback_searches", &DetectionMetrics::fallback_searches},
    {"detection_rate", &DetectionMetrics::detection_rate},
    {"corner_rms_px", &DetectionMetrics::corner_rms_px},
    {"corner_p95_px", &DetectionMetrics::corner_p95_px},
    {"render_us_mean", &DetectionMetrics::render_us_mean},
    {"detect_us_mean", &DetectionMetrics::detect_us_mean},
};

// "detection" only for a rendered camera: point-camera results keep their shape.
void WriteDetection(const std::optional<DetectionMetrics>& d, nlohmann::json& j) {
  if (d) WriteJsonFields<DetectionMetrics>(*d, kDetectionFields, j["detection"]);
}
void ReadDetection(const nlohmann::json& j, std::optional<DetectionMetrics>& d) {
  const auto it = j.find("detection");
  if (it == j.end() || !it->is_object()) return;
  d.emplace();
  ReadJsonFields<DetectionMetrics>(*it, kDetectionFields, *d);
}

nlohmann::json ToJson(const SolverMetrics& sv) {
  nlohmann::json j;
  WriteJsonFields<SolverMetrics>(sv, kSolverFields, j);
  if (sv.fov_active_steps >= 0) j["fov_active_steps"] = sv.fov_active_steps;
  j["solve_us"] = nullptr;
  j["iterations_mean"] = nullptr;
  if (sv.count > 0) {
    WriteJsonFields<SolveTimeStats>(sv.solve_us, kSolveTimeFields, j["solve_us"]);
    j["iterations_mean"] = JsonNumber(sv.iterations_mean);
  }
  return j;
}

SolverMetrics SolverFromJson(const nlohmann::json& j) {
  SolverMetrics sv;
  ReadJsonFields<SolverMetrics>(j, kSolverFields, sv);
  ReadJsonFields<SolverMetrics>(j, std::span<const JsonField<SolverMetrics>>(), sv);
  if (const auto f = j.find("fov_active_steps"); f != j.end() && f->is_number_integer()) {
    sv.fov_active_steps = f->get<std::int64_t>();
  }
  const auto it = j.find("iterations_mean");
  sv.iterations_mean = it != j.end() && it->is_number() ? it->get<double>() : std::numeric_limits<double>::quiet_NaN();
  if (const auto u = j.find("solve_us"); u != j.end() && u->is_object()) {
    ReadJsonFields<SolveTimeStats>(*u, kSolveTimeFields, sv.solve_us);
  }
  return sv;
}

}  // namespace

nlohmann::json ToJson(const RunMetrics& metrics) {
  nlohmann::json run;
  WriteJsonFields<RunMetrics>(metrics, kRunFields, run);
  nlohmann::json& vehicles = run["vehicles"] = nlohmann::json::array();
  for (const VehicleMetrics& v : metrics.vehicles) {
    nlohmann::json jv;
    WriteJsonFields<VehicleMetrics>(v, kVehicleFields, jv);
    jv["solver"] = ToJson(v.solver);
    WriteDetection(v.detection, jv);
    nlohmann::json& segments = jv["segments"] = nlohmann::json::array();
    for (const SegmentMetrics& s : v.segments) {
      nlohmann::json js;
      WriteJsonFields<SegmentMetrics>(s, kSegmentFields, js);
      WriteDetection(s.detection, js);
      segments.push_back(std::move(js));
    }
    vehicles.push_back(std::move(jv));
  }
  return run;
}

RunMetrics MetricsFromJson(const nlohmann::json& j) {
  RunMetrics m;
  if (!j.is_object()) return m;
  ReadJsonFields<RunMetrics>(j, kRunFields, m);
  const auto vehicles = j.find("vehicles");
  if (vehicles == j.end() || !vehicles->is_array()) return m;
  for (const nlohmann::json& jv : *vehicles) {
    VehicleMetrics v;
    ReadJsonFields<VehicleMetrics>(jv, kVehicleFields, v);
    if (const auto js = jv.find("solver"); js != jv.end() && js->is_object()) v.solver = SolverFromJson(*js);
    ReadDetection(jv, v.detection);
    if (const auto segments = jv.find("segments"); segments != jv.end() && segments->is_array()) {
      for (const nlohmann::json& jg : *segments) {
        SegmentMetrics g;
        ReadJsonFields<SegmentMetrics>(jg, kSegmentFields, g);
        ReadDetection(jg, g.detection);
        v.segments.push_back(std::move(g));
      }
    }
    m.vehicles.push_back(std::move(v));
  }
  return m;
}

}  // namespace servobench::server
