// Variance-based global sensitivity analysis on plain arrays: which input
// explains how much of the variance of an output. mc_sensitivity.h applies
// it to the trials of a Monte Carlo study; the checks against functions
// whose indices are known in closed form (Ishigami, Sobol' g) are in
// tests/server/sensitivity_test.cc.
//
// Sobol' indices from the Saltelli design (scenario/saltelli_design.h):
// N base samples, each a row of k + 2 outputs (f(A), f(AB^1) .. f(AB^k),
// f(B)):
//   V     = variance (population, 1/2N) of the 2N values f(A_j), f(B_j)
//   S_i   = (1/N) sum_j f(B_j) (f(AB_j^i) - f(A_j)) / V     first order (Saltelli et al. 2010, Table 2 b)
//   ST_i  = (1/2N) sum_j (f(A_j) - f(AB_j^i))^2 / V        total (Jansen 1999; Saltelli et al. 2010, Table 2 f)
// (the formulas of SALib's sobol.analyze with calc_second_order=False;
// f(B) enters S_i centred on the mean of the 2N values, which leaves the
// estimate's expectation and cuts its variance, as SALib centres too).
// S_i is the share of the variance that input i explains alone; ST_i the
// share it takes part in, interactions included; sum S_i, the share that
// single inputs explain.
//
// Correlation ratio (given data: any sample of independent draws): the
// trials sorted by x_i and cut into M = clamp(round(sqrt(n)), 2, 32) runs
// of about n / M trials (QuantileBins: a run never splits equal values, so
// a two-valued input has two bins);
//   eta^2_i = sum_b n_b (mean_b - mean)^2 / sum (y - mean)^2 = Var(E[y | bin of x_i]) / Var(y),
// the first-order index estimated from given data (Plischke, Borgonovo &
// Smith 2013), corrected for its bias under no effect, (M - 1) / (n - 1),
// as the adjusted R^2 of a one-way analysis of variance:
//   index = 1 - (1 - eta^2) (n - 1) / (n - M), reported in [0, 1].
// The share single inputs explain sums the unclamped indices of the inputs
// the permutation test keeps (p_family below sum_alpha): with 14 inputs and
// 100 trials, the noise of the others would swamp the sum.
// It sees an effect of any shape (bad on both sides of the nominal, a
// step) but not interactions. How sure: a permutation test (y permuted P
// times, bins kept; p = (1 + #{eta^2_perm >= eta^2}) / (1 + P)). Its null
// is independence, so a field that acts only through an interaction (it
// changes the spread of y, not its mean) can have a small p and an index
// near zero. With many inputs some p < 0.05 come by chance: p_family
// holds the family-wise error over all inputs (max-T of Westfall & Young
// 1993 on each input's eta^2 standardized by its permutation mean and sd:
// the share of permutations whose largest standardized value over the
// inputs reaches the input's).
//
// Intervals (both): 95% percentile bootstrap, B resamples of the rows
// (base samples, or trials) with replacement, the same resampled rows for
// every input, nearest-rank percentiles 2.5 and 97.5. A resample of the
// correlation ratio is bias-corrected with its own chance level (its
// duplicated trials make bin means noisier; correlation_ratio.cc). All resampling draws
// from std::mt19937_64(options.seed) through UniformBelow (no standard
// library distribution), so results are the same on every platform and
// for any scheduling of the trials.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::server {

struct IndexEstimate {
  double value = std::numeric_limits<double>::quiet_NaN();
  double low = std::numeric_limits<double>::quiet_NaN();   // 95% bootstrap interval
  double high = std::numeric_limits<double>::quiet_NaN();
};

struct ResamplingOptions {
  int bootstrap = 500;      // resamples for the intervals (>= 0; 0: no interval)
  int permutations = 199;   // correlation ratio: permutations for p (>= 0; 0: p = NaN)
  double sum_alpha = 0.05;  // correlation ratio: the sum takes the inputs with p_family below this
  std::uint64_t seed = 1;
};

struct SobolIndices {
  int base_samples = 0;
  double variance = std::numeric_limits<double>::quiet_NaN();
  std::vector<IndexEstimate> first_order;  // S_i, per input
  std::vector<IndexEstimate> total;        // ST_i
  IndexEstimate first_order_sum;
};

// rows: N (k + 2) outputs, row by row as above, all finite; k >= 1, N >= 2,
// V > 0 (else an Error saying which).
[[nodiscard]] Result<SobolIndices> EstimateSobolIndices(std::span<const double> rows, int k,
                                                        const ResamplingOptions& options);

struct CorrelationRatio {
  IndexEstimate index;  // bias-corrected eta^2
  double p_value = std::numeric_limits<double>::quiet_NaN();   // this input alone
  double p_family = std::numeric_limits<double>::quiet_NaN();  // family-wise over all inputs (max-T)
  int bins = 0;
};

struct CorrelationRatios {
  std::vector<CorrelationRatio> per_input;
  IndexEstimate sum;    // sum of the indices of the inputs with p_family < sum_alpha (all without permutations)
  double variance = std::numeric_limits<double>::quiet_NaN();
};

// x: one column per input, each with y.size() values; all finite; n >= 4
// and Var(y) > 0 (else an Error).
[[nodiscard]] Result<CorrelationRatios> EstimateCorrelationRatios(const std::vector<std::vector<double>>& x,
                                                                  std::span<const double> y,
                                                                  const ResamplingOptions& options);

// Bin of each value (0-based, in order of x) for at most `bins` bins of
// about equal count, equal values in one bin; the bins used are max + 1.
[[nodiscard]] std::vector<int> QuantileBins(std::span<const double> x, int bins);

// The number of bins of the correlation ratio for n values.
[[nodiscard]] int CorrelationRatioBins(std::size_t n);

// How y depends on x, from the means of y in up to 8 quantile bins of x
// (R = the range of the bin means):
//   kValley  the lowest mean inside, both end bins at least 0.4 R above it
//            (y grows when x leaves a middle value, in both directions)
//   kPeak    the mirror image (y largest inside)
//   kRising / kFalling  otherwise, last minus first mean >= 0.5 R / <= -0.5 R
//   kMixed   none of these;  kFlat  all bin means equal (or fewer than 4 values)
enum class EffectShape { kFlat, kRising, kFalling, kValley, kPeak, kMixed };
[[nodiscard]] EffectShape ShapeOfEffect(std::span<const double> x, std::span<const double> y);
[[nodiscard]] const char* EffectShapeName(EffectShape shape);  // "flat", "rising", "falling", "valley", "peak", "mixed"

}  // namespace servobench::server
