// Metrics of a run: the result contract (docs/architecture.md "Metrics"), computed from an
// EpisodeRecording after the loop (never inside it).
//
// Per vehicle and per mission segment (ticks [first_tick, end_tick)):
//   feature_rms_px       RMS over time of the per-tick feature_rms_px
//                        (itself the RMS over visible features of the true
//                        pixel distance to s*); ticks with no visible feature
//                        (NaN) are left out of the time average.
//   settle_time_s        from the segment start to the first tick after which
//                        feature_rms_px stays < settle_tolerance_px up to and
//                        including the segment's last tick; none (JSON null)
//                        if the last tick is not below. A NaN tick (nothing in
//                        view) counts as not settled.
//   steady_state_px      mean feature_rms_px over the last
//                        round(steady_state_window_s / control_period_s) ticks
//                        (at least 1, at most the segment); NaN ticks are left
//                        out; NaN (JSON null) if all of them are NaN.
//   overshoot_m          max over the segment of (p - p_goal) . d_hat, d_hat the
//                        unit step direction (goal - start position), clamped
//                        >= 0; 0 when the step is shorter than 1 mm.
//   max_tilt_deg         max of the tilt angle acos(R_WB(2,2)), the angle
//                        between body z and world z (one number that does not
//                        depend on yaw or on the Euler order).
//   min_altitude_m       min of p_W.z.
//   constraint_violations ticks with |roll| or |pitch| > tilt_limit_rad + 1e-3
//                        (the bound the MPC is given is on roll and pitch);
//                        0 when the vehicle has no limit (tilt_limit_rad <= 0).
//   features_lost_steps, mixer_saturated_steps: ticks with the flag set.
//   max_speed_mps        max |v_W| (an addition to the contract).
//   duration_s           end_time_s - start_time_s of the SegmentRecord.
//
// Segment status, first rule that applies:
//   controller_error, controller_timeout, controller_disconnected
//                 the controller failed before the end of this segment (a
//                 command rejected, a remote client that did not answer in
//                 time or left; reason: "<status> at t = 1.23 s: <message> (tick k)");
//   numerical_error the controller met a NaN/Inf before the end of this
//                 segment (reason: "numerical_error at t = 1.23 s: <cause>");
//   crashed       the vehicle crashed before the end of this segment;
//   diverged      likewise for divergence (left the flight envelope);
//   lost_target   features lost at the segment's last tick, or for more
//                 than half its ticks;
//   converged     settle_time_s exists and steady_state_px < converged_px;
//   not_converged otherwise (also: a segment without ticks).
// The reason names the number that decided, e.g.
//   "steady_state_px 3.1 >= converged_px 2".
// Vehicle status: the worst segment status, severity
//   controller_* > numerical_error > crashed > diverged > lost_target > not_converged > converged,
// and the reason of the first segment with that status.
//
// Solver (ibvs_mpc): over the ticks with mpc_solved. count = 0 for other
// controllers (and for an MPC vehicle that never solved); then ToJson writes
// solve_us and iterations_mean as null. infeasible = ticks whose primary
// solve returned kInfeasible, fallbacks = ticks with `fallback` set (both
// counted from the ticks, so they agree with the time series CSV).
//
// Percentiles use the nearest-rank method: the p-th percentile of n values
// is the k-th smallest, k = ceil(p/100 * n) (k >= 1). It is always one of the
// data and needs no interpolation; computed with nth_element on a copy.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>


#include "servobench/server/engine/recording.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::server {

// A rendered camera's frames (recording.h RenderedFrameRecord): detection
// rate = detected / frames; corner error of the detected corners against the
// analytic projection of the true corners, RMS and nearest-rank p95 over
// every detected corner (px, NaN without a detection); mean render and
// detect time per frame (us; they measure the machine).
struct DetectionMetrics {
  std::int64_t frames = 0;
  std::int64_t detected = 0;
  std::int64_t frames_lost = 0;
  std::int64_t fallback_searches = 0;   // frames whose ROI search failed and the full frame was searched
  double detection_rate = 0.0;
  double corner_rms_px = 0.0;
  double corner_p95_px = 0.0;
  double render_us_mean = 0.0;
  double detect_us_mean = 0.0;
};

struct SegmentMetrics {
  std::string name;
  std::string status;   // "converged", "not_converged", "diverged", "crashed", "lost_target", "numerical_error"
  std::string reason;
  double duration_s = 0.0;
  double initial_feature_rms_px = 0.0;   // first tick of the segment (NaN if nothing in view)
  double final_feature_rms_px = 0.0;     // last tick of the segment
  double feature_rms_px = 0.0;           // RMS over time
  std::optional<double> settle_time_s;   // from the segment start; none if never settled
  double steady_state_px = 0.0;
  double overshoot_m = 0.0;
  double max_tilt_deg = 0.0;
  double min_altitude_m = 0.0;
  std::int64_t constraint_violations = 0;
  std::int64_t features_lost_steps = 0;
  double max_speed_mps = 0.0;
  std::int64_t mixer_saturated_steps = 0;
  std::int64_t num_ticks = 0;            // not in the JSON; for tables and tests
  std::optional<DetectionMetrics> detection;  // rendered cameras only
};

struct SolveTimeStats {
  double min = 0.0, p50 = 0.0, mean = 0.0, p99 = 0.0, max = 0.0;  // microseconds
};

struct SolverMetrics {
  std::int64_t count = 0;                // ticks with mpc_solved
  SolveTimeStats solve_us;               // meaningful only when count > 0
  double iterations_mean = 0.0;          // meaningful only when count > 0
  std::int64_t infeasible = 0;
  std::int64_t fallbacks = 0;
  // Ticks whose field-of-view constraint was active (ibvs_ltv_mpc); -1 for
  // controllers without one, and then absent from the JSON.
  std::int64_t fov_active_steps = -1;
};

struct VehicleMetrics {
  std::string name;
  std::string controller;     // the controller type
  std::string command_level;  // "wrench", "rotor_thrusts", "attitude_thrust", "velocity" ("" for kinematic)
  std::string kind;
  std::string status;
  std::string reason;
  std::vector<SegmentMetrics> segments;
  SolverMetrics solver;
  std::int64_t features_lost_steps = 0;
  std::int64_t commands_clipped = 0;  // ticks whose command was clipped to the limits (command_tracker.h)
  double max_tilt_deg = 0.0;
  std::optional<DetectionMetrics> detection;  // rendered cameras only (JSON "detection")
};

// The detection metrics of the frames of `v` with segment == `segment`
// (all frames when segment < 0).
[[nodiscard]] DetectionMetrics ComputeDetection(const VehicleRecording& v, int segment);

struct RunMetrics {
  std::string scenario;
  std::uint64_t seed = 0;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  double realtime_factor = 0.0;          // sim / wall; NaN (JSON null) when wall is 0
  int threads = 1;
  std::vector<VehicleMetrics> vehicles;
};

// Throws std::invalid_argument when the recording kept no time series
// (EpisodeOptions::keep_series false): its metrics were computed online
// (EpisodeOptions::online_metrics).
[[nodiscard]] RunMetrics ComputeMetrics(const EpisodeRecording& recording, const MetricsSpec& spec);

// The run-level fields of RunMetrics (scenario, seed, times, threads) from a
// recording, with no vehicle.
[[nodiscard]] RunMetrics RunMetricsHeader(const EpisodeRecording& recording);

// One vehicle's metrics, computed one row at a time in tick order. This is
// the only definition: ComputeMetrics feeds it the recorded rows after the
// loop; the episode runner feeds it each row as it is produced when the time
// series is not kept. Same rows in the same order give bit-identical
// metrics. Memory: a fixed amount per segment (the steady-state window's
// last values) plus one double per MPC solve (the solve-time percentiles).
// `vehicle` must outlive the accumulator; its segments' first_tick, end_tick
// and start_time_s must be set before the first Add, and each segment's
// start_p_W_m and goal before the first row of that segment.
class VehicleMetricsAccumulator {
 public:
  VehicleMetricsAccumulator(const VehicleRecording& vehicle, double control_period_s, const MetricsSpec& spec);
  void Add(const TickRecord& row);
  // The metrics of the rows added so far, with the vehicle's outcome
  // (crash, divergence, faults) and its rendered frames.
  [[nodiscard]] VehicleMetrics Finish() const;

 private:
  struct Segment {
    std::int64_t n = 0;
    double sum_sq = 0.0;
    std::int64_t n_finite = 0;
    double max_tilt, min_alt, max_speed, overshoot = 0.0;
    std::int64_t last_unsettled = -1;
    double settle_t_s = 0.0;  // t_s of the tick after the last unsettled one
    std::int64_t violations = 0, lost = 0, saturated = 0;
    double first_rms = 0.0, last_rms = 0.0;
    bool last_lost = false;
    bool has_step = false;
    Eigen::Vector3d d_hat = Eigen::Vector3d::Zero();
    std::vector<double> window;  // ring of the last feature_rms_px values
  };
  void StartSegment(std::size_t s);
  void AddToSegment(Segment& m, const SegmentRecord& seg, const TickRecord& r);
  [[nodiscard]] SegmentMetrics FinishSegment(const Segment& acc, const SegmentRecord& seg) const;

  const VehicleRecording* v_;
  MetricsSpec spec_;
  std::int64_t window_ticks_ = 1;
  std::int64_t tick_ = 0;
  std::size_t segment_ = 0;
  std::vector<Segment> segments_;
  // Whole run.
  std::int64_t features_lost_steps_ = 0;
  double max_tilt_;
  SolverMetrics solver_;
  std::vector<double> solve_times_;
  double iter_sum_ = 0.0;
};

// Numbers in reasons and tables: 3 significant digits ("3.1", "0.000412",
// "230"; "none" for NaN), and a fixed number of decimals.
[[nodiscard]] std::string CompactNumber(double x);
[[nodiscard]] std::string FixedNumber(double x, int decimals);

// Nearest-rank percentile (see above), p in [0, 100]; p = 0 gives the minimum.
// NaN for an empty input. Takes a copy: the caller's order is kept.
[[nodiscard]] double Percentile(std::vector<double> values, double p);

// min / p50 / mean / p99 / max of the values in one pass plus two nth_element
// calls (the p50 one only over the part below p99). All NaN when empty.
[[nodiscard]] SolveTimeStats ComputeStats(std::vector<double> values);

}  // namespace servobench::server
