// Monte Carlo statistics (docs/architecture.md "Metrics": Monte Carlo
// adds distributions, success rate and the worst trials with their seeds).
//
// The runner reduces every trial of every variant to a TrialOutcome (a few
// numbers and the sampled parameter values; no time series) and streams it
// into a MonteCarloAccumulator from any thread, in any order. Summarize()
// sorts by (variant, trial) first, so the summary, its JSON and its text do
// not depend on the order of Add() calls nor on the number of workers.
//
// Statistics:
//   success rate   successes / trials with the 95% Wilson score interval
//                  (p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n),
//                  z = 1.959963984540054; [NaN, NaN] for n = 0. Wilson rather
//                  than the normal (Wald) interval: it stays inside [0, 1] and
//                  is not degenerate at 0/n and n/n, which is where a robust
//                  controller lives.
//   Quantiles      p5/p50/p95 by the nearest rank (metrics.h Percentile) over
//                  the finite values only; `non_finite` counts the rest (e.g.
//                  trials that never settled); NaN when no value is finite.
//   worst trials   the 5 worst of a variant: failures first, by status
//                  severity error > crashed > diverged > lost_target >
//                  not_converged > converged, then by steady_state_px
//                  descending (NaN counts as worst), then by trial ascending.
//   paired         every variant b against variant 0 (a) over the trials both
//                  have (matched by trial index; the same seeds):
//                  McNemar's exact test: p = min(1, 2 P(X <= min(only_a, only_b))),
//                    X ~ Binomial(only_a + only_b, 1/2); 1 when there is no
//                    discordant pair.
//                  median_steady_diff_px: the median (mean of the two middle
//                    values for an even count) of b - a over pairs where both
//                    steady_state_px are finite; NaN when there are none.
//                  Wilcoxon signed-rank, two-sided, normal approximation with
//                    the tie correction, no continuity correction (as scipy's
//                    wilcoxon(zero_method='wilcox', correction=False,
//                    method='approx')): zero differences are dropped, |d| get
//                    average ranks, z = (W+ - n(n+1)/4) / sqrt(n(n+1)(2n+1)/24
//                    - sum(t^3 - t)/48), p = erfc(|z| / sqrt 2). NaN when fewer
//                    than 10 non-zero finite differences remain (the normal
//                    approximation is poor there) or when every |d| ties.
//   sensitivity    per variant and metric, which sampled field explains the
//                  spread (mc_sensitivity.h: the correlation ratio for the
//                  random design, Sobol' indices for sobol_saltelli), with a
//                  one-line finding.
//
// JSON (ToJson(MonteCarloSummary)); names are stable, non-finite numbers are null:
//   { "scenario", "trials", "variants": [name...],
//     "wall_time_s", "trials_per_second",
//     "design": "random" | "sobol_saltelli", "base_samples" (0 for random),
//     "success_px", "parameters": [path...]  (the sampled fields, draw order),
//     "per_variant": [{ "name", "trials", "successes", "success_rate",
//         "success_ci95": [low, high],
//         "settle_time_s" | "steady_state_px" | "max_tilt_deg" | "solve_p50_us" |
//         "solve_p99_us" | "solve_max_us": {"p5", "p50", "p95", "count", "non_finite"},
//         "never_settled", "infeasible", "fallbacks",
//         "failures_by_status": {status: count},
//         "worst": [trial...],
//         "sensitivity": [{ "metric", "method", "samples", "left_out", "mean",
//             "variance", "explained", "explained_ci95": [low, high],
//             "skipped", "finding",
//             "ranking": [{ "parameter", "first_order", "first_order_ci95",
//                 "total", "total_ci95", "p_value", "p_family", "shape" }...] }...] }],
//     "comparisons": [{ "a", "b", "pairs", "both_success", "only_a", "only_b",
//         "neither", "mcnemar_p", "median_steady_diff_px", "wilcoxon_p" }] }
//   trial (ToJson(TrialOutcome)): { "trial", "variant", "seed", "success",
//     "status", "reason", "settle_time_s", "steady_state_px", "max_tilt_deg",
//     "solve_p50_us", "solve_p99_us", "solve_max_us", "infeasible", "fallbacks",
//     "features_lost_steps", "sampled": {path: value} }
//   TrialOutcomeFromJson is its inverse (for outcomes that crossed a process
//   or MPI boundary as JSON).
//
// CSV (WriteTrialsCsv), one row per trial per variant, sorted by (variant,
// trial); columns:
//   variant, trial, seed, success, status, settle_time_s, steady_state_px,
//   max_tilt_deg, solve_p50_us, solve_p99_us, solve_max_us, infeasible,
//   fallbacks, features_lost_steps, <sampled parameter paths...>, reason
// Sampled columns in the order of first appearance over the sorted rows; a
// trial without a value for one writes `nan`. Numbers in shortest round-trip
// form (strtod gives the double back), NaN as `nan`, success as 0/1; fields
// with a comma, quote or newline are quoted ("" for a quote), RFC 4180.
//
// Plots (WriteMonteCarloPlots), PNG in <dir> (created), gnuplot as plots.cc:
//   mc_box_<metric>.png for settle_time_s, steady_state_px, max_tilt_deg,
//     solve_p50_us, solve_p99_us, solve_max_us: one box per variant, box
//     p25..p75, whiskers p5..p95, median line (finite values only);
//   mc_success_rate.png: success rate per variant with the Wilson interval;
//   mc_sensitivity_<metric>.png for steady_state_px, settle_time_s,
//     max_tilt_deg, success: one panel per variant side by side, one bar per
//     sampled field (draw order) with its 95% interval: the total index
//     (sobol_saltelli, first order as a dot) or the correlation ratio;
//   mc_scatter_<metric>.png for steady_state_px, settle_time_s, max_tilt_deg:
//     one row per variant, one panel per top-3 field of that variant's
//     ranking, every trial a point (successes and failures apart), the
//     success threshold (success_px) drawn on the steady-state error.
// Errors name the path; none throws.
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "servobench/server/engine/mc_sensitivity.h"
#include "servobench/server/engine/status.h"
#include "servobench/server/engine/metrics.h"

namespace servobench::server {

// One trial of one variant, reduced to what the statistics need.
struct TrialOutcome {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  int trial = 0;
  int variant = 0;
  std::uint64_t seed = 0;
  bool success = false;             // every segment of every vehicle converged
  std::string status;               // worst vehicle status, or "error" (the trial did not run)
  std::string reason;
  double settle_time_s = kNaN;      // max over vehicles/segments; NaN if any segment never settled
  double steady_state_px = kNaN;    // max over vehicles/segments; NaN if any segment's is NaN
  double max_tilt_deg = kNaN;       // max over vehicles
  double solve_p50_us = kNaN;       // max over MPC vehicles (count > 0); NaN without one
  double solve_p99_us = kNaN;
  double solve_max_us = kNaN;
  std::int64_t infeasible = 0;      // sums over vehicles
  std::int64_t fallbacks = 0;
  std::int64_t features_lost_steps = 0;
  std::vector<std::pair<std::string, double>> sampled;  // parameter path -> sampled value
};

// Reduces one run's metrics to an outcome. A run without vehicles (or
// without segments) is not a success: status "error" / "not_converged".
[[nodiscard]] TrialOutcome OutcomeFromMetrics(const RunMetrics& m, int trial, int variant, std::uint64_t seed);

// StatusSeverity (status.h) orders the outcomes' statuses.

struct Quantiles {
  double p5 = TrialOutcome::kNaN, p50 = TrialOutcome::kNaN, p95 = TrialOutcome::kNaN;
  int count = 0;        // finite values the quantiles are over
  int non_finite = 0;   // values left out
};
[[nodiscard]] Quantiles ComputeQuantiles(const std::vector<double>& values);

struct WilsonInterval {
  double low = TrialOutcome::kNaN, high = TrialOutcome::kNaN;
};
[[nodiscard]] WilsonInterval Wilson95(int successes, int trials);

// Exact two-sided McNemar p on the discordant counts (see above).
[[nodiscard]] double McNemarExactP(int only_a, int only_b);

// Two-sided Wilcoxon signed-rank p of the differences (see above; non-finite
// differences are dropped like zeros).
[[nodiscard]] double WilcoxonSignedRankP(const std::vector<double>& differences);

struct VariantSummary {
  std::string name;
  int trials = 0;
  int successes = 0;
  double success_rate = TrialOutcome::kNaN;
  double success_ci_low = TrialOutcome::kNaN, success_ci_high = TrialOutcome::kNaN;  // Wilson, 95%
  Quantiles settle_time_s, steady_state_px, max_tilt_deg, solve_p50_us, solve_p99_us, solve_max_us;
  int never_settled = 0;            // trials with NaN settle time
  std::int64_t infeasible = 0, fallbacks = 0;
  std::map<std::string, int> failures_by_status;  // over the trials that did not succeed
  std::vector<TrialOutcome> worst;  // up to 5, ordered as above
  std::vector<MetricSensitivity> sensitivity;  // per metric (mc_sensitivity.h)
};

struct PairedComparison {           // variant b against variant a on the same trials
  std::string a, b;
  int pairs = 0;
  int both_success = 0, only_a = 0, only_b = 0, neither = 0;
  double mcnemar_p = TrialOutcome::kNaN;
  double median_steady_diff_px = TrialOutcome::kNaN;  // b - a
  double wilcoxon_p = TrialOutcome::kNaN;
};

struct MonteCarloSummary {
  std::string scenario;
  int trials = 0;                   // trials per variant requested
  std::vector<std::string> variants;
  std::vector<VariantSummary> per_variant;
  std::vector<PairedComparison> comparisons;  // every variant against variant 0
  std::string design = "random";    // DesignName
  int base_samples = 0;             // sobol_saltelli: complete base samples of the trials requested
  double success_px = TrialOutcome::kNaN;
  std::vector<std::string> parameters;  // the sampled fields the sensitivity is over
  double wall_time_s = 0;           // set by the runner (Summarize leaves 0: the summary is deterministic)
  double trials_per_second = 0;
};

// Summary of outcomes in any order (sorted by (variant, trial) inside);
// outcomes whose variant is out of range are ignored. `analysis` says the
// design and the sampled fields (AnalysisOf(spec); the default: random,
// the fields as the trials name them).
[[nodiscard]] MonteCarloSummary Summarize(std::string scenario, std::vector<std::string> variant_names, int trials,
                                          std::vector<TrialOutcome> outcomes, const McAnalysis& analysis = {});

// Streaming accumulator; memory O(trials) small records.
class MonteCarloAccumulator {
 public:
  MonteCarloAccumulator(std::string scenario, std::vector<std::string> variant_names, int trials,
                        McAnalysis analysis = {});
  // Thread-safe. Throws std::invalid_argument for a variant index out of
  // range (a runner bug, not a trial outcome).
  void Add(TrialOutcome outcome);
  [[nodiscard]] MonteCarloSummary Summarize() const;
  [[nodiscard]] std::vector<TrialOutcome> Outcomes() const;  // sorted by (variant, trial)
  [[nodiscard]] std::size_t size() const;
  [[nodiscard]] int successes() const;  // so far, for a progress bar
  [[nodiscard]] const std::vector<std::string>& variant_names() const { return variant_names_; }

 private:
  std::string scenario_;
  std::vector<std::string> variant_names_;
  int trials_;
  McAnalysis analysis_;
  mutable std::mutex mutex_;
  std::vector<TrialOutcome> outcomes_;
  int successes_ = 0;
};

}  // namespace servobench::server
