// The correlation ratio (first-order index from given data) with its
// permutation test and bootstrap interval (engine/sensitivity.h).
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "resampling.h"
#include "servobench/server/engine/sensitivity.h"

namespace servobench::server {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One input's bins and the scratch space to sum y over them.
struct BinnedInput {
  std::vector<int> bin;  // per trial
  int bins = 0;
  std::vector<double> sums;
  std::vector<double> counts;
};

BinnedInput Bin(std::span<const double> x, int bins) {
  BinnedInput b;
  b.bin = QuantileBins(x, bins);
  b.bins = b.bin.empty() ? 0 : *std::max_element(b.bin.begin(), b.bin.end()) + 1;
  b.sums.assign(static_cast<std::size_t>(b.bins), 0.0);
  b.counts.assign(static_cast<std::size_t>(b.bins), 0.0);
  return b;
}

// Sum over the bins of n_b mean_b^2, of the values y[rows[i]] (rows empty:
// every trial once), and the number of non-empty bins.
double BetweenSum(BinnedInput& b, std::span<const double> y, const std::vector<std::size_t>* rows, int* used_bins) {
  std::fill(b.sums.begin(), b.sums.end(), 0.0);
  std::fill(b.counts.begin(), b.counts.end(), 0.0);
  if (rows == nullptr) {
    for (std::size_t i = 0; i < y.size(); ++i) {
      const auto k = static_cast<std::size_t>(b.bin[i]);
      b.sums[k] += y[i];
      b.counts[k] += 1.0;
    }
  } else {
    for (std::size_t r : *rows) {
      const auto k = static_cast<std::size_t>(b.bin[r]);
      b.sums[k] += y[r];
      b.counts[k] += 1.0;
    }
  }
  double between = 0.0;
  int used = 0;
  for (std::size_t k = 0; k < b.sums.size(); ++k) {
    if (b.counts[k] > 0.0) {
      between += b.sums[k] * b.sums[k] / b.counts[k];
      ++used;
    }
  }
  if (used_bins != nullptr) *used_bins = used;
  return between;
}

// eta^2 corrected for its bias with `bins` groups of n values, in [0, 1].
double Adjusted(double eta2, double n, int bins) {
  if (!(n - bins > 0.0)) return kNaN;
  return std::clamp(1.0 - (1.0 - eta2) * (n - 1.0) / (n - bins), 0.0, 1.0);
}

// A sum of squares that is rounding noise next to the sample's: the resample does not vary.
constexpr double kNoVariance = 1e-12;

// Mean and sum of squares about the mean of y[rows] (rows null: all of y).
void Moments(std::span<const double> y, const std::vector<std::size_t>* rows, double* mean, double* ss) {
  double sum = 0.0, n = 0.0;
  auto each = [&](auto&& f) {
    if (rows == nullptr) {
      for (double v : y) f(v);
    } else {
      for (std::size_t r : *rows) f(y[r]);
    }
  };
  each([&](double v) {
    sum += v;
    n += 1.0;
  });
  *mean = sum / n;
  double s = 0.0;
  each([&](double v) { s += (v - *mean) * (v - *mean); });
  *ss = s;
}

}  // namespace

int CorrelationRatioBins(std::size_t n) {
  return std::clamp(static_cast<int>(std::lround(std::sqrt(static_cast<double>(n)))), 2, 32);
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
  const std::size_t n = y_in.size();
  if (n < 4) return Error("correlation ratio: at least 4 values needed, got " + std::to_string(n));
  for (const auto& column : x) {
    if (column.size() != n) return Error("correlation ratio: every input needs one value per output");
    for (double v : column)
      if (!std::isfinite(v)) return Error("correlation ratio: non-finite input");
  }
  for (double v : y_in)
    if (!std::isfinite(v)) return Error("correlation ratio: non-finite output");
  double mean = 0.0, total = 0.0;
  Moments(y_in, nullptr, &mean, &total);
  if (!(total > 0.0)) return Error("correlation ratio: the output does not vary");
  // Centred, so that the sums of squares below lose nothing to a large mean.
  std::vector<double> y(n);
  for (std::size_t i = 0; i < n; ++i) y[i] = y_in[i] - mean;

  const int bins = CorrelationRatioBins(n);
  std::vector<BinnedInput> inputs;
  for (const auto& column : x) inputs.push_back(Bin(column, bins));
  const double dn = static_cast<double>(n);

  CorrelationRatios out;
  out.variance = total / dn;
  std::vector<double> eta2(inputs.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    eta2[i] = BetweenSum(inputs[i], y, nullptr, nullptr) / total;  // the mean of y is 0
    CorrelationRatio c;
    c.bins = inputs[i].bins;
    c.index.value = Adjusted(eta2[i], dn, inputs[i].bins);
    sum += c.index.value;
    out.per_input.push_back(c);
  }
  out.sum.value = sum;

  std::mt19937_64 rng(options.seed);
  // Permutations: the bins stay, y is shuffled; the total sum of squares does not change.
  if (options.permutations > 0) {
    std::vector<int> exceed(inputs.size(), 0);
    std::vector<double> permuted = y;
    for (int p = 0; p < options.permutations; ++p) {
      internal::Shuffle(rng, permuted);
      for (std::size_t i = 0; i < inputs.size(); ++i)
        if (BetweenSum(inputs[i], permuted, nullptr, nullptr) / total >= eta2[i]) ++exceed[i];
    }
    for (std::size_t i = 0; i < inputs.size(); ++i)
      out.per_input[i].p_value = (1.0 + exceed[i]) / (1.0 + options.permutations);
  }
  // Bootstrap over trials; each resample's own mean and bins in use.
  std::vector<std::vector<double>> boot(inputs.size());
  std::vector<double> boot_sum;
  std::vector<std::size_t> rows(n);
  for (int b = 0; b < options.bootstrap; ++b) {
    internal::Resample(rng, rows);
    double m = 0.0, ss = 0.0;
    Moments(y, &rows, &m, &ss);
    double s = 0.0;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      int used = 0;
      const double between = BetweenSum(inputs[i], y, &rows, &used) - dn * m * m;
      const double value = ss > kNoVariance * total ? Adjusted(between / ss, dn, used) : kNaN;
      boot[i].push_back(value);
      s += value;
    }
    boot_sum.push_back(s);
  }
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const internal::Interval ci = internal::Percentile95(boot[i]);
    out.per_input[i].index.low = ci.low;
    out.per_input[i].index.high = ci.high;
  }
  const internal::Interval ci = internal::Percentile95(boot_sum);
  out.sum.low = ci.low;
  out.sum.high = ci.high;
  return out;
}

}  // namespace servobench::server
