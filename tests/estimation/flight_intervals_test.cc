// The airborne intervals identification fits (estimation/flight_intervals.h):
// the selection rules on hand-made logs, and identification of a simulated
// flight framed by time on the ground (standing, idle, spin-up), which the
// whole-log fit cannot explain.
#include "servobench/estimation/flight_intervals.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "servobench/estimation/identification.h"
#include "simulated_flight.h"

namespace se = servobench::estimation;

namespace {

// A 10 s log at 100 Hz whose command is `level(t)`; on_ground from `ground(t)` when given.
struct HandLog {
  se::FlightLog log;
  std::vector<double> level;
};
template <typename Level>
HandLog MakeLog(Level level, const std::function<double(double)>& ground = nullptr) {
  HandLog h;
  h.log.columns.rotor_cmd = true;
  h.log.columns.on_ground = static_cast<bool>(ground);
  for (int k = 0; k <= 1000; ++k) {
    se::FlightLogSample s;
    s.t_s = 0.01 * k;
    if (ground) s.on_ground = ground(s.t_s);
    h.log.samples.push_back(s);
    h.level.push_back(level(s.t_s));
  }
  return h;
}

TEST(FlightIntervals, ALogWithoutGroundRowsIsTheWholeLog) {
  const HandLog h = MakeLog([](double t) { return 10.0 + std::sin(t); });
  const auto f = se::SelectFlightIntervals(h.log, h.level, {});
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_EQ(f->source, se::IntervalSource::kWholeLog);
  ASSERT_EQ(f->intervals.size(), 1u);
  EXPECT_EQ(f->intervals[0].start_s, 0.0);
  EXPECT_EQ(f->intervals[0].end_s, 10.0);
  EXPECT_EQ(f->excluded_s, 0.0);
}

// Idle (below 60% of hover) until 2 s, a spin-up ramp to hover reached at
// 3 s (ground until then), flight, idle again from 8 s: [3.5, 7.5] after the margins.
TEST(FlightIntervals, IdleAndSpinUpAreGroundAndTheMarginsTrimTheEdges) {
  const HandLog h = MakeLog([](double t) {
    if (t < 2.0 || t >= 8.0) return 1.0;
    if (t < 3.0) return 6.0 + 4.0 * (t - 2.0);  // 6 >= 0.6 * 10: above idle, below hover
    return 10.0;
  });
  const auto f = se::SelectFlightIntervals(h.log, h.level, {});
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_EQ(f->source, se::IntervalSource::kCommandHeuristic);
  ASSERT_EQ(f->intervals.size(), 1u);
  EXPECT_NEAR(f->intervals[0].start_s, 3.5, 1e-9);
  EXPECT_NEAR(f->intervals[0].end_s, 7.99 - 0.5, 1e-9);
}

// The ground column decides where the command alone cannot: hover-level
// commands while the detector says landed (and NaN = unknown = ground).
TEST(FlightIntervals, TheGroundColumnSplitsAndShortRunsAreDropped) {
  const HandLog h = MakeLog([](double) { return 10.0; },
                            [](double t) {
                              if (t < 1.0) return std::nan("");
                              return (t >= 4.0 && t < 5.0) || (t >= 9.5) ? 1.0 : 0.0;
                            });
  const auto f = se::SelectFlightIntervals(h.log, h.level, {});
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_EQ(f->source, se::IntervalSource::kGroundColumn);
  ASSERT_EQ(f->intervals.size(), 2u);
  EXPECT_NEAR(f->intervals[0].start_s, 1.5, 1e-9);
  EXPECT_NEAR(f->intervals[0].end_s, 3.49, 1e-9);
  EXPECT_NEAR(f->intervals[1].start_s, 5.5, 1e-9);
  EXPECT_NEAR(f->intervals[1].end_s, 8.99, 1e-9);
  se::IntervalOptions longer;
  longer.min_length_s = 2.5;  // the first run (1.99 s) goes
  const auto g = se::SelectFlightIntervals(h.log, h.level, longer);
  ASSERT_TRUE(g.ok());
  ASSERT_EQ(g->intervals.size(), 1u);
  EXPECT_NEAR(g->intervals[0].start_s, 5.5, 1e-9);
}

TEST(FlightIntervals, WindowsAreClippedMergedAndCheckedAgainstTheLog) {
  const HandLog h = MakeLog([](double) { return 0.0; });  // rotors stopped: no airborne part on its own
  const auto none = se::SelectFlightIntervals(h.log, h.level, {});
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().message.find("no airborne part"), std::string::npos) << none.error().message;
  EXPECT_NE(none.error().message.find("--window"), std::string::npos);
  se::IntervalOptions o;
  o.windows = {{6.0, 12.0}, {1.0, 3.0}, {2.5, 4.0}};
  const auto f = se::SelectFlightIntervals(h.log, h.level, o);
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_EQ(f->source, se::IntervalSource::kWindows);
  ASSERT_EQ(f->intervals.size(), 2u);
  EXPECT_EQ(f->intervals[0].start_s, 1.0);
  EXPECT_EQ(f->intervals[0].end_s, 4.0);
  EXPECT_EQ(f->intervals[1].end_s, 10.0);
  EXPECT_NEAR(f->excluded_s, 3.0, 1e-12);
  o.windows = {{20.0, 30.0}};
  const auto outside = se::SelectFlightIntervals(h.log, h.level, o);
  ASSERT_FALSE(outside.ok());
  EXPECT_EQ(outside.error().message, "--window 20:30: outside the log's [0, 10] s");
  o.windows = {{3.0, 2.0}};
  const auto reversed = se::SelectFlightIntervals(h.log, h.level, o);
  ASSERT_FALSE(reversed.ok());
  EXPECT_NE(reversed.error().message.find("T0 < T1"), std::string::npos);
}

// A simulated flight (simulated_flight.h) between 6 s on the ground before
// (standing with idle rotors, then a 1 s spin-up to hover) and 4 s after: the
// IMU reads +g there whatever the commands say.
se::FlightLog WithGroundTime(const se::FlightLog& flight, double hover_cmd_n, bool column) {
  se::FlightLog out = flight;
  out.columns.on_ground = column;
  out.samples.clear();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  const auto ground_row = [&](double t, double cmd) {
    se::FlightLogSample s;
    s.t_s = t;
    s.v_W_mps.setZero();
    s.omega_B_radps = Eigen::Vector3d(noise(rng), noise(rng), noise(rng)) * 0.05;
    s.specific_force_B_mps2 = Eigen::Vector3d(noise(rng), noise(rng), 9.81 + noise(rng));
    s.rotor_cmd_n.setConstant(cmd);
    s.on_ground = column ? 1.0 : se::kNaN;
    out.samples.push_back(s);
  };
  for (int k = 0; k < 600; ++k) {
    const double t = 0.01 * k;
    ground_row(t, t < 5.0 ? 0.1 * hover_cmd_n : hover_cmd_n * (0.1 + 0.9 * (t - 5.0)));
  }
  for (se::FlightLogSample s : flight.samples) {
    s.t_s += 6.0;
    s.on_ground = column ? 0.0 : se::kNaN;
    out.samples.push_back(s);
  }
  const double t_end = out.samples.back().t_s;
  for (int k = 1; k <= 400; ++k) ground_row(t_end + 0.01 * k, 0.1 * hover_cmd_n);
  return out;
}

TEST(FlightIntervals, IdentificationLeavesTheGroundOutAndRecoversTheVehicle) {
  const servobench::testing::Truth truth;
  servobench::testing::Flight fl;
  fl.duration_s = 40;
  fl.seed = 21;
  const se::FlightLog flight = servobench::testing::Simulate(truth, fl);
  se::IdentificationOptions options;
  options.mass_kg = truth.mass_kg;
  const double hover_cmd_n = truth.mass_kg * 9.81 / 4 / truth.scale;
  for (bool column : {false, true}) {
    SCOPED_TRACE(column ? "on_ground column" : "command heuristic");
    const se::FlightLog log = WithGroundTime(flight, hover_cmd_n, column);
    const se::IdentificationResult r = se::Identify(log, options);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.intervals.source, column ? se::IntervalSource::kGroundColumn : se::IntervalSource::kCommandHeuristic);
    ASSERT_EQ(r.intervals.intervals.size(), 1u);
    EXPECT_GE(r.intervals.intervals[0].start_s, 6.0);  // after the spin-up
    EXPECT_LE(r.intervals.intervals[0].end_s, log.samples.back().t_s - 4.0);
    EXPECT_LT(std::abs(r.at(se::ParameterId::kThrustScale).value / truth.scale - 1.0), 0.003);
    for (int a = 0; a < 3; ++a) {
      const auto& J = r.at(static_cast<se::ParameterId>(static_cast<int>(se::ParameterId::kInertiaX) + a));
      EXPECT_TRUE(J.identifiable) << a;
      EXPECT_LT(std::abs(J.value / truth.inertia[a] - 1.0), 0.05) << a << ": " << J.value;
    }
    EXPECT_GT(r.validation.r2_specific_force, 0.9);
  }
  // The whole log forced by hand: the ground time ruins the fit (what
  // identification did before it chose intervals).
  se::IdentificationOptions whole = options;
  const se::FlightLog log = WithGroundTime(flight, hover_cmd_n, false);
  whole.interval.windows = {{log.samples.front().t_s, log.samples.back().t_s}};
  const se::IdentificationResult r = se::Identify(log, whole);
  EXPECT_EQ(r.status, se::IdentificationResult::Status::kModelMismatch) << r.message;
}

}  // namespace
