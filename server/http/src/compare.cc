#include <set>

#include "dashboard.h"

namespace servobench::server::http {

namespace {
using json = nlohmann::json;
constexpr const char* kSegmentMetrics[] = {"settle_time_s", "steady_state_px", "feature_rms_px", "overshoot_m",
                                           "max_tilt_deg", "min_altitude_m", "max_speed_mps", "constraint_violations"};
}  // namespace

json CompareJson(const std::vector<JobRecord>& jobs) {
  bool same = true;
  for (const JobRecord& r : jobs) same = same && r.scenario_hash == jobs.front().scenario_hash;
  json rows = json::array();
  // key "vehicle/segment" -> per job the segment object (null when absent).
  std::map<std::string, std::vector<json>> by_key;
  std::vector<std::string> key_order;
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    const json metrics = json::parse(jobs[j].metrics_json, nullptr, false);
    if (!metrics.is_object()) continue;
    for (const json& v : metrics.value("vehicles", json::array())) {
      for (const json& s : v.value("segments", json::array())) {
        json row = {{"job_id", jobs[j].job_id},
                    {"scenario", jobs[j].scenario_name},
                    {"vehicle", v.value("name", "")},
                    {"controller", v.value("controller", "")},
                    {"segment", s.value("name", "")},
                    {"status", s.value("status", "")}};
        for (const char* m : kSegmentMetrics) row[m] = s.value(m, json());
        rows.push_back(row);
        const std::string key = v.value("name", "") + "/" + s.value("name", "");
        auto& slot = by_key[key];
        if (slot.empty()) {
          slot.resize(jobs.size());
          key_order.push_back(key);
        }
        slot[j] = s;
      }
    }
  }
  json out = {{"same_scenario", same}, {"jobs", json::array()}, {"rows", rows}};
  for (const JobRecord& r : jobs) out["jobs"].push_back({{"job_id", r.job_id}, {"scenario", r.scenario_name}});
  if (!same) return out;
  json diffs = json::array();
  for (const std::string& key : key_order) {
    const auto& segs = by_key[key];
    json d = {{"key", key}, {"metrics", json::object()}};
    for (const char* m : kSegmentMetrics) {
      json values = json::array(), deltas = json::array();
      const bool base = segs[0].is_object() && segs[0].contains(m) && segs[0][m].is_number();
      for (const json& s : segs) {
        const bool num = s.is_object() && s.contains(m) && s[m].is_number();
        values.push_back(num ? s[m] : json());
        deltas.push_back(num && base ? json(s[m].get<double>() - segs[0][m].get<double>()) : json());
      }
      d["metrics"][m] = {{"values", values}, {"delta_vs_first", deltas}};
    }
    diffs.push_back(d);
  }
  out["differences"] = diffs;
  return out;
}

std::string StatusClass(const std::string& status) {
  if (status == "converged" || status == "finished") return "good";
  if (status == "running" || status == "queued" || status == "not_converged" || status == "cancelled" ||
      status == "interrupted" || status == "lost_target") {
    return "warn";
  }
  return "bad";
}

}  // namespace servobench::server::http
