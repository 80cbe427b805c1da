// Internal to engine/: the resampling primitives of the sensitivity
// estimators, platform independent (no standard-library distribution).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace servobench::server::internal {

__extension__ using Uint128 = unsigned __int128;  // GCC and Clang

// Uniform in [0, n), n >= 1, without bias: Lemire's multiply-and-shift
// with rejection (D. Lemire, "Fast random integer generation in an
// interval", ACM TOMACS 29 (2019)); a division only on the rare rejection path.
inline std::uint64_t UniformBelow(std::mt19937_64& rng, std::uint64_t n) {
  Uint128 m = static_cast<Uint128>(rng()) * n;
  auto low = static_cast<std::uint64_t>(m);
  if (low < n) {
    const std::uint64_t threshold = (0 - n) % n;
    while (low < threshold) {
      m = static_cast<Uint128>(rng()) * n;
      low = static_cast<std::uint64_t>(m);
    }
  }
  return static_cast<std::uint64_t>(m >> 64);
}

// n indices drawn with replacement from [0, n).
inline void Resample(std::mt19937_64& rng, std::vector<std::size_t>& rows) {
  const std::size_t n = rows.size();
  for (std::size_t& r : rows) r = static_cast<std::size_t>(UniformBelow(rng, n));
}

// Fisher-Yates shuffle.
template <typename T>
void Shuffle(std::mt19937_64& rng, std::vector<T>& v) {
  for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[static_cast<std::size_t>(UniformBelow(rng, i))]);
}

// The 2.5 and 97.5 nearest-rank percentiles of the finite values (NaN, NaN without any).
struct Interval {
  double low = std::numeric_limits<double>::quiet_NaN();
  double high = std::numeric_limits<double>::quiet_NaN();
};
inline Interval Percentile95(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  if (values.empty()) return {};
  std::sort(values.begin(), values.end());
  auto rank = [&](double p) {
    std::size_t k = static_cast<std::size_t>(std::ceil(p * static_cast<double>(values.size())));
    k = std::clamp<std::size_t>(k, 1, values.size());
    return values[k - 1];
  };
  return {rank(0.025), rank(0.975)};
}

}  // namespace servobench::server::internal
