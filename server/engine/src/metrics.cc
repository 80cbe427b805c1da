#include "servobench/server/engine/metrics.h"
#include "servobench/server/engine/status.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "servobench/controllers/mpc_qp.h"

namespace servobench::server {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr double kTiltSlackRad = 1e-3;   // constraint_violations tolerance
constexpr double kMinStepM = 1e-3;       // overshoot is 0 for shorter steps
constexpr auto kInfeasibleStatus = static_cast<std::uint8_t>(controllers::MpcSolution::Status::kInfeasible);

// The status strings (their order: StatusSeverity, status.h).
constexpr std::string_view kConverged = "converged";
constexpr std::string_view kNotConverged = "not_converged";
constexpr std::string_view kLostTarget = "lost_target";
constexpr std::string_view kDiverged = "diverged";
constexpr std::string_view kCrashed = "crashed";
constexpr std::string_view kNumericalError = "numerical_error";


std::string ControllerFaultReason(const VehicleRecording& v) {
  return v.controller_fault + " at t = " + FixedNumber(v.controller_fault_time_s, 2) + " s: " + v.controller_fault_message;
}

// Tilt of body z from world z: acos(R_WB(2,2)), R(2,2) = 1 - 2 (qx^2 + qy^2) / |q|^2.
double TiltRad(const Eigen::Quaterniond& q) {
  const double n2 = q.squaredNorm();
  if (!(n2 > 0.0)) return kNaN;
  const double r22 = 1.0 - 2.0 * (q.x() * q.x() + q.y() * q.y()) / n2;
  return std::acos(std::clamp(r22, -1.0, 1.0));
}

// max that ignores NaN (std::max would keep whichever comes first).
double MaxIgnoringNaN(double acc, double x) { return (std::isnan(acc) || x > acc) ? x : acc; }
double MinIgnoringNaN(double acc, double x) { return (std::isnan(acc) || x < acc) ? x : acc; }

SegmentMetrics ComputeSegment(const VehicleRecording& v, const SegmentRecord& seg, double control_period_s,
                              const MetricsSpec& spec) {
  SegmentMetrics m;
  m.name = seg.name;
  m.duration_s = seg.end_time_s - seg.start_time_s;
  const std::int64_t n_ticks = static_cast<std::int64_t>(v.ticks.size());
  const std::int64_t first = std::clamp<std::int64_t>(seg.first_tick, 0, n_ticks);
  const std::int64_t end = std::clamp<std::int64_t>(seg.end_tick, first, n_ticks);
  const std::int64_t n = end - first;
  m.num_ticks = n;

  const Eigen::Vector3d step = seg.goal_p_W_m - seg.start_p_W_m;
  const bool has_step = step.norm() >= kMinStepM;
  const Eigen::Vector3d d_hat = has_step ? Eigen::Vector3d(step.normalized()) : Eigen::Vector3d::Zero();
  const bool has_limit = v.tilt_limit_rad > 0.0;
  const double limit = v.tilt_limit_rad + kTiltSlackRad;

  double sum_sq = 0.0;
  std::int64_t n_finite = 0;
  double max_tilt = kNaN, min_alt = kNaN, max_speed = kNaN, overshoot = 0.0;
  std::int64_t last_unsettled = -1;  // index (relative) of the last tick not below tolerance
  for (std::int64_t k = first; k < end; ++k) {
    const TickRecord& r = v.ticks[static_cast<std::size_t>(k)];
    const double e = r.feature_rms_px;
    if (std::isfinite(e)) {
      sum_sq += e * e;
      ++n_finite;
    }
    if (!(e < spec.settle_tolerance_px)) last_unsettled = k - first;
    max_tilt = MaxIgnoringNaN(max_tilt, TiltRad(r.q_WB));
    min_alt = MinIgnoringNaN(min_alt, r.p_W_m.z());
    max_speed = MaxIgnoringNaN(max_speed, r.v_W_mps.norm());
    if (has_step) overshoot = std::max(overshoot, (r.p_W_m - seg.goal_p_W_m).dot(d_hat));
    if (has_limit && (std::abs(r.rpy_rad.x()) > limit || std::abs(r.rpy_rad.y()) > limit)) ++m.constraint_violations;
    if (r.features_lost) ++m.features_lost_steps;
    if (r.mixer_saturated) ++m.mixer_saturated_steps;
  }

  if (n > 0) {
    const TickRecord& first_tick = v.ticks[static_cast<std::size_t>(first)];
    const TickRecord& last_tick = v.ticks[static_cast<std::size_t>(end - 1)];
    m.initial_feature_rms_px = first_tick.feature_rms_px;
    m.final_feature_rms_px = last_tick.feature_rms_px;
    m.feature_rms_px = n_finite > 0 ? std::sqrt(sum_sq / static_cast<double>(n_finite)) : kNaN;
    if (last_unsettled < n - 1) {
      const std::int64_t k_settled = first + last_unsettled + 1;
      m.settle_time_s = std::max(0.0, v.ticks[static_cast<std::size_t>(k_settled)].t_s - seg.start_time_s);
    }
    const double window_ticks = control_period_s > 0.0 ? spec.steady_state_window_s / control_period_s : 1.0;
    const std::int64_t w = std::clamp<std::int64_t>(std::llround(window_ticks), 1, n);
    double sum = 0.0;
    std::int64_t cnt = 0;
    for (std::int64_t k = end - w; k < end; ++k) {
      const double e = v.ticks[static_cast<std::size_t>(k)].feature_rms_px;
      if (std::isfinite(e)) {
        sum += e;
        ++cnt;
      }
    }
    m.steady_state_px = cnt > 0 ? sum / static_cast<double>(cnt) : kNaN;
  } else {
    m.initial_feature_rms_px = m.final_feature_rms_px = m.feature_rms_px = m.steady_state_px = kNaN;
  }
  m.overshoot_m = overshoot;
  m.max_tilt_deg = max_tilt * kRadToDeg;
  m.min_altitude_m = min_alt;
  m.max_speed_mps = max_speed;

  // Status, first rule that applies.
  const double seg_end_s = seg.end_time_s;
  if (!v.controller_fault.empty() && v.controller_fault_time_s <= seg_end_s + 1e-9) {
    m.status = v.controller_fault;
    m.reason = ControllerFaultReason(v);
  } else if (v.numerical_error && v.numerical_error_time_s <= seg_end_s + 1e-9) {
    m.status = kNumericalError;
    m.reason = "numerical_error at t = " + FixedNumber(v.numerical_error_time_s, 2) + " s: " + v.numerical_error_cause;
  } else if (v.crashed && v.crash_time_s <= seg_end_s + 1e-9) {
    m.status = kCrashed;
    m.reason = "crashed at t = " + FixedNumber(v.crash_time_s, 2) + " s" +
               (v.crash_cause.empty() ? std::string() : ": " + v.crash_cause);
  } else if (v.diverged && v.diverge_time_s <= seg_end_s + 1e-9) {
    m.status = kDiverged;
    m.reason = "diverged at t = " + FixedNumber(v.diverge_time_s, 2) + " s" +
               (v.diverge_cause.empty() ? std::string() : ": " + v.diverge_cause);
  } else if (n == 0) {
    m.status = kNotConverged;
    m.reason = "no ticks recorded in this segment";
  } else if (v.ticks[static_cast<std::size_t>(end - 1)].features_lost) {
    m.status = kLostTarget;
    m.reason = "features lost at the segment end (" + std::to_string(m.features_lost_steps) + " of " +
               std::to_string(n) + " ticks lost)";
  } else if (2 * m.features_lost_steps > n) {
    m.status = kLostTarget;
    m.reason = "features lost for " + std::to_string(m.features_lost_steps) + " of " + std::to_string(n) +
               " ticks (more than half)";
  } else if (!m.settle_time_s) {
    m.status = kNotConverged;
    m.reason = "never settled below settle_tolerance_px " + CompactNumber(spec.settle_tolerance_px) +
               (std::isfinite(m.final_feature_rms_px)
                    ? " (final_feature_rms_px " + CompactNumber(m.final_feature_rms_px) + ")"
                    : std::string(" (no feature in view at the segment end)"));
  } else if (!(m.steady_state_px < spec.converged_px)) {
    m.status = kNotConverged;
    m.reason = "steady_state_px " + CompactNumber(m.steady_state_px) + " >= converged_px " + CompactNumber(spec.converged_px);
  } else {
    m.status = kConverged;
    m.reason = "settled after " + FixedNumber(*m.settle_time_s, 2) + " s, steady_state_px " + CompactNumber(m.steady_state_px) +
               " < converged_px " + CompactNumber(spec.converged_px);
  }
  return m;
}

SolverMetrics ComputeSolver(const VehicleRecording& v) {
  SolverMetrics s;
  std::vector<double> times;
  times.reserve(v.ticks.size());
  double iter_sum = 0.0;
  for (const TickRecord& r : v.ticks) {
    if (r.fallback) ++s.fallbacks;
    if (r.fov_reported) s.fov_active_steps = std::max<std::int64_t>(s.fov_active_steps, 0) + (r.fov_active ? 1 : 0);
    if (!r.mpc_solved) continue;
    times.push_back(r.solve_us);
    iter_sum += r.iterations;
    if (r.mpc_status == kInfeasibleStatus) ++s.infeasible;
  }
  s.count = static_cast<std::int64_t>(times.size());
  s.iterations_mean = s.count > 0 ? iter_sum / static_cast<double>(s.count) : kNaN;
  s.solve_us = ComputeStats(std::move(times));
  return s;
}


}  // namespace

std::string CompactNumber(double x) {
  if (std::isnan(x)) return "none";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

std::string FixedNumber(double x, int decimals) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, x);
  return buf;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return kNaN;
  const auto n = static_cast<std::int64_t>(values.size());
  // 1e-9 guards against p/100*n landing a hair above an integer (e.g. 0.29 * 100).
  const auto rank = static_cast<std::int64_t>(std::ceil(std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(n) - 1e-9));
  const std::int64_t k = std::clamp<std::int64_t>(rank - 1, 0, n - 1);
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[static_cast<std::size_t>(k)];
}

SolveTimeStats ComputeStats(std::vector<double> values) {
  SolveTimeStats s;
  if (values.empty()) {
    s.min = s.p50 = s.mean = s.p99 = s.max = kNaN;
    return s;
  }
  double lo = values.front(), hi = values.front(), sum = 0.0;
  for (double x : values) {
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    sum += x;
  }
  const auto n = static_cast<std::int64_t>(values.size());
  auto rank_index = [n](double p) {
    const auto rank = static_cast<std::int64_t>(std::ceil(p / 100.0 * static_cast<double>(n) - 1e-9));
    return std::clamp<std::int64_t>(rank - 1, 0, n - 1);
  };
  const std::int64_t k99 = rank_index(99.0);
  const std::int64_t k50 = rank_index(50.0);
  std::nth_element(values.begin(), values.begin() + k99, values.end());
  s.p99 = values[static_cast<std::size_t>(k99)];
  // Everything before k99 is <= p99, and k50 <= k99: select within that part.
  if (k50 < k99) std::nth_element(values.begin(), values.begin() + k50, values.begin() + k99);
  s.p50 = values[static_cast<std::size_t>(k50)];
  s.min = lo;
  s.max = hi;
  s.mean = sum / static_cast<double>(n);
  return s;
}

DetectionMetrics ComputeDetection(const VehicleRecording& v, int segment) {
  DetectionMetrics d;
  std::vector<double> errors;
  double sum_sq = 0.0;
  double render_us = 0.0;
  double detect_us = 0.0;
  for (const RenderedFrameRecord& f : v.rendered_frames) {
    if (segment >= 0 && f.segment != segment) continue;
    ++d.frames;
    render_us += f.render_us;
    detect_us += f.detect_us;
    if (f.used_fallback) ++d.fallback_searches;
    if (!f.detected) continue;
    ++d.detected;
    for (const double e : f.corner_error_px) {
      if (!std::isfinite(e)) continue;  // no reference (rendered_frame.cc)
      sum_sq += e * e;
      errors.push_back(e);
    }
  }
  d.frames_lost = d.frames - d.detected;
  d.detection_rate = d.frames > 0 ? static_cast<double>(d.detected) / static_cast<double>(d.frames) : kNaN;
  d.corner_rms_px = errors.empty() ? kNaN : std::sqrt(sum_sq / static_cast<double>(errors.size()));
  d.corner_p95_px = errors.empty() ? kNaN : Percentile(std::move(errors), 95.0);
  d.render_us_mean = d.frames > 0 ? render_us / static_cast<double>(d.frames) : kNaN;
  d.detect_us_mean = d.frames > 0 ? detect_us / static_cast<double>(d.frames) : kNaN;
  return d;
}

RunMetrics ComputeMetrics(const EpisodeRecording& recording, const MetricsSpec& spec) {
  RunMetrics run;
  run.scenario = recording.scenario_name;
  run.seed = recording.seed;
  run.sim_time_s = recording.sim_time_s;
  run.wall_time_s = recording.wall_time_s;
  run.realtime_factor = recording.wall_time_s > 0.0 ? recording.sim_time_s / recording.wall_time_s : kNaN;
  run.threads = recording.threads;
  run.vehicles.reserve(recording.vehicles.size());
  for (const VehicleRecording& v : recording.vehicles) {
    VehicleMetrics vm;
    vm.name = v.name;
    vm.controller = v.controller;
    vm.command_level = v.command_level;
    vm.commands_clipped = v.commands_clipped;
    vm.kind = v.kind;
    vm.segments.reserve(v.segments.size());
    for (const SegmentRecord& seg : v.segments) {
      vm.segments.push_back(ComputeSegment(v, seg, recording.control_period_s, spec));
      if (v.rendered) vm.segments.back().detection = ComputeDetection(v, static_cast<int>(vm.segments.size()) - 1);
    }
    if (v.rendered) vm.detection = ComputeDetection(v, -1);
    vm.solver = ComputeSolver(v);
    double max_tilt = kNaN;
    for (const TickRecord& r : v.ticks) {
      if (r.features_lost) ++vm.features_lost_steps;
      max_tilt = MaxIgnoringNaN(max_tilt, TiltRad(r.q_WB));
    }
    vm.max_tilt_deg = max_tilt * kRadToDeg;

    const SegmentMetrics* worst = nullptr;
    for (const SegmentMetrics& s : vm.segments) {
      if (worst == nullptr || StatusSeverity(s.status) > StatusSeverity(worst->status)) worst = &s;
    }
    if (!v.controller_fault.empty()) {
      vm.status = v.controller_fault;
      vm.reason = ControllerFaultReason(v);
    } else if (v.numerical_error && (worst == nullptr || StatusSeverity(worst->status) < StatusSeverity(kNumericalError))) {
      vm.status = kNumericalError;
      vm.reason = "numerical_error at t = " + FixedNumber(v.numerical_error_time_s, 2) + " s: " + v.numerical_error_cause;
    } else if (v.crashed && (worst == nullptr || StatusSeverity(worst->status) < StatusSeverity(kCrashed))) {
      vm.status = kCrashed;
      vm.reason = "crashed at t = " + FixedNumber(v.crash_time_s, 2) + " s" +
                  (v.crash_cause.empty() ? std::string() : ": " + v.crash_cause);
    } else if (v.diverged && (worst == nullptr || StatusSeverity(worst->status) < StatusSeverity(kDiverged))) {
      vm.status = kDiverged;
      vm.reason = "diverged at t = " + FixedNumber(v.diverge_time_s, 2) + " s" +
                  (v.diverge_cause.empty() ? std::string() : ": " + v.diverge_cause);
    } else if (worst == nullptr) {
      vm.status = kNotConverged;
      vm.reason = "no mission segments recorded";
    } else if (worst->status == kConverged) {
      vm.status = kConverged;
      vm.reason = "all " + std::to_string(vm.segments.size()) + " segments converged";
    } else {
      vm.status = worst->status;
      vm.reason = "segment '" + worst->name + "': " + worst->reason;
    }
    run.vehicles.push_back(std::move(vm));
  }
  return run;
}

}  // namespace servobench::server
