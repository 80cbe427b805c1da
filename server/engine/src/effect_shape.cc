// The shape of an input's effect, from binned means (engine/sensitivity.h).
#include <algorithm>
#include <cmath>

#include "servobench/server/engine/sensitivity.h"

namespace servobench::server {
namespace {

constexpr int kShapeBins = 8;
constexpr double kEndRise = 0.4;   // of the range of the bin means, for a valley or a peak
constexpr double kTrend = 0.5;     // for rising / falling

std::vector<double> BinMeans(std::span<const double> x, std::span<const double> y, int bins) {
  const std::vector<int> bin = QuantileBins(x, bins);
  const int used = bin.empty() ? 0 : *std::max_element(bin.begin(), bin.end()) + 1;
  std::vector<double> sum(static_cast<std::size_t>(used), 0.0), count(static_cast<std::size_t>(used), 0.0);
  for (std::size_t i = 0; i < bin.size(); ++i) {
    sum[static_cast<std::size_t>(bin[i])] += y[i];
    count[static_cast<std::size_t>(bin[i])] += 1.0;
  }
  for (std::size_t b = 0; b < sum.size(); ++b) sum[b] /= count[b];
  return sum;
}

}  // namespace

EffectShape ShapeOfEffect(std::span<const double> x, std::span<const double> y) {
  if (x.size() != y.size() || x.size() < 4) return EffectShape::kFlat;
  const int bins = std::clamp(static_cast<int>(x.size() / 10), 2, kShapeBins);
  const std::vector<double> m = BinMeans(x, y, bins);
  if (m.size() < 2) return EffectShape::kFlat;
  const auto [lo, hi] = std::minmax_element(m.begin(), m.end());
  const double range = *hi - *lo;
  if (!(range > 0.0)) return EffectShape::kFlat;
  const double first = m.front(), last = m.back();
  const bool low_inside = lo != m.begin() && lo != m.end() - 1;
  const bool high_inside = hi != m.begin() && hi != m.end() - 1;
  if (low_inside && first - *lo >= kEndRise * range && last - *lo >= kEndRise * range) return EffectShape::kValley;
  if (high_inside && *hi - first >= kEndRise * range && *hi - last >= kEndRise * range) return EffectShape::kPeak;
  if (last - first >= kTrend * range) return EffectShape::kRising;
  if (first - last >= kTrend * range) return EffectShape::kFalling;
  return EffectShape::kMixed;
}

const char* EffectShapeName(EffectShape shape) {
  switch (shape) {
    case EffectShape::kFlat: return "flat";
    case EffectShape::kRising: return "rising";
    case EffectShape::kFalling: return "falling";
    case EffectShape::kValley: return "valley";
    case EffectShape::kPeak: return "peak";
    case EffectShape::kMixed: return "mixed";
  }
  return "mixed";
}

}  // namespace servobench::server
