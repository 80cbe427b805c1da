#include "servobench/server/engine/metrics.h"
#include "servobench/server/engine/status.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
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

VehicleMetricsAccumulator::VehicleMetricsAccumulator(const VehicleRecording& vehicle, double control_period_s,
                                                     const MetricsSpec& spec)
    : v_(&vehicle), spec_(spec), segments_(vehicle.segments.size()), max_tilt_(kNaN) {
  const double window_ticks = control_period_s > 0.0 ? spec.steady_state_window_s / control_period_s : 1.0;
  window_ticks_ = std::max<std::int64_t>(1, std::llround(window_ticks));
}

void VehicleMetricsAccumulator::StartSegment(std::size_t s) {
  const SegmentRecord& seg = v_->segments[s];
  Segment& m = segments_[s];
  m.max_tilt = m.min_alt = m.max_speed = kNaN;
  const Eigen::Vector3d step = seg.goal_p_W_m - seg.start_p_W_m;
  m.has_step = step.norm() >= kMinStepM;
  m.d_hat = m.has_step ? Eigen::Vector3d(step.normalized()) : Eigen::Vector3d::Zero();
  const std::int64_t planned = std::max<std::int64_t>(1, seg.end_tick - seg.first_tick);
  m.window.assign(static_cast<std::size_t>(std::min(window_ticks_, planned)), 0.0);
}

void VehicleMetricsAccumulator::AddToSegment(Segment& m, const SegmentRecord& seg, const TickRecord& r) {
  const bool has_limit = v_->tilt_limit_rad > 0.0;
  const double limit = v_->tilt_limit_rad + kTiltSlackRad;
  const double e = r.feature_rms_px;
  if (m.n == 0) m.first_rms = e;
  m.last_rms = e;
  m.last_lost = r.features_lost;
  m.window[static_cast<std::size_t>(m.n % static_cast<std::int64_t>(m.window.size()))] = e;
  if (std::isfinite(e)) {
    m.sum_sq += e * e;
    ++m.n_finite;
  }
  if (!(e < spec_.settle_tolerance_px)) {
    m.last_unsettled = m.n;
  } else if (m.last_unsettled == m.n - 1) {
    m.settle_t_s = r.t_s;  // the first tick after the last unsettled one (so far)
  }
  m.max_tilt = MaxIgnoringNaN(m.max_tilt, TiltRad(r.q_WB));
  m.min_alt = MinIgnoringNaN(m.min_alt, r.p_W_m.z());
  m.max_speed = MaxIgnoringNaN(m.max_speed, r.v_W_mps.norm());
  if (m.has_step) m.overshoot = std::max(m.overshoot, (r.p_W_m - seg.goal_p_W_m).dot(m.d_hat));
  if (has_limit && (std::abs(r.rpy_rad.x()) > limit || std::abs(r.rpy_rad.y()) > limit)) ++m.violations;
  if (r.features_lost) ++m.lost;
  if (r.mixer_saturated) ++m.saturated;
  ++m.n;
}

void VehicleMetricsAccumulator::Add(const TickRecord& r) {
  const auto& segs = v_->segments;
  while (segment_ < segs.size() && tick_ >= segs[segment_].end_tick) ++segment_;
  if (segment_ < segs.size() && tick_ >= segs[segment_].first_tick) {
    if (segments_[segment_].n == 0) StartSegment(segment_);
    AddToSegment(segments_[segment_], segs[segment_], r);
  }
  ++tick_;
  if (r.features_lost) ++features_lost_steps_;
  max_tilt_ = MaxIgnoringNaN(max_tilt_, TiltRad(r.q_WB));
  SolverMetrics& s = solver_;
  if (r.fallback) ++s.fallbacks;
  if (r.fov_reported) s.fov_active_steps = std::max<std::int64_t>(s.fov_active_steps, 0) + (r.fov_active ? 1 : 0);
  if (!r.mpc_solved) return;
  solve_times_.push_back(r.solve_us);
  iter_sum_ += r.iterations;
  if (r.mpc_status == kInfeasibleStatus) ++s.infeasible;
}

SegmentMetrics VehicleMetricsAccumulator::FinishSegment(const Segment& acc, const SegmentRecord& seg) const {
  const VehicleRecording& v = *v_;
  const MetricsSpec& spec = spec_;
  SegmentMetrics m;
  m.name = seg.name;
  m.duration_s = seg.end_time_s - seg.start_time_s;
  const std::int64_t n = acc.n;
  m.num_ticks = n;
  m.constraint_violations = acc.violations;
  m.features_lost_steps = acc.lost;
  m.mixer_saturated_steps = acc.saturated;
  if (n > 0) {
    m.initial_feature_rms_px = acc.first_rms;
    m.final_feature_rms_px = acc.last_rms;
    m.feature_rms_px = acc.n_finite > 0 ? std::sqrt(acc.sum_sq / static_cast<double>(acc.n_finite)) : kNaN;
    if (acc.last_unsettled < n - 1) m.settle_time_s = std::max(0.0, acc.settle_t_s - seg.start_time_s);
    // The mean over the last w ticks, oldest first.
    const auto cap = static_cast<std::int64_t>(acc.window.size());
    const std::int64_t w = std::min(cap, n);
    double sum = 0.0;
    std::int64_t cnt = 0;
    for (std::int64_t k = n - w; k < n; ++k) {
      const double e = acc.window[static_cast<std::size_t>(k % cap)];
      if (std::isfinite(e)) {
        sum += e;
        ++cnt;
      }
    }
    m.steady_state_px = cnt > 0 ? sum / static_cast<double>(cnt) : kNaN;
  } else {
    m.initial_feature_rms_px = m.final_feature_rms_px = m.feature_rms_px = m.steady_state_px = kNaN;
  }
  m.overshoot_m = acc.overshoot;
  m.max_tilt_deg = (n > 0 ? acc.max_tilt : kNaN) * kRadToDeg;
  m.min_altitude_m = n > 0 ? acc.min_alt : kNaN;
  m.max_speed_mps = n > 0 ? acc.max_speed : kNaN;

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
  } else if (acc.last_lost) {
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

VehicleMetrics VehicleMetricsAccumulator::Finish() const {
  const VehicleRecording& v = *v_;
  VehicleMetrics vm;
  vm.name = v.name;
  vm.controller = v.controller;
  vm.command_level = v.command_level;
  vm.commands_clipped = v.commands_clipped;
  vm.kind = v.kind;
  vm.segments.reserve(v.segments.size());
  for (std::size_t s = 0; s < v.segments.size(); ++s) {
    vm.segments.push_back(FinishSegment(segments_[s], v.segments[s]));
    if (v.rendered) vm.segments.back().detection = ComputeDetection(v, static_cast<int>(s));
  }
  if (v.rendered) vm.detection = ComputeDetection(v, -1);
  vm.solver = solver_;
  vm.solver.count = static_cast<std::int64_t>(solve_times_.size());
  vm.solver.iterations_mean = vm.solver.count > 0 ? iter_sum_ / static_cast<double>(vm.solver.count) : kNaN;
  vm.solver.solve_us = ComputeStats(solve_times_);
  vm.features_lost_steps = features_lost_steps_;
  vm.max_tilt_deg = max_tilt_ * kRadToDeg;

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
  return vm;
}

RunMetrics RunMetricsHeader(const EpisodeRecording& recording) {
  RunMetrics run;
  run.scenario = recording.scenario_name;
  run.seed = recording.seed;
  run.sim_time_s = recording.sim_time_s;
  run.wall_time_s = recording.wall_time_s;
  run.realtime_factor = recording.wall_time_s > 0.0 ? recording.sim_time_s / recording.wall_time_s : kNaN;
  run.threads = recording.threads;
  return run;
}

RunMetrics ComputeMetrics(const EpisodeRecording& recording, const MetricsSpec& spec) {
  RunMetrics run = RunMetricsHeader(recording);
  run.vehicles.reserve(recording.vehicles.size());
  if (!recording.series_kept) {
    throw std::invalid_argument(
        "ComputeMetrics: the recording kept no time series; its metrics were computed online (EpisodeOptions)");
  }
  for (const VehicleRecording& v : recording.vehicles) {
    VehicleMetricsAccumulator acc(v, recording.control_period_s, spec);
    for (const TickRecord& r : v.ticks) acc.Add(r);
    run.vehicles.push_back(acc.Finish());
  }
  return run;
}

}  // namespace servobench::server
