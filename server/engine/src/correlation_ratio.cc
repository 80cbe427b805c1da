// The correlation ratio (first-order index from given data) with its
// permutation test and bootstrap interval (engine/sensitivity.h).
//
// Speed (10,000 trials x 14 fields x 4 metrics, bench/sensitivity_benchmark.cc):
// every resample is one sequential pass per field over a byte-sized bin
// index. A bootstrap resample is held as a count per trial (how often it
// was drawn) rather than a list of drawn trials, so no field reads the
// trials out of order; a permutation shuffles y once for all fields.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>

#include "resampling.h"
#include "servobench/server/engine/sensitivity.h"

namespace servobench::server {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMaxBins = 32;  // CorrelationRatioBins' upper end: fits a byte

// A sum of squares that is rounding noise next to the sample's: the resample does not vary.
constexpr double kNoVariance = 1e-12;

// One input's bins (per trial) and their sizes in the sample.
struct BinnedInput {
  std::vector<std::uint8_t> bin;
  int bins = 0;
  std::vector<double> counts;
};

BinnedInput Bin(std::span<const double> x, int bins) {
  BinnedInput b;
  const std::vector<int> index = QuantileBins(x, std::min(bins, kMaxBins));
  b.bins = index.empty() ? 0 : *std::max_element(index.begin(), index.end()) + 1;
  b.bin.assign(index.begin(), index.end());
  b.counts.assign(static_cast<std::size_t>(b.bins), 0.0);
  for (std::uint8_t k : b.bin) b.counts[k] += 1.0;
  return b;
}

// sum_b S_b^2 / n_b with S_b the sum of y over bin b and n_b its size (the
// sample's); y centred, so this is the between-bins sum of squares.
double BetweenSum(const BinnedInput& b, std::span<const double> y) {
  double sums[kMaxBins] = {};
  for (std::size_t i = 0; i < y.size(); ++i) sums[b.bin[i]] += y[i];
  double between = 0.0;
  for (int k = 0; k < b.bins; ++k) between += sums[k] * sums[k] / b.counts[static_cast<std::size_t>(k)];
  return between;
}

// A resample: trial i drawn w[i] times, n draws in all, y about the resample's mean m.
struct Resample {
  std::vector<double> w, wy, ww;  // w_i, w_i y_i, w_i^2
  double n = 0.0, m = 0.0, ss = 0.0, sum_ww = 0.0;
};

// The resample's eta^2 of one input and the value eta^2 has in expectation
// when y does not depend on x (e0: with weights w, E[between] = sigma^2
// (sum_b sum_(i in b) w_i^2 / c_b - sum w_i^2 / n), E[total] = sigma^2
// (n - sum w_i^2 / n); with every w_i = 1, e0 = (M - 1) / (n - 1)).
// Duplicated trials make a bin's mean noisier, so a resample's eta^2 is
// larger by chance than the sample's: corrected with its own e0, the
// replicates stay comparable with the estimate.
void WeightedEta2(const BinnedInput& b, const Resample& r, double* eta2, double* e0) {
  double sums[kMaxBins] = {}, counts[kMaxBins] = {}, squares[kMaxBins] = {};
  for (std::size_t i = 0; i < r.w.size(); ++i) {
    sums[b.bin[i]] += r.wy[i];
    counts[b.bin[i]] += r.w[i];
    squares[b.bin[i]] += r.ww[i];
  }
  double between = 0.0, chance = 0.0;
  for (int k = 0; k < b.bins; ++k) {
    if (counts[k] > 0.0) {
      between += sums[k] * sums[k] / counts[k];
      chance += squares[k] / counts[k];
    }
  }
  *eta2 = (between - r.n * r.m * r.m) / r.ss;
  *e0 = (chance - r.sum_ww / r.n) / (r.n - r.sum_ww / r.n);
}

// eta^2 corrected for its chance level e0: (eta^2 - e0) / (1 - e0); for
// the sample (e0 = (M - 1) / (n - 1)) the adjusted R^2 of a one-way
// analysis of variance, 1 - (1 - eta^2) (n - 1) / (n - M). Not clamped:
// sums over inputs stay unbiased.
double Adjusted(double eta2, double e0) { return e0 < 1.0 ? (eta2 - e0) / (1.0 - e0) : kNaN; }

double SampleChance(double n, int bins) { return n > bins ? (bins - 1.0) / (n - 1.0) : 1.0; }

// An index as reported: in [0, 1].
double Clamped(double index) { return std::isfinite(index) ? std::clamp(index, 0.0, 1.0) : index; }

Status CheckInput(const std::vector<std::vector<double>>& x, std::span<const double> y) {
  if (y.size() < 4) return Error("correlation ratio: at least 4 values needed, got " + std::to_string(y.size()));
  for (const auto& column : x) {
    if (column.size() != y.size()) return Error("correlation ratio: every input needs one value per output");
    for (double v : column)
      if (!std::isfinite(v)) return Error("correlation ratio: non-finite input");
  }
  for (double v : y)
    if (!std::isfinite(v)) return Error("correlation ratio: non-finite output");
  return Status();
}

// Each input's eta^2 standardized by its permutation distribution (mean, sd): comparable across inputs with
// different numbers of bins. An input whose eta^2 never varies gets 0.
std::vector<std::vector<double>> Standardized(const std::vector<std::vector<double>>& values,
                                              const std::vector<double>& observed, std::vector<double>* z_observed) {
  std::vector<std::vector<double>> z(values.size());
  z_observed->assign(values.size(), 0.0);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double n = static_cast<double>(values[i].size());
    double mean = 0.0, ss = 0.0;
    for (double v : values[i]) mean += v / n;
    for (double v : values[i]) ss += (v - mean) * (v - mean);
    const double sd = std::sqrt(ss / n);
    auto standard = [&](double v) { return sd > 0.0 ? (v - mean) / sd : 0.0; };
    for (double v : values[i]) z[i].push_back(standard(v));
    (*z_observed)[i] = standard(observed[i]);
  }
  return z;
}

// p of each input: the share of permutations of y (bins kept) with an eta^2
// at least the sample's; and the family-wise p over all inputs (max-T,
// Westfall & Young 1993: the share of permutations whose largest
// standardized eta^2 over the inputs reaches the input's).
void PermutationTest(const std::vector<BinnedInput>& inputs, const std::vector<double>& y, double total,
                     const std::vector<double>& eta2, int permutations, std::mt19937_64& rng, CorrelationRatios& out) {
  if (permutations <= 0) return;
  std::vector<std::vector<double>> values(inputs.size());
  std::vector<double> permuted = y;
  for (int p = 0; p < permutations; ++p) {
    internal::Shuffle(rng, permuted);
    for (std::size_t i = 0; i < inputs.size(); ++i) values[i].push_back(BetweenSum(inputs[i], permuted) / total);
  }
  std::vector<double> z_observed;
  const std::vector<std::vector<double>> z = Standardized(values, eta2, &z_observed);
  std::vector<double> max_z(static_cast<std::size_t>(permutations), -std::numeric_limits<double>::infinity());
  for (const auto& zi : z)
    for (std::size_t p = 0; p < zi.size(); ++p) max_z[p] = std::max(max_z[p], zi[p]);
  const double denominator = 1.0 + permutations;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const auto exceed = std::count_if(values[i].begin(), values[i].end(), [&](double v) { return v >= eta2[i]; });
    const auto exceed_max = std::count_if(max_z.begin(), max_z.end(), [&](double v) { return v >= z_observed[i]; });
    out.per_input[i].p_value = (1.0 + static_cast<double>(exceed)) / denominator;
    out.per_input[i].p_family = (1.0 + static_cast<double>(exceed_max)) / denominator;
  }
}

// Percentile intervals of each index and of the sum of those `in_sum` over bootstrap resamples of the trials.
void Bootstrap(const std::vector<BinnedInput>& inputs, const std::vector<double>& y, double total,
               const std::vector<bool>& in_sum, int resamples, std::mt19937_64& rng, CorrelationRatios& out) {
  const std::size_t n = y.size();
  std::vector<std::vector<double>> boot(inputs.size());
  std::vector<double> boot_sum;
  Resample r;
  r.w.resize(n);
  r.wy.resize(n);
  r.ww.resize(n);
  r.n = static_cast<double>(n);
  for (int b = 0; b < resamples; ++b) {
    std::fill(r.w.begin(), r.w.end(), 0.0);
    for (std::size_t k = 0; k < n; ++k) r.w[static_cast<std::size_t>(internal::UniformBelow(rng, n))] += 1.0;
    double sum = 0.0;
    r.sum_ww = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      r.wy[i] = r.w[i] * y[i];
      r.ww[i] = r.w[i] * r.w[i];
      sum += r.wy[i];
      r.sum_ww += r.ww[i];
    }
    r.m = sum / r.n;
    r.ss = 0.0;
    for (std::size_t i = 0; i < n; ++i) r.ss += r.w[i] * (y[i] - r.m) * (y[i] - r.m);
    double s = 0.0;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      double value = kNaN;
      if (r.ss > kNoVariance * total) {
        double eta2 = 0.0, e0 = 0.0;
        WeightedEta2(inputs[i], r, &eta2, &e0);
        value = Adjusted(eta2, e0);
      }
      boot[i].push_back(Clamped(value));
      if (in_sum[i]) s += value;
    }
    boot_sum.push_back(Clamped(s));
  }
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const internal::Interval ci = internal::Percentile95(boot[i]);
    out.per_input[i].index.low = ci.low;
    out.per_input[i].index.high = ci.high;
  }
  const internal::Interval ci = internal::Percentile95(boot_sum);
  out.sum.low = ci.low;
  out.sum.high = ci.high;
}

}  // namespace

int CorrelationRatioBins(std::size_t n) {
  return std::clamp(static_cast<int>(std::lround(std::sqrt(static_cast<double>(n)))), 2, kMaxBins);
}

std::vector<int> QuantileBins(std::span<const double> x, int bins) {
  const std::size_t n = x.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
  std::vector<int> bin(n, 0);
  const std::size_t m = static_cast<std::size_t>(std::max(bins, 1));
  std::size_t current = 0;
  for (std::size_t pos = 0; pos < n; ++pos) {
    // A new bin starts once this one holds its share, at a change of value.
    const std::size_t boundary = (current + 1) * n / m;
    if (pos > 0 && pos >= boundary && current + 1 < m && x[order[pos]] != x[order[pos - 1]]) ++current;
    bin[order[pos]] = static_cast<int>(current);
  }
  return bin;
}

Result<CorrelationRatios> EstimateCorrelationRatios(const std::vector<std::vector<double>>& x,
                                                    std::span<const double> y_in, const ResamplingOptions& options) {
  if (Status ok = CheckInput(x, y_in); !ok) return ok.error();
  const std::size_t n = y_in.size();
  const double dn = static_cast<double>(n);
  double mean = 0.0;
  for (double v : y_in) mean += v / dn;
  // Centred, so that the sums of squares lose nothing to a large mean.
  std::vector<double> y(n);
  double total = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    y[i] = y_in[i] - mean;
    total += y[i] * y[i];
  }
  if (!(total > 0.0)) return Error("correlation ratio: the output does not vary");

  std::vector<BinnedInput> inputs;
  for (const auto& column : x) inputs.push_back(Bin(column, CorrelationRatioBins(n)));
  CorrelationRatios out;
  out.variance = total / dn;
  std::vector<double> eta2(inputs.size());
  std::vector<double> adjusted(inputs.size());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    eta2[i] = BetweenSum(inputs[i], y) / total;
    CorrelationRatio c;
    c.bins = inputs[i].bins;
    adjusted[i] = Adjusted(eta2[i], SampleChance(dn, inputs[i].bins));
    c.index.value = Clamped(adjusted[i]);
    out.per_input.push_back(c);
  }
  std::mt19937_64 rng(options.seed);
  PermutationTest(inputs, y, total, eta2, options.permutations, rng, out);
  // The sum over the inputs the test keeps: the others would add nothing but their noise.
  std::vector<bool> in_sum(inputs.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    in_sum[i] = options.permutations <= 0 || out.per_input[i].p_family < options.sum_alpha;
    if (in_sum[i]) sum += adjusted[i];
  }
  out.sum.value = Clamped(sum);
  Bootstrap(inputs, y, total, in_sum, options.bootstrap, rng, out);
  return out;
}

}  // namespace servobench::server
