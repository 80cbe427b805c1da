// Monte Carlo statistics; see mc_stats.h for the definitions and formats.
#include "servobench/server/mc_stats.h"

#include "gnuplot.h"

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

namespace fs = std::filesystem;
constexpr double kNaN = TrialOutcome::kNaN;
constexpr double kZ95 = 1.959963984540054;
constexpr std::size_t kWorst = 5;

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

bool ByVariantTrial(const TrialOutcome& x, const TrialOutcome& y) {
  return std::tie(x.variant, x.trial, x.seed) < std::tie(y.variant, y.trial, y.seed);
}

// Worse first: failures, by severity, then larger (NaN: largest) steady state.
bool Worse(const TrialOutcome& x, const TrialOutcome& y) {
  if (x.success != y.success) return !x.success;
  const int sx = StatusSeverity(x.status), sy = StatusSeverity(y.status);
  if (sx != sy) return sx > sy;
  const bool fx = Finite(x.steady_state_px), fy = Finite(y.steady_state_px);
  if (fx != fy) return !fx;
  if (fx && x.steady_state_px != y.steady_state_px) return x.steady_state_px > y.steady_state_px;
  return x.trial < y.trial;
}

double Median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Average ranks (1-based) of values; ties share the mean of their ranks.
// Also returns sum(t^3 - t) over tie groups.
std::vector<double> AverageRanks(const std::vector<double>& values, double* tie_term) {
  const std::size_t n = values.size();
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return values[a] < values[b]; });
  std::vector<double> rank(n);
  double ties = 0.0;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i;
    while (j + 1 < n && values[order[j + 1]] == values[order[i]]) ++j;
    const double r = 0.5 * static_cast<double>(i + j) + 1.0;
    for (std::size_t k = i; k <= j; ++k) rank[order[k]] = r;
    const double t = static_cast<double>(j - i + 1);
    ties += t * t * t - t;
    i = j + 1;
  }
  if (tie_term != nullptr) *tie_term = ties;
  return rank;
}

std::string FormatNum(double x, int digits = 4) {
  if (!Finite(x)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
}

// Shortest round-trip form; NaN as "nan".
void CsvNum(std::string& out, double x) {
  if (std::isnan(x)) {
    out += "nan";
    return;
  }
  char tmp[32];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, x);
  out.append(tmp, r.ptr);
}

void CsvField(std::string& out, const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) {
    out += s;
    return;
  }
  out += '"';
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

}  // namespace

int StatusSeverity(const std::string& status) {
  if (status == "converged") return 0;
  if (status == "not_converged") return 1;
  if (status == "lost_target") return 2;
  if (status == "diverged") return 3;
  if (status == "crashed") return 4;
  if (status == "numerical_error") return 5;
  return 6;
}

TrialOutcome OutcomeFromMetrics(const RunMetrics& m, int trial, int variant, std::uint64_t seed) {
  TrialOutcome o;
  o.trial = trial;
  o.variant = variant;
  o.seed = seed;
  if (m.vehicles.empty()) {
    o.status = "error";
    o.reason = "no vehicles in the run";
    return o;
  }
  bool all_converged = true;
  bool any_segment = false;
  int worst = -1;
  double settle = -std::numeric_limits<double>::infinity();
  double steady = -std::numeric_limits<double>::infinity();
  bool settle_nan = false, steady_nan = false;
  double tilt = kNaN;
  for (const VehicleMetrics& v : m.vehicles) {
    const int sev = StatusSeverity(v.status);
    if (sev > worst) {
      worst = sev;
      o.status = v.status;
      o.reason = v.reason;
    }
    if (v.status != "converged") all_converged = false;
    for (const SegmentMetrics& s : v.segments) {
      any_segment = true;
      if (s.status != "converged") all_converged = false;
      if (s.settle_time_s.has_value() && Finite(*s.settle_time_s)) {
        settle = std::max(settle, *s.settle_time_s);
      } else {
        settle_nan = true;
      }
      if (Finite(s.steady_state_px)) {
        steady = std::max(steady, s.steady_state_px);
      } else {
        steady_nan = true;
      }
    }
    if (Finite(v.max_tilt_deg)) tilt = Finite(tilt) ? std::max(tilt, v.max_tilt_deg) : v.max_tilt_deg;
    if (v.solver.count > 0) {
      auto mx = [](double& acc, double x) {
        if (Finite(x)) acc = Finite(acc) ? std::max(acc, x) : x;
      };
      mx(o.solve_p50_us, v.solver.solve_us.p50);
      mx(o.solve_p99_us, v.solver.solve_us.p99);
      mx(o.solve_max_us, v.solver.solve_us.max);
    }
    o.infeasible += v.solver.infeasible;
    o.fallbacks += v.solver.fallbacks;
    o.features_lost_steps += v.features_lost_steps;
  }
  if (!any_segment) {
    settle_nan = steady_nan = true;
    all_converged = false;
    if (o.status == "converged") {
      o.status = "not_converged";
      o.reason = "no mission segments";
    }
  }
  o.settle_time_s = settle_nan ? kNaN : settle;
  o.steady_state_px = steady_nan ? kNaN : steady;
  o.max_tilt_deg = tilt;
  o.success = all_converged;
  return o;
}

Quantiles ComputeQuantiles(const std::vector<double>& values) {
  Quantiles q;
  std::vector<double> finite;
  finite.reserve(values.size());
  for (double x : values) {
    if (Finite(x)) {
      finite.push_back(x);
    } else {
      ++q.non_finite;
    }
  }
  q.count = static_cast<int>(finite.size());
  if (finite.empty()) return q;
  std::sort(finite.begin(), finite.end());
  auto rank = [&](double p) {
    const double n = static_cast<double>(finite.size());
    std::size_t k = static_cast<std::size_t>(std::ceil(p / 100.0 * n));
    k = std::clamp<std::size_t>(k, 1, finite.size());
    return finite[k - 1];
  };
  q.p5 = rank(5);
  q.p50 = rank(50);
  q.p95 = rank(95);
  return q;
}

WilsonInterval Wilson95(int successes, int trials) {
  WilsonInterval w;
  if (trials <= 0 || successes < 0 || successes > trials) return w;
  const double n = trials, p = successes / n, z2 = kZ95 * kZ95;
  const double denom = 1.0 + z2 / n;
  const double center = (p + z2 / (2.0 * n)) / denom;
  const double half = kZ95 * std::sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom;
  w.low = std::max(0.0, center - half);
  w.high = std::min(1.0, center + half);
  // Exact ends: at 0/n the low end is 0, at n/n the high end is 1 (the formula
  // gives them up to rounding).
  if (successes == 0) w.low = 0.0;
  if (successes == trials) w.high = 1.0;
  return w;
}

double McNemarExactP(int only_a, int only_b) {
  const int n = only_a + only_b;
  if (n <= 0) return 1.0;
  const int k = std::min(only_a, only_b);
  // Sum of C(n, i) / 2^n for i <= k. Up to n = 1000 by the recurrence
  // C(n, i) = C(n, i-1) (n-i+1) / i on 2^-n (exact for small n: the terms are
  // integers times a power of two); beyond, 2^-n underflows, so in log space.
  double sum = 0.0;
  if (n <= 1000) {
    double term = std::ldexp(1.0, -n);
    for (int i = 0; i <= k; ++i) {
      if (i > 0) term = term * (n - i + 1) / i;
      sum += term;
    }
  } else {
    const double log_half_n = -n * std::log(2.0);
    for (int i = 0; i <= k; ++i) {
      sum += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) + log_half_n);
    }
  }
  return std::min(1.0, 2.0 * sum);
}

double WilcoxonSignedRankP(const std::vector<double>& differences) {
  std::vector<double> d;
  for (double x : differences) {
    if (Finite(x) && x != 0.0) d.push_back(x);
  }
  if (d.size() < 10) return kNaN;
  std::vector<double> mag(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) mag[i] = std::fabs(d[i]);
  double ties = 0.0;
  const std::vector<double> r = AverageRanks(mag, &ties);
  double w_plus = 0.0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d[i] > 0) w_plus += r[i];
  }
  const double n = static_cast<double>(d.size());
  const double mean = n * (n + 1.0) / 4.0;
  const double var = n * (n + 1.0) * (2.0 * n + 1.0) / 24.0 - ties / 48.0;
  if (!(var > 0.0)) return kNaN;
  const double z = (w_plus - mean) / std::sqrt(var);
  return std::erfc(std::fabs(z) / std::sqrt(2.0));
}

MonteCarloSummary Summarize(std::string scenario, std::vector<std::string> variant_names, int trials,
                            std::vector<TrialOutcome> outcomes) {
  std::sort(outcomes.begin(), outcomes.end(), ByVariantTrial);
  MonteCarloSummary s;
  s.scenario = std::move(scenario);
  s.trials = trials;
  s.variants = std::move(variant_names);
  const std::size_t nv = s.variants.size();
  std::vector<std::vector<const TrialOutcome*>> by_variant(nv);
  for (const TrialOutcome& o : outcomes) {
    if (o.variant >= 0 && static_cast<std::size_t>(o.variant) < nv) by_variant[static_cast<std::size_t>(o.variant)].push_back(&o);
  }

  for (std::size_t v = 0; v < nv; ++v) {
    const auto& list = by_variant[v];
    VariantSummary vs;
    vs.name = s.variants[v];
    vs.trials = static_cast<int>(list.size());
    std::vector<double> settle, steady, tilt, p50, p99, pmax;
    for (const TrialOutcome* o : list) {
      if (o->success) {
        ++vs.successes;
      } else {
        ++vs.failures_by_status[o->status.empty() ? std::string("error") : o->status];
      }
      if (!Finite(o->settle_time_s)) ++vs.never_settled;
      settle.push_back(o->settle_time_s);
      steady.push_back(o->steady_state_px);
      tilt.push_back(o->max_tilt_deg);
      p50.push_back(o->solve_p50_us);
      p99.push_back(o->solve_p99_us);
      pmax.push_back(o->solve_max_us);
      vs.infeasible += o->infeasible;
      vs.fallbacks += o->fallbacks;
    }
    if (vs.trials > 0) vs.success_rate = static_cast<double>(vs.successes) / vs.trials;
    const WilsonInterval w = Wilson95(vs.successes, vs.trials);
    vs.success_ci_low = w.low;
    vs.success_ci_high = w.high;
    vs.settle_time_s = ComputeQuantiles(settle);
    vs.steady_state_px = ComputeQuantiles(steady);
    vs.max_tilt_deg = ComputeQuantiles(tilt);
    vs.solve_p50_us = ComputeQuantiles(p50);
    vs.solve_p99_us = ComputeQuantiles(p99);
    vs.solve_max_us = ComputeQuantiles(pmax);
    std::vector<const TrialOutcome*> order = list;
    const std::size_t k = std::min(kWorst, order.size());
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k), order.end(),
                      [](const TrialOutcome* x, const TrialOutcome* y) { return Worse(*x, *y); });
    for (std::size_t i = 0; i < k; ++i) vs.worst.push_back(*order[i]);
    s.per_variant.push_back(std::move(vs));
  }

  // Paired comparisons against variant 0, matched by trial index (lists are sorted by trial).
  for (std::size_t v = 1; v < nv; ++v) {
    PairedComparison c;
    c.a = s.variants[0];
    c.b = s.variants[v];
    std::vector<double> diffs;
    const auto& la = by_variant[0];
    const auto& lb = by_variant[v];
    std::size_t i = 0, j = 0;
    while (i < la.size() && j < lb.size()) {
      if (la[i]->trial < lb[j]->trial) {
        ++i;
      } else if (lb[j]->trial < la[i]->trial) {
        ++j;
      } else {
        const TrialOutcome& a = *la[i];
        const TrialOutcome& b = *lb[j];
        ++c.pairs;
        if (a.success && b.success) {
          ++c.both_success;
        } else if (a.success) {
          ++c.only_a;
        } else if (b.success) {
          ++c.only_b;
        } else {
          ++c.neither;
        }
        if (Finite(a.steady_state_px) && Finite(b.steady_state_px)) diffs.push_back(b.steady_state_px - a.steady_state_px);
        ++i;
        ++j;
      }
    }
    c.mcnemar_p = McNemarExactP(c.only_a, c.only_b);
    c.median_steady_diff_px = Median(diffs);
    c.wilcoxon_p = WilcoxonSignedRankP(diffs);
    s.comparisons.push_back(std::move(c));
  }

  // Parameter influence: AUC of each parameter between successes and failures.
  std::map<std::string, std::vector<std::pair<double, bool>>> values;
  for (const TrialOutcome& o : outcomes) {
    if (o.variant < 0 || static_cast<std::size_t>(o.variant) >= nv) continue;
    for (const auto& [path, x] : o.sampled) {
      if (Finite(x)) values[path].emplace_back(x, o.success);
    }
  }
  for (const auto& [path, vals] : values) {
    ParameterInfluence pi;
    pi.parameter = path;
    pi.trials = static_cast<int>(vals.size());
    std::vector<double> x(vals.size());
    double n_succ = 0;
    for (std::size_t i = 0; i < vals.size(); ++i) {
      x[i] = vals[i].first;
      if (vals[i].second) ++n_succ;
    }
    const double n_fail = static_cast<double>(vals.size()) - n_succ;
    if (n_succ > 0 && n_fail > 0) {
      const std::vector<double> r = AverageRanks(x, nullptr);
      double rank_sum = 0.0;
      for (std::size_t i = 0; i < vals.size(); ++i) {
        if (vals[i].second) rank_sum += r[i];
      }
      pi.auc = (rank_sum - n_succ * (n_succ + 1.0) / 2.0) / (n_succ * n_fail);
      pi.separation = std::fabs(pi.auc - 0.5);
    }
    s.parameter_influence.push_back(std::move(pi));
  }
  std::stable_sort(s.parameter_influence.begin(), s.parameter_influence.end(),
                   [](const ParameterInfluence& x, const ParameterInfluence& y) { return x.separation > y.separation; });
  if (!s.parameter_influence.empty() && Finite(s.parameter_influence.front().auc)) {
    s.most_influential_parameter = s.parameter_influence.front().parameter;
  }
  return s;
}

MonteCarloAccumulator::MonteCarloAccumulator(std::string scenario, std::vector<std::string> variant_names, int trials)
    : scenario_(std::move(scenario)), variant_names_(std::move(variant_names)), trials_(trials) {
  if (trials_ > 0) outcomes_.reserve(static_cast<std::size_t>(trials_) * variant_names_.size());
}

void MonteCarloAccumulator::Add(TrialOutcome outcome) {
  if (outcome.variant < 0 || static_cast<std::size_t>(outcome.variant) >= variant_names_.size()) {
    throw std::invalid_argument("MonteCarloAccumulator: variant " + std::to_string(outcome.variant) +
                                " out of range (" + std::to_string(variant_names_.size()) + " variants)");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (outcome.success) ++successes_;
  outcomes_.push_back(std::move(outcome));
}

MonteCarloSummary MonteCarloAccumulator::Summarize() const {
  return server::Summarize(scenario_, variant_names_, trials_, Outcomes());
}

std::vector<TrialOutcome> MonteCarloAccumulator::Outcomes() const {
  std::vector<TrialOutcome> copy;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    copy = outcomes_;
  }
  std::sort(copy.begin(), copy.end(), ByVariantTrial);
  return copy;
}

std::size_t MonteCarloAccumulator::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return outcomes_.size();
}

int MonteCarloAccumulator::successes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return successes_;
}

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

std::string FormatSummary(const MonteCarloSummary& s) {
  std::ostringstream out;
  out << "Monte Carlo: " << s.scenario << ", " << s.trials << " trials x " << s.variants.size() << " variants";
  if (s.wall_time_s > 0) out << ", " << FormatNum(s.wall_time_s) << " s wall, " << FormatNum(s.trials_per_second) << " trials/s";
  out << "\n";
  auto q = [&](const char* name, const Quantiles& x) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "    %-16s p5 %-10s p50 %-10s p95 %-10s", name, FormatNum(x.p5).c_str(),
                  FormatNum(x.p50).c_str(), FormatNum(x.p95).c_str());
    out << buf;
    if (x.non_finite > 0) out << " (" << x.non_finite << " none)";
    out << "\n";
  };
  for (const VariantSummary& v : s.per_variant) {
    out << "\n" << v.name << ": success " << v.successes << "/" << v.trials << " = " << FormatNum(100.0 * v.success_rate, 4)
        << "% [95% CI " << FormatNum(100.0 * v.success_ci_low, 4) << ", " << FormatNum(100.0 * v.success_ci_high, 4)
        << "]\n";
    q("settle_time_s", v.settle_time_s);
    q("steady_state_px", v.steady_state_px);
    q("max_tilt_deg", v.max_tilt_deg);
    q("solve_p50_us", v.solve_p50_us);
    q("solve_p99_us", v.solve_p99_us);
    q("solve_max_us", v.solve_max_us);
    out << "    never settled " << v.never_settled << ", infeasible " << v.infeasible << ", fallbacks " << v.fallbacks
        << "\n";
    if (!v.failures_by_status.empty()) {
      out << "    failures:";
      for (const auto& [status, n] : v.failures_by_status) out << " " << status << " " << n;
      out << "\n";
    }
    if (!v.worst.empty()) out << "    worst trials:\n";
    for (const TrialOutcome& o : v.worst) {
      out << "      trial " << o.trial << " seed " << o.seed << " " << o.status << " steady " << FormatNum(o.steady_state_px)
          << " px";
      if (!o.reason.empty()) out << " (" << o.reason << ")";
      if (!o.sampled.empty()) {
        out << "\n        ";
        for (std::size_t i = 0; i < o.sampled.size(); ++i) {
          out << (i ? ", " : "") << o.sampled[i].first << "=" << FormatNum(o.sampled[i].second, 6);
        }
      }
      out << "\n";
    }
  }
  if (!s.comparisons.empty()) out << "\npaired comparisons (same trials):\n";
  for (const PairedComparison& c : s.comparisons) {
    out << "  " << c.b << " vs " << c.a << ": " << c.pairs << " pairs, both " << c.both_success << ", only " << c.a << " "
        << c.only_a << ", only " << c.b << " " << c.only_b << ", neither " << c.neither << "; McNemar p "
        << FormatNum(c.mcnemar_p) << "; median steady diff " << FormatNum(c.median_steady_diff_px) << " px, Wilcoxon p "
        << FormatNum(c.wilcoxon_p) << "\n";
  }
  if (!s.most_influential_parameter.empty()) {
    out << "\nmost influential parameter: " << s.most_influential_parameter << " (AUC "
        << FormatNum(s.parameter_influence.front().auc, 3) << ")\n";
  }
  return out.str();
}

std::optional<std::string> WriteTrialsCsv(const std::vector<TrialOutcome>& outcomes,
                                          const std::vector<std::string>& variant_names, const fs::path& file) {
  std::vector<const TrialOutcome*> rows;
  rows.reserve(outcomes.size());
  for (const TrialOutcome& o : outcomes) rows.push_back(&o);
  std::sort(rows.begin(), rows.end(), [](const TrialOutcome* x, const TrialOutcome* y) { return ByVariantTrial(*x, *y); });
  std::vector<std::string> columns;
  std::map<std::string, std::size_t> column_of;
  for (const TrialOutcome* o : rows) {
    for (const auto& kv : o->sampled) {
      if (column_of.emplace(kv.first, columns.size()).second) columns.push_back(kv.first);
    }
  }
  std::string text =
      "variant,trial,seed,success,status,settle_time_s,steady_state_px,max_tilt_deg,solve_p50_us,solve_p99_us,"
      "solve_max_us,infeasible,fallbacks,features_lost_steps";
  for (const std::string& c : columns) {
    text += ',';
    CsvField(text, c);
  }
  text += ",reason\n";
  std::vector<double> values(columns.size());
  for (const TrialOutcome* o : rows) {
    const std::string name = (o->variant >= 0 && static_cast<std::size_t>(o->variant) < variant_names.size())
                                 ? variant_names[static_cast<std::size_t>(o->variant)]
                                 : std::to_string(o->variant);
    CsvField(text, name);
    text += ',' + std::to_string(o->trial) + ',' + std::to_string(o->seed) + ',' + (o->success ? "1" : "0") + ',';
    CsvField(text, o->status);
    for (double x : {o->settle_time_s, o->steady_state_px, o->max_tilt_deg, o->solve_p50_us, o->solve_p99_us,
                     o->solve_max_us}) {
      text += ',';
      CsvNum(text, x);
    }
    text += ',' + std::to_string(o->infeasible) + ',' + std::to_string(o->fallbacks) + ',' +
            std::to_string(o->features_lost_steps);
    std::fill(values.begin(), values.end(), kNaN);
    for (const auto& [path, x] : o->sampled) values[column_of[path]] = x;
    for (double x : values) {
      text += ',';
      CsvNum(text, x);
    }
    text += ',';
    CsvField(text, o->reason);
    text += '\n';
  }
  std::error_code ec;
  if (file.has_parent_path()) {
    fs::create_directories(file.parent_path(), ec);
    if (ec) return "csv: cannot create directory '" + file.parent_path().string() + "': " + ec.message();
  }
  std::FILE* f = std::fopen(file.c_str(), "wb");
  if (f == nullptr) return "csv: cannot write '" + file.string() + "': " + std::strerror(errno);
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) return "csv: cannot write '" + file.string() + "'";
  return std::nullopt;
}

// ----------------------------------------------------------------- plots

namespace {

std::string GpQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += '\'';
    out += c;
  }
  return out + "'";
}

void GpNum(std::string& out, double x) {
  if (!Finite(x)) {
    out += "NaN";
    return;
  }
  char tmp[32];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, x, std::chars_format::general, 7);
  out.append(tmp, r.ptr);
}

void NoData(std::string& s, const std::string& message) {
  s += "set xrange [0:1]\nset yrange [0:1]\nset label 99 " + GpQuote(message) +
       " at graph 0.5, graph 0.5 center\nplot NaN notitle\nunset label 99\n";
}

// Nearest-rank percentile of sorted finite values.
double Rank(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return kNaN;
  std::size_t k = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(sorted.size())));
  k = std::clamp<std::size_t>(k, 1, sorted.size());
  return sorted[k - 1];
}

std::string XTics(const std::vector<std::string>& names) {
  std::string s = "set xtics (";
  for (std::size_t i = 0; i < names.size(); ++i) {
    s += (i ? ", " : "") + GpQuote(names[i]) + " " + std::to_string(i + 1);
  }
  return s + ")\n";
}

struct MetricDef {
  const char* name;
  const char* label;
  double TrialOutcome::*field;
};

constexpr MetricDef kMetrics[] = {
    {"settle_time_s", "settle time (s)", &TrialOutcome::settle_time_s},
    {"steady_state_px", "steady-state error (px)", &TrialOutcome::steady_state_px},
    {"max_tilt_deg", "max tilt (deg)", &TrialOutcome::max_tilt_deg},
    {"solve_p50_us", "solve time p50 (us)", &TrialOutcome::solve_p50_us},
    {"solve_p99_us", "solve time p99 (us)", &TrialOutcome::solve_p99_us},
    {"solve_max_us", "solve time max (us)", &TrialOutcome::solve_max_us},
};

constexpr int kBins = 10;

std::vector<fs::path> PlotFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const MetricDef& m : kMetrics) files.push_back(dir / (std::string("mc_box_") + m.name + ".png"));
  files.push_back(dir / "mc_success_rate.png");
  files.push_back(dir / "mc_success_vs_parameter.png");
  return files;
}

std::string PlotScript(const MonteCarloSummary& summary, const std::vector<TrialOutcome>& outcomes,
                       const std::vector<fs::path>& files) {
  const std::size_t nv = summary.variants.size();
  std::string s = "set terminal pngcairo size 900,550 noenhanced font 'sans,10'\n";
  const std::string xr = "set xrange [0.4:" + std::to_string(nv) + ".6]\n";
  for (std::size_t m = 0; m < std::size(kMetrics); ++m) {
    const MetricDef& def = kMetrics[m];
    s += "reset\nset output " + GpQuote(files[m].string()) + "\nset title " +
         GpQuote(summary.scenario + ": " + def.label + " per variant (box p25-p75, whiskers p5-p95)") +
         "\nset ylabel " + GpQuote(def.label) + "\nset grid ytics\nset key off\n";
    std::string data = "$box" + std::to_string(m) + " << EOD\n";
    bool any = false;
    for (std::size_t v = 0; v < nv; ++v) {
      std::vector<double> x;
      for (const TrialOutcome& o : outcomes) {
        if (o.variant == static_cast<int>(v) && Finite(o.*def.field)) x.push_back(o.*def.field);
      }
      std::sort(x.begin(), x.end());
      any = any || !x.empty();
      data += std::to_string(v + 1);
      for (double p : {25.0, 5.0, 95.0, 75.0, 50.0}) {
        data += ' ';
        GpNum(data, Rank(x, p));
      }
      data += '\n';
    }
    data += "EOD\n";
    if (!any || nv == 0) {
      NoData(s, "no finite values");
      continue;
    }
    s += data + xr + XTics(summary.variants) + "set boxwidth 0.5\nset style fill solid 0.3\n";
    const std::string d = "$box" + std::to_string(m);
    s += "plot " + d + " using 1:2:3:4:5 with candlesticks lc rgb '#1f77b4' lw 1.5 whiskerbars, " + d +
         " using 1:6:6:6:6 with candlesticks lc rgb 'black' lw 2\n";
  }

  // Success rate with the Wilson interval.
  s += "reset\nset output " + GpQuote(files[std::size(kMetrics)].string()) + "\nset title " +
       GpQuote(summary.scenario + ": success rate per variant (95% Wilson interval)") +
       "\nset ylabel 'success rate'\nset grid ytics\nset key off\n";
  if (nv == 0) {
    NoData(s, "no variants");
  } else {
    s += "$rate << EOD\n";
    for (std::size_t v = 0; v < summary.per_variant.size(); ++v) {
      const VariantSummary& vs = summary.per_variant[v];
      s += std::to_string(v + 1) + ' ';
      GpNum(s, vs.success_rate);
      s += ' ';
      GpNum(s, vs.success_ci_low);
      s += ' ';
      GpNum(s, vs.success_ci_high);
      s += '\n';
    }
    s += "EOD\n" + xr + XTics(summary.variants) +
         "set yrange [0:1.05]\nset boxwidth 0.5\nset style fill solid 0.4\n"
         "plot $rate using 1:2 with boxes lc rgb '#2ca02c', $rate using 1:2:3:4 with yerrorbars lc rgb 'black' pt 7 lw 1.5\n";
  }

  // Success rate against the most influential parameter, binned.
  const std::string& param = summary.most_influential_parameter;
  s += "reset\nset output " + GpQuote(files[std::size(kMetrics) + 1].string()) + "\nset title " +
       GpQuote(summary.scenario + ": success rate vs " + (param.empty() ? std::string("(no parameter)") : param)) +
       "\nset xlabel " + GpQuote(param.empty() ? std::string("parameter") : param) +
       "\nset ylabel 'success rate'\nset grid\nset key outside right top\n";
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  std::vector<std::pair<int, std::pair<double, bool>>> pts;  // variant, (value, success)
  if (!param.empty()) {
    for (const TrialOutcome& o : outcomes) {
      if (o.variant < 0 || static_cast<std::size_t>(o.variant) >= nv) continue;
      for (const auto& [path, x] : o.sampled) {
        if (path == param && Finite(x)) {
          pts.push_back({o.variant, {x, o.success}});
          lo = std::min(lo, x);
          hi = std::max(hi, x);
        }
      }
    }
  }
  if (pts.empty()) {
    NoData(s, "no sampled parameter separates success from failure");
  } else {
    const double width = hi > lo ? (hi - lo) / kBins : 1.0;
    std::vector<std::vector<int>> n(nv, std::vector<int>(kBins, 0)), ok(nv, std::vector<int>(kBins, 0));
    for (const auto& [v, p] : pts) {
      const int b = std::clamp(static_cast<int>(std::floor((p.first - lo) / width)), 0, kBins - 1);
      ++n[static_cast<std::size_t>(v)][static_cast<std::size_t>(b)];
      if (p.second) ++ok[static_cast<std::size_t>(v)][static_cast<std::size_t>(b)];
    }
    s += "$bins << EOD\n";
    for (int b = 0; b < kBins; ++b) {
      GpNum(s, lo + (b + 0.5) * width);
      for (std::size_t v = 0; v < nv; ++v) {
        s += ' ';
        const int nb = n[v][static_cast<std::size_t>(b)];
        GpNum(s, nb > 0 ? static_cast<double>(ok[v][static_cast<std::size_t>(b)]) / nb : kNaN);
      }
      s += '\n';
    }
    s += "EOD\nset yrange [0:1.05]\nplot ";
    for (std::size_t v = 0; v < nv; ++v) {
      s += "$bins using 1:" + std::to_string(v + 2) + " with linespoints lw 1.5 pt 7 title " +
           GpQuote(summary.variants[v]) + (v + 1 < nv ? ", " : "\n");
    }
  }
  s += "set output\n";
  return s;
}

}  // namespace

std::optional<std::string> WriteMonteCarloPlots(const MonteCarloSummary& summary,
                                                const std::vector<TrialOutcome>& outcomes, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    return "plots: cannot create directory '" + dir.string() + "'" + (ec ? ": " + ec.message() : std::string());
  }
  const std::string stem = ".servobench_mc_plots_" + std::to_string(::getpid());
  const fs::path script_file = dir / (stem + ".gp");
  const std::vector<fs::path> files = PlotFiles(dir);
  {
    const std::string script = PlotScript(summary, outcomes, files);
    std::FILE* f = std::fopen(script_file.c_str(), "wb");
    if (f == nullptr) return "plots: cannot write to directory '" + dir.string() + "'";
    const bool ok = std::fwrite(script.data(), 1, script.size(), f) == script.size();
    if (std::fclose(f) != 0 || !ok) {
      fs::remove(script_file, ec);
      return "plots: cannot write '" + script_file.string() + "'";
    }
  }
  if (std::string err = internal::RunGnuplotScript(script_file); !err.empty()) return err;
  for (const fs::path& p : files) {
    if (!fs::exists(p, ec) || fs::file_size(p, ec) == 0) return "plots: gnuplot did not write '" + p.string() + "'";
  }
  return std::nullopt;
}

}  // namespace servobench::server
