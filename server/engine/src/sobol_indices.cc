// Sobol' indices from the Saltelli design: Saltelli 2010 first order,
// Jansen total, bootstrap over base samples (engine/sensitivity.h).
#include <cmath>
#include <string>

#include "resampling.h"
#include "servobench/server/engine/sensitivity.h"

namespace servobench::server {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Point {
  double variance = kNaN;
  std::vector<double> s, st;
  double s_sum = kNaN;
};

// The estimates over the base samples `rows` (indices into the N rows, with
// repeats for a bootstrap resample); none when the variance is below
// min_variance (a resample that does not vary, up to rounding).
Point Estimate(std::span<const double> y, int k, const std::vector<std::size_t>& rows, double min_variance) {
  const std::size_t stride = static_cast<std::size_t>(k) + 2;
  const double n = static_cast<double>(rows.size());
  Point p;
  p.s.assign(static_cast<std::size_t>(k), kNaN);
  p.st.assign(static_cast<std::size_t>(k), kNaN);
  double sum = 0.0;
  for (std::size_t r : rows) sum += y[r * stride] + y[r * stride + stride - 1];
  const double mean = sum / (2.0 * n);
  double ss = 0.0;
  for (std::size_t r : rows) {
    const double a = y[r * stride] - mean, b = y[r * stride + stride - 1] - mean;
    ss += a * a + b * b;
  }
  p.variance = ss / (2.0 * n);
  if (!(p.variance > min_variance)) return p;
  p.s_sum = 0.0;
  for (int i = 0; i < k; ++i) {
    double first = 0.0, total = 0.0;
    for (std::size_t r : rows) {
      const double* row = &y[r * stride];
      const double fa = row[0], fab = row[1 + i], fb = row[stride - 1];
      first += (fb - mean) * (fab - fa);  // centred: same mean, smaller variance
      total += (fa - fab) * (fa - fab);
    }
    p.s[static_cast<std::size_t>(i)] = first / n / p.variance;
    p.st[static_cast<std::size_t>(i)] = total / (2.0 * n) / p.variance;
    p.s_sum += p.s[static_cast<std::size_t>(i)];
  }
  return p;
}

}  // namespace

Result<SobolIndices> EstimateSobolIndices(std::span<const double> y, int k, const ResamplingOptions& options) {
  if (k < 1) return Error("Sobol' indices: k must be >= 1, got " + std::to_string(k));
  const std::size_t stride = static_cast<std::size_t>(k) + 2;
  if (y.size() % stride != 0)
    return Error("Sobol' indices: " + std::to_string(y.size()) + " outputs are not whole rows of k + 2 = " +
                 std::to_string(stride));
  const std::size_t n = y.size() / stride;
  if (n < 2) return Error("Sobol' indices: at least 2 base samples needed, got " + std::to_string(n));
  for (double v : y)
    if (!std::isfinite(v)) return Error("Sobol' indices: non-finite output");

  std::vector<std::size_t> rows(n);
  for (std::size_t j = 0; j < n; ++j) rows[j] = j;
  const Point point = Estimate(y, k, rows, 0.0);
  if (!(point.variance > 0.0)) return Error("Sobol' indices: the output does not vary");

  const std::size_t b_count = static_cast<std::size_t>(std::max(options.bootstrap, 0));
  std::vector<std::vector<double>> boot_s(static_cast<std::size_t>(k)), boot_st(static_cast<std::size_t>(k));
  std::vector<double> boot_sum;
  std::mt19937_64 rng(options.seed);
  for (std::size_t b = 0; b < b_count; ++b) {
    internal::Resample(rng, rows);
    const Point p = Estimate(y, k, rows, 1e-12 * point.variance);
    for (std::size_t i = 0; i < static_cast<std::size_t>(k); ++i) {
      boot_s[i].push_back(p.s[i]);
      boot_st[i].push_back(p.st[i]);
    }
    boot_sum.push_back(p.s_sum);
  }
  auto with_interval = [&](double value, const std::vector<double>& boot) {
    const internal::Interval ci = internal::Percentile95(boot);
    return IndexEstimate{value, ci.low, ci.high};
  };
  SobolIndices out;
  out.base_samples = static_cast<int>(n);
  out.variance = point.variance;
  for (std::size_t i = 0; i < static_cast<std::size_t>(k); ++i) {
    out.first_order.push_back(with_interval(point.s[i], boot_s[i]));
    out.total.push_back(with_interval(point.st[i], boot_st[i]));
  }
  out.first_order_sum = with_interval(point.s_sum, boot_sum);
  return out;
}

}  // namespace servobench::server
