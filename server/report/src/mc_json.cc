// Monte Carlo trial records and summaries as JSON (report/metrics_json.h).
#include "servobench/server/report/metrics_json.h"

#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "json_fields.h"
#include "sensitivity_json.h"

namespace servobench::server {
namespace {

constexpr double kNaN = TrialOutcome::kNaN;

constexpr internal::JsonField<TrialOutcome> kTrialFields[] = {
    {"trial", &TrialOutcome::trial},
    {"variant", &TrialOutcome::variant},
    {"seed", &TrialOutcome::seed},
    {"success", &TrialOutcome::success},
    {"status", &TrialOutcome::status},
    {"reason", &TrialOutcome::reason},
    {"settle_time_s", &TrialOutcome::settle_time_s},
    {"steady_state_px", &TrialOutcome::steady_state_px},
    {"max_tilt_deg", &TrialOutcome::max_tilt_deg},
    {"solve_p50_us", &TrialOutcome::solve_p50_us},
    {"solve_p99_us", &TrialOutcome::solve_p99_us},
    {"solve_max_us", &TrialOutcome::solve_max_us},
    {"infeasible", &TrialOutcome::infeasible},
    {"fallbacks", &TrialOutcome::fallbacks},
    {"features_lost_steps", &TrialOutcome::features_lost_steps},
};

}  // namespace

nlohmann::json ToJson(const TrialOutcome& o) {
  nlohmann::json j;
  internal::WriteJsonFields<TrialOutcome>(o, kTrialFields, j);
  nlohmann::json sampled = nlohmann::json::object();
  for (const auto& [path, x] : o.sampled) sampled[path] = internal::JsonNumber(x);
  j["sampled"] = std::move(sampled);
  return j;
}

TrialOutcome TrialOutcomeFromJson(const nlohmann::json& j) {
  TrialOutcome o;
  if (!j.is_object()) return o;
  internal::ReadJsonFields<TrialOutcome>(j, kTrialFields, o);
  if (const auto it = j.find("sampled"); it != j.end() && it->is_object()) {
    for (const auto& [k, v] : it->items()) o.sampled.emplace_back(k, v.is_number() ? v.get<double>() : kNaN);
  }
  return o;
}

namespace {
nlohmann::json ToJson(const Quantiles& q) {
  return {{"p5", internal::JsonNumber(q.p5)}, {"p50", internal::JsonNumber(q.p50)}, {"p95", internal::JsonNumber(q.p95)}, {"count", q.count}, {"non_finite", q.non_finite}};
}
}  // namespace

nlohmann::json ToJson(const MonteCarloSummary& s) {
  nlohmann::json j;
  j["scenario"] = s.scenario;
  j["trials"] = s.trials;
  j["variants"] = s.variants;
  j["wall_time_s"] = internal::JsonNumber(s.wall_time_s);
  j["trials_per_second"] = internal::JsonNumber(s.trials_per_second);
  j["design"] = s.design;
  j["base_samples"] = s.base_samples;
  j["success_px"] = internal::JsonNumber(s.success_px);
  j["parameters"] = s.parameters;
  nlohmann::json pv = nlohmann::json::array();
  for (const VariantSummary& v : s.per_variant) {
    nlohmann::json x;
    x["name"] = v.name;
    x["trials"] = v.trials;
    x["successes"] = v.successes;
    x["success_rate"] = internal::JsonNumber(v.success_rate);
    x["success_ci95"] = nlohmann::json::array({internal::JsonNumber(v.success_ci_low), internal::JsonNumber(v.success_ci_high)});
    x["settle_time_s"] = ToJson(v.settle_time_s);
    x["steady_state_px"] = ToJson(v.steady_state_px);
    x["max_tilt_deg"] = ToJson(v.max_tilt_deg);
    x["solve_p50_us"] = ToJson(v.solve_p50_us);
    x["solve_p99_us"] = ToJson(v.solve_p99_us);
    x["solve_max_us"] = ToJson(v.solve_max_us);
    x["never_settled"] = v.never_settled;
    x["infeasible"] = v.infeasible;
    x["fallbacks"] = v.fallbacks;
    nlohmann::json f = nlohmann::json::object();
    for (const auto& [status, n] : v.failures_by_status) f[status] = n;
    x["failures_by_status"] = std::move(f);
    nlohmann::json w = nlohmann::json::array();
    for (const TrialOutcome& o : v.worst) w.push_back(ToJson(o));
    x["worst"] = std::move(w);
    nlohmann::json sens = nlohmann::json::array();
    for (const MetricSensitivity& m : v.sensitivity) sens.push_back(internal::SensitivityJson(m));
    x["sensitivity"] = std::move(sens);
    pv.push_back(std::move(x));
  }
  j["per_variant"] = std::move(pv);
  nlohmann::json cs = nlohmann::json::array();
  for (const PairedComparison& c : s.comparisons) {
    cs.push_back({{"a", c.a},
                  {"b", c.b},
                  {"pairs", c.pairs},
                  {"both_success", c.both_success},
                  {"only_a", c.only_a},
                  {"only_b", c.only_b},
                  {"neither", c.neither},
                  {"mcnemar_p", internal::JsonNumber(c.mcnemar_p)},
                  {"median_steady_diff_px", internal::JsonNumber(c.median_steady_diff_px)},
                  {"wilcoxon_p", internal::JsonNumber(c.wilcoxon_p)}});
  }
  j["comparisons"] = std::move(cs);
  return j;
}

}  // namespace servobench::server
