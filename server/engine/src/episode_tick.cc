// The steps of one vehicle's control tick (episode_vehicle.h); the tick's
// schedule over the vehicles and the physics cells is episode.cc's.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "episode_vehicle.h"
#include "rendered_frame.h"
#include "servobench/controllers/visual_servo_controller.h"
#include "servobench/physics/attitude.h"
#include "servobench/physics/kinematic_body.h"

namespace servobench::server::episode {
namespace {

constexpr double kMaxSpeedMps = 30.0;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

TickRecord& Row(VehicleRun& v) { return v.keep_series ? v.recording->ticks.back() : v.row; }

namespace {

// A fresh row for tick k (default values, as a new TickRecord).
TickRecord& NewRow(VehicleRun& v) {
  if (v.keep_series) return v.recording->ticks.emplace_back();
  v.row = TickRecord{};
  return v.row;
}

}  // namespace

void CommitRow(VehicleRun& v) {
  if (!v.row_pending) return;
  v.row_pending = false;
  if (v.metrics) v.metrics->Add(Row(v));
}

namespace {

// Starts segment s of vehicle v: goal image, controller goal and heading.
void StartSegment(VehicleRun& v, int s, std::int64_t tick, double time_s, const phy::VehicleState& truth) {
  v.segment = s;
  const SegmentPlan& plan = v.segments[static_cast<std::size_t>(s)];
  const phy::CameraModel& true_camera = v.camera->model();
  SegmentRecord& rec = v.recording->segments[static_cast<std::size_t>(s)];
  rec.first_tick = tick;
  rec.start_time_s = time_s;
  rec.start_p_W_m = truth.p_W_m;
  // A goal point outside the image still defines s*: its projection.
  const phy::VehicleState at_goal{plan.goal.p_W_m, Eigen::Vector3d::Zero(), plan.goal.q_WB, Eigen::Vector3d::Zero()};
  std::vector<Eigen::Vector3d> points_C;
  for (const auto& p_W : *v.points_W) points_C.push_back(true_camera.PointInCamera(at_goal, p_W));
  rec.goal_px = phy::ProjectPoints(true_camera.params().intrinsics, points_C);
  std::vector<Eigen::Vector2d> normalized;
  phy::PixelsToNormalized(v.spec->controller.model.intrinsics, rec.goal_px, normalized);
  for (std::size_t i = 0; i < normalized.size(); ++i) {
    v.goal[i].s = normalized[i];
    v.goal[i].depth_m = points_C[i].z();
  }
  v.goal_yaw_rad = phy::EulerZyxFromQuaternion(plan.goal.q_WB)(2);
  v.goal_changed = true;
  if (v.tracker) v.tracker->SetHeading(v.goal_yaw_rad);
}

// Steps 1-4 for one vehicle at tick k. Writes v.wrench and the tick's record.
// 1. Segment bookkeeping, and the row with the tick's true state.
void BeginTick(VehicleRun& v, std::int64_t k, double t, const phy::VehicleState& truth, TickRecord& row) {
  while (v.segment + 1 < static_cast<int>(v.segments.size()) &&
         k >= v.segments[static_cast<std::size_t>(v.segment + 1)].first_tick) {
    StartSegment(v, v.segment + 1, k, t, truth);
  }
  row.t_s = t;
  row.segment = std::max(v.segment, 0);
  row.p_W_m = truth.p_W_m;
  row.v_W_mps = truth.v_W_mps;
  row.q_WB = truth.q_WB;
  row.rpy_rad = truth.EulerRpy();
  row.omega_B_radps = truth.omega_B_radps;
  row.est_v_W_mps = truth.v_W_mps;  // replaced by the estimate (quadrotors)
  row.est_q_WB = truth.q_WB;
  row.est_omega_B_radps = truth.omega_B_radps;
}

// True (noise-free) pixels for the metrics, against the segment's goal image.
void RecordTruePixels(VehicleRun& v, const phy::VehicleState& truth, TickRecord& row) {
  VehicleRecording& rec = *v.recording;
  const SegmentRecord& seg = rec.segments[static_cast<std::size_t>(row.segment)];
  v.camera->model().Observe(truth, *v.points_W, v.truth_obs);
  double sum_sq = 0.0;
  int visible = 0;
  for (std::size_t i = 0; i < v.truth_obs.size(); ++i) {
    const auto& o = v.truth_obs[i];
    if (o.visible()) {
      if (v.keep_series) rec.feature_px.push_back(o.pixel_px);
      sum_sq += (o.pixel_px - seg.goal_px[i]).squaredNorm();
      ++visible;
    } else if (v.keep_series) {
      rec.feature_px.push_back({kNaN, kNaN});
    }
  }
  row.num_visible = visible;
  row.feature_rms_px = visible > 0 ? std::sqrt(sum_sq / visible) : kNaN;
}

// A rendered camera's capture (rendered_frame.h): its observation replaces the projection.
void RenderFrame(VehicleRun& v, std::int64_t k, const phy::VehicleState& truth, int segment) {
  v.recording->rendered_frames.push_back(CaptureRenderedFrame(*v.renderer, v.camera->model(), *v.target, *v.points_W,
                                                              truth, v.truth_obs, v.render_seed, k, segment,
                                                              v.rendered_obs));
}

// 2. Camera sensor and perception: a new frame becomes the controller's
// measured features, normalised with the intrinsics the controller believes.
void Perceive(VehicleRun& v, std::int64_t k, double t, const phy::VehicleState& truth, int segment) {
  if (v.renderer && k % v.camera->ticks_per_frame() == 0) {
    RenderFrame(v, k, truth, segment);
    v.camera->TickObserved(k, t, v.rendered_obs);
  } else {
    v.camera->TickObserved(k, t, v.truth_obs);  // the observation above: one projection per tick
  }
  const auto& latest = v.camera->latest();
  if (!latest) {
    for (auto& f : v.features) f.valid = false;
    return;
  }
  if (latest->capture_tick == v.last_capture_tick) return;
  v.last_capture_tick = latest->capture_tick;
  v.pixel_scratch.clear();
  for (const auto& f : latest->features) v.pixel_scratch.push_back(f.pixel_px);
  std::vector<Eigen::Vector2d>& normalized = v.normalized_scratch;
  phy::PixelsToNormalized(v.spec->controller.model.intrinsics, v.pixel_scratch, normalized);
  for (std::size_t i = 0; i < latest->features.size(); ++i) {
    v.features[i].valid = latest->features[i].visible();
    v.features[i].pixel_px = latest->features[i].pixel_px;
    v.features[i].normalized = normalized[i];
    v.features[i].depth_m = latest->features[i].depth_m;
  }
}

// A kinematic vehicle: the camera follows the IBVS twist exactly over the
// tick (physics/kinematic_body.h).
void KinematicTick(VehicleRun& v, double h, TickRecord& row) {
  for (std::size_t i = 0; i < v.features.size(); ++i) {
    v.kinematic_measured[i].s = v.features[i].normalized;
    v.kinematic_measured[i].depth_m = v.features[i].depth_m;
    v.kinematic_measured[i].valid = v.features[i].valid;
  }
  const ctl::IbvsResult& r = v.kinematic_ibvs->Compute(v.kinematic_measured, v.goal);
  row.num_used = r.num_features;
  row.features_lost = !r.ok;
  row.v_c = r.v_c;
  const phy::CameraParams& camera = v.camera->model().params();
  v.kinematic_state = phy::StepKinematicBody(v.kinematic_state, camera.R_BC, camera.p_BC_m, r.v_c, h);
  row.v_ref_W_mps = v.kinematic_state.v_W_mps;
}

// A NaN/Inf met by the controller (it then gave a finite hover wrench) or
// one in the sum with the excitation: the vehicle is switched off and the
// run reports numerical_error with the first time and cause.
void SwitchOffOnNumericalError(VehicleRun& v, const ctl::StepReport& report, double t, TickRecord& row) {
  if (!report.numerical_error && v.wrench.allFinite()) return;
  VehicleRecording& rec = *v.recording;
  v.switched_off = true;
  v.wrench.setZero();
  row.wrench_cmd = v.wrench;
  if (rec.numerical_error) return;
  rec.numerical_error = true;
  rec.numerical_error_time_s = t;
  rec.numerical_error_cause =
      report.numerical_error ? std::string(report.numerical_cause) : std::string("the commanded wrench is not finite");
}

// The controller failed (a rejected command, a failed Reset, a remote
// controller that timed out or left): switched off from this tick on.
void ControllerFault(VehicleRun& v, std::string_view status, double t, std::int64_t k, const std::string& message) {
  VehicleRecording& rec = *v.recording;
  v.switched_off = true;
  v.wrench.setZero();
  v.to_rotors = false;
  if (!rec.controller_fault.empty()) return;
  rec.controller_fault = std::string(status);
  rec.controller_fault_time_s = t;
  rec.controller_fault_message = message + " (tick " + std::to_string(k) + ")";
}

// The controller's view of this tick (controller.h).
void Observe(VehicleRun& v, std::int64_t k, double t, const phy::VehicleState& truth,
             const phy::StateEstimate& estimate) {
  ctl::Observation& o = v.observation;
  o.tick = k;
  o.time_s = t;
  o.features = v.features;
  o.desired = v.goal;
  o.segment = std::max(v.segment, 0);
  o.goal_changed = v.goal_changed;
  o.goal_yaw_rad = v.goal_yaw_rad;
  o.p_W_m = truth.p_W_m;
  o.v_W_mps = estimate.v_W_mps;
  o.q_WB = estimate.q_WB;
  o.rpy_rad = estimate.euler_rpy_rad;
  o.omega_B_radps = estimate.omega_B_radps;
  o.specific_force_B_mps2 = estimate.specific_force_B_mps2;
  o.last_command = v.last_command;
  v.goal_changed = false;
}

// The first tick: the controller learns the believed model, the camera and
// the first segment's goal.
Status ResetController(VehicleRun& v) {
  const ControllerSpec& c = v.spec->controller;
  const phy::CameraIntrinsics& in = c.model.intrinsics;
  ctl::ControllerSetup& setup = v.setup;
  setup.believed = c.options.believed;
  setup.mount = c.options.mount;
  setup.intrinsics = {in.fx_px, in.fy_px, in.cx_px, in.cy_px, in.width_px, in.height_px};
  setup.control_period_s = c.options.control_period_s;
  setup.num_points = static_cast<int>(v.points_W->size());
  setup.goal = v.goal;
  setup.goal_yaw_rad = v.goal_yaw_rad;
  if (!v.controller) return {};
  return v.controller->Reset(setup);
}

// The controller's command through the tracker (checks, clipping, inner
// loops) into v.wrench, and the tick's diagnostics into the row.
void ApplyCommand(VehicleRun& v, const ctl::Command& command, const ctl::StepReport& report, double t,
                  TickRecord& row) {
  VehicleRecording& rec = *v.recording;
  Result<const ctl::TrackedCommand*> tracked = v.tracker->Track(command, v.observation);
  if (!tracked) {
    ControllerFault(v, "controller_error", t, v.observation.tick, tracked.error().message);
    row.wrench_cmd = v.wrench;
    return;
  }
  const ctl::TrackedCommand& tc = *tracked.value();
  v.to_rotors = tc.to_rotors;
  v.wrench = tc.value;
  v.last_command = tc.applied;
  if (tc.clipped) ++rec.commands_clipped;
  // The excitation enters at the plant input; the log records the sum (what the mixer got).
  if (v.excitation && !v.to_rotors) v.wrench += v.excitation->Evaluate(t);
  // The velocity level's inner loop reports the solver; the controller the rest.
  const bool inner = v.tracker->level() == ctl::CommandLevel::kVelocity;
  const ctl::StepReport& solver = inner ? tc.inner : report;
  row.v_c = report.v_c;
  row.v_ref_W_mps = inner ? tc.inner.v_ref_W_mps : report.v_ref_W_mps;
  row.wrench_cmd = v.to_rotors ? Eigen::Vector4d::Zero() : v.wrench;
  row.num_used = report.num_features;
  row.features_lost = report.features_lost;
  row.solve_us = solver.solve_us;
  row.iterations = solver.iterations;
  row.mpc_status = solver.solver_status;
  row.mpc_solved = solver.solved;
  row.fallback = solver.fallback;
  row.fov_reported = report.reports_fov;
  row.fov_active = report.fov_active;
  if (solver.solver_infeasible) ++rec.infeasible;
  if (solver.fallback) ++rec.fallbacks;
  const bool inner_fault = inner && tc.inner.numerical_error && !report.numerical_error;
  SwitchOffOnNumericalError(v, inner_fault ? tc.inner : report, t, row);
}

// 3. State estimate. 4. Controller: the command (remote vehicles: after the
// parallel phase, RemoteExchange).
void ControllerTick(VehicleRun& v, std::int64_t k, double t, const phy::World& world, const phy::VehicleState& truth,
                    TickRecord& row) {
  const phy::StateEstimate estimate = v.estimator->Estimate(truth, world.imu(v.id));
  row.specific_force_B_mps2 = world.imu(v.id).specific_force_B_mps2;
  row.est_v_W_mps = estimate.v_W_mps;
  row.est_q_WB = estimate.q_WB;
  row.est_omega_B_radps = estimate.omega_B_radps;
  row.est_specific_force_B_mps2 = estimate.specific_force_B_mps2;
  row.rotor_thrust_n = world.rotor_thrusts_n(v.id);
  if (k == 0 && !v.switched_off) {
    const Status reset = ResetController(v);
    if (!reset) ControllerFault(v, "controller_error", t, k, "Reset: " + reset.error().message);
  }
  if (v.switched_off || world.status(v.id).status == phy::FlightStatus::kCrashed) {
    v.wrench.setZero();
    v.to_rotors = false;
    row.wrench_cmd = v.wrench;
    return;
  }
  Observe(v, k, t, truth, estimate);
  if (v.remote) return;
  const ctl::Command& command = v.controller->Step(v.observation);
  ApplyCommand(v, command, v.controller->report(), t, row);
}

}  // namespace

void ControlTick(VehicleRun& v, std::int64_t k, double t, const phy::World& world, double h) {
  CommitRow(v);
  const phy::VehicleState& truth = v.kinematic ? v.kinematic_state : world.state(v.id);
  TickRecord& row = NewRow(v);
  BeginTick(v, k, t, truth, row);
  RecordTruePixels(v, truth, row);
  Perceive(v, k, t, truth, row.segment);
  if (v.kinematic) {
    KinematicTick(v, h, row);
  } else {
    ControllerTick(v, k, t, world, truth, row);
  }
  v.row_pending = true;
}

void CheckEnvelope(VehicleRun& v, const phy::World& world, double t) {
  VehicleRecording& rec = *v.recording;
  if (v.kinematic) return;
  const phy::VehicleStatus& status = world.status(v.id);
  if (status.status == phy::FlightStatus::kCrashed && !rec.crashed) {
    rec.crashed = true;
    rec.crash_time_s = status.crash_time_s;
    rec.crash_cause = status.cause;
  }
  if (rec.diverged || rec.crashed) return;
  const phy::VehicleState& s = world.state(v.id);
  std::string cause;
  if (!s.p_W_m.allFinite() || !s.v_W_mps.allFinite() || !s.omega_B_radps.allFinite() || !s.q_WB.coeffs().allFinite()) {
    cause = "non-finite state";
  } else if (s.q_WB.toRotationMatrix()(2, 2) < 0.0) {
    cause = "flipped (body z below the horizon)";
  } else if (s.v_W_mps.norm() > kMaxSpeedMps) {
    cause = "speed above 30 m/s";
  }
  if (!cause.empty()) {
    rec.diverged = true;
    rec.diverge_time_s = t;
    rec.diverge_cause = cause;
    v.switched_off = true;
  }
}

void ApplyWrench(VehicleRun& v, phy::World& world) {
  if (v.kinematic) return;
  if (world.status(v.id).status == phy::FlightStatus::kCrashed) return;
  TickRecord& row = Row(v);
  if (v.to_rotors && !v.switched_off) {
    // Thrusts (clipped to the believed range by the tracker) through the believed mapping, as the mixer does.
    const phy::MixerParams& mixer = v.spec->controller.model.mixer;
    const Eigen::Vector4d commands = ((v.wrench.array() - mixer.thrust_offset_n) / mixer.thrust_scale).matrix();
    world.SetRotorCommands(v.id, commands);
    row.rotor_cmd_n = commands;
    return;
  }
  const phy::MixResult mix = world.SetWrenchCommand(v.id, v.switched_off ? Eigen::Vector4d::Zero() : v.wrench);
  row.rotor_cmd_n = mix.commands_n;
  row.mixer_saturated = mix.saturated();
}

bool RemoteExchange(std::vector<VehicleRun>& runs, RemoteControllers& remote, bool& started, double t,
                    std::int64_t k) {
  std::vector<RemoteControllers::Vehicle> active;
  std::vector<const ctl::Observation*> observations;
  for (VehicleRun& v : runs) {
    if (!v.remote || v.switched_off || v.observation.tick != k || v.recording->crashed) continue;
    active.push_back({v.index, v.spec->name, v.tracker->level(), &v.setup});
    observations.push_back(&v.observation);
  }
  Status status;
  if (!started) {
    std::vector<RemoteControllers::Vehicle> all;
    for (VehicleRun& v : runs) {
      if (v.remote) all.push_back({v.index, v.spec->name, v.tracker->level(), &v.setup});
    }
    status = remote.Start(all);
    started = true;
  }
  std::vector<ctl::Command> commands(active.size());
  if (status && !active.empty()) status = remote.Exchange(active, observations, commands);
  if (!status) {
    const auto failure = status.error().code_as<RemoteControllers::Failure>();
    const std::string_view name = failure == RemoteControllers::Failure::kTimeout        ? "controller_timeout"
                                  : failure == RemoteControllers::Failure::kDisconnected ? "controller_disconnected"
                                                                                         : "controller_error";
    for (VehicleRun& v : runs) {
      if (v.remote) ControllerFault(v, name, t, k, status.error().message);
    }
    return false;
  }
  std::size_t next = 0;
  for (VehicleRun& v : runs) {
    if (next < active.size() && active[next].index == v.index) {
      ApplyCommand(v, commands[next++], ctl::StepReport{}, t, Row(v));
    }
  }
  return true;
}

}  // namespace servobench::server::episode
