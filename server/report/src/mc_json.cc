// Monte Carlo trial records and summaries as JSON (report/metrics_json.h).

#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/mc_outputs.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <tuple>

#include <unistd.h>

namespace servobench::server {
namespace {

constexpr double kNaN = TrialOutcome::kNaN;

bool Finite(double x) { return std::isfinite(x); }

nlohmann::json Num(double x) { return Finite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

double ReadNum(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return (it != j.end() && it->is_number()) ? it->get<double>() : kNaN;
}

template <typename T>
T ReadInt(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return (it != j.end() && it->is_number_integer()) ? it->get<T>() : T{0};
}

std::string ReadStr(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return (it != j.end() && it->is_string()) ? it->get<std::string>() : std::string();
}

}  // namespace

nlohmann::json ToJson(const TrialOutcome& o) {
  nlohmann::json j;
  j["trial"] = o.trial;
  j["variant"] = o.variant;
  j["seed"] = o.seed;
  j["success"] = o.success;
  j["status"] = o.status;
  j["reason"] = o.reason;
  j["settle_time_s"] = Num(o.settle_time_s);
  j["steady_state_px"] = Num(o.steady_state_px);
  j["max_tilt_deg"] = Num(o.max_tilt_deg);
  j["solve_p50_us"] = Num(o.solve_p50_us);
  j["solve_p99_us"] = Num(o.solve_p99_us);
  j["solve_max_us"] = Num(o.solve_max_us);
  j["infeasible"] = o.infeasible;
  j["fallbacks"] = o.fallbacks;
  j["features_lost_steps"] = o.features_lost_steps;
  nlohmann::json sampled = nlohmann::json::object();
  for (const auto& [path, x] : o.sampled) sampled[path] = Num(x);
  j["sampled"] = std::move(sampled);
  return j;
}

TrialOutcome TrialOutcomeFromJson(const nlohmann::json& j) {
  TrialOutcome o;
  if (!j.is_object()) return o;
  o.trial = ReadInt<int>(j, "trial");
  o.variant = ReadInt<int>(j, "variant");
  o.seed = ReadInt<std::uint64_t>(j, "seed");
  if (const auto it = j.find("success"); it != j.end() && it->is_boolean()) o.success = it->get<bool>();
  o.status = ReadStr(j, "status");
  o.reason = ReadStr(j, "reason");
  o.settle_time_s = ReadNum(j, "settle_time_s");
  o.steady_state_px = ReadNum(j, "steady_state_px");
  o.max_tilt_deg = ReadNum(j, "max_tilt_deg");
  o.solve_p50_us = ReadNum(j, "solve_p50_us");
  o.solve_p99_us = ReadNum(j, "solve_p99_us");
  o.solve_max_us = ReadNum(j, "solve_max_us");
  o.infeasible = ReadInt<std::int64_t>(j, "infeasible");
  o.fallbacks = ReadInt<std::int64_t>(j, "fallbacks");
  o.features_lost_steps = ReadInt<std::int64_t>(j, "features_lost_steps");
  if (const auto it = j.find("sampled"); it != j.end() && it->is_object()) {
    for (const auto& [k, v] : it->items()) o.sampled.emplace_back(k, v.is_number() ? v.get<double>() : kNaN);
  }
  return o;
}

namespace {
nlohmann::json ToJson(const Quantiles& q) {
  return {{"p5", Num(q.p5)}, {"p50", Num(q.p50)}, {"p95", Num(q.p95)}, {"count", q.count}, {"non_finite", q.non_finite}};
}
}  // namespace

nlohmann::json ToJson(const MonteCarloSummary& s) {
  nlohmann::json j;
  j["scenario"] = s.scenario;
  j["trials"] = s.trials;
  j["variants"] = s.variants;
  j["wall_time_s"] = Num(s.wall_time_s);
  j["trials_per_second"] = Num(s.trials_per_second);
  j["most_influential_parameter"] =
      s.most_influential_parameter.empty() ? nlohmann::json(nullptr) : nlohmann::json(s.most_influential_parameter);
  nlohmann::json infl = nlohmann::json::array();
  for (const ParameterInfluence& p : s.parameter_influence) {
    infl.push_back({{"parameter", p.parameter}, {"auc", Num(p.auc)}, {"separation", Num(p.separation)}, {"trials", p.trials}});
  }
  j["parameter_influence"] = std::move(infl);
  nlohmann::json pv = nlohmann::json::array();
  for (const VariantSummary& v : s.per_variant) {
    nlohmann::json x;
    x["name"] = v.name;
    x["trials"] = v.trials;
    x["successes"] = v.successes;
    x["success_rate"] = Num(v.success_rate);
    x["success_ci95"] = nlohmann::json::array({Num(v.success_ci_low), Num(v.success_ci_high)});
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
                  {"mcnemar_p", Num(c.mcnemar_p)},
                  {"median_steady_diff_px", Num(c.median_steady_diff_px)},
                  {"wilcoxon_p", Num(c.wilcoxon_p)}});
  }
  j["comparisons"] = std::move(cs);
  return j;
}

}  // namespace servobench::server
