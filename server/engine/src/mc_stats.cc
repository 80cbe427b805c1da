// Monte Carlo statistics; see mc_stats.h for the definitions and formats.
#include "servobench/server/engine/mc_stats.h"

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

#include "servobench/server/scenario/saltelli_design.h"

namespace servobench::server {
namespace {

constexpr double kNaN = TrialOutcome::kNaN;
constexpr double kZ95 = 1.959963984540054;
constexpr std::size_t kWorst = 5;

bool Finite(double x) { return std::isfinite(x); }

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

}  // namespace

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

namespace {

using OutcomeList = std::vector<const TrialOutcome*>;

// One variant's counts, quantiles and worst trials.
VariantSummary SummarizeVariant(std::string name, const OutcomeList& list) {
  VariantSummary vs;
  vs.name = std::move(name);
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
  OutcomeList order = list;
  const std::size_t k = std::min(kWorst, order.size());
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k), order.end(),
                    [](const TrialOutcome* x, const TrialOutcome* y) { return Worse(*x, *y); });
  for (std::size_t i = 0; i < k; ++i) vs.worst.push_back(*order[i]);
  return vs;
}

// Variant b against variant a, matched by trial index (both lists sorted by trial).
PairedComparison ComparePaired(std::string a_name, const OutcomeList& la, std::string b_name, const OutcomeList& lb) {
  PairedComparison c;
  c.a = std::move(a_name);
  c.b = std::move(b_name);
  std::vector<double> diffs;
  std::size_t i = 0, j = 0;
  while (i < la.size() && j < lb.size()) {
    if (la[i]->trial < lb[j]->trial) {
      ++i;
      continue;
    }
    if (lb[j]->trial < la[i]->trial) {
      ++j;
      continue;
    }
    const TrialOutcome& a = *la[i++];
    const TrialOutcome& b = *lb[j++];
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
  }
  c.mcnemar_p = McNemarExactP(c.only_a, c.only_b);
  c.median_steady_diff_px = Median(diffs);
  c.wilcoxon_p = WilcoxonSignedRankP(diffs);
  return c;
}

// The design's fields and the sensitivity of each variant (over that
// variant's trials only: a variant changes how the fields act).
void AddSensitivity(const std::vector<TrialOutcome>& outcomes, const std::vector<OutcomeList>& by_variant,
                    const McAnalysis& analysis, int trials, MonteCarloSummary& s) {
  s.design = DesignName(analysis.design);
  s.success_px = analysis.success_px;
  if (analysis.design == McDesign::kSobolSaltelli && !analysis.parameters.empty())
    s.base_samples = trials / static_cast<int>(SaltelliTrialsPerSample(static_cast<int>(analysis.parameters.size())));
  s.parameters = analysis.parameters;
  if (s.parameters.empty()) {  // in the order the trials first name them
    std::set<std::string> seen;
    for (const TrialOutcome& o : outcomes)
      for (const auto& kv : o.sampled)
        if (seen.insert(kv.first).second) s.parameters.push_back(kv.first);
  }
  McAnalysis fields = analysis;
  fields.parameters = s.parameters;
  for (std::size_t v = 0; v < by_variant.size(); ++v)
    s.per_variant[v].sensitivity = AnalyzeSensitivity(by_variant[v], fields, v);
}

}  // namespace

MonteCarloSummary Summarize(std::string scenario, std::vector<std::string> variant_names, int trials,
                            std::vector<TrialOutcome> outcomes, const McAnalysis& analysis) {
  std::sort(outcomes.begin(), outcomes.end(), ByVariantTrial);
  MonteCarloSummary s;
  s.scenario = std::move(scenario);
  s.trials = trials;
  s.variants = std::move(variant_names);
  const std::size_t nv = s.variants.size();
  std::vector<OutcomeList> by_variant(nv);
  for (const TrialOutcome& o : outcomes) {
    if (o.variant >= 0 && static_cast<std::size_t>(o.variant) < nv) by_variant[static_cast<std::size_t>(o.variant)].push_back(&o);
  }
  for (std::size_t v = 0; v < nv; ++v) s.per_variant.push_back(SummarizeVariant(s.variants[v], by_variant[v]));
  for (std::size_t v = 1; v < nv; ++v)
    s.comparisons.push_back(ComparePaired(s.variants[0], by_variant[0], s.variants[v], by_variant[v]));
  AddSensitivity(outcomes, by_variant, analysis, trials, s);
  return s;
}

MonteCarloAccumulator::MonteCarloAccumulator(std::string scenario, std::vector<std::string> variant_names, int trials,
                                             McAnalysis analysis)
    : scenario_(std::move(scenario)),
      variant_names_(std::move(variant_names)),
      trials_(trials),
      analysis_(std::move(analysis)) {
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
  return server::Summarize(scenario_, variant_names_, trials_, Outcomes(), analysis_);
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

}  // namespace servobench::server
