// Monte Carlo statistics against hand-computed values: success rates,
// intervals and paired tests are what users pick a controller by, so each
// formula is checked on a case worked out by hand (the Wilson values were
// evaluated from the formula in mc_stats.h with Python's math module).
#include <nlohmann/json.hpp>

#include "result_value.h"
#include "servobench/server/engine/mc_stats.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"
#include "servobench/server/report/mc_outputs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <tuple>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

using servobench::testing::IsOk;

namespace servobench::server {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = TrialOutcome::kNaN;

TrialOutcome Make(int variant, int trial, bool success, const std::string& status, double steady_px,
                  double settle_s = 1.0) {
  TrialOutcome o;
  o.variant = variant;
  o.trial = trial;
  o.seed = 1000 + static_cast<std::uint64_t>(trial);
  o.success = success;
  o.status = status;
  o.reason = success ? "" : "because";
  o.steady_state_px = steady_px;
  o.settle_time_s = settle_s;
  o.max_tilt_deg = 5.0 + trial;
  o.solve_p50_us = 100.0;
  o.solve_p99_us = 200.0;
  o.solve_max_us = 300.0;
  return o;
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("mc_stats_test_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(std::random_device{}()));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// The interval is what says "95% +- 2%" is not "95% +- 20%"; its ends at 0/n
// and n/n are where the normal interval fails.
TEST(McStats, WilsonIntervalMatchesHandValues) {
  struct Case {
    int k, n;
    double low, high;
  } cases[] = {{0, 10, 0.0, 0.277532799862889},
               {10, 10, 0.722467200137111, 1.0},
               {7, 10, 0.396778147461145, 0.892208732593699},
               {950, 1000, 0.934686179755749, 0.961869737607251}};
  for (const Case& c : cases) {
    const WilsonInterval w = Wilson95(c.k, c.n);
    EXPECT_NEAR(w.low, c.low, 1e-12) << c.k << "/" << c.n;
    EXPECT_NEAR(w.high, c.high, 1e-12) << c.k << "/" << c.n;
  }
  EXPECT_TRUE(std::isnan(Wilson95(0, 0).low));
}

// Nearest rank: for 1..20, p5 is the 1st, p50 the 10th, p95 the 19th value;
// NaNs are left out and counted.
TEST(McStats, QuantilesAreNearestRankOverFiniteValues) {
  std::vector<double> v;
  for (int i = 20; i >= 1; --i) v.push_back(i);
  v.push_back(kNaN);
  v.push_back(std::numeric_limits<double>::infinity());
  const Quantiles q = ComputeQuantiles(v);
  EXPECT_EQ(q.p5, 1.0);
  EXPECT_EQ(q.p50, 10.0);
  EXPECT_EQ(q.p95, 19.0);
  EXPECT_EQ(q.count, 20);
  EXPECT_EQ(q.non_finite, 2);
  const Quantiles e = ComputeQuantiles({kNaN});
  EXPECT_TRUE(std::isnan(e.p50));
  EXPECT_EQ(e.non_finite, 1);
}

// McNemar exact: 2 P(X <= 1; n = 10, 1/2) = 2 * 11 / 1024.
TEST(McStats, McNemarExactMatchesBinomialSums) {
  EXPECT_DOUBLE_EQ(McNemarExactP(1, 9), 0.021484375);
  EXPECT_DOUBLE_EQ(McNemarExactP(9, 1), 0.021484375);
  EXPECT_NEAR(McNemarExactP(5, 15), 0.04138946533203125, 1e-14);  // 2 * sum_{i<=5} C(20,i) / 2^20
  EXPECT_EQ(McNemarExactP(0, 0), 1.0);
  EXPECT_EQ(McNemarExactP(5, 5), 1.0);  // capped
  EXPECT_LT(McNemarExactP(0, 2000), 1e-300 + 1e-290);  // no overflow
}

// Worked by hand: d = 1.5 -0.5 2 3 -1 2 0 4 -2 5 1; the zero is dropped
// (n = 10). |d| ranks: 0.5->1, 1,1->2.5, 1.5->4, 2,2,2->6, 3->8, 4->9, 5->10.
// W+ = 4+6+8+6+9+10+2.5 = 45.5, mean 27.5, var = 10*11*21/24 - (6+24)/48 =
// 95.625, z = 18 / sqrt(95.625) = 1.84072, p = erfc(z / sqrt 2) = 0.0656632.
TEST(McStats, WilcoxonMatchesHandExample) {
  const std::vector<double> d = {1.5, -0.5, 2.0, 3.0, -1.0, 2.0, 0.0, 4.0, -2.0, 5.0, 1.0};
  EXPECT_NEAR(WilcoxonSignedRankP(d), 0.065663191909465, 1e-12);
  std::vector<double> neg = d;
  for (double& x : neg) x = -x;
  EXPECT_NEAR(WilcoxonSignedRankP(neg), 0.065663191909465, 1e-12);  // two-sided
  EXPECT_TRUE(std::isnan(WilcoxonSignedRankP({1, 2, 3, 4, 5, 6, 7, 8, 9})));  // < 10
}

// The worst trials are what a user replays; failures by severity come first.
TEST(McStats, WorstTrialsAndFailuresByStatus) {
  std::vector<TrialOutcome> all;
  all.push_back(Make(0, 0, true, "converged", 0.5));
  all.push_back(Make(0, 1, true, "converged", 1.5));
  all.push_back(Make(0, 2, false, "not_converged", 9.0));
  all.push_back(Make(0, 3, false, "crashed", 1.0));
  all.push_back(Make(0, 4, false, "lost_target", kNaN, kNaN));
  all.push_back(Make(0, 5, false, "lost_target", 4.0, kNaN));
  all.push_back(Make(0, 6, true, "converged", 1.0));
  all.push_back(Make(0, 7, false, "error", kNaN, kNaN));
  const MonteCarloSummary s = Summarize("sc", {"v0"}, 8, all);
  ASSERT_EQ(s.per_variant.size(), 1u);
  const VariantSummary& v = s.per_variant[0];
  EXPECT_EQ(v.trials, 8);
  EXPECT_EQ(v.successes, 3);
  EXPECT_EQ(v.never_settled, 3);
  ASSERT_EQ(v.worst.size(), 5u);
  const int expected[] = {7, 3, 4, 5, 2};
  for (int i = 0; i < 5; ++i) EXPECT_EQ(v.worst[static_cast<std::size_t>(i)].trial, expected[i]) << i;
  EXPECT_EQ(v.worst[0].seed, 1007u);
  const std::map<std::string, int> fails = {{"crashed", 1}, {"error", 1}, {"lost_target", 2}, {"not_converged", 1}};
  EXPECT_EQ(v.failures_by_status, fails);
  EXPECT_EQ(v.steady_state_px.non_finite, 2);
}

// Same trials for both variants: the paired counts and tests.
TEST(McStats, PairedComparisonCountsDiscordantPairs) {
  std::vector<TrialOutcome> all;
  // 12 trials: a fails 1..9 where b succeeds (only_b = 9), trial 0 only a, 10..11 both.
  for (int t = 0; t < 12; ++t) {
    const bool a_ok = t == 0 || t >= 10;
    const bool b_ok = t >= 1;
    all.push_back(Make(0, t, a_ok, a_ok ? "converged" : "not_converged", 2.0 + t));
    all.push_back(Make(1, t, b_ok, b_ok ? "converged" : "crashed", 1.0 + t));  // b always 1 px better
  }
  all.push_back(Make(1, 99, true, "converged", 1.0));  // no partner: not paired
  const MonteCarloSummary s = Summarize("sc", {"a", "b"}, 12, all);
  ASSERT_EQ(s.comparisons.size(), 1u);
  const PairedComparison& c = s.comparisons[0];
  EXPECT_EQ(c.pairs, 12);
  EXPECT_EQ(c.only_a, 1);
  EXPECT_EQ(c.only_b, 9);
  EXPECT_EQ(c.both_success, 2);
  EXPECT_EQ(c.neither, 0);
  EXPECT_DOUBLE_EQ(c.mcnemar_p, 0.021484375);
  EXPECT_DOUBLE_EQ(c.median_steady_diff_px, -1.0);
  // 12 equal negative differences: one tie group, W+ = 0, var = 12*13*25/24 - (1728-12)/48 = 126.75,
  // z = -39 / sqrt(126.75) = -3.4641, p = 5.32e-4.
  EXPECT_NEAR(c.wilcoxon_p, std::erfc(39.0 / std::sqrt(126.75) / std::sqrt(2.0)), 1e-15);
}

// The runner is parallel: the JSON must not depend on the order of Add().
TEST(McStats, SummaryIsIndependentOfAddOrder) {
  std::vector<TrialOutcome> all;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int v = 0; v < 3; ++v) {
    for (int t = 0; t < 50; ++t) {
      const double x = u(rng);
      TrialOutcome o = Make(v, t, x < 0.7, x < 0.7 ? "converged" : (x < 0.85 ? "crashed" : "not_converged"), 10 * u(rng),
                            x < 0.9 ? u(rng) * 5 : kNaN);
      o.sampled = {{"vehicle.mass_kg", 1 + u(rng)}, {"camera.noise_px", u(rng)}};
      all.push_back(o);
    }
  }
  MonteCarloAccumulator ordered("sc", {"a", "b", "c"}, 50);
  for (const TrialOutcome& o : all) ordered.Add(o);
  std::shuffle(all.begin(), all.end(), rng);
  MonteCarloAccumulator shuffled("sc", {"a", "b", "c"}, 50);
  for (const TrialOutcome& o : all) shuffled.Add(o);
  EXPECT_EQ(ToJson(ordered.Summarize()).dump(), ToJson(shuffled.Summarize()).dump());
  const std::vector<TrialOutcome> out = shuffled.Outcomes();
  ASSERT_EQ(out.size(), 150u);
  EXPECT_TRUE(std::is_sorted(out.begin(), out.end(), [](const TrialOutcome& x, const TrialOutcome& y) {
    return std::tie(x.variant, x.trial) < std::tie(y.variant, y.trial);
  }));
  EXPECT_THROW(shuffled.Add(Make(3, 0, true, "converged", 1)), std::invalid_argument);
}

std::vector<std::string> SplitCsv(const std::string& line);

// Success depends on the mass alone; the noise parameter is irrelevant.
// Each variant gets its own ranking, in the summary, its JSON, the text
// and the sensitivity CSV.
TEST(McStats, FindsTheParameterThatDecidesSuccess) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<TrialOutcome> all;
  for (int v = 0; v < 2; ++v) {
    for (int t = 0; t < 200; ++t) {
      const double mass = 0.8 + 0.4 * u(rng);
      const double noise = u(rng);
      const bool ok = mass < 1.05;
      TrialOutcome o = Make(v, t, ok, ok ? "converged" : "crashed", 1.0 + (v == 0 ? 10 * noise : 0.0));
      o.sampled = {{"camera.pixel_noise_px", noise}, {"vehicle.mass_kg", mass}, {"controller.horizon", 10.0}};
      all.push_back(o);
    }
  }
  const MonteCarloSummary s = Summarize("sc", {"a", "b"}, 200, all);
  EXPECT_EQ(s.design, "random");
  EXPECT_EQ(s.parameters, (std::vector<std::string>{"camera.pixel_noise_px", "vehicle.mass_kg", "controller.horizon"}));
  for (const VariantSummary& v : s.per_variant) {
    ASSERT_EQ(v.sensitivity.size(), 4u);
    const MetricSensitivity& success = v.sensitivity[3];
    EXPECT_EQ(success.metric, "success");
    EXPECT_EQ(success.ranking[0].parameter, "vehicle.mass_kg");
    EXPECT_EQ(success.ranking[0].shape, EffectShape::kFalling);
    EXPECT_LT(success.ranking[0].p_value, 0.01);
    EXPECT_LT(success.ranking[0].p_family, 0.01);
    EXPECT_EQ(success.finding.rfind("success: ", 0), 0u);
    EXPECT_NE(success.finding.find("from vehicle.mass_kg (fails more as it grows)"), std::string::npos) << success.finding;
  }
  // The steady-state error of variant a follows the noise; b's does not vary.
  EXPECT_EQ(s.per_variant[0].sensitivity[0].ranking[0].parameter, "camera.pixel_noise_px");
  EXPECT_EQ(s.per_variant[1].sensitivity[0].skipped, "no_variance");
  const nlohmann::json j = ToJson(s);
  const nlohmann::json& js = j["per_variant"][0]["sensitivity"][3];
  EXPECT_EQ(js["metric"], "success");
  EXPECT_EQ(js["method"], "correlation_ratio");
  EXPECT_EQ(js["samples"], 200);
  EXPECT_EQ(js["ranking"][0]["parameter"], "vehicle.mass_kg");
  EXPECT_EQ(js["ranking"][0]["shape"], "falling");
  EXPECT_TRUE(js["ranking"][0]["total"].is_null());
  EXPECT_EQ(js["ranking"][0]["first_order_ci95"].size(), 2u);
  EXPECT_EQ(js["finding"], s.per_variant[0].sensitivity[3].finding);
  EXPECT_EQ(j["design"], "random");
  EXPECT_EQ(j["parameters"].size(), 3u);
  EXPECT_NE(FormatSummary(s).find("findings:\n  a: steady_state_px: "), std::string::npos) << FormatSummary(s);

  TempDir tmp;
  const fs::path file = tmp.path / "sens" / "sensitivity.csv";
  ASSERT_TRUE(IsOk(WriteSensitivityCsv(s, file)));
  std::ifstream in(file);
  std::string header, first;
  std::getline(in, header);
  std::getline(in, first);
  EXPECT_EQ(header,
            "variant,metric,method,samples,left_out,explained,explained_low,explained_high,rank,parameter,first_order,"
            "first_order_low,first_order_high,total,total_low,total_high,p_value,p_family,shape,finding");
  EXPECT_EQ(SplitCsv(first).size(), 20u);
  EXPECT_EQ(SplitCsv(first)[0], "a");
  EXPECT_EQ(SplitCsv(first)[9], "camera.pixel_noise_px");
  int rows = 0;
  for (std::string line; std::getline(in, line);) ++rows;
  // One row per field, one for a metric without indices (settle time does not vary here).
  EXPECT_EQ(s.per_variant[0].sensitivity[1].skipped, "no_variance");
  EXPECT_EQ(rows + 1, (3 + 1 + 3 + 3) + (1 + 1 + 3 + 3));
}

// NaN is not a valid JSON number; it must come out as null.
TEST(McStats, NaNsAreNullInJson) {
  TrialOutcome o = Make(0, 0, false, "lost_target", kNaN, kNaN);
  o.solve_p50_us = o.solve_p99_us = o.solve_max_us = kNaN;
  o.sampled = {{"p", kNaN}};
  const MonteCarloSummary s = Summarize("sc", {"a"}, 1, {o});
  const nlohmann::json j = ToJson(s);
  const nlohmann::json& v = j["per_variant"][0];
  EXPECT_TRUE(v["settle_time_s"]["p50"].is_null());
  EXPECT_EQ(v["settle_time_s"]["non_finite"], 1);
  EXPECT_TRUE(v["solve_p99_us"]["p95"].is_null());
  EXPECT_EQ(v["success_ci95"][0], 0.0);
  EXPECT_TRUE(v["worst"][0]["steady_state_px"].is_null());
  EXPECT_TRUE(v["worst"][0]["sampled"]["p"].is_null());
  EXPECT_EQ(v["failures_by_status"]["lost_target"], 1);
  // dump() must not throw on any value and must parse back.
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j);
  // Trial JSON round-trips.
  TrialOutcome r = Make(1, 4, true, "converged", 0.25);
  r.seed = 18446744073709551615ull;
  r.sampled = {{"a.b", 0.1}};
  const TrialOutcome back = TrialOutcomeFromJson(nlohmann::json::parse(ToJson(r).dump()));
  EXPECT_EQ(ToJson(back), ToJson(r));
  EXPECT_EQ(back.seed, r.seed);
  EXPECT_FALSE(FormatSummary(s).empty());
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

// The CSV is what users load into pandas: fixed columns, one row per trial.
TEST(McStats, CsvHasHeaderRowsAndRoundTripsValues) {
  TempDir tmp;
  TrialOutcome a = Make(1, 0, true, "converged", 0.1 + 0.2);
  a.sampled = {{"vehicle.mass_kg", 1.2345678901234567}};
  TrialOutcome b = Make(0, 1, false, "crashed", kNaN);
  b.reason = "hit the ground, hard \"fast\"";
  b.sampled = {{"camera.noise_px", 0.3}};
  const fs::path file = tmp.path / "sub" / "trials.csv";
  ASSERT_TRUE(IsOk(WriteTrialsCsv({a, b}, {"mpc", "pid"}, file)));
  std::ifstream in(file);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 3u);
  const std::vector<std::string> header = SplitCsv(lines[0]);
  const std::vector<std::string> expected = {
      "variant", "trial", "seed", "success", "status", "settle_time_s", "steady_state_px", "max_tilt_deg",
      "solve_p50_us", "solve_p99_us", "solve_max_us", "infeasible", "fallbacks", "features_lost_steps",
      "camera.noise_px", "vehicle.mass_kg", "reason"};
  EXPECT_EQ(header, expected);
  const std::vector<std::string> r0 = SplitCsv(lines[1]);  // variant 0 first
  const std::vector<std::string> r1 = SplitCsv(lines[2]);
  ASSERT_EQ(r0.size(), header.size());
  ASSERT_EQ(r1.size(), header.size());
  EXPECT_EQ(r0[0], "mpc");
  EXPECT_EQ(r0[4], "crashed");
  EXPECT_EQ(r0[6], "nan");
  EXPECT_EQ(r0[15], "nan");  // no mass sampled in this trial
  EXPECT_EQ(r0[16], b.reason);
  EXPECT_EQ(r1[0], "pid");
  EXPECT_EQ(r1[3], "1");
  EXPECT_EQ(std::strtod(r1[6].c_str(), nullptr), 0.1 + 0.2);
  EXPECT_EQ(std::strtod(r1[15].c_str(), nullptr), 1.2345678901234567);
  // An unwritable target names the path.
  const fs::path blocker = tmp.path / "file";
  std::ofstream(blocker) << "x";
  const auto err = WriteTrialsCsv({a}, {"mpc", "pid"}, blocker / "trials.csv");
  ASSERT_FALSE(err.ok());
  EXPECT_NE(err.error().message.find(blocker.string()), std::string::npos) << err.error().message;
}

bool IsPng(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in.gcount() == 8 && std::string(sig, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

bool HaveGnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

// Plots are part of the deliverable; each must be a real PNG.
TEST(McStats, PlotsAreWrittenAsPngs) {
  if (!HaveGnuplot()) GTEST_SKIP() << "gnuplot not installed";
  TempDir tmp;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<TrialOutcome> all;
  for (int v = 0; v < 2; ++v) {
    for (int t = 0; t < 40; ++t) {
      const double m = u(rng);
      const bool ok = m < 0.6 + 0.2 * v;
      TrialOutcome o = Make(v, t, ok, ok ? "converged" : "crashed", 3 * u(rng), ok ? u(rng) : kNaN);
      if (v == 1) o.solve_p50_us = o.solve_p99_us = o.solve_max_us = kNaN;  // e.g. a PID variant
      o.sampled = {{"vehicle.mass_kg", m}};
      all.push_back(o);
    }
  }
  const MonteCarloSummary s = Summarize("it's", {"mpc", "pid"}, 40, all);
  ASSERT_TRUE(IsOk(WriteMonteCarloPlots(s, all, tmp.path / "plots")));
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(tmp.path / "plots")) {
    EXPECT_EQ(e.path().extension(), ".png") << e.path();  // temporaries removed
    EXPECT_TRUE(IsPng(e.path())) << e.path();
    ++pngs;
  }
  EXPECT_EQ(pngs, 14);  // 6 boxes, the success rate, 4 sensitivity bar charts, 3 scatter grids
  EXPECT_TRUE(IsPng(tmp.path / "plots" / "mc_sensitivity_success.png"));
  EXPECT_TRUE(IsPng(tmp.path / "plots" / "mc_scatter_steady_state_px.png"));
  EXPECT_TRUE(IsPng(tmp.path / "plots" / "mc_box_steady_state_px.png"));

  // No sampled parameters and no data at all still gives frames, not an error.
  const MonteCarloSummary empty = Summarize("sc", {"a"}, 0, {});
  EXPECT_TRUE(IsOk(WriteMonteCarloPlots(empty, {}, tmp.path / "empty")));

  const fs::path blocker = tmp.path / "file";
  std::ofstream(blocker) << "x";
  const auto err = WriteMonteCarloPlots(s, all, blocker / "plots");
  ASSERT_FALSE(err.ok());
  EXPECT_NE(err.error().message.find((blocker / "plots").string()), std::string::npos) << err.error().message;
}

// Reduction of one run: worst status, max over segments, NaN when a segment never settled.
TEST(McStats, OutcomeFromHandBuiltMetrics) {
  RunMetrics m;
  VehicleMetrics v0;
  v0.name = "q0";
  v0.status = "converged";
  v0.max_tilt_deg = 12.0;
  v0.features_lost_steps = 3;
  v0.solver.count = 100;
  v0.solver.solve_us = {10, 50, 60, 90, 120};
  v0.solver.infeasible = 2;
  v0.solver.fallbacks = 1;
  SegmentMetrics s0;
  s0.status = "converged";
  s0.settle_time_s = 2.5;
  s0.steady_state_px = 0.4;
  SegmentMetrics s1 = s0;
  s1.settle_time_s = 4.0;
  s1.steady_state_px = 0.9;
  v0.segments = {s0, s1};
  VehicleMetrics v1 = v0;
  v1.name = "q1";
  v1.max_tilt_deg = 20.0;
  v1.solver.solve_us = {5, 70, 60, 80, 200};
  m.vehicles = {v0, v1};

  TrialOutcome o = OutcomeFromMetrics(m, 7, 2, 1234);
  EXPECT_EQ(o.trial, 7);
  EXPECT_EQ(o.variant, 2);
  EXPECT_EQ(o.seed, 1234u);
  EXPECT_TRUE(o.success);
  EXPECT_EQ(o.status, "converged");
  EXPECT_EQ(o.settle_time_s, 4.0);
  EXPECT_EQ(o.steady_state_px, 0.9);
  EXPECT_EQ(o.max_tilt_deg, 20.0);
  EXPECT_EQ(o.solve_p50_us, 70.0);
  EXPECT_EQ(o.solve_p99_us, 90.0);
  EXPECT_EQ(o.solve_max_us, 200.0);
  EXPECT_EQ(o.infeasible, 4);
  EXPECT_EQ(o.fallbacks, 2);
  EXPECT_EQ(o.features_lost_steps, 6);

  // One segment of q1 never settles and q1 lost the target: not a success.
  m.vehicles[1].segments[1].settle_time_s.reset();
  m.vehicles[1].segments[1].status = "lost_target";
  m.vehicles[1].status = "lost_target";
  m.vehicles[1].reason = "features lost at the last tick";
  m.vehicles[0].status = "not_converged";
  o = OutcomeFromMetrics(m, 7, 2, 1234);
  EXPECT_FALSE(o.success);
  EXPECT_EQ(o.status, "lost_target");
  EXPECT_EQ(o.reason, "features lost at the last tick");
  EXPECT_TRUE(std::isnan(o.settle_time_s));

  // A PID vehicle (no solves) has no solver times.
  RunMetrics pid;
  pid.vehicles = {v0};
  pid.vehicles[0].solver = {};
  EXPECT_TRUE(std::isnan(OutcomeFromMetrics(pid, 0, 0, 0).solve_p99_us));
  EXPECT_EQ(OutcomeFromMetrics(RunMetrics{}, 0, 0, 0).status, "error");
}

}  // namespace
}  // namespace servobench::server
