// One line in plain words per metric (engine/mc_sensitivity.h, FindingLine).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "servobench/server/engine/mc_sensitivity.h"

namespace servobench::server {
namespace {

constexpr double kNamed = 0.05;        // an index worth naming
constexpr double kSignificant = 0.05;  // family-wise permutation p (random design)
constexpr double kUnexplained = 0.20;  // say what single fields leave unexplained from here
constexpr std::size_t kMaxNamed = 3;
constexpr const char* kVehiclePrefix = "vehicles[0].";

// A share in words: estimates can stray outside [0, 1] (a total index of
// 1.2 with its interval [0.97, 1.4]); the words say at most 100%.
std::string Percent(double share) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.0f%%", 100.0 * std::clamp(share, 0.0, 1.0));
  return buf;
}

// The share that names a field: the total index where there is one.
double Share(const ParameterSensitivity& p) { return std::isfinite(p.total.value) ? p.total.value : p.first_order.value; }

// Family-wise: with 14 fields, a single p < 0.05 comes by chance one time in two.
bool Sure(const ParameterSensitivity& p) { return !std::isfinite(p.p_family) || p.p_family < kSignificant; }

// The shape in words; success grows the other way round (1 is good).
std::string ShapeWords(EffectShape shape, bool success) {
  switch (shape) {
    case EffectShape::kValley: return success ? "succeeds only at the ends" : "both directions";
    case EffectShape::kPeak: return success ? "fails on both sides" : "largest inside the range";
    case EffectShape::kRising: return success ? "succeeds more as it grows" : "grows with it";
    case EffectShape::kFalling: return success ? "fails more as it grows" : "shrinks as it grows";
    case EffectShape::kFlat:
    case EffectShape::kMixed: break;
  }
  return "";
}

std::string Skipped(const MetricSensitivity& m) {
  if (m.skipped == "too_few") {
    return std::string("too few ") + (m.method == "sobol_saltelli" ? "whole base samples" : "trials") +
           " with a finite value (" + std::to_string(m.samples) + ") to analyse";
  }
  if (m.metric == "success") {
    if (m.mean == 1.0) return "every trial succeeded, nothing to explain";
    if (m.mean == 0.0) return "no trial succeeded, nothing to explain";
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", m.mean);
  return std::string("the same in every trial (") + buf + "), nothing to explain";
}

}  // namespace

std::string ShortParameterName(const std::string& path, const std::vector<std::string>& parameters) {
  const std::string prefix = kVehiclePrefix;
  for (const std::string& p : parameters)
    if (p.rfind(prefix, 0) != 0) return path;
  return path.rfind(prefix, 0) == 0 ? path.substr(prefix.size()) : path;
}

std::string FindingLine(const MetricSensitivity& m, const std::vector<std::string>& parameters) {
  const std::string head = m.metric + ": ";
  if (!m.skipped.empty()) return head + Skipped(m);
  std::string named, text;
  std::size_t count = 0, more = 0, unsure = 0;
  for (const ParameterSensitivity& p : m.ranking) {
    if (!(Share(p) >= kNamed)) continue;
    if (!Sure(p)) {
      ++unsure;
    } else if (count == kMaxNamed) {
      ++more;
    } else {
      const std::string words = ShapeWords(p.shape, m.metric == "success");
      named += (count ? ", " : "") + Percent(Share(p)) + " from " + ShortParameterName(p.parameter, parameters) +
               (words.empty() ? "" : " (" + words + ")");
      ++count;
    }
  }
  // A field above 5% whose family-wise p is 0.05 or more is not named (chance can do that): "clearly".
  const std::string clearly = unsure > 0 ? "clearly " : "";
  if (count == 0) {
    text = "no field " + clearly + "explains 5% or more";
  } else {
    text = named + (more > 0 ? "; " + std::to_string(more) + " more above 5%" : "; nothing else " + clearly + "above 5%");
  }
  const double unexplained = 1.0 - std::clamp(m.explained.value, 0.0, 1.0);
  if (std::isfinite(unexplained) && unexplained >= kUnexplained)
    text += "; " + Percent(unexplained) + " not explained by single fields (noise, interactions)";
  return head + text;
}

}  // namespace servobench::server
