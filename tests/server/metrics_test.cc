// Metrics against synthetic recordings with known analytic answers: the
// numbers in the metrics JSON are what users compare controllers by, so each
// one is checked against a value computed by hand.
#include <nlohmann/json.hpp>

#include "servobench/server/engine/metrics.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace servobench::server {
namespace {

constexpr double kH = 0.01;
constexpr double kPi = 3.14159265358979323846;

// One vehicle, one segment per entry of durations_s, ticks at t = k h from 0.
VehicleRecording MakeVehicle(const std::vector<double>& durations_s,
                             const std::function<void(std::int64_t, TickRecord&)>& fill,
                             const std::string& controller = "ibvs_mpc") {
  VehicleRecording v;
  v.name = "quad0";
  v.controller = controller;
  v.kind = "quadrotor";
  v.num_points = 0;
  v.tilt_limit_rad = kPi / 9.0;
  double t0 = 0.0;
  std::int64_t k = 0;
  for (std::size_t s = 0; s < durations_s.size(); ++s) {
    SegmentRecord seg;
    seg.name = "seg" + std::to_string(s);
    seg.first_tick = k;
    seg.start_time_s = t0;
    seg.end_time_s = t0 + durations_s[s];
    const auto n = static_cast<std::int64_t>(std::llround(durations_s[s] / kH));
    for (std::int64_t i = 0; i < n; ++i, ++k) {
      TickRecord r;
      r.t_s = static_cast<double>(k) * kH;
      r.segment = static_cast<int>(s);
      r.p_W_m = Eigen::Vector3d(0.0, 0.0, 1.0);
      fill(k, r);
      v.ticks.push_back(r);
    }
    seg.end_tick = k;
    t0 = seg.end_time_s;
    v.segments.push_back(seg);
  }
  return v;
}

EpisodeRecording Wrap(VehicleRecording v) {
  EpisodeRecording rec;
  rec.scenario_name = "synthetic";
  rec.seed = 7;
  rec.control_period_s = kH;
  rec.sim_time_s = v.ticks.empty() ? 0.0 : v.ticks.back().t_s + kH;
  rec.wall_time_s = 0.05;
  rec.threads = 2;
  rec.vehicles.push_back(std::move(v));
  return rec;
}

// 100 exp(-t/2) px: the feature error of an exponentially converging IBVS loop.
void Exponential(std::int64_t k, TickRecord& r) { r.feature_rms_px = 100.0 * std::exp(-static_cast<double>(k) * kH / 2.0); }

TEST(MetricsTest, SettleTimeOfExponentialDecayMatchesAnalytic) {
  // settle_time_s is the headline convergence-speed figure; for 100 e^(-t/2)
  // and a 2 px tolerance it is 2 ln 50 = 7.824 s, to within one tick.
  const RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({20.0}, Exponential)), MetricsSpec{});
  const SegmentMetrics& s = m.vehicles.at(0).segments.at(0);
  ASSERT_TRUE(s.settle_time_s.has_value());
  const double analytic = 2.0 * std::log(50.0);
  EXPECT_GE(*s.settle_time_s, analytic);
  EXPECT_LE(*s.settle_time_s, analytic + kH);
  EXPECT_EQ(s.status, "converged") << s.reason;
  EXPECT_DOUBLE_EQ(s.initial_feature_rms_px, 100.0);
  EXPECT_NEAR(s.final_feature_rms_px, 100.0 * std::exp(-19.99 / 2.0), 1e-15);
  EXPECT_DOUBLE_EQ(s.duration_s, 20.0);
  EXPECT_EQ(s.num_ticks, 2000);
}

TEST(MetricsTest, SettleTimeCountsFromSegmentStartAndRequiresStayingBelow) {
  // A second segment that steps the error back up must settle again, timed
  // from its own start; an excursion above the tolerance resets settling.
  auto fill = [](std::int64_t k, TickRecord& r) {
    const double t = static_cast<double>(k) * kH;
    if (k < 1000) {
      r.feature_rms_px = 1.0;                     // settled from the start
    } else {
      const double ts = t - 10.0;
      r.feature_rms_px = ts < 3.0 ? 1.0 : (ts < 4.0 ? 5.0 : 0.5);  // excursion 3..4 s
    }
  };
  const RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({10.0, 10.0}, fill)), MetricsSpec{});
  const auto& segs = m.vehicles[0].segments;
  ASSERT_TRUE(segs[0].settle_time_s.has_value());
  EXPECT_DOUBLE_EQ(*segs[0].settle_time_s, 0.0);
  ASSERT_TRUE(segs[1].settle_time_s.has_value());
  EXPECT_NEAR(*segs[1].settle_time_s, 4.0, 1e-9);
}

TEST(MetricsTest, NeverSettledIsNotConvergedWithReason) {
  // A segment whose last tick is above the tolerance has no settle time.
  auto fill = [](std::int64_t k, TickRecord& r) { r.feature_rms_px = 3.0 + std::sin(static_cast<double>(k)); };
  const RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({5.0}, fill)), MetricsSpec{});
  const SegmentMetrics& s = m.vehicles[0].segments[0];
  EXPECT_FALSE(s.settle_time_s.has_value());
  EXPECT_EQ(s.status, "not_converged");
  EXPECT_NE(s.reason.find("settle_tolerance_px 2"), std::string::npos) << s.reason;
  EXPECT_TRUE(ToJson(m)["vehicles"][0]["segments"][0]["settle_time_s"].is_null());
}

TEST(MetricsTest, SteadyStateIsMeanOverLastWindowAndDecidesConvergence) {
  // steady_state_px reproduces the paper's Fig. 4 offset: it must be the mean
  // over the last window, here (1/W) * integral of 100 e^(-t/2) over [19, 20].
  const RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({20.0}, Exponential)), MetricsSpec{});
  const double analytic = 200.0 * (std::exp(-9.5) - std::exp(-10.0));
  EXPECT_NEAR(m.vehicles[0].segments[0].steady_state_px, analytic, 0.005 * analytic);

  // Settled below 2 px but a 1.5 px offset with converged_px 1: not converged, the reason names both numbers.
  auto offset = [](std::int64_t, TickRecord& r) { r.feature_rms_px = 1.5; };
  MetricsSpec spec;
  spec.converged_px = 1.0;
  const RunMetrics m2 = ComputeMetrics(Wrap(MakeVehicle({5.0}, offset)), spec);
  const SegmentMetrics& s = m2.vehicles[0].segments[0];
  EXPECT_DOUBLE_EQ(s.steady_state_px, 1.5);
  EXPECT_EQ(s.status, "not_converged");
  EXPECT_EQ(s.reason, "steady_state_px 1.5 >= converged_px 1");
}

TEST(MetricsTest, FeatureRmsIsRmsOverTime) {
  // Alternating 3 and 4 px: RMS over time sqrt((9 + 16) / 2).
  auto fill = [](std::int64_t k, TickRecord& r) { r.feature_rms_px = (k % 2 == 0) ? 3.0 : 4.0; };
  const RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({2.0}, fill)), MetricsSpec{});
  EXPECT_DOUBLE_EQ(m.vehicles[0].segments[0].feature_rms_px, std::sqrt(12.5));
}

TEST(MetricsTest, OvershootAlongStepDirection) {
  // A 1 m step along x that goes to 1.25 m and comes back: overshoot 0.25 m.
  // Motion across the step (y) is not overshoot.
  auto fill = [](std::int64_t k, TickRecord& r) {
    const double t = static_cast<double>(k) * kH;
    const double x = t < 2.5 ? 0.5 * t : std::max(1.0, 1.25 - 0.5 * (t - 2.5));
    r.p_W_m = Eigen::Vector3d(x, t < 1.0 ? 0.4 : 0.0, 1.0);
  };
  VehicleRecording v = MakeVehicle({6.0}, fill);
  v.segments[0].start_p_W_m = Eigen::Vector3d(0.0, 0.0, 1.0);
  v.segments[0].goal_p_W_m = Eigen::Vector3d(1.0, 0.0, 1.0);
  RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
  EXPECT_NEAR(m.vehicles[0].segments[0].overshoot_m, 0.25, 1e-12);

  // The same path for a goal behind it (step along -x): never beyond the goal.
  v.segments[0].goal_p_W_m = Eigen::Vector3d(-1.0, 0.0, 1.0);
  m = ComputeMetrics(Wrap(v), MetricsSpec{});
  EXPECT_DOUBLE_EQ(m.vehicles[0].segments[0].overshoot_m, 0.0);

  // A step below 1 mm has no direction: overshoot 0.
  v.segments[0].goal_p_W_m = Eigen::Vector3d(0.0005, 0.0, 1.0);
  m = ComputeMetrics(Wrap(v), MetricsSpec{});
  EXPECT_DOUBLE_EQ(m.vehicles[0].segments[0].overshoot_m, 0.0);
}

TEST(MetricsTest, TiltAltitudeViolationsAndCounters) {
  // constraint_violations checks the MPC's roll/pitch bound with a 1e-3 rad
  // slack; max_tilt_deg is acos(R_WB(2,2)), for a pure roll the roll angle.
  const double lim = kPi / 9.0;
  auto fill = [lim](std::int64_t k, TickRecord& r) {
    if (k >= 10 && k < 17) r.rpy_rad.x() = lim + 0.002;        // 7 violations
    if (k >= 20 && k < 25) r.rpy_rad.y() = -(lim + 0.0005);    // inside the slack
    if (k >= 30 && k < 33) r.rpy_rad.y() = -(lim + 0.01);      // 3 violations
    if (k == 40) r.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()));
    if (k == 41) r.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 1, 0).normalized()));
    r.p_W_m.z() = 1.0 - 0.3 * std::exp(-std::pow(static_cast<double>(k - 60), 2));  // min 0.7 at k = 60
    r.v_W_mps = (k == 70) ? Eigen::Vector3d(3.0, 4.0, 0.0) : Eigen::Vector3d::Zero();
    r.features_lost = (k >= 80 && k < 84);
    r.mixer_saturated = (k % 10 == 0);
    r.feature_rms_px = 0.1;
  };
  const RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({1.0}, fill)), MetricsSpec{});
  const SegmentMetrics& s = m.vehicles[0].segments[0];
  EXPECT_EQ(s.constraint_violations, 10);
  EXPECT_NEAR(s.max_tilt_deg, 0.5 * 180.0 / kPi, 1e-9);
  EXPECT_NEAR(m.vehicles[0].max_tilt_deg, 0.5 * 180.0 / kPi, 1e-9);
  EXPECT_DOUBLE_EQ(s.min_altitude_m, 0.7);
  EXPECT_DOUBLE_EQ(s.max_speed_mps, 5.0);
  EXPECT_EQ(s.features_lost_steps, 4);
  EXPECT_EQ(m.vehicles[0].features_lost_steps, 4);
  EXPECT_EQ(s.mixer_saturated_steps, 10);
}

TEST(MetricsTest, StatusPrecedenceCrashedDivergedLostTarget) {
  // A failed vehicle is a result: the status must name the most severe
  // outcome, and a crash in segment 1 must not spoil segment 0.
  VehicleRecording base = MakeVehicle({20.0, 20.0}, [](std::int64_t k, TickRecord& r) {
    Exponential(k % 2000, r);
  });
  {
    VehicleRecording v = base;
    v.crashed = true;
    v.crash_time_s = 25.0;
    v.crash_cause = "hit the ground";
    v.diverged = true;       // both: crashed wins
    v.diverge_time_s = 24.0;
    const RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].segments[0].status, "converged");
    EXPECT_EQ(m.vehicles[0].segments[1].status, "crashed");
    EXPECT_NE(m.vehicles[0].segments[1].reason.find("hit the ground"), std::string::npos);
    EXPECT_EQ(m.vehicles[0].status, "crashed");
  }
  {
    VehicleRecording v = base;
    v.crashed = true;
    v.crash_time_s = 5.0;   // before the end of segment 0: every segment from there on
    const RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].segments[0].status, "crashed");
    EXPECT_EQ(m.vehicles[0].segments[1].status, "crashed");
  }
  {
    VehicleRecording v = base;
    v.diverged = true;
    v.diverge_time_s = 30.0;
    v.ticks.back().features_lost = true;  // lost at the end too: diverged wins
    const RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].segments[1].status, "diverged");
    EXPECT_EQ(m.vehicles[0].status, "diverged");
  }
  {
    VehicleRecording v = base;
    v.ticks.back().features_lost = true;  // lost at the last tick, otherwise converged
    const RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].segments[0].status, "converged");
    EXPECT_EQ(m.vehicles[0].segments[1].status, "lost_target");
    EXPECT_EQ(m.vehicles[0].status, "lost_target");
    EXPECT_EQ(m.vehicles[0].reason.rfind("segment 'seg1': ", 0), 0u) << m.vehicles[0].reason;
  }
  {
    // Lost for exactly half the ticks: not lost_target; one more tick: lost_target.
    VehicleRecording v = base;
    for (int k = 0; k < 1000; ++k) v.ticks[static_cast<std::size_t>(k)].features_lost = true;
    RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].segments[0].status, "converged");
    v.ticks[1000].features_lost = true;
    m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].segments[0].status, "lost_target");
    EXPECT_NE(m.vehicles[0].segments[0].reason.find("1001 of 2000"), std::string::npos);
  }
  {
    // Worst segment wins: converged + not_converged -> not_converged.
    VehicleRecording v = base;
    for (std::size_t k = 3000; k < 4000; ++k) v.ticks[k].feature_rms_px = 10.0;
    const RunMetrics m = ComputeMetrics(Wrap(v), MetricsSpec{});
    EXPECT_EQ(m.vehicles[0].status, "not_converged");
    const RunMetrics ok = ComputeMetrics(Wrap(base), MetricsSpec{});
    EXPECT_EQ(ok.vehicles[0].status, "converged");
    EXPECT_EQ(ok.vehicles[0].reason, "all 2 segments converged");
  }
}

TEST(MetricsTest, PercentilesMatchHandComputedNearestRank) {
  // Nearest rank: k = ceil(p/100 n). Values from the textbook example.
  const std::vector<double> x = {35, 20, 50, 15, 40};   // sorted: 15 20 35 40 50
  EXPECT_DOUBLE_EQ(Percentile(x, 0.0), 15.0);
  EXPECT_DOUBLE_EQ(Percentile(x, 5.0), 15.0);    // ceil(0.25) = 1
  EXPECT_DOUBLE_EQ(Percentile(x, 30.0), 20.0);   // ceil(1.5) = 2
  EXPECT_DOUBLE_EQ(Percentile(x, 40.0), 20.0);   // 2
  EXPECT_DOUBLE_EQ(Percentile(x, 50.0), 35.0);   // ceil(2.5) = 3
  EXPECT_DOUBLE_EQ(Percentile(x, 99.0), 50.0);   // ceil(4.95) = 5
  EXPECT_DOUBLE_EQ(Percentile(x, 100.0), 50.0);
  EXPECT_TRUE(std::isnan(Percentile({}, 50.0)));

  std::vector<double> v(100);
  std::iota(v.begin(), v.end(), 1.0);
  std::shuffle(v.begin(), v.end(), std::mt19937(3));
  const SolveTimeStats s = ComputeStats(v);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.p50, 50.0);
  EXPECT_DOUBLE_EQ(s.p99, 99.0);
  EXPECT_DOUBLE_EQ(s.max, 100.0);
  EXPECT_DOUBLE_EQ(s.mean, 50.5);
  const SolveTimeStats one = ComputeStats({4.0});
  EXPECT_DOUBLE_EQ(one.p50, 4.0);
  EXPECT_DOUBLE_EQ(one.p99, 4.0);
  // ComputeStats (nth_element twice) agrees with Percentile on random data.
  std::mt19937 rng(11);
  std::lognormal_distribution<double> dist(1.0, 0.7);
  std::vector<double> r(10007);
  for (double& y : r) y = dist(rng);
  const SolveTimeStats sr = ComputeStats(r);
  EXPECT_EQ(sr.p50, Percentile(r, 50.0));
  EXPECT_EQ(sr.p99, Percentile(r, 99.0));
  std::vector<double> sorted = r;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sr.p99, sorted[static_cast<std::size_t>(std::ceil(0.99 * 10007)) - 1]);
}

TEST(MetricsTest, SolverMetricsOverSolvedTicksOnly) {
  // Solve-time figures are the paper's Sec. IV-A comparison: only ticks that
  // solved a QP count; other controllers report count 0 and null times.
  auto fill = [](std::int64_t k, TickRecord& r) {
    r.feature_rms_px = 0.1;
    if (k < 10) {
      r.mpc_solved = true;
      r.solve_us = static_cast<double>(k + 1);   // 1..10
      r.iterations = (k < 5) ? 0 : 2;             // mean 1
      if (k == 3 || k == 7) r.mpc_status = static_cast<std::uint8_t>(controllers::MpcSolution::Status::kInfeasible);
    }
    r.fallback = (k == 3 || k == 7 || k == 50);
  };
  RunMetrics m = ComputeMetrics(Wrap(MakeVehicle({1.0}, fill)), MetricsSpec{});
  const SolverMetrics& s = m.vehicles[0].solver;
  EXPECT_EQ(s.count, 10);
  EXPECT_DOUBLE_EQ(s.solve_us.min, 1.0);
  EXPECT_DOUBLE_EQ(s.solve_us.p50, 5.0);
  EXPECT_DOUBLE_EQ(s.solve_us.p99, 10.0);
  EXPECT_DOUBLE_EQ(s.solve_us.max, 10.0);
  EXPECT_DOUBLE_EQ(s.solve_us.mean, 5.5);
  EXPECT_DOUBLE_EQ(s.iterations_mean, 1.0);
  EXPECT_EQ(s.infeasible, 2);
  EXPECT_EQ(s.fallbacks, 3);
  const nlohmann::json j = ToJson(m)["vehicles"][0]["solver"];
  EXPECT_DOUBLE_EQ(j["solve_us"]["p99"].get<double>(), 10.0);

  m = ComputeMetrics(Wrap(MakeVehicle({1.0}, [](std::int64_t, TickRecord& r) { r.feature_rms_px = 0.1; }, "ibvs_pid")),
                     MetricsSpec{});
  EXPECT_EQ(m.vehicles[0].solver.count, 0);
  const nlohmann::json jp = ToJson(m)["vehicles"][0]["solver"];
  EXPECT_EQ(jp["count"], 0);
  EXPECT_TRUE(jp["solve_us"].is_null());
  EXPECT_TRUE(jp["iterations_mean"].is_null());
}

TEST(MetricsTest, JsonHasContractNamesAndNullForNonFinite) {
  // The JSON is the result contract other tools parse: exactly these names,
  // and valid JSON even when a number is NaN (nothing in view) or inf.
  auto fill = [](std::int64_t, TickRecord& r) { r.feature_rms_px = std::nan(""); };
  EpisodeRecording rec = Wrap(MakeVehicle({2.0}, fill));
  rec.wall_time_s = 0.0;  // realtime_factor undefined
  const RunMetrics m = ComputeMetrics(rec, MetricsSpec{});
  EXPECT_EQ(m.vehicles[0].segments[0].status, "not_converged");
  const nlohmann::json j = ToJson(m);
  const std::string text = j.dump();
  EXPECT_EQ(text.find("NaN"), std::string::npos);
  EXPECT_EQ(text.find("nan"), std::string::npos);
  const nlohmann::json back = nlohmann::json::parse(text);   // throws if invalid

  auto keys = [](const nlohmann::json& o) {
    std::set<std::string> k;
    for (auto it = o.begin(); it != o.end(); ++it) k.insert(it.key());
    return k;
  };
  EXPECT_EQ(keys(back), (std::set<std::string>{"scenario", "seed", "sim_time_s", "wall_time_s", "realtime_factor",
                                               "threads", "vehicles"}));
  const nlohmann::json& v = back["vehicles"][0];
  EXPECT_EQ(keys(v), (std::set<std::string>{"name", "controller", "command_level", "kind", "status", "reason",
                                            "features_lost_steps", "commands_clipped", "max_tilt_deg", "solver",
                                            "segments"}));
  EXPECT_EQ(keys(v["solver"]),
            (std::set<std::string>{"count", "solve_us", "iterations_mean", "infeasible", "fallbacks"}));
  const nlohmann::json& s = v["segments"][0];
  EXPECT_EQ(keys(s), (std::set<std::string>{"name", "status", "reason", "duration_s", "settle_time_s",
                                            "steady_state_px", "feature_rms_px", "initial_feature_rms_px",
                                            "final_feature_rms_px", "overshoot_m", "max_tilt_deg", "min_altitude_m",
                                            "max_speed_mps", "constraint_violations", "features_lost_steps",
                                            "mixer_saturated_steps"}));
  EXPECT_TRUE(back["realtime_factor"].is_null());
  EXPECT_TRUE(s["steady_state_px"].is_null());
  EXPECT_TRUE(s["feature_rms_px"].is_null());
  EXPECT_TRUE(s["settle_time_s"].is_null());
  EXPECT_EQ(back["scenario"], "synthetic");
  EXPECT_EQ(back["seed"], 7);
  EXPECT_EQ(back["threads"], 2);

  RunMetrics inf = m;
  inf.vehicles[0].segments[0].overshoot_m = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(ToJson(inf)["vehicles"][0]["segments"][0]["overshoot_m"].is_null());
}

TEST(MetricsTest, RealtimeFactorIsSimOverWall) {
  EpisodeRecording rec = Wrap(MakeVehicle({1.0}, Exponential));
  rec.sim_time_s = 90.0;
  rec.wall_time_s = 0.2;
  const RunMetrics m = ComputeMetrics(rec, MetricsSpec{});
  EXPECT_DOUBLE_EQ(m.realtime_factor, 450.0);
  EXPECT_DOUBLE_EQ(ToJson(m)["realtime_factor"].get<double>(), 450.0);
}

TEST(MetricsTest, TableColumnsAlignAndRunLineLast) {
  // The table is what a user reads first: the status column must line up and
  // the run line must carry the realtime factor.
  EpisodeRecording rec = Wrap(MakeVehicle({20.0, 20.0}, [](std::int64_t k, TickRecord& r) {
    Exponential(k % 2000, r);
    r.mpc_solved = true;
    r.solve_us = 1.5;
  }));
  VehicleRecording second = rec.vehicles[0];
  second.name = "a_much_longer_vehicle_name";
  second.controller = "ibvs_pid";
  for (auto& r : second.ticks) r.mpc_solved = false;
  rec.vehicles.push_back(second);
  rec.sim_time_s = 40.0;
  rec.wall_time_s = 0.1;
  const std::string table = FormatTable(ComputeMetrics(rec, MetricsSpec{}));
  std::vector<std::string> lines;
  std::istringstream in(table);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 1u + 2u * 3u + 1u) << table;
  const std::size_t status_col = lines[0].find("status");
  const std::size_t settle_end = lines[0].find("settle_s") + std::string("settle_s").size();
  ASSERT_NE(status_col, std::string::npos);
  for (std::size_t i = 1; i + 1 < lines.size(); ++i) {
    EXPECT_EQ(lines[i].find("converged"), status_col) << table;
    EXPECT_EQ(lines[i][settle_end - 1] == ' ', false) << "settle column right-aligned\n" << table;
  }
  EXPECT_NE(lines[1].find("1.5"), std::string::npos);   // solver p50
  EXPECT_NE(table.find("7.83"), std::string::npos);      // settle time of seg0
  EXPECT_EQ(lines.back().rfind("run: ", 0), 0u);
  EXPECT_NE(lines.back().find("realtime factor 400.0x"), std::string::npos) << lines.back();
}

}  // namespace
}  // namespace servobench::server
