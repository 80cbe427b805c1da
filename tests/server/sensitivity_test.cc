// The sensitivity estimators against functions whose Sobol' indices are
// known in closed form (Ishigami; Sobol' g), and the analysis of Monte
// Carlo trials built on them (engine/sensitivity.h, mc_sensitivity.h).
#include "servobench/server/engine/sensitivity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "servobench/server/engine/mc_sensitivity.h"
#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/scenario/saltelli_design.h"

namespace servobench::server {
namespace {

constexpr double kPi = std::numbers::pi;

// Ishigami: f = sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U[-pi, pi].
constexpr double kA = 7.0, kB = 0.1;
double Ishigami(const std::vector<double>& u) {
  const double x1 = -kPi + 2 * kPi * u[0], x2 = -kPi + 2 * kPi * u[1], x3 = -kPi + 2 * kPi * u[2];
  return std::sin(x1) + kA * std::sin(x2) * std::sin(x2) + kB * std::pow(x3, 4) * std::sin(x1);
}
struct Exact {
  std::vector<double> first, total;
};
Exact IshigamiExact() {
  const double v1 = 0.5 * std::pow(1 + kB * std::pow(kPi, 4) / 5, 2);
  const double v2 = kA * kA / 8;
  const double v13 = 8 * kB * kB * std::pow(kPi, 8) / 225;
  const double v = v1 + v2 + v13;
  return {{v1 / v, v2 / v, 0.0}, {(v1 + v13) / v, v2 / v, v13 / v}};
}

// Sobol' g: prod (|4 u_i - 2| + a_i) / (1 + a_i), u_i ~ U[0, 1].
const std::vector<double> kG = {0, 1, 4.5, 9, 99, 99, 99, 99};
double G(const std::vector<double>& u) {
  double f = 1;
  for (std::size_t i = 0; i < kG.size(); ++i) f *= (std::fabs(4 * u[i] - 2) + kG[i]) / (1 + kG[i]);
  return f;
}
Exact GExact() {
  std::vector<double> vi;
  double prod = 1;
  for (double a : kG) {
    vi.push_back(1.0 / (3 * (1 + a) * (1 + a)));
    prod *= 1 + vi.back();
  }
  const double v = prod - 1;
  Exact e;
  for (double x : vi) {
    e.first.push_back(x / v);
    e.total.push_back(x * prod / (1 + x) / v);
  }
  return e;
}

// The outputs of the Saltelli design of `function` with N base samples, row by row.
std::vector<double> Rows(const std::function<double(const std::vector<double>&)>& function, int k, int n) {
  const Result<SaltelliDesign> design = SaltelliDesign::Create(k, 11);
  EXPECT_TRUE(design);
  std::vector<double> y;
  for (std::int64_t t = 0; t < static_cast<std::int64_t>(n) * (k + 2); ++t) y.push_back(function(design->UnitPoint(t)));
  return y;
}

// "S2", "ST3" (snprintf: GCC 12 warns falsely on "S" + std::to_string(i)).
std::string Name(const char* prefix, std::size_t i) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%s%zu", prefix, i + 1);
  return buf;
}

void ExpectWithin(const IndexEstimate& e, double exact, const std::string& what) {
  EXPECT_LE(e.low, exact) << what << " = " << e.value << " [" << e.low << ", " << e.high << "], exact " << exact;
  EXPECT_GE(e.high, exact) << what << " = " << e.value << " [" << e.low << ", " << e.high << "], exact " << exact;
  std::printf("  %-6s %8.4f  [%7.4f, %7.4f]  exact %7.4f\n", what.c_str(), e.value, e.low, e.high, exact);
}

// The estimators are what every Sobol' design report rests on: on the
// Ishigami function each index's interval holds the exact value, and the
// intervals shrink as 1 / sqrt(N) (4x the base samples, half the width).
TEST(SobolIndices, IshigamiWithinIntervalsThatShrinkAsOneOverSqrtN) {
  const Exact exact = IshigamiExact();
  std::vector<double> widths[2];
  const int sizes[2] = {1024, 4096};
  for (int s = 0; s < 2; ++s) {
    const Result<SobolIndices> r = EstimateSobolIndices(Rows(Ishigami, 3, sizes[s]), 3, ResamplingOptions{});
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->base_samples, sizes[s]);
    std::printf("Ishigami, N = %d:\n", sizes[s]);
    for (int i = 0; i < 3; ++i) {
      const auto u = static_cast<std::size_t>(i);
      ExpectWithin(r->first_order[u], exact.first[u], Name("S", u));
      ExpectWithin(r->total[u], exact.total[u], Name("ST", u));
      widths[s].push_back(r->first_order[static_cast<std::size_t>(i)].high - r->first_order[static_cast<std::size_t>(i)].low);
      widths[s].push_back(r->total[static_cast<std::size_t>(i)].high - r->total[static_cast<std::size_t>(i)].low);
    }
  }
  double mean_ratio = 0;
  for (std::size_t i = 0; i < widths[0].size(); ++i) {
    const double ratio = widths[0][i] / widths[1][i];
    EXPECT_GT(ratio, 1.4) << i;
    EXPECT_LT(ratio, 2.8) << i;
    mean_ratio += ratio / static_cast<double>(widths[0].size());
  }
  std::printf("interval width N = 1024 / N = 4096: %.3f (1/sqrt(N): 2)\n", mean_ratio);
  EXPECT_NEAR(mean_ratio, 2.0, 0.25);
}

TEST(SobolIndices, SobolGFunctionWithinIntervals) {
  const Exact exact = GExact();
  const int k = static_cast<int>(kG.size());
  const Result<SobolIndices> r = EstimateSobolIndices(Rows(G, k, 4096), k, ResamplingOptions{});
  ASSERT_TRUE(r) << r.error().message;
  std::printf("Sobol' g, a = (0, 1, 4.5, 9, 99, 99, 99, 99), N = 4096:\n");
  for (std::size_t i = 0; i < kG.size(); ++i) {
    ExpectWithin(r->first_order[i], exact.first[i], Name("S", i));
    ExpectWithin(r->total[i], exact.total[i], Name("ST", i));
  }
  double sum = 0;
  for (double s : exact.first) sum += s;
  ExpectWithin(r->first_order_sum, sum, "sum S");
}

TEST(SobolIndices, RefusesBadInput) {
  EXPECT_EQ(EstimateSobolIndices(std::vector<double>(10, 1.0), 3, {}).error().message,
            "Sobol' indices: the output does not vary");
  EXPECT_EQ(EstimateSobolIndices(std::vector<double>(9, 1.0), 3, {}).error().message,
            "Sobol' indices: 9 outputs are not whole rows of k + 2 = 5");
  EXPECT_EQ(EstimateSobolIndices(std::vector<double>(5, 1.0), 3, {}).error().message,
            "Sobol' indices: at least 2 base samples needed, got 1");
  std::vector<double> nan = Rows(Ishigami, 3, 4);
  nan[3] = NAN;
  EXPECT_FALSE(EstimateSobolIndices(nan, 3, {}));
  EXPECT_FALSE(EstimateSobolIndices(nan, 0, {}));
}

// Same input, same seed: the same intervals (results must not depend on
// how the trials were scheduled); another seed: other resamples.
TEST(SobolIndices, ResamplingIsDeterministic) {
  const std::vector<double> y = Rows(Ishigami, 3, 256);
  const auto a = EstimateSobolIndices(y, 3, {}), b = EstimateSobolIndices(y, 3, {});
  ResamplingOptions other;
  other.seed = 2;
  const auto c = EstimateSobolIndices(y, 3, other);
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->total[0].low, b->total[0].low);
  EXPECT_EQ(a->total[0].value, c->total[0].value);
  EXPECT_NE(a->total[0].low, c->total[0].low);
}

// Given data, the correlation ratio estimates the first-order indices of
// Ishigami; x3 (no first-order effect, only an interaction) scores ~0.
TEST(CorrelationRatio, IshigamiFirstOrderFromRandomDraws) {
  std::mt19937_64 rng(5);
  std::vector<std::vector<double>> x(3);
  std::vector<double> y;
  for (int t = 0; t < 10000; ++t) {
    std::vector<double> u(3);
    for (int i = 0; i < 3; ++i) {
      u[static_cast<std::size_t>(i)] = static_cast<double>(rng() >> 11) * 0x1.0p-53;
      x[static_cast<std::size_t>(i)].push_back(u[static_cast<std::size_t>(i)]);
    }
    y.push_back(Ishigami(u));
  }
  const Result<CorrelationRatios> r = EstimateCorrelationRatios(x, y, ResamplingOptions{});
  ASSERT_TRUE(r) << r.error().message;
  const Exact exact = IshigamiExact();
  std::printf("Ishigami from 10000 random draws (correlation ratio, %d bins):\n", r->per_input[0].bins);
  for (std::size_t i = 0; i < 3; ++i) {
    const CorrelationRatio& c = r->per_input[i];
    std::printf("  S%zu %8.4f  [%7.4f, %7.4f]  p %.3f  exact %7.4f\n", i + 1, c.index.value, c.index.low, c.index.high,
                c.p_value, exact.first[i]);
    EXPECT_NEAR(c.index.value, exact.first[i], 0.02) << i;
    EXPECT_EQ(c.bins, 32);
  }
  EXPECT_EQ(r->per_input[0].p_value, 1.0 / 200);  // no permutation comes near
  EXPECT_EQ(r->per_input[1].p_value, 1.0 / 200);
  // x3 acts only through its interaction with x1: no first-order share,
  // but y does depend on it, and the permutation test (whose null is
  // independence) may say so; its index stays at zero.
  EXPECT_LT(r->per_input[2].index.value, 0.01);
  EXPECT_LE(r->per_input[0].index.low, exact.first[0]);
  EXPECT_GE(r->per_input[0].index.high, exact.first[0]);
}

// The point of replacing the AUC ranking: an output that is bad on both
// sides of the nominal value (a V) has no linear or rank correlation with
// its input, but the correlation ratio sees it, and the shape says so.
TEST(CorrelationRatio, SeesAnEffectThatIsBadInBothDirections) {
  std::mt19937_64 rng(9);
  auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<std::vector<double>> x(2);
  std::vector<double> v, peak, rise;
  double sxy = 0, sxx = 0, sy = 0, sx = 0;
  const int n = 400;
  for (int t = 0; t < n; ++t) {
    const double a = uniform(), b = uniform(), noise = 0.05 * (uniform() - 0.5);
    x[0].push_back(a);
    x[1].push_back(b);
    v.push_back(std::fabs(a - 0.5) + noise);
    peak.push_back(-std::fabs(a - 0.5) + noise);
    rise.push_back(a + noise);
    sx += a;
    sy += v.back();
    sxy += a * v.back();
    sxx += a * a;
  }
  const double covariance = sxy / n - sx / n * sy / n;
  EXPECT_LT(std::fabs(covariance / std::sqrt(sxx / n - sx / n * sx / n)), 0.05);  // blind to a linear look
  const Result<CorrelationRatios> r = EstimateCorrelationRatios(x, v, ResamplingOptions{});
  ASSERT_TRUE(r);
  EXPECT_GT(r->per_input[0].index.value, 0.9);
  EXPECT_LT(r->per_input[0].p_value, 0.01);
  EXPECT_LT(r->per_input[1].index.value, 0.02);
  EXPECT_EQ(ShapeOfEffect(x[0], v), EffectShape::kValley);
  EXPECT_EQ(ShapeOfEffect(x[0], peak), EffectShape::kPeak);
  EXPECT_EQ(ShapeOfEffect(x[0], rise), EffectShape::kRising);
  std::vector<double> fall(rise);
  for (double& f : fall) f = -f;
  EXPECT_EQ(ShapeOfEffect(x[0], fall), EffectShape::kFalling);
  EXPECT_EQ(ShapeOfEffect(x[0], std::vector<double>(static_cast<std::size_t>(n), 3.0)), EffectShape::kFlat);
}

TEST(CorrelationRatio, BinsNeverSplitEqualValuesAndInputErrorsAreNamed) {
  const std::vector<int> bins = QuantileBins(std::vector<double>{10, 20, 10, 20, 10, 20, 20, 10, 10}, 4);
  EXPECT_EQ(bins, (std::vector<int>{0, 1, 0, 1, 0, 1, 1, 0, 0}));  // a two-valued input: two bins
  EXPECT_EQ(QuantileBins(std::vector<double>{4, 3, 2, 1}, 2), (std::vector<int>{1, 1, 0, 0}));
  EXPECT_EQ(CorrelationRatioBins(100), 10);
  EXPECT_EQ(CorrelationRatioBins(5), 2);
  EXPECT_EQ(CorrelationRatioBins(1000000), 32);
  const std::vector<std::vector<double>> x = {{1, 2, 3, 4, 5}};
  EXPECT_EQ(EstimateCorrelationRatios(x, std::vector<double>{1, 1, 1, 1, 1}, {}).error().message,
            "correlation ratio: the output does not vary");
  EXPECT_EQ(EstimateCorrelationRatios({{1, 2, 3}}, std::vector<double>{1, 2, 3}, {}).error().message,
            "correlation ratio: at least 4 values needed, got 3");
  EXPECT_EQ(EstimateCorrelationRatios({{1, 2, 3, NAN, 5}}, std::vector<double>{1, 2, 3, 4, 5}, {}).error().message,
            "correlation ratio: non-finite input");
  EXPECT_EQ(EstimateCorrelationRatios({{1, 2, 3, 4}}, std::vector<double>{1, 2, 3, 4, 5}, {}).error().message,
            "correlation ratio: every input needs one value per output");
}

// ----------------------------------------------------------- Monte Carlo trials

TrialOutcome Trial(int trial, double steady, std::vector<std::pair<std::string, double>> sampled) {
  TrialOutcome o;
  o.trial = trial;
  o.steady_state_px = steady;
  o.success = steady < 4.0;
  o.status = o.success ? "converged" : "not_converged";
  o.settle_time_s = 5.0;
  o.max_tilt_deg = 6.0;
  o.sampled = std::move(sampled);
  return o;
}

std::vector<const TrialOutcome*> Pointers(const std::vector<TrialOutcome>& v) {
  std::vector<const TrialOutcome*> p;
  for (const TrialOutcome& o : v) p.push_back(&o);
  return p;
}

const MetricSensitivity& Metric(const std::vector<MetricSensitivity>& all, const std::string& name) {
  for (const MetricSensitivity& m : all)
    if (m.metric == name) return m;
  throw std::runtime_error("no metric " + name);
}

// mc_robustness's lesson in small: a thrust-mapping error of either sign
// costs ~17 px per 1%; the pixel noise matters little. The random design's
// analysis must name the thrust, say "both directions", and leave the rest.
TEST(McSensitivity, RandomDesignNamesTheCulpritInPlainWords) {
  std::mt19937_64 rng(3);
  auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<TrialOutcome> trials;
  for (int t = 0; t < 200; ++t) {
    const double thrust = 0.99 + 0.02 * uniform(), noise = 0.5 + 0.5 * uniform();
    // Listed in another order than the fields, as after a JSON round trip.
    trials.push_back(Trial(t, 1700 * std::fabs(thrust - 1) + 1.5 * noise + 0.3 * uniform(),
                           {{"vehicles[0].camera.pixel_noise_px", noise}, {"vehicles[0].rotors.thrust_scale", thrust}}));
  }
  McAnalysis analysis;
  analysis.parameters = {"vehicles[0].rotors.thrust_scale", "vehicles[0].camera.pixel_noise_px"};
  const std::vector<MetricSensitivity> all = AnalyzeSensitivity(Pointers(trials), analysis, 0);
  ASSERT_EQ(all.size(), 4u);
  const MetricSensitivity& steady = Metric(all, "steady_state_px");
  EXPECT_EQ(steady.method, "correlation_ratio");
  EXPECT_EQ(steady.samples, 200);
  ASSERT_EQ(steady.ranking.size(), 2u);
  EXPECT_EQ(steady.ranking[0].parameter, "vehicles[0].rotors.thrust_scale");
  EXPECT_EQ(steady.ranking[0].shape, EffectShape::kValley);
  EXPECT_GT(steady.ranking[0].first_order.value, 0.9);
  EXPECT_EQ(steady.finding.rfind("steady_state_px: 9", 0), 0u) << steady.finding;
  EXPECT_NE(steady.finding.find("% from rotors.thrust_scale (both directions); nothing else above 5%"), std::string::npos)
      << steady.finding;
  const MetricSensitivity& success = Metric(all, "success");
  EXPECT_EQ(success.ranking[0].parameter, "vehicles[0].rotors.thrust_scale");
  EXPECT_EQ(success.ranking[0].shape, EffectShape::kPeak);
  EXPECT_NE(success.finding.find("from rotors.thrust_scale (fails on both sides)"), std::string::npos) << success.finding;
  EXPECT_EQ(Metric(all, "max_tilt_deg").skipped, "no_variance");
  EXPECT_EQ(Metric(all, "max_tilt_deg").finding, "max_tilt_deg: the same in every trial (6), nothing to explain");
  // The same analysis again: bit for bit.
  const std::vector<MetricSensitivity> again = AnalyzeSensitivity(Pointers(trials), analysis, 0);
  EXPECT_EQ(again[0].ranking[0].first_order.low, steady.ranking[0].first_order.low);
  EXPECT_EQ(again[0].ranking[1].p_value, steady.ranking[1].p_value);
}

// On a Saltelli design the analysis reads each trial's role from its
// number; a base sample with a missing or non-finite trial is left out.
TEST(McSensitivity, SaltelliDesignRanksByTotalIndexAndLeavesOutBrokenSamples) {
  const int k = 3, n = 512;
  const Result<SaltelliDesign> design = SaltelliDesign::Create(k, 1);
  ASSERT_TRUE(design);
  std::vector<TrialOutcome> trials;
  for (int t = 0; t < n * (k + 2); ++t) {
    const std::vector<double> u = design->UnitPoint(t);
    if (t == 7) continue;  // base sample 1 incomplete
    trials.push_back(Trial(t, 20 + Ishigami(u), {{"x1", u[0]}, {"x2", u[1]}, {"x3", u[2]}}));
    if (t == 3 * (k + 2) + 2) trials.back().steady_state_px = NAN;  // base sample 3 broken
  }
  McAnalysis analysis;
  analysis.design = McDesign::kSobolSaltelli;
  analysis.parameters = {"x1", "x2", "x3"};
  const std::vector<MetricSensitivity> all = AnalyzeSensitivity(Pointers(trials), analysis, 0);
  const MetricSensitivity& steady = Metric(all, "steady_state_px");
  EXPECT_EQ(steady.method, "sobol_saltelli");
  EXPECT_EQ(steady.samples, n - 2);
  EXPECT_EQ(steady.left_out, 2);
  ASSERT_EQ(steady.ranking.size(), 3u);
  const Exact exact = IshigamiExact();
  EXPECT_EQ(steady.ranking[0].parameter, "x1");
  EXPECT_EQ(steady.ranking[1].parameter, "x2");
  EXPECT_EQ(steady.ranking[2].parameter, "x3");
  EXPECT_NEAR(steady.ranking[0].total.value, exact.total[0], 0.05);
  EXPECT_NEAR(steady.ranking[2].first_order.value, 0.0, 0.05);
  EXPECT_EQ(steady.ranking[1].shape, EffectShape::kPeak);  // 7 sin^2(x2) on [-pi, pi]: highest at +-pi/2, inside
}

TEST(McSensitivity, FindingLines) {
  MetricSensitivity m;
  m.metric = "steady_state_px";
  m.explained = {0.9, 0.85, 0.95};
  ParameterSensitivity thrust;
  thrust.parameter = "vehicles[0].rotors.thrust_scale";
  thrust.first_order = {0.87, 0.8, 0.91};
  thrust.p_value = thrust.p_family = 0.005;
  thrust.shape = EffectShape::kValley;
  ParameterSensitivity lag = thrust;
  lag.parameter = "vehicles[0].rotors.time_constant_s";
  lag.first_order = {0.03, 0.0, 0.08};
  lag.shape = EffectShape::kRising;
  m.ranking = {thrust, lag};
  const std::vector<std::string> fields = {thrust.parameter, lag.parameter};
  EXPECT_EQ(FindingLine(m, fields), "steady_state_px: 87% from rotors.thrust_scale (both directions); nothing else above 5%");
  m.ranking[1].first_order.value = 0.12;
  EXPECT_EQ(FindingLine(m, fields),
            "steady_state_px: 87% from rotors.thrust_scale (both directions), 12% from rotors.time_constant_s (grows with "
            "it); nothing else above 5%");
  m.ranking[1].p_family = 0.2;  // not sure: not named
  EXPECT_EQ(FindingLine(m, fields),
            "steady_state_px: 87% from rotors.thrust_scale (both directions); nothing else clearly above 5%");
  m.ranking[0].first_order.value = 0.02;
  m.explained.value = 0.1;
  EXPECT_EQ(FindingLine(m, fields),
            "steady_state_px: no field clearly explains 5% or more; 90% not explained by single fields (noise, "
            "interactions)");
  // Two vehicles: the paths keep their index.
  EXPECT_EQ(ShortParameterName("vehicles[0].body.mass_kg", {"vehicles[0].body.mass_kg", "vehicles[1].body.mass_kg"}),
            "vehicles[0].body.mass_kg");
  MetricSensitivity all_ok;
  all_ok.metric = "success";
  all_ok.skipped = "no_variance";
  all_ok.mean = 1.0;
  EXPECT_EQ(FindingLine(all_ok, fields), "success: every trial succeeded, nothing to explain");
  all_ok.skipped = "too_few";
  all_ok.samples = 3;
  EXPECT_EQ(FindingLine(all_ok, fields), "success: too few trials with a finite value (3) to analyse");
  all_ok.method = "sobol_saltelli";
  EXPECT_EQ(FindingLine(all_ok, fields), "success: too few whole base samples with a finite value (3) to analyse");
  // An estimate above 1 reads as 100%; a negative sum leaves everything unexplained.
  m.ranking[0].first_order.value = 1.2;
  m.explained.value = -0.1;
  EXPECT_EQ(FindingLine(m, fields),
            "steady_state_px: 100% from rotors.thrust_scale (both directions); nothing else clearly above 5%; 100% not "
            "explained by single fields (noise, interactions)");
}

}  // namespace
}  // namespace servobench::server
