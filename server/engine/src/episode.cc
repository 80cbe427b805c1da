#include "servobench/server/engine/episode.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "servobench/controllers/command_tracker.h"
#include "servobench/controllers/controller.h"
#include "servobench/controllers/excitation.h"
#include "servobench/controllers/ibvs.h"
#include "servobench/controllers/visual_servo_controller.h"
#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/estimator.h"
#include "servobench/physics/kinematic_body.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/world.h"
#include "rendered_frame.h"
#include "tick_pool.h"

namespace servobench::server {
namespace {

namespace ctl = servobench::controllers;
namespace phy = servobench::physics;

constexpr double kMaxSpeedMps = 30.0;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

struct SegmentPlan {
  std::int64_t first_tick = 0;
  std::int64_t end_tick = 0;
  GoalPose goal;
};

// Everything one vehicle needs during the loop.
struct VehicleRun {
  const VehicleSpec* spec = nullptr;
  int index = 0;
  bool kinematic = false;
  phy::VehicleId id = -1;
  const std::vector<Eigen::Vector3d>* points_W = nullptr;
  std::unique_ptr<phy::CameraSensor> camera;
  // camera.render: the marker is drawn and detected at each capture tick.
  std::unique_ptr<phy::MarkerRenderer> renderer;
  const phy::Target* target = nullptr;
  std::uint64_t render_seed = 0;
  std::vector<phy::FeatureObservation> rendered_obs;
  std::unique_ptr<phy::StateEstimator> estimator;
  std::unique_ptr<ctl::Controller> controller;  // null when it cannot be built (numerical_error) or remote
  std::unique_ptr<ctl::CommandTracker> tracker;  // the command's checks, clipping and inner loops
  bool remote = false;                           // commanded by options.remote (type remote)
  ctl::ControllerSetup setup;                    // filled at tick 0 (Reset)
  std::unique_ptr<ctl::IbvsLaw> kinematic_ibvs;
  std::unique_ptr<ctl::Multisine> excitation;  // identification flights: added to the commanded wrench
  std::vector<SegmentPlan> segments;
  int segment = -1;
  // Per-tick buffers (sized before the loop).
  std::vector<ctl::FeatureSample> features;  // the controller's view of the last frame
  std::vector<ctl::FeatureMeasurement> kinematic_measured;
  std::vector<ctl::FeatureGoal> goal;
  double goal_yaw_rad = 0.0;
  bool goal_changed = false;
  ctl::Observation observation;  // this tick's (spans into features and goal)
  ctl::Command last_command;
  std::vector<phy::FeatureObservation> truth_obs;
  std::vector<Eigen::Vector2d> pixel_scratch;
  std::vector<Eigen::Vector2d> normalized_scratch;
  std::int64_t last_capture_tick = -1;
  // Kinematic vehicles integrate their own state.
  phy::VehicleState kinematic_state;
  // Output of steps 1-4 for the serial phase.
  Eigen::Vector4d wrench = Eigen::Vector4d::Zero();  // or rotor thrusts when to_rotors
  bool to_rotors = false;
  bool switched_off = false;
  VehicleRecording* recording = nullptr;
  // This tick's row when no series is kept (else it is written in place at
  // the end of recording->ticks, Row()); complete after ApplyWrench,
  // committed by CommitRow.
  TickRecord row;
  bool row_pending = false;
  bool keep_series = true;
  std::unique_ptr<VehicleMetricsAccumulator> metrics;  // online metrics (EpisodeOptions::metrics)
};

// This tick's row: written in place at the end of the kept series (reserved
// before the loop, so no copy and no allocation), else the vehicle's own.
TickRecord& Row(VehicleRun& v) { return v.keep_series ? v.recording->ticks.back() : v.row; }

// A fresh row for tick k (default values, as a new TickRecord).
TickRecord& NewRow(VehicleRun& v) {
  if (v.keep_series) return v.recording->ticks.emplace_back();
  v.row = TickRecord{};
  return v.row;
}

// The finished row of the previous tick: into the online metrics (it is
// already in the series when that is kept).
void CommitRow(VehicleRun& v) {
  if (!v.row_pending) return;
  v.row_pending = false;
  if (v.metrics) v.metrics->Add(Row(v));
}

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

// One control tick of one vehicle, recorded as one row.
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

// Envelope check after a world step.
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

}  // namespace

std::uint64_t VehicleSeed(std::uint64_t run_seed, std::string_view vehicle_name, int stream) {
  std::uint64_t name_hash = 0xCBF29CE484222325ULL;  // FNV-1a
  for (const char c : vehicle_name) {
    name_hash = (name_hash ^ static_cast<unsigned char>(c)) * 0x100000001B3ULL;
  }
  return SplitMix64(SplitMix64(run_seed) ^ SplitMix64(name_hash + static_cast<std::uint64_t>(stream)));
}

namespace {

// Worker threads for perception, control and the physics cells: the
// scenario's or the caller's choice, else one worker per 16 vehicles up to
// the core count. With a few vehicles the barriers of a tick cost more than
// the work they split
// (measured: 5 vehicles run 5% slower on 2 threads than on 1).
int ResolveThreads(int requested, int num_vehicles) {
  int threads = requested;
  if (threads <= 0) {
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    threads = std::min(cores, std::max(1, num_vehicles / 16));
  }
  return std::max(1, std::min(threads, num_vehicles));
}

// The dynamic vehicle's body, estimator and controller. A believed model too
// ill-conditioned for the Riccati equation (valid field by field, e.g. an
// inertia near singular) is a result of the run, not bad input: the vehicle
// never flies and reports numerical_error, so that a Monte Carlo trial that
// samples such a model is counted, not fatal. Other setup failures throw
// std::invalid_argument (bad input).
void SetUpQuadrotor(VehicleRun& v, std::uint64_t seed, double h, phy::World& world) {
  const VehicleSpec& spec = *v.spec;
  const ControllerSpec& c = spec.controller;
  v.id = world.AddVehicle(spec.truth, spec.initial);
  v.estimator = std::make_unique<phy::StateEstimator>(spec.estimate_noise, VehicleSeed(seed, spec.name, 1));
  auto ill_conditioned = [&v](const Error& e) {
    if (e.code_as<ctl::SetupFailure>() != ctl::SetupFailure::kIllConditioned) throw std::invalid_argument(e.message);
    v.switched_off = true;
    v.recording->numerical_error = true;
    v.recording->numerical_error_time_s = 0.0;
    v.recording->numerical_error_cause = "the controller cannot be built: " + e.message;
  };
  ctl::CommandLevel level = ctl::CommandLevel::kWrench;
  if (c.type == ctl::kRemoteControllerType) {
    v.remote = true;
    level = c.remote_command.value_or(ctl::CommandLevel::kWrench);
  } else {
    const ctl::ControllerType* type = ctl::ControllerRegistry::Global().Find(c.type);
    if (type == nullptr) throw std::invalid_argument("controller.type: unknown controller type '" + c.type + "'");
    level = type->level;
    Result<std::unique_ptr<ctl::Controller>> controller = type->create({c.params, c.options});
    if (controller) {
      v.controller = std::move(controller).value();
    } else {
      ill_conditioned(controller.error());
    }
  }
  v.recording->command_level = std::string(ctl::ToString(level));
  const ctl::RotorRange rotors{c.model.mixer.min_rotor_thrust_n, c.model.mixer.max_rotor_thrust_n};
  Result<std::unique_ptr<ctl::CommandTracker>> tracker = ctl::CommandTracker::Create(level, c.options, rotors);
  if (tracker) {
    v.tracker = std::move(tracker).value();
  } else if (!v.switched_off) {
    ill_conditioned(tracker.error());
  }
  if (c.excitation) {
    Result<std::unique_ptr<ctl::Multisine>> excitation = ctl::Multisine::Create(*c.excitation, h);
    if (!excitation) throw std::invalid_argument("controller." + excitation.error().message);
    v.excitation = std::move(excitation).value();
  }
}

// The mission as tick ranges with their goal poses (plan and recording);
// returns the mission's length in ticks.
std::int64_t PlanMission(VehicleRun& v, const phy::Target& target, double h) {
  VehicleRecording& rec = *v.recording;
  std::int64_t tick = 0;
  for (const MissionSegment& m : v.spec->mission) {
    SegmentPlan plan;
    plan.first_tick = tick;
    tick += std::max<std::int64_t>(1, std::llround(m.duration_s / h));
    plan.end_tick = tick;
    plan.goal = GoalPoseFor(target, m.goal);
    v.segments.push_back(plan);
    SegmentRecord sr;
    sr.name = m.name;
    sr.first_tick = plan.first_tick;
    sr.end_tick = plan.end_tick;
    sr.start_time_s = static_cast<double>(plan.first_tick) * h;
    sr.end_time_s = static_cast<double>(plan.end_tick) * h;
    sr.goal_p_W_m = plan.goal.p_W_m;
    sr.goal_q_WB = plan.goal.q_WB;
    rec.segments.push_back(sr);
  }
  return tick;
}

// Vehicle i of the scenario, ready to fly: sensors, controller, buffers and
// mission plan. Returns its mission length in ticks. Bad input throws
// std::invalid_argument naming vehicles[i].
std::int64_t SetUpVehicle(VehicleRun& v, const Scenario& scenario, int i, std::uint64_t seed, phy::World& world,
                          const std::vector<phy::TargetId>& target_ids) {
  const double h = scenario.world.control_period_s;
  const VehicleSpec& spec = *v.spec;
  v.index = i;
  v.kinematic = spec.kind == VehicleKind::kKinematic;
  v.points_W = &world.target_points_W(target_ids.at(static_cast<std::size_t>(spec.target_index)));
  const std::size_t points = v.points_W->size();
  try {
    v.camera = std::make_unique<phy::CameraSensor>(spec.camera, h, VehicleSeed(seed, spec.name, 0));
    if (spec.render) {
      v.renderer = std::make_unique<phy::MarkerRenderer>(spec.camera, *spec.render);
      v.target = &scenario.targets.at(static_cast<std::size_t>(spec.target_index)).target;
      v.render_seed = VehicleSeed(seed, spec.name, 2);
    }
    if (v.kinematic) {
      v.kinematic_ibvs = std::make_unique<ctl::IbvsLaw>(spec.controller.options.ibvs);
      v.kinematic_state.p_W_m = spec.initial.p_W_m;
      v.kinematic_state.q_WB = spec.initial.q_WB;
    } else {
      SetUpQuadrotor(v, seed, h, world);
    }
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("vehicles[" + std::to_string(i) + "]: " + e.what());
  }
  v.features.assign(points, {});
  v.kinematic_measured.assign(points, {});
  v.goal.assign(points, {});
  v.truth_obs.reserve(points);
  v.pixel_scratch.reserve(points);
  v.normalized_scratch.reserve(points);

  v.rendered_obs.reserve(points);
  VehicleRecording& rec = *v.recording;
  rec.rendered = v.renderer != nullptr;
  rec.name = spec.name;
  rec.kind = v.kinematic ? "kinematic" : "quadrotor";
  rec.controller = v.kinematic ? "ibvs" : spec.controller.type;
  rec.num_points = static_cast<int>(points);
  rec.image_width_px = spec.camera.intrinsics.width_px;
  rec.image_height_px = spec.camera.intrinsics.height_px;
  const ctl::VisualServoOptions& o = spec.controller.options;
  rec.tilt_limit_rad = o.type == ctl::VisualServoType::kIbvsPid ? o.pid.tilt_limit_rad : o.mpc.tilt_limit_rad;
  return PlanMission(v, scenario.targets.at(static_cast<std::size_t>(spec.target_index)).target, h);
}

// The wrench of this tick to the world's mixer (a crashed or kinematic
// vehicle has none); the mixer's rotor commands go into the tick's row.
// Touches vehicle v only, so the vehicles' calls may run concurrently.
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

// The remote vehicles' commands of this tick, in one exchange with the
// client. Returns false when the exchange failed: every remote vehicle then
// ends with the failure's status and the episode stops.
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

// The fused tick's order of the vehicles and the cells' countdowns.
struct CellSchedule {
  int cells = -1;                                 // World::num_cells() the order was built for
  std::vector<int> order;                         // indices into runs (see PlanCells)
  std::vector<int> cell_of_run;                   // per run: its cell, -1 for a kinematic vehicle
  std::unique_ptr<std::atomic<int>[]> remaining;  // per cell: its vehicles not yet commanded this tick
};

// After World::PrepareStep: the vehicles grouped by cell, the largest cells
// first (so the last cell to become ready is a small one) and the
// kinematic vehicles, which hold up no cell, last (they fill the other
// workers' time while it steps); and every cell's countdown. Cells only
// ever merge, so the grouping changes exactly when num_cells() does.
void PlanCells(CellSchedule& s, const std::vector<VehicleRun>& runs, const phy::World& world) {
  const int cells = world.num_cells();
  if (cells != s.cells) {
    s.cells = cells;
    std::vector<int> by_size(static_cast<std::size_t>(cells));
    for (int c = 0; c < cells; ++c) by_size[static_cast<std::size_t>(c)] = c;
    std::stable_sort(by_size.begin(), by_size.end(),
                     [&](int a, int b) { return world.cell_size(a) > world.cell_size(b); });
    s.cell_of_run.assign(runs.size(), -1);
    std::vector<std::vector<int>> members(static_cast<std::size_t>(cells));
    for (std::size_t r = 0; r < runs.size(); ++r) {
      if (runs[r].kinematic) continue;
      s.cell_of_run[r] = world.cell_of(runs[r].id);
      members[static_cast<std::size_t>(s.cell_of_run[r])].push_back(static_cast<int>(r));
    }
    s.order.clear();
    for (const int c : by_size) {
      for (const int r : members[static_cast<std::size_t>(c)]) s.order.push_back(r);
    }
    for (std::size_t r = 0; r < runs.size(); ++r) {
      if (runs[r].kinematic) s.order.push_back(static_cast<int>(r));
    }
    s.remaining = std::make_unique<std::atomic<int>[]>(static_cast<std::size_t>(cells));
  }
  for (int c = 0; c < cells; ++c) s.remaining[static_cast<std::size_t>(c)].store(world.cell_size(c), std::memory_order_relaxed);
}

// The ticks of the episode; returns how many were recorded. A tick is the
// merge sweep (World::PrepareStep, serial and short: it reads the states
// after the last step), then one TickPool::RunPhases of one phase whose
// tasks are the vehicles, handed out one at a time in PlanCells' order:
// a vehicle's task does its envelope check of the last step, its control
// tick (steps 1-4) and its mixer (step 5), and the task that commands the
// last vehicle of a cell steps that cell's control period at once (6), while
// the other workers go on with other vehicles. So a tick has two barriers
// (the pool's start and end), no barrier between control and physics, and
// nothing serial but the sweep, World::FinishStep and the progress
// callback. Each vehicle's work and each cell's step are done by one
// thread in a fixed order, and a cell is stepped only after all its
// vehicles are commanded (an acq_rel countdown), so the results do not
// depend on the number of threads. With remote vehicles, the client's
// exchange comes between the control tick and the mixers: the control
// ticks on the pool, the exchange, then the mixers and World::Step serially.
std::int64_t FlyTicks(std::vector<VehicleRun>& runs, phy::World& world, TickPool& pool, const EpisodeOptions& options,
                      std::int64_t total_ticks, double h, bool has_remote) {
  const int num_vehicles = static_cast<int>(runs.size());
  std::int64_t current_tick = 0;
  double current_time = 0.0;
  bool check_pending = false;  // a step not yet followed by the envelope checks
  double check_time = 0.0;     // the end of that step
  CellSchedule schedule;
  const std::array<TickPool::Phase, 1> fused{TickPool::Phase{
      [&] { return num_vehicles; },
      [&](int i) {
        const int r = schedule.order[static_cast<std::size_t>(i)];
        VehicleRun& v = runs[static_cast<std::size_t>(r)];
        if (check_pending) CheckEnvelope(v, world, check_time);
        ControlTick(v, current_tick, current_time, world, h);
        ApplyWrench(v, world);
        const int c = schedule.cell_of_run[static_cast<std::size_t>(r)];
        if (c >= 0 && schedule.remaining[static_cast<std::size_t>(c)].fetch_sub(1, std::memory_order_acq_rel) == 1) {
          world.StepCell(c);
        }
      }}};
  const std::array<TickPool::Phase, 1> control{TickPool::Phase{[&] { return num_vehicles; },
                                                               [&](int i) {
                                                                 VehicleRun& v = runs[static_cast<std::size_t>(i)];
                                                                 if (check_pending) CheckEnvelope(v, world, check_time);
                                                                 ControlTick(v, current_tick, current_time, world, h);
                                                               }}};
  const phy::ParallelFor parallel_for = [&pool](int count, const std::function<void(int)>& task) {
    pool.ParallelFor(count, task);
  };
  bool remote_started = false;
  const std::int64_t progress_every = std::max<std::int64_t>(1, total_ticks / 100);
std::int64_t k = 0;
  for (; k < total_ticks; ++k) {
    if (options.cancel != nullptr && options.cancel->load(std::memory_order_relaxed)) break;
    current_tick = k;
    current_time = static_cast<double>(k) * h;
    if (!has_remote) {
      world.PrepareStep();
      PlanCells(schedule, runs, world);
      pool.RunPhases(fused);
      world.FinishStep();
    } else {
      pool.RunPhases(control);
      check_pending = false;
      if (!RemoteExchange(runs, *options.remote, remote_started, current_time, k)) {
        ++k;  // this tick is recorded
        break;
      }
      for (auto& v : runs) ApplyWrench(v, world);
      world.Step(parallel_for);
    }
    check_pending = true;
    check_time = current_time + h;
    if (options.progress && (k + 1) % progress_every == 0) {
      options.progress(static_cast<double>(k + 1) * h, static_cast<double>(total_ticks) * h);
    }
  }
  if (check_pending) {
    for (auto& v : runs) CheckEnvelope(v, world, check_time);
  }
  return k;
}

}  // namespace

EpisodeRecording RunEpisode(const Scenario& scenario, const EpisodeOptions& options) {
  const std::uint64_t seed = options.seed.value_or(scenario.seed);
  const int num_vehicles = static_cast<int>(scenario.vehicles.size());
  const int threads = ResolveThreads(options.threads.value_or(scenario.threads), num_vehicles);

  const phy::WorldParams& wp = scenario.world;
  const double h = wp.control_period_s;
  phy::World world(wp);
  std::vector<phy::TargetId> target_ids;
  for (const auto& t : scenario.targets) target_ids.push_back(world.AddTarget(t.target));

  EpisodeRecording out;
  out.scenario_name = scenario.name;
  out.seed = seed;
  out.control_period_s = h;
  out.physics_step_s = wp.physics_step_s;
  out.threads = threads;
  out.vehicles.resize(static_cast<std::size_t>(num_vehicles));

  std::vector<VehicleRun> runs(static_cast<std::size_t>(num_vehicles));
  std::int64_t total_ticks = 0;
  for (int i = 0; i < num_vehicles; ++i) {
    VehicleRun& v = runs[static_cast<std::size_t>(i)];
    v.spec = &scenario.vehicles[static_cast<std::size_t>(i)];
    v.recording = &out.vehicles[static_cast<std::size_t>(i)];
    total_ticks = std::max(total_ticks, SetUpVehicle(v, scenario, i, seed, world, target_ids));
  }
  out.series_kept = options.keep_series;
  for (auto& v : runs) {
    v.keep_series = options.keep_series;
    if (v.keep_series) {
      v.recording->Reserve(total_ticks, static_cast<int>(v.points_W->size()));
    } else if (v.recording->rendered) {
      v.recording->rendered_frames.reserve(static_cast<std::size_t>(total_ticks));
    }
    if (options.metrics != nullptr) {
      v.metrics = std::make_unique<VehicleMetricsAccumulator>(*v.recording, h, scenario.metrics);
    }
  }
  bool has_remote = false;
  for (const auto& v : runs) {
    if (v.remote && options.remote == nullptr)
      throw std::invalid_argument("vehicles[" + std::to_string(v.index) +
                                  "].controller.type: remote controllers fly only on servobench-server, driven by a "
                                  "client (docs/controllers.md)");
    has_remote = has_remote || v.remote;
  }

  TickPool pool(threads);
  const auto wall_start = std::chrono::steady_clock::now();
  const std::int64_t k = FlyTicks(runs, world, pool, options, total_ticks, h, has_remote);
  for (auto& v : runs) CommitRow(v);
  const auto wall_end = std::chrono::steady_clock::now();
  out.sim_time_s = static_cast<double>(k) * h;
  out.wall_time_s = std::chrono::duration<double>(wall_end - wall_start).count();
  out.pool_wait_s = pool.wait_times().after_phase_s[0];
  if (options.metrics != nullptr) {
    *options.metrics = RunMetricsHeader(out);
    for (const auto& v : runs) options.metrics->vehicles.push_back(v.metrics->Finish());
  }
  return out;
}

}  // namespace servobench::server
