// Which sampled field explains the spread of each metric of a Monte Carlo
// study, per variant (docs/montecarlo.md, "Sensitivity"). The estimators
// are in sensitivity.h; this file turns trials into their inputs.
//
// Metrics: steady_state_px, settle_time_s, max_tilt_deg and success (1 for
// a success, 0 otherwise), each against every sampled field
// (MonteCarloSpec::sampled_paths).
//   design random          correlation ratio of each field (first-order
//                          index from given data) with its permutation p and
//                          bootstrap interval, over the trials whose metric is
//                          finite; ranked by the index.
//   design sobol_saltelli  Sobol' first-order and total indices with
//                          bootstrap intervals over the base samples whose
//                          k + 2 trials all ran with a finite metric (an
//                          incomplete or non-finite base sample is left out);
//                          ranked by the total index.
// Fewer than 10 trials (random) or 8 base samples (sobol_saltelli) with a
// finite metric: no indices, skipped "too_few".
// Both: the shape of each field's effect (ShapeOfEffect; for the Saltelli
// design over its A and B trials, which are independent draws), and the
// share of variance that single fields explain (sum of first-order indices).
// Ties in the ranking keep the draw order. Deterministic: the trials are
// taken in trial order and every resampling seed is fixed.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "servobench/server/engine/sensitivity.h"
#include "servobench/server/scenario/montecarlo.h"

namespace servobench::server {

struct TrialOutcome;

// What the analysis needs to know about the study.
struct McAnalysis {
  McDesign design = McDesign::kRandom;
  std::vector<std::string> parameters;  // sampled fields in draw order; empty: in the order the trials first name them
  double success_px = std::numeric_limits<double>::quiet_NaN();  // the success threshold, for the reports
  // Resampling: Sobol' indices cost O(N k) per resample, the correlation
  // ratio O(n k): 200 resamples keep 10,000 trials x 14 fields under a
  // second (bench/sensitivity_benchmark.cc).
  int sobol_bootstrap = 500;
  int ratio_bootstrap = 200;
  int permutations = 199;
  std::uint64_t seed = 1;
};
[[nodiscard]] McAnalysis AnalysisOf(const MonteCarloSpec& spec);

struct ParameterSensitivity {
  std::string parameter;       // concrete path, e.g. vehicles[0].rotors.thrust_scale
  IndexEstimate first_order;   // S_i (sobol_saltelli) or the correlation ratio (random)
  IndexEstimate total;         // ST_i (sobol_saltelli); NaN for random
  double p_value = std::numeric_limits<double>::quiet_NaN();   // random: permutation p; NaN for sobol_saltelli
  double p_family = std::numeric_limits<double>::quiet_NaN();  // random: family-wise over the fields (max-T)
  EffectShape shape = EffectShape::kFlat;
};

struct MetricSensitivity {
  std::string metric;          // steady_state_px, settle_time_s, max_tilt_deg, success
  std::string method;          // "correlation_ratio" or "sobol_saltelli"
  int samples = 0;             // trials (random) or base samples (sobol_saltelli) analysed
  int left_out = 0;            // left out: non-finite metric (or, sobol_saltelli, an incomplete base sample)
  double mean = std::numeric_limits<double>::quiet_NaN();
  double variance = std::numeric_limits<double>::quiet_NaN();
  IndexEstimate explained;     // sum of the first-order indices
  std::vector<ParameterSensitivity> ranking;  // most influential first
  std::string skipped;         // why there are no indices ("" when analysed): "no_variance", "too_few"
  std::string finding;         // one line in plain words (FindingLine)
};

// trials: one variant's outcomes sorted by trial. seed varies the
// resampling per variant (each metric adds its index).
[[nodiscard]] std::vector<MetricSensitivity> AnalyzeSensitivity(const std::vector<const TrialOutcome*>& trials,
                                                                const McAnalysis& analysis, std::uint64_t seed);

// The finding of one metric (findings.cc), e.g.
//   "steady_state_px: 87% from rotors.thrust_scale (both directions); nothing else above 5%"
// Named: up to three fields with an index of at least 5% (the total index
// for sobol_saltelli, the correlation ratio with family-wise p < 0.05 for random), with
// the shape in words; then what is left ("clearly" when a field above 5%
// is left out for its p), and the share no single field
// explains when it is 20% or more. Paths lose a "vehicles[0]." that all
// fields share.
[[nodiscard]] std::string FindingLine(const MetricSensitivity& metric, const std::vector<std::string>& parameters);

// The path as the findings and plots show it.
[[nodiscard]] std::string ShortParameterName(const std::string& path, const std::vector<std::string>& parameters);

}  // namespace servobench::server
