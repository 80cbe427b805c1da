// Trials -> sensitivity inputs -> indices, per variant and metric
// (engine/mc_sensitivity.h).
#include "servobench/server/engine/mc_sensitivity.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/scenario/saltelli_design.h"

namespace servobench::server {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Below these, an index is mostly noise: the metric is reported "too_few".
constexpr std::size_t kMinTrials = 10;        // random design
constexpr int kMinBaseSamples = 8;            // Saltelli design

struct MetricDef {
  const char* name;
  double (*of)(const TrialOutcome&);
};

constexpr MetricDef kMetrics[] = {
    {"steady_state_px", [](const TrialOutcome& o) { return o.steady_state_px; }},
    {"settle_time_s", [](const TrialOutcome& o) { return o.settle_time_s; }},
    {"max_tilt_deg", [](const TrialOutcome& o) { return o.max_tilt_deg; }},
    {"success", [](const TrialOutcome& o) { return o.success ? 1.0 : 0.0; }},
};

// The fields, from the analysis or in the order the trials first name them.
std::vector<std::string> Fields(const std::vector<const TrialOutcome*>& trials, const McAnalysis& analysis) {
  if (!analysis.parameters.empty()) return analysis.parameters;
  std::vector<std::string> names;
  for (const TrialOutcome* o : trials)
    for (const auto& kv : o->sampled)
      if (std::find(names.begin(), names.end(), kv.first) == names.end()) names.push_back(kv.first);
  return names;
}

// x[i][t]: field i of trial t (NaN when the trial did not sample it).
std::vector<std::vector<double>> Columns(const std::vector<const TrialOutcome*>& trials,
                                         const std::vector<std::string>& fields) {
  std::map<std::string, std::size_t> column;
  for (std::size_t i = 0; i < fields.size(); ++i) column.emplace(fields[i], i);
  std::vector<std::vector<double>> x(fields.size(), std::vector<double>(trials.size(), kNaN));
  for (std::size_t t = 0; t < trials.size(); ++t) {
    const auto& sampled = trials[t]->sampled;
    for (std::size_t s = 0; s < sampled.size(); ++s) {
      // Usually in draw order (not after a JSON round trip, which sorts by name).
      std::size_t i = fields.size();
      if (s < fields.size() && sampled[s].first == fields[s]) {
        i = s;
      } else if (const auto it = column.find(sampled[s].first); it != column.end()) {
        i = it->second;
      }
      if (i < fields.size()) x[i][t] = sampled[s].second;
    }
  }
  return x;
}

// Rows of the trials in `keep` only.
std::vector<std::vector<double>> Select(const std::vector<std::vector<double>>& x, const std::vector<std::size_t>& keep) {
  std::vector<std::vector<double>> out(x.size());
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t t : keep) out[i].push_back(x[i][t]);
  return out;
}

void SetMoments(MetricSensitivity& m, const std::vector<double>& y) {
  double sum = 0.0;
  for (double v : y) sum += v;
  m.mean = y.empty() ? kNaN : sum / static_cast<double>(y.size());
  double ss = 0.0;
  for (double v : y) ss += (v - m.mean) * (v - m.mean);
  m.variance = y.empty() ? kNaN : ss / static_cast<double>(y.size());
}

// Most influential first; NaN last; ties keep the draw order.
void Rank(MetricSensitivity& m, bool by_total) {
  auto key = [&](const ParameterSensitivity& p) {
    const double v = by_total ? p.total.value : p.first_order.value;
    return std::isfinite(v) ? v : -std::numeric_limits<double>::infinity();
  };
  std::stable_sort(m.ranking.begin(), m.ranking.end(),
                   [&](const ParameterSensitivity& a, const ParameterSensitivity& b) { return key(a) > key(b); });
}

MetricSensitivity AnalyzeRandom(const std::vector<const TrialOutcome*>& trials, const MetricDef& metric,
                                const std::vector<std::string>& fields, const std::vector<std::vector<double>>& x,
                                const ResamplingOptions& resampling) {
  MetricSensitivity m;
  m.metric = metric.name;
  m.method = "correlation_ratio";
  std::vector<std::size_t> keep;
  std::vector<double> y;
  for (std::size_t t = 0; t < trials.size(); ++t) {
    const double v = metric.of(*trials[t]);
    bool finite = std::isfinite(v);
    for (const auto& column : x) finite = finite && std::isfinite(column[t]);
    if (finite) {
      keep.push_back(t);
      y.push_back(v);
    }
  }
  m.samples = static_cast<int>(keep.size());
  m.left_out = static_cast<int>(trials.size() - keep.size());
  SetMoments(m, y);
  const std::vector<std::vector<double>> xs = Select(x, keep);
  if (y.size() < kMinTrials) {
    m.skipped = "too_few";
    return m;
  }
  if (!(m.variance > 0.0)) {
    m.skipped = "no_variance";
    return m;
  }
  const Result<CorrelationRatios> r = EstimateCorrelationRatios(xs, y, resampling);
  if (!r) {
    m.skipped = "too_few";
    return m;
  }
  m.explained = r->sum;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    ParameterSensitivity p;
    p.parameter = fields[i];
    p.first_order = r->per_input[i].index;
    p.p_value = r->per_input[i].p_value;
    p.p_family = r->per_input[i].p_family;
    p.shape = ShapeOfEffect(xs[i], y);
    m.ranking.push_back(std::move(p));
  }
  Rank(m, false);
  return m;
}

MetricSensitivity AnalyzeSaltelli(const std::vector<const TrialOutcome*>& trials, const MetricDef& metric,
                                  const std::vector<std::string>& fields, const std::vector<std::vector<double>>& x,
                                  const ResamplingOptions& resampling) {
  MetricSensitivity m;
  m.metric = metric.name;
  m.method = "sobol_saltelli";
  const int k = static_cast<int>(fields.size());
  if (k < 1) {
    m.skipped = "too_few";
    return m;
  }
  const std::size_t stride = static_cast<std::size_t>(SaltelliTrialsPerSample(k));
  // Trial index into `trials` per cell of each base sample that has any trial.
  std::map<std::int64_t, std::vector<std::size_t>> cells;
  constexpr std::size_t kMissing = static_cast<std::size_t>(-1);
  for (std::size_t t = 0; t < trials.size(); ++t) {
    const std::int64_t trial = trials[t]->trial;
    if (trial < 0) continue;
    std::vector<std::size_t>& row = cells[trial / static_cast<std::int64_t>(stride)];
    if (row.empty()) row.assign(stride, kMissing);
    row[static_cast<std::size_t>(trial % static_cast<std::int64_t>(stride))] = t;
  }
  std::vector<double> rows;                  // the usable base samples' outputs, row by row
  std::vector<std::size_t> independent;      // their A and B trials (for the shapes and moments)
  for (const auto& [sample, row] : cells) {
    bool usable = true;
    for (std::size_t t : row) usable = usable && t != kMissing && std::isfinite(metric.of(*trials[t]));
    if (!usable) {
      ++m.left_out;
      continue;
    }
    for (std::size_t t : row) rows.push_back(metric.of(*trials[t]));
    independent.push_back(row.front());
    independent.push_back(row.back());
  }
  m.samples = static_cast<int>(rows.size() / stride);
  std::vector<double> y;
  for (std::size_t t : independent) y.push_back(metric.of(*trials[t]));
  SetMoments(m, y);
  if (m.samples < kMinBaseSamples) {
    m.skipped = "too_few";
    return m;
  }
  if (!(m.variance > 0.0)) {
    m.skipped = "no_variance";
    return m;
  }
  const Result<SobolIndices> r = EstimateSobolIndices(rows, k, resampling);
  if (!r) {
    m.skipped = "no_variance";
    return m;
  }
  m.explained = r->first_order_sum;
  const std::vector<std::vector<double>> xs = Select(x, independent);
  for (std::size_t i = 0; i < fields.size(); ++i) {
    ParameterSensitivity p;
    p.parameter = fields[i];
    p.first_order = r->first_order[i];
    p.total = r->total[i];
    p.shape = ShapeOfEffect(xs[i], y);
    m.ranking.push_back(std::move(p));
  }
  Rank(m, true);
  return m;
}

}  // namespace

McAnalysis AnalysisOf(const MonteCarloSpec& spec) {
  McAnalysis a;
  a.design = spec.design;
  a.parameters = spec.sampled_paths;
  a.success_px = spec.success_px;
  return a;
}

std::vector<MetricSensitivity> AnalyzeSensitivity(const std::vector<const TrialOutcome*>& trials,
                                                  const McAnalysis& analysis, std::uint64_t seed) {
  const std::vector<std::string> fields = Fields(trials, analysis);
  const std::vector<std::vector<double>> x = Columns(trials, fields);
  std::vector<MetricSensitivity> out;
  for (std::size_t i = 0; i < std::size(kMetrics); ++i) {
    ResamplingOptions resampling;
    resampling.bootstrap = analysis.design == McDesign::kSobolSaltelli ? analysis.sobol_bootstrap : analysis.ratio_bootstrap;
    resampling.permutations = analysis.permutations;
    resampling.seed = analysis.seed + 16 * seed + i;
    MetricSensitivity m = analysis.design == McDesign::kSobolSaltelli
                              ? AnalyzeSaltelli(trials, kMetrics[i], fields, x, resampling)
                              : AnalyzeRandom(trials, kMetrics[i], fields, x, resampling);
    m.finding = FindingLine(m, fields);
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace servobench::server
