// The episode runner end to end: kinematic IBVS decay, thread and vehicle
// independence, the paper_sim acceptance, crashes and feature loss.
#include <nlohmann/json.hpp>

#include "servobench/server/engine/episode.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>
#include <string>

#include <gtest/gtest.h>

#include "servobench/server/engine/metrics.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"
#include "test_paths.h"
#include "result_value.h"

namespace servobench::server {
namespace {

Scenario Parse(const std::string& yaml) {
  ScenarioLoad load = ParseScenario(yaml);
  EXPECT_TRUE(load.scenario.has_value()) << load.error;
  if (!load.scenario) throw std::runtime_error(load.error);
  return *load.scenario;
}

Scenario LoadShipped(const std::string& name) {
  ScenarioLoad load = LoadScenarioFile(servobench::testing::SourceDir() / "scenarios" / name);
  EXPECT_TRUE(load.scenario.has_value()) << load.error;
  if (!load.scenario) throw std::runtime_error(load.error);
  return *load.scenario;
}

const char* kTarget = R"(
world: {physics_rate_hz: 1000, control_rate_hz: 100}
targets:
  - {name: t0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
  - {name: t1, type: square, side_m: 0.3, position_m: [1.3, 5, 1.5], normal_yaw_deg: 180}
  - {name: t2, type: square, side_m: 0.3, position_m: [1.3, 10, 1.5], normal_yaw_deg: 180}
)";

// With the desired depth, L_s* is constant and an ideal camera that follows
// v_c exactly over h makes e_{k+1} = (1 - eta h) e_k + O(h |e|^2): the
// first-order decay the issue asks for. So the departure from (1 - eta h)^k
// must be small, and shrink in proportion to the initial error.
double WorstDepartureFromFirstOrderDecay(double offset_m) {
  const Scenario s = Parse(std::string("name: kinematic_decay\n") + kTarget + R"(
vehicles:
  - name: cam
    target: t0
    model: kinematic
    initial: {goal: {distance_m: )" + std::to_string(1.3 + offset_m) + ", left_m: " + std::to_string(offset_m / 2) +
                           ", up_m: " + std::to_string(offset_m / 4) + R"(}}
    controller: {ibvs: {gain: 0.5, depth: desired}}
    mission: [{name: converge, duration_s: 4, goal: {distance_m: 1.3}}]
)");
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const auto& ticks = rec.vehicles.at(0).ticks;
  EXPECT_EQ(ticks.size(), 400u);
  const double e0 = ticks.at(0).feature_rms_px;
  EXPECT_GT(e0, 0.1);  // a real error to decay
  double worst = 0.0;
  for (std::size_t k = 0; k < ticks.size(); ++k) {
    const double predicted = e0 * std::pow(1.0 - 0.5 * 0.01, static_cast<double>(k));
    worst = std::max(worst, std::abs(ticks[k].feature_rms_px / predicted - 1.0));
  }
  return worst;
}

TEST(EpisodeTest, KinematicCameraDecaysAsOneMinusEtaHToTheK) {
  const double small = WorstDepartureFromFirstOrderDecay(0.002);   // ~2.5 px
  const double large = WorstDepartureFromFirstOrderDecay(0.02);    // ~25 px
  EXPECT_LT(small, 0.005) << "relative departure from (1 - eta h)^k over 4 s";
  // First order: ten times the error, about ten times the departure.
  EXPECT_GT(large / small, 6.0);
  EXPECT_LT(large / small, 14.0);
}

TEST(EpisodeTest, ShippedKinematicScenarioConverges) {
  const Scenario s = LoadShipped("kinematic.yaml");
  const RunMetrics m = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(s)), s.metrics);
  for (const auto& v : m.vehicles) {
    for (const auto& seg : v.segments) {
      EXPECT_EQ(seg.status, "converged") << v.name << "/" << seg.name << ": " << seg.reason;
      EXPECT_LT(seg.steady_state_px, 0.5) << v.name << "/" << seg.name;
    }
  }
}

std::string NoisyVehicle(const std::string& name, const std::string& target, double left) {
  return "  - name: " + name + "\n    target: " + target +
         "\n    initial: {goal: {distance_m: 1.5, left_m: " + std::to_string(left) +
         "}}\n    camera: {pixel_noise_px: 0.5, disparity_noise_px: 0.2, dropout_probability: 0.05}\n"
         "    estimate_noise: {velocity_mps: 0.01, attitude_deg: 0.2, body_rates_dps: 0.5}\n"
         "    mission: [{name: m, duration_s: 3, goal: {distance_m: 1.3}}]\n";
}

// Bit-identical rows over the first b.ticks.size() ticks (a run among
// vehicles with longer missions goes on after this vehicle's mission ends).
void ExpectSameTicks(const VehicleRecording& a, const VehicleRecording& b, bool same_length = true) {
  if (same_length) {
    ASSERT_EQ(a.ticks.size(), b.ticks.size());
  }
  ASSERT_GE(a.ticks.size(), b.ticks.size());
  for (std::size_t k = 0; k < b.ticks.size(); ++k) {
    ASSERT_EQ(a.ticks[k].p_W_m, b.ticks[k].p_W_m) << a.name << " tick " << k;
    ASSERT_EQ(a.ticks[k].v_W_mps, b.ticks[k].v_W_mps) << a.name << " tick " << k;
    ASSERT_EQ(a.ticks[k].wrench_cmd, b.ticks[k].wrench_cmd) << a.name << " tick " << k;
    ASSERT_EQ(a.ticks[k].v_c, b.ticks[k].v_c) << a.name << " tick " << k;
    ASSERT_EQ(a.ticks[k].num_used, b.ticks[k].num_used) << a.name << " tick " << k;
  }
}

TEST(EpisodeTest, ResultsDoNotDependOnTheNumberOfThreads) {
  const Scenario s = Parse(std::string("name: threads\n") + kTarget + "vehicles:\n" + NoisyVehicle("a", "t0", 0.1) +
                           NoisyVehicle("b", "t1", -0.1) + NoisyVehicle("c", "t2", 0.2));
  EpisodeOptions one;
  one.threads = 1;
  EpisodeOptions two;
  two.threads = 2;
  const EpisodeRecording r1 = servobench::testing::ValueOrFail(RunEpisode(s, one));
  const EpisodeRecording r2 = servobench::testing::ValueOrFail(RunEpisode(s, two));
  EXPECT_EQ(r1.threads, 1);
  EXPECT_EQ(r2.threads, 2);
  ASSERT_EQ(r1.vehicles.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) ExpectSameTicks(r1.vehicles[i], r2.vehicles[i]);
  // The noise is real: the commands differ between vehicles and from a noise-free run.
  EXPECT_NE(r1.vehicles[0].ticks[50].wrench_cmd, r1.vehicles[1].ticks[50].wrench_cmd);
}

// The metrics JSON without what measures the machine or the thread count.
std::string MachineFreeJson(const RunMetrics& m) {
  nlohmann::json j = ToJson(m);
  j.erase("wall_time_s");
  j.erase("realtime_factor");
  j.erase("threads");
  for (auto& v : j["vehicles"]) {
    if (v.contains("solver")) v["solver"].erase("solve_us");
  }
  return j.dump();
}

// Every field of every row, bit for bit (NaN equals NaN of the same bits).
bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
template <typename M>
bool SameBits(const M& a, const M& b) {
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    if (!SameBits(a.data()[i], b.data()[i])) return false;
  }
  return true;
}
void ExpectSameRecording(const VehicleRecording& a, const VehicleRecording& b) {
  ASSERT_EQ(a.ticks.size(), b.ticks.size()) << a.name;
  for (std::size_t k = 0; k < a.ticks.size(); ++k) {
    const TickRecord& x = a.ticks[k];
    const TickRecord& y = b.ticks[k];
    const bool doubles = SameBits(x.t_s, y.t_s) && SameBits(x.p_W_m, y.p_W_m) && SameBits(x.v_W_mps, y.v_W_mps) &&
                         SameBits(x.q_WB.coeffs(), y.q_WB.coeffs()) && SameBits(x.rpy_rad, y.rpy_rad) &&
                         SameBits(x.omega_B_radps, y.omega_B_radps) &&
                         SameBits(x.specific_force_B_mps2, y.specific_force_B_mps2) &&
                         SameBits(x.est_v_W_mps, y.est_v_W_mps) && SameBits(x.est_q_WB.coeffs(), y.est_q_WB.coeffs()) &&
                         SameBits(x.est_omega_B_radps, y.est_omega_B_radps) &&
                         SameBits(x.est_specific_force_B_mps2, y.est_specific_force_B_mps2) &&
                         SameBits(x.v_c, y.v_c) && SameBits(x.v_ref_W_mps, y.v_ref_W_mps) &&
                         SameBits(x.wrench_cmd, y.wrench_cmd) && SameBits(x.rotor_cmd_n, y.rotor_cmd_n) &&
                         SameBits(x.rotor_thrust_n, y.rotor_thrust_n) && SameBits(x.feature_rms_px, y.feature_rms_px);
    const bool rest = x.segment == y.segment && x.num_visible == y.num_visible && x.num_used == y.num_used &&
                      x.iterations == y.iterations && x.mpc_status == y.mpc_status && x.mpc_solved == y.mpc_solved &&
                      x.fallback == y.fallback && x.fov_reported == y.fov_reported && x.fov_active == y.fov_active &&
                      x.features_lost == y.features_lost && x.mixer_saturated == y.mixer_saturated;
    ASSERT_TRUE(doubles && rest) << a.name << " tick " << k;
  }
  ASSERT_EQ(a.feature_px.size(), b.feature_px.size());
  for (std::size_t i = 0; i < a.feature_px.size(); ++i) ASSERT_TRUE(SameBits(a.feature_px[i], b.feature_px[i])) << i;
  EXPECT_EQ(a.crashed, b.crashed);
  EXPECT_EQ(a.crash_cause, b.crash_cause);
  EXPECT_TRUE(SameBits(a.crash_time_s, b.crash_time_s));
  EXPECT_EQ(a.diverged, b.diverged);
  EXPECT_EQ(a.commands_clipped, b.commands_clipped);
  EXPECT_EQ(a.infeasible, b.infeasible);
  EXPECT_EQ(a.fallbacks, b.fallbacks);
}

// 18 noisy vehicles on a grid, each with its own target: two physics cells
// (16 + 2, physics/world.h), stepped on 1, 2 or 4 workers.
TEST(EpisodeTest, SwarmIsBitIdenticalOn1And2And4Threads) {
  const Scenario s = Parse(R"(name: swarm_threads
seed: 11
world: {physics_rate_hz: 1000, control_rate_hz: 100}
targets:
  - {name: tag, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
vehicles:
  - name: uav
    target: tag
    replicate: {count: [6, 3, 1], spacing_m: [4, 4, 0]}
    initial: {goal: {distance_m: 1.5, left_m: 0.1}}
    camera: {pixel_noise_px: 0.5, disparity_noise_px: 0.2, dropout_probability: 0.05}
    estimate_noise: {velocity_mps: 0.01, attitude_deg: 0.2, body_rates_dps: 0.5}
    mission: [{name: m, duration_s: 1.5, goal: {distance_m: 1.3}}]
)");
  ASSERT_EQ(s.vehicles.size(), 18u);
  std::vector<EpisodeRecording> runs;
  for (const int threads : {1, 2, 4}) {
    EpisodeOptions o;
    o.threads = threads;
    runs.push_back(servobench::testing::ValueOrFail(RunEpisode(s, o)));
    EXPECT_EQ(runs.back().threads, threads);
  }
  for (std::size_t r = 1; r < runs.size(); ++r) {
    for (std::size_t i = 0; i < 18; ++i) ExpectSameRecording(runs[0].vehicles[i], runs[r].vehicles[i]);
    EXPECT_EQ(MachineFreeJson(ComputeMetrics(runs[0], s.metrics)), MachineFreeJson(ComputeMetrics(runs[r], s.metrics)));
  }
  // The noise is real and the vehicles fly: the rows differ between vehicles.
  EXPECT_NE(runs[0].vehicles[0].ticks[50].wrench_cmd, runs[0].vehicles[17].ticks[50].wrench_cmd);
  EXPECT_FALSE(runs[0].vehicles[17].crashed);
}

// The metrics computed online, row by row, without keeping the series are
// the metrics of the kept series, bit for bit (every JSON number), on the
// shipped paper_sim (four segments) and on multi_vehicle.
TEST(EpisodeTest, OnlineMetricsWithoutTheSeriesEqualTheMetricsOfTheSeries) {
  for (const char* name : {"paper_sim.yaml", "multi_vehicle.yaml"}) {
    const Scenario s = LoadShipped(name);
    const EpisodeRecording kept = servobench::testing::ValueOrFail(RunEpisode(s));
    RunMetrics online;
    EpisodeOptions o;
    o.keep_series = false;
    o.metrics = &online;
    const EpisodeRecording dropped = servobench::testing::ValueOrFail(RunEpisode(s, o));
    EXPECT_FALSE(dropped.series_kept);
    for (const auto& v : dropped.vehicles) {
      EXPECT_TRUE(v.ticks.empty()) << name;
      EXPECT_TRUE(v.feature_px.empty()) << name;
    }
    EXPECT_THROW((void)ComputeMetrics(dropped, s.metrics), std::invalid_argument);
    const RunMetrics batch = ComputeMetrics(kept, s.metrics);
    EXPECT_EQ(MachineFreeJson(batch), MachineFreeJson(online)) << name;
    ASSERT_EQ(batch.vehicles.size(), online.vehicles.size());
    EXPECT_FALSE(batch.vehicles.empty());
    for (std::size_t i = 0; i < batch.vehicles.size(); ++i) {
      EXPECT_EQ(batch.vehicles[i].solver.count, online.vehicles[i].solver.count);
    }
  }
}

TEST(EpisodeTest, AVehicleAloneFliesExactlyAsAmongOthers) {
  const Scenario all = Parse(std::string("name: all\n") + kTarget + "vehicles:\n" + NoisyVehicle("a", "t0", 0.1) +
                             NoisyVehicle("b", "t1", -0.1) + NoisyVehicle("c", "t2", 0.2));
  const Scenario alone = Parse(std::string("name: alone\n") + kTarget + "vehicles:\n" + NoisyVehicle("b", "t1", -0.1));
  const EpisodeRecording r_all = servobench::testing::ValueOrFail(RunEpisode(all));
  const EpisodeRecording r_alone = servobench::testing::ValueOrFail(RunEpisode(alone));
  ExpectSameTicks(r_all.vehicles[1], r_alone.vehicles[0]);
}

TEST(EpisodeTest, SeedChangesTheNoiseAndOnlyTheNoise) {
  const Scenario s = Parse(std::string("name: seeds\n") + kTarget + "vehicles:\n" + NoisyVehicle("a", "t0", 0.1));
  EpisodeOptions o1;
  o1.seed = 1;
  EpisodeOptions o2;
  o2.seed = 2;
  const EpisodeRecording a = servobench::testing::ValueOrFail(RunEpisode(s, o1));
  const EpisodeRecording b = servobench::testing::ValueOrFail(RunEpisode(s, o1));
  const EpisodeRecording c = servobench::testing::ValueOrFail(RunEpisode(s, o2));
  ExpectSameTicks(a.vehicles[0], b.vehicles[0]);
  EXPECT_NE(a.vehicles[0].ticks[10].wrench_cmd, c.vehicles[0].ticks[10].wrench_cmd);
  EXPECT_EQ(a.vehicles[0].ticks[0].p_W_m, c.vehicles[0].ticks[0].p_W_m);
}

// Sec. IV-A: every segment converges below 0.5 px, within the tilt bound,
// no crash, no infeasible QP (docs/performance.md "Closed loop").
TEST(EpisodeTest, PaperSimAcceptance) {
  const Scenario s = LoadShipped("paper_sim.yaml");
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const RunMetrics m = ComputeMetrics(rec, s.metrics);
  ASSERT_EQ(m.vehicles.size(), 1u);
  const VehicleMetrics& v = m.vehicles[0];
  EXPECT_EQ(v.status, "converged") << v.reason;
  ASSERT_EQ(v.segments.size(), 4u);
  for (const auto& seg : v.segments) {
    EXPECT_EQ(seg.status, "converged") << seg.name << ": " << seg.reason;
    EXPECT_LT(seg.steady_state_px, 0.5) << seg.name;
    EXPECT_LT(seg.max_tilt_deg, 20.0) << seg.name;
    EXPECT_EQ(seg.constraint_violations, 0) << seg.name;
    EXPECT_EQ(seg.features_lost_steps, 0) << seg.name;
  }
  EXPECT_FALSE(rec.vehicles[0].crashed);
  EXPECT_EQ(v.solver.infeasible, 0);
  EXPECT_EQ(v.solver.count, static_cast<std::int64_t>(rec.vehicles[0].ticks.size()));
  EXPECT_GT(v.solver.solve_us.p50, 0.0);
}

// paper_sim flown by ibvs_ltv_mpc (docs/ltv_mpc.md): every segment converges,
// the FOV counter is reported.
TEST(EpisodeTest, PaperSimLtvConverges) {
  const Scenario s = LoadShipped("paper_sim_ltv.yaml");
  const RunMetrics m = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(s)), s.metrics);
  ASSERT_EQ(m.vehicles.size(), 1u);
  const VehicleMetrics& v = m.vehicles[0];
  EXPECT_EQ(v.controller, "ibvs_ltv_mpc");
  for (const auto& seg : v.segments) {
    EXPECT_EQ(seg.status, "converged") << seg.name << ": " << seg.reason;
    EXPECT_LT(seg.steady_state_px, 0.5) << seg.name;
    EXPECT_EQ(seg.features_lost_steps, 0) << seg.name;
  }
  EXPECT_EQ(v.solver.fallbacks, 0);
  EXPECT_GE(v.solver.fov_active_steps, 0);
}

// iris_asymmetric: paper_sim's mission with an Iris-type frame given as a
// rotor list (front pair wider than the rear, c = 0.05 m): the physics, the
// mixer and the MPC's per-axis torque bounds all follow the listed geometry,
// and every segment converges as paper_sim's do.
TEST(EpisodeTest, IrisAsymmetricFrameConverges) {
  const Scenario s = LoadShipped("iris_asymmetric.yaml");
  const auto& mpc = s.vehicles[0].controller.options.mpc;
  ASSERT_TRUE(mpc.torque_per_thrust_m.has_value());
  EXPECT_GT((*mpc.torque_per_thrust_m)[0], (*mpc.torque_per_thrust_m)[1]);  // the roll arm (y) is the longer one
  const RunMetrics m = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(s)), s.metrics);
  ASSERT_EQ(m.vehicles.size(), 1u);
  const VehicleMetrics& v = m.vehicles[0];
  for (const auto& seg : v.segments) {
    EXPECT_EQ(seg.status, "converged") << seg.name << ": " << seg.reason;
    EXPECT_LT(seg.steady_state_px, 0.5) << seg.name;
    EXPECT_EQ(seg.features_lost_steps, 0) << seg.name;
  }
  EXPECT_EQ(v.solver.infeasible, 0);
  EXPECT_EQ(v.solver.fallbacks, 0);
}

// ltv_fov: the paper's IBVS-MPC loses the target on the close fast approach
// (lost_target); ibvs_ltv_mpc converges with every feature in view on every
// tick (its soft image bounds, 20 px inside the border, were never violated
// by more than that margin), with those bounds active on some ticks.
TEST(EpisodeTest, LtvFovKeepsTheTargetInViewWhereTheCascadeLosesIt) {
  const Scenario s = LoadShipped("ltv_fov.yaml");
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const RunMetrics m = ComputeMetrics(rec, s.metrics);
  ASSERT_EQ(m.vehicles.size(), 2u);
  const VehicleMetrics& paper = m.vehicles[0];
  const VehicleMetrics& ltv = m.vehicles[1];
  ASSERT_EQ(paper.controller, "ibvs_mpc");
  ASSERT_EQ(ltv.controller, "ibvs_ltv_mpc");
  EXPECT_EQ(paper.status, "lost_target") << paper.reason;
  EXPECT_EQ(paper.segments.back().status, "lost_target") << paper.segments.back().reason;
  EXPECT_EQ(paper.solver.fov_active_steps, -1);  // no FOV constraint: not reported
  EXPECT_EQ(ltv.status, "converged") << ltv.reason;
  EXPECT_EQ(ltv.features_lost_steps, 0);
  EXPECT_GT(ltv.solver.fov_active_steps, 0);
  EXPECT_EQ(ltv.solver.fallbacks, 0);
  const VehicleRecording& flown = rec.vehicles[1];
  ASSERT_FALSE(flown.ticks.empty());
  for (const auto& t : flown.ticks) ASSERT_EQ(t.num_visible, 4) << "t = " << t.t_s;
}

TEST(EpisodeTest, ContactCrashesTheVehicleAndItsCommandsStayFinite) {
  const Scenario s = Parse(std::string("name: crash\n") + kTarget + R"(
vehicles:
  - name: low
    target: t0
    initial: {position_m: [0, 0, 0.02]}
    mission: [{name: m, duration_s: 1, goal: {distance_m: 1.3}}]
)");
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const VehicleRecording& v = rec.vehicles[0];
  EXPECT_TRUE(v.crashed);
  EXPECT_LT(v.crash_time_s, 0.05);
  EXPECT_NE(v.crash_cause.find("ground"), std::string::npos) << v.crash_cause;
  for (const auto& t : v.ticks) ASSERT_TRUE(t.wrench_cmd.allFinite() && t.rotor_cmd_n.allFinite());
  const RunMetrics m = ComputeMetrics(rec, s.metrics);
  EXPECT_EQ(m.vehicles[0].status, "crashed");
}

// A state estimator that returns Inf/NaN (here: an absurd noise sigma whose
// samples overflow) must not abort the run or put a NaN on a rotor: the
// vehicle is reported numerical_error with the time and the cause, in the
// segment, the vehicle, the JSON and the table.
TEST(EpisodeTest, NonFiniteEstimateIsANumericalErrorAndNoNaNReachesARotor) {
  const Scenario s = Parse(std::string("name: nan_estimate\n") + kTarget + R"(
vehicles:
  - name: broken
    target: t0
    estimate_noise: {velocity_mps: 1.0e308}
    mission: [{name: hold, duration_s: 1, goal: {distance_m: 1.3}}]
)");
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const VehicleRecording& v = rec.vehicles[0];
  ASSERT_TRUE(v.numerical_error);
  EXPECT_GE(v.numerical_error_time_s, 0.0);
  EXPECT_LT(v.numerical_error_time_s, 1.0);
  EXPECT_NE(v.numerical_error_cause.find("state estimate"), std::string::npos) << v.numerical_error_cause;
  for (const auto& t : v.ticks) {
    ASSERT_TRUE(t.wrench_cmd.allFinite()) << t.t_s;
    ASSERT_TRUE(t.rotor_cmd_n.allFinite()) << t.t_s;
  }
  const RunMetrics m = ComputeMetrics(rec, s.metrics);
  EXPECT_EQ(m.vehicles[0].status, "numerical_error");
  EXPECT_NE(m.vehicles[0].reason.find("numerical_error at t = "), std::string::npos) << m.vehicles[0].reason;
  EXPECT_NE(m.vehicles[0].reason.find("state estimate"), std::string::npos) << m.vehicles[0].reason;
  EXPECT_EQ(m.vehicles[0].segments.at(0).status, "numerical_error");
  const nlohmann::json j = ToJson(m);
  EXPECT_EQ(j["vehicles"][0]["status"], "numerical_error");
  EXPECT_EQ(j["vehicles"][0]["reason"], m.vehicles[0].reason);
  EXPECT_NE(FormatTable(m).find("numerical_error at t = "), std::string::npos) << FormatTable(m);
}

// A believed inertia near singular (1e-9 kg m^2 about x, or a 1e6 ratio):
// the run ends normally with a status, and every command stays finite. The
// same for a true body that near-singular (Bullet integrates it).
TEST(EpisodeTest, NearSingularInertiaEndsWithAStatusAndFiniteCommands) {
  const char* cases[] = {
      "controller: {model: {inertia_kgm2: [1.0e-9, 0.046, 0.098]}}",
      "controller: {model: {inertia_kgm2: [1.0e3, 1.0e-3, 0.098]}}",
      "body: {inertia_kgm2: [1.0e-9, 0.046, 0.098], allow_nonphysical_inertia: true}\n"
      "    controller: {model: {inertia_kgm2: [0.034, 0.046, 0.098]}}",
  };
  for (const char* c : cases) {
    const Scenario s = Parse(std::string("name: singular\n") + kTarget + R"(
vehicles:
  - name: v
    target: t0
    initial: {goal: {distance_m: 1.4, left_m: 0.05}}
    )" + c + R"(
    mission: [{name: m, duration_s: 2, goal: {distance_m: 1.3}}]
)");
    const Result<EpisodeRecording> run = RunEpisode(s);
    ASSERT_TRUE(run.ok()) << c << ": " << run.error().message;
    const EpisodeRecording& rec = *run;
    const VehicleRecording& v = rec.vehicles[0];
    for (const auto& t : v.ticks) {
      ASSERT_TRUE(t.wrench_cmd.allFinite()) << c << " t = " << t.t_s;
      ASSERT_TRUE(t.rotor_cmd_n.allFinite()) << c << " t = " << t.t_s;
    }
    const RunMetrics m = ComputeMetrics(rec, s.metrics);
    const std::string& status = m.vehicles[0].status;
    EXPECT_TRUE(status == "converged" || status == "not_converged" || status == "diverged" ||
                status == "numerical_error" || status == "crashed" || status == "lost_target")
        << c << ": " << status;
    if (std::string(c).find("1.0e-9, 0.046, 0.098]}}") != std::string::npos && c[0] == 'c') {
      // The DARE (26) cannot be solved for it: the vehicle never flies.
      EXPECT_EQ(status, "numerical_error") << m.vehicles[0].reason;
      EXPECT_NE(m.vehicles[0].reason.find("at t = 0.00 s: the controller cannot be built: mpc: "), std::string::npos)
          << m.vehicles[0].reason;
    }
    std::printf("  %s -> %s (%s)\n", c, status.c_str(), m.vehicles[0].reason.c_str());
  }
}

// A goal whose image lies far outside the view: the target leaves the image
// on the way, the controller replays its plan and then holds hover; the
// vehicle neither crashes nor produces a NaN, and the segment says
// lost_target. The loader refuses such a goal (scenario_test), so the goal is
// moved on the parsed scenario: the runner must still cope with a target
// that leaves the view (a sampled start, a gust).
TEST(EpisodeTest, LosingTheTargetReplaysThePlanThenHovers) {
  Scenario s = Parse(std::string("name: lost\n") + kTarget + R"(
vehicles:
  - name: v
    target: t0
    initial: {goal: {distance_m: 1.3}}
    mission: [{name: m, duration_s: 12, goal: {distance_m: 1.3}}]
)");
  s.vehicles[0].mission[0].goal.left_m = 2.5;
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const VehicleRecording& v = rec.vehicles[0];
  EXPECT_FALSE(v.crashed);
  EXPECT_FALSE(v.diverged);
  std::int64_t lost = 0;
  for (const auto& t : v.ticks) {
    ASSERT_TRUE(t.wrench_cmd.allFinite());
    lost += t.features_lost ? 1 : 0;
  }
  EXPECT_GT(lost, 100);
  // Holding hover: at the end it is nearly at rest, near its starting height.
  EXPECT_LT(v.ticks.back().v_W_mps.norm(), 0.05);
  EXPECT_NEAR(v.ticks.back().p_W_m.z(), v.ticks.front().p_W_m.z(), 0.3);
  const RunMetrics m = ComputeMetrics(rec, s.metrics);
  EXPECT_EQ(m.vehicles[0].segments[0].status, "lost_target") << m.vehicles[0].segments[0].reason;
  EXPECT_EQ(m.vehicles[0].segments[0].features_lost_steps, lost);
}

TEST(EpisodeTest, ProgressAndCancel) {
  const Scenario s = Parse(std::string("name: progress\n") + kTarget + "vehicles:\n" + NoisyVehicle("a", "t0", 0.1));
  std::atomic<bool> cancel{false};
  int calls = 0;
  EpisodeOptions o;
  o.cancel = &cancel;
  o.progress = [&](double done, double total) {
    ++calls;
    EXPECT_NEAR(total, 3.0, 1e-9);
    if (done >= 1.0) cancel = true;
  };
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s, o));
  EXPECT_GE(calls, 30);
  EXPECT_NEAR(rec.sim_time_s, 1.02, 0.021);  // progress every 3 ticks, cancel seen at the next tick
  EXPECT_EQ(rec.vehicles[0].ticks.size(), static_cast<std::size_t>(std::llround(rec.sim_time_s / 0.01)));
}

}  // namespace
}  // namespace servobench::server

namespace servobench::server {
namespace {

// Every vehicle of multi_vehicle converges, and each one flies exactly as it
// does alone in the same world (they are far apart: no physical interaction).
TEST(EpisodeTest, MultiVehicleConvergesAndVehiclesAreIndependent) {
  const Scenario s = LoadShipped("multi_vehicle.yaml");
  ASSERT_GE(s.vehicles.size(), 4u);
  const EpisodeRecording all = servobench::testing::ValueOrFail(RunEpisode(s));
  const RunMetrics m = ComputeMetrics(all, s.metrics);
  for (const auto& v : m.vehicles) EXPECT_EQ(v.status, "converged") << v.name << ": " << v.reason;
  for (std::size_t i = 0; i < s.vehicles.size(); ++i) {
    Scenario alone = s;
    alone.vehicles = {s.vehicles[i]};
    const EpisodeRecording one = servobench::testing::ValueOrFail(RunEpisode(alone));
    ExpectSameTicks(all.vehicles[i], one.vehicles[0], /*same_length=*/false);
  }
}

// Sec. IV-B: a 3% weaker thrust mapping and a rough inertia leave a visible
// steady-state image error (no integral action), with the target in view.
TEST(EpisodeTest, PaperRealShowsTheSteadyStateError) {
  const Scenario s = LoadShipped("paper_real.yaml");
  const RunMetrics m = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(s)), s.metrics);
  ASSERT_EQ(m.vehicles.size(), 1u);
  for (const auto& seg : m.vehicles[0].segments) {
    EXPECT_GT(seg.steady_state_px, 10.0) << seg.name;
    EXPECT_LT(seg.steady_state_px, 150.0) << seg.name;
    EXPECT_EQ(seg.features_lost_steps, 0) << seg.name;
    EXPECT_NE(seg.status, "crashed");
  }
}

// Issue 7: the steady-state error of paper_real is the thrust mapping. A
// controller whose flight-control layer believes the true mapping (0.97)
// must fly it with a near-zero steady state (what the noise leaves, ~1.5 px),
// and the offset-free MPC must get there with the nominal (1:1) belief.
TEST(EpisodeTest, PaperRealWithTheTrueThrustMappingOrOffsetFreeHasNoSteadyStateError) {
  const Scenario nominal = LoadShipped("paper_real.yaml");
  Scenario believed = nominal;
  believed.vehicles[0].controller.model.mixer.thrust_scale = 0.97;
  believed.vehicles[0].truth.mixer.thrust_scale = 0.97;  // what the loader does with controller.model.rotors
  Scenario offset_free = nominal;
  offset_free.vehicles[0].controller.type = "ibvs_mpc_offset_free";
  const RunMetrics a = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(nominal)), nominal.metrics);
  const RunMetrics b = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(believed)), believed.metrics);
  const RunMetrics c = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(offset_free)), offset_free.metrics);
  ASSERT_EQ(b.vehicles.at(0).segments.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    const double ss_a = a.vehicles[0].segments[i].steady_state_px;
    const double ss_b = b.vehicles[0].segments[i].steady_state_px;
    const double ss_c = c.vehicles[0].segments[i].steady_state_px;
    EXPECT_GT(ss_a, 30.0) << i;
    EXPECT_LT(ss_b, 3.0) << i;
    EXPECT_LT(ss_c, 3.0) << i;
    EXPECT_LT(10.0 * ss_b, ss_a) << i;
    EXPECT_EQ(b.vehicles[0].segments[i].features_lost_steps, 0) << i;
    EXPECT_EQ(c.vehicles[0].segments[i].features_lost_steps, 0) << i;
  }
  EXPECT_EQ(c.vehicles[0].controller, "ibvs_mpc_offset_free");
}

// The believed mapping is applied between the mixer and the rotors, and
// the excitation is part of the logged commands (identification reads them).
TEST(EpisodeTest, LoggedCommandsIncludeTheExcitationAndTheBelievedMapping) {
  Scenario s = LoadShipped("paper_real.yaml");
  for (auto& m : s.vehicles[0].mission) m.duration_s = 3.0;
  s.vehicles[0].controller.model.mixer.thrust_scale = 0.95;
  s.vehicles[0].truth.mixer.thrust_scale = 0.95;
  s.vehicles[0].truth.mixer.thrust_offset_n = 0.05;
  controllers::ExcitationOptions x;
  x.torque_rms_nm = {0.02, 0.02, 0.005};
  x.thrust_rms_n = 0.5;
  x.start_s = 1.0;
  x.end_s = 9.0;
  x.ramp_s = 0.5;
  s.vehicles[0].controller.excitation = x;
  Scenario plain = s;
  plain.vehicles[0].controller.excitation.reset();
  const EpisodeRecording rec = servobench::testing::ValueOrFail(RunEpisode(s));
  const EpisodeRecording ref = servobench::testing::ValueOrFail(RunEpisode(plain));
  const auto& ticks = rec.vehicles.at(0).ticks;
  const auto& ref_ticks = ref.vehicles.at(0).ticks;
  const auto multisine = testing::ValueOrFail(controllers::Multisine::Create(x, 0.01));
  ASSERT_TRUE(multisine);
  // Before the window both runs are identical; the first excited tick differs by exactly the excitation.
  const std::size_t first = 101;  // t = 1.01 s: inside the ramp, nonzero
  for (std::size_t k = 0; k < first - 1; ++k) ASSERT_EQ(ticks[k].wrench_cmd, ref_ticks[k].wrench_cmd) << k;
  double max_thrust_dev = 0.0;
  for (std::size_t k = 0; k < ticks.size(); ++k) {
    const auto& r = ticks[k];
    // rotor commands = (mixer thrusts - offset) / scale; the mixer thrusts sum to the thrust command.
    if (!r.mixer_saturated) {
      EXPECT_NEAR((r.rotor_cmd_n.array() * 0.95 + 0.05).sum(), r.wrench_cmd[3], 1e-9) << k;
    }
    max_thrust_dev = std::max(max_thrust_dev, std::abs(r.wrench_cmd[3] - ticks[0].wrench_cmd[3]));
  }
  EXPECT_GT(max_thrust_dev, 0.5);  // the total thrust varies: scale and offset can be told apart
  EXPECT_NE(ticks[first].wrench_cmd, ref_ticks[first].wrench_cmd);
  EXPECT_EQ(rec.vehicles[0].crashed, false);
}

}  // namespace
}  // namespace servobench::server

namespace servobench::server {
namespace {

// What a server returns is the metrics JSON; the client prints its table
// from it. The round trip must lose nothing the JSON carries.
// A scenario built in code that the physics models would reject is the
// run's Error, naming the vehicle and the field, before anything is built.
TEST(EpisodeTest, AScenarioTheModelsRejectIsAnErrorNamingTheField) {
  const Scenario good = Parse(std::string("name: two\n") + kTarget + "vehicles:\n" + NoisyVehicle("a", "t0", 0.1) +
                              NoisyVehicle("b", "t1", 0.1));
  Scenario world = good;
  world.world.physics_step_s = 0.003;
  EXPECT_EQ(servobench::testing::ErrorText(RunEpisode(world), "ran"),
            "world.physics_step_s: must divide control_period_s = 0.01 into a whole number of steps, got 0.003 (ratio "
            "3.33333)");
  Scenario camera = good;
  camera.vehicles[1].camera.frame_rate_hz = 30;
  EXPECT_EQ(servobench::testing::ErrorText(RunEpisode(camera), "ran"),
            "vehicles[1]: camera.frame_rate_hz: the frame period must be a whole number (>= 1) of control periods (0.01 "
            "s), got 30 Hz = 3.33333 periods");
  Scenario body = good;
  body.vehicles[1].truth.body.mass_kg = -1;
  EXPECT_EQ(servobench::testing::ErrorText(RunEpisode(body), "ran"),
            "vehicles[1]: body.mass_kg: must be > 0, got -1");
  Scenario noise = good;
  noise.vehicles[0].estimate_noise.velocity_sigma_mps = -1;
  EXPECT_EQ(servobench::testing::ErrorText(RunEpisode(noise), "ran"),
            "vehicles[0]: estimate_noise.velocity_sigma_mps: must be >= 0, got -1");
  Scenario type = good;
  type.vehicles[1].controller.type = "no_such_law";
  EXPECT_EQ(servobench::testing::ErrorText(RunEpisode(type), "ran"),
            "vehicles[1]: controller.type: unknown controller type 'no_such_law'");
}

TEST(EpisodeTest, MetricsJsonRoundTripsThroughMetricsFromJson) {
  const Scenario s = LoadShipped("multi_vehicle.yaml");
  Scenario short_run = s;
  for (auto& v : short_run.vehicles) {
    for (auto& m : v.mission) m.duration_s = 2.0;
  }
  const RunMetrics m = ComputeMetrics(servobench::testing::ValueOrFail(RunEpisode(short_run)), short_run.metrics);
  const nlohmann::json j = ToJson(m);
  const RunMetrics back = MetricsFromJson(j);
  EXPECT_EQ(ToJson(back), j);
  ASSERT_EQ(back.vehicles.size(), m.vehicles.size());
  EXPECT_EQ(back.vehicles[0].segments.size(), m.vehicles[0].segments.size());
  EXPECT_EQ(MetricsFromJson(nlohmann::json::parse("[1, 2]")).vehicles.size(), 0u);  // garbage in: empty, no throw
}

}  // namespace
}  // namespace servobench::server
