// What an episode records: one row per control tick per vehicle, the
// features' pixels, and the mission segments, all preallocated before the
// loop (Reserve) so recording adds no allocation to a tick.
//
// Everything is what the *truth* says, except where a name says otherwise:
// feature pixels come from the true camera model without noise (what the
// metrics judge), `measured_px` is what the sensor delivered to the controller.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace servobench::server {

// Per control tick, per vehicle. Units SI; angles rad.
struct TickRecord {
  double t_s = 0.0;
  int segment = 0;                                   // index into VehicleRecording::segments
  // True state after the tick's physics (what the estimate at the next tick is based on).
  Eigen::Vector3d p_W_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d rpy_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d specific_force_B_mps2 = Eigen::Vector3d::Zero();  // IMU (true)
  // What the vehicle's estimator reported at the start of the tick (with the
  // scenario's estimate_noise): the signals of the flight log, as a real log
  // holds measurements, not the truth. Kinematic vehicles: the truth.
  Eigen::Vector3d est_v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond est_q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d est_omega_B_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d est_specific_force_B_mps2 = Eigen::Vector3d::Zero();
  // Controller side, computed at the start of the tick.
  Eigen::Matrix<double, 6, 1> v_c = Eigen::Matrix<double, 6, 1>::Zero();  // IBVS twist (camera frame)
  Eigen::Vector3d v_ref_W_mps = Eigen::Vector3d::Zero();   // x* velocity, world frame
  Eigen::Vector4d wrench_cmd = Eigen::Vector4d::Zero();    // [tau_x, tau_y, tau_z (N m), nu_z (N)] sent to the mixer
  Eigen::Vector4d rotor_cmd_n = Eigen::Vector4d::Zero();   // mixer output
  Eigen::Vector4d rotor_thrust_n = Eigen::Vector4d::Zero();// true rotor thrusts at the end of the tick
  double feature_rms_px = 0.0;   // RMS over visible features of |pixel - goal pixel| (true pixels); NaN if none visible
  int num_visible = 0;           // features in view (true camera, before dropout)
  int num_used = 0;              // features the controller used this tick (delivered and valid)
  // Solver (ibvs_mpc only; zero otherwise).
  double solve_us = 0.0;
  int iterations = 0;
  std::uint8_t mpc_status = 0;   // controllers::MpcSolution::Status of the primary solve
  bool mpc_solved = false;       // a QP was solved this tick (primary or fallback)
  bool fallback = false;         // the applied input did not come from the primary QP
  bool fov_reported = false;     // the controller has a field-of-view constraint (StepReport::reports_fov)
  bool fov_active = false;       // ... and it was active this tick
  bool features_lost = false;    // fewer than min_features: replayed plan or hover
  bool mixer_saturated = false;
};

// Mode string of a tick for logs: "mpc", "fallback", "lost", "pid", "kinematic".

// One captured frame of a rendered camera (physics/marker_camera.h).
struct RenderedFrameRecord {
  std::int64_t tick = 0;          // capture tick
  int segment = 0;
  bool detected = false;
  bool used_fallback = false;     // the ROI search failed and the full frame was searched
  // Detected corners against the analytic projection of the true corners at
  // the capture instant (true intrinsics), per corner and RMS over the four; NaN when not detected.
  std::array<double, 4> corner_error_px{};
  double corner_rms_px = 0.0;
  double distance_m = 0.0;        // camera centre to marker centre
  double view_angle_deg = 0.0;    // between the marker's normal and the direction to the camera
  double render_us = 0.0;
  double detect_us = 0.0;
  std::array<Eigen::Vector2d, 4> corners_px{};  // detected (meaningful when detected)
};

struct SegmentRecord {
  std::string name;
  std::int64_t first_tick = 0;    // index into VehicleRecording::ticks
  std::int64_t end_tick = 0;      // one past the last
  double start_time_s = 0.0;
  double end_time_s = 0.0;
  Eigen::Vector3d goal_p_W_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond goal_q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d start_p_W_m = Eigen::Vector3d::Zero();  // position when the segment began
  std::vector<Eigen::Vector2d> goal_px;  // goal pixel of each target point (true intrinsics)
};

struct VehicleRecording {
  std::string name;
  std::string controller;          // the controller type: "ibvs_mpc", "ibvs_pid", a plugin's, "remote"
  std::string command_level;       // "wrench", "rotor_thrusts", "attitude_thrust", "velocity" (kinematic: "")
  std::string kind;                // "quadrotor", "kinematic"
  int num_points = 0;              // target points
  double tilt_limit_rad = 0.0;     // the controller's bound (for constraint_violations)
  int image_width_px = 1280;       // true camera resolution (for the image-plane plot)
  int image_height_px = 720;
  std::vector<TickRecord> ticks;
  // Row-major [tick][point]: true pixel (NaN, NaN when not in view).
  std::vector<Eigen::Vector2d> feature_px;
  std::vector<SegmentRecord> segments;
  // Outcome of the physics.
  bool crashed = false;
  double crash_time_s = 0.0;
  std::string crash_cause;
  bool diverged = false;           // left the flight envelope (see episode.h)
  double diverge_time_s = 0.0;
  std::string diverge_cause;
  // The controller met a NaN/Inf (its input or its own output) at this time;
  // the vehicle is switched off like a diverged one (episode.h).
  bool numerical_error = false;
  double numerical_error_time_s = 0.0;
  std::string numerical_error_cause;
  // The controller failed the run (controller.h, episode.h): status is
  // "controller_error" (a command rejected, a Reset that failed),
  // "controller_timeout" or "controller_disconnected" (remote controllers);
  // the vehicle is switched off from then on.
  std::string controller_fault;    // empty: none
  double controller_fault_time_s = 0.0;
  std::string controller_fault_message;
  std::int64_t commands_clipped = 0;  // ticks whose command was clipped to the limits (command_tracker.h)
  std::int64_t infeasible = 0;     // primary solves with status infeasible
  std::int64_t fallbacks = 0;      // ticks whose input came from a fallback
  bool rendered = false;           // camera.render: frames below
  std::vector<RenderedFrameRecord> rendered_frames;

  void Reserve(std::int64_t num_ticks, int points) {
    ticks.reserve(static_cast<std::size_t>(num_ticks));
    feature_px.reserve(static_cast<std::size_t>(num_ticks) * static_cast<std::size_t>(points));
    if (rendered) rendered_frames.reserve(static_cast<std::size_t>(num_ticks));
  }
  [[nodiscard]] const Eigen::Vector2d& pixel(std::int64_t tick, int point) const {
    return feature_px[static_cast<std::size_t>(tick) * static_cast<std::size_t>(num_points) + static_cast<std::size_t>(point)];
  }
};

struct EpisodeRecording {
  std::string scenario_name;
  std::uint64_t seed = 0;
  double control_period_s = 0.01;
  double physics_step_s = 0.001;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;       // the loop only (not loading or writing)
  int threads = 1;
  // Time the pool's workers spent waiting at the end of each tick for the
  // others, summed over the workers (like wall_time_s, a measurement of the
  // machine; zero on one thread).
  double pool_wait_s = 0.0;
  // False when the run kept no time series (EpisodeOptions::keep_series):
  // every vehicle's ticks and feature_px are empty, the rest is complete.
  bool series_kept = true;
  std::vector<VehicleRecording> vehicles;
};

}  // namespace servobench::server
