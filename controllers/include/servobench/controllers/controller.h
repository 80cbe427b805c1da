// The one controller interface of servobench (docs/controllers.md).
//
// Every vehicle's controller, built-in (`ibvs_mpc`, `ibvs_mpc_offset_free`,
// `ibvs_pid`), loaded from a plugin, or driven by a remote client, is a
// Controller found by name in the ControllerRegistry. The episode runner
// calls, per vehicle:
//
//   Create(config)        once, from the scenario's validated options
//   Reset(setup)          once before the first tick: the believed model,
//                         camera and period, the first segment's goal
//   Step(observation)     once per control tick -> the Command
//
// and checks every command (finite, the declared level; out-of-range values
// are clipped and counted). The command levels and what servobench does
// with each:
//
//   wrench           [tau_x, tau_y, tau_z (N m, body B), thrust (N)] to the
//                    mixer: what the paper's MPC outputs.
//   rotor_thrusts    [f_1, f_2, f_3, f_4] (N), the mixer's rotor order, to the
//                    rotors directly (clipped to the believed rotor range).
//   attitude_thrust  [roll, pitch (rad, ZYX), yaw_rate (rad/s), thrust (N)]:
//                    servobench closes the attitude and rate loops with the
//                    `ibvs_pid` baseline's inner loops (pid.h).
//   velocity         [v_x, v_y, v_z (m/s, world W), yaw_rate (rad/s)]:
//                    tracked by servobench's MPC (the QP (28)) or the PID
//                    velocity loop, chosen in the scenario (`inner_loop`).
//
// Frames and units follow the rest of servobench: W world (z up), B body
// (x forward, y left, z up), C camera (OpenCV); SI units, angles in rad.
// Everything here is plain Eigen: no sockets, YAML or simulator types.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"
#include "servobench/controllers/ibvs.h"
#include "servobench/controllers/params.h"
#include "servobench/controllers/quadrotor_model.h"
#include "servobench/controllers/velocity_reference.h"
#include "servobench/controllers/visual_servo_controller.h"

namespace servobench::controllers {

enum class CommandLevel { kWrench, kRotorThrusts, kAttitudeThrust, kVelocity };
std::string_view ToString(CommandLevel level);                      // "wrench", "rotor_thrusts", ...
std::optional<CommandLevel> ParseCommandLevel(std::string_view name);
// The names of the four values of a command at `level` ("thrust_n", ...), for messages.
std::span<const std::string_view> CommandFieldNames(CommandLevel level);

struct Command {
  CommandLevel level = CommandLevel::kWrench;
  Eigen::Vector4d value = Eigen::Vector4d::Zero();  // meaning: see the level table above
};

// Pinhole intrinsics as the controller believes them (pixels <-> normalised).
struct PinholeIntrinsics {
  double fx_px = 700.0, fy_px = 700.0, cx_px = 640.0, cy_px = 360.0;
  int width_px = 1280, height_px = 720;
};

// What a controller learns once, before the first tick.
struct ControllerSetup {
  QuadrotorParams believed;      // mass, inertia, gravity the vehicle is believed to have
  CameraMount mount;             // believed camera extrinsics (R_BC, p_BC)
  PinholeIntrinsics intrinsics;  // believed camera intrinsics
  double control_period_s = 0.01;
  int num_points = 0;            // target points (features per frame)
  std::vector<FeatureGoal> goal; // s*, Z* of the first mission segment
  double goal_yaw_rad = 0.0;     // yaw at the first segment's goal pose
};

// One feature as the camera delivered it in its last frame.
struct FeatureSample {
  Eigen::Vector2d pixel_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();  // with the believed intrinsics
  double depth_m = 0.0;
  bool valid = false;            // detected in the frame (inside the image, in front)
};

// What a controller sees at one control tick.
struct Observation {
  std::int64_t tick = 0;
  double time_s = 0.0;
  std::span<const FeatureSample> features;  // the last frame, in target-point order
  std::span<const FeatureGoal> desired;     // s*, Z* of the current segment
  int segment = 0;
  bool goal_changed = false;      // the segment started at this tick (also true at tick 0)
  double goal_yaw_rad = 0.0;      // yaw of the current segment's goal pose
  // The state estimate (what the flight controller reports).
  Eigen::Vector3d p_W_m = Eigen::Vector3d::Zero();       // position: the true one (no position sensor is modelled)
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d rpy_rad = Eigen::Vector3d::Zero();     // ZYX Euler angles of q_WB
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d specific_force_B_mps2 = Eigen::Vector3d::Zero();  // IMU
  Command last_command;           // the command applied at the previous tick (after clipping; zero at tick 0)
};

// Optional per-tick diagnostics a controller may report; the runner records
// them (and the built-ins' metrics, e.g. QP solve time and fallbacks, come from here).
struct StepReport {
  int num_features = 0;               // features the law used
  bool features_lost = false;         // too few usable features: the law did not servo
  Twist v_c = Twist::Zero();          // the visual-servoing twist, camera frame
  Eigen::Vector3d v_ref_W_mps = Eigen::Vector3d::Zero();  // velocity reference, world frame
  double solve_us = 0.0;              // optimiser time this tick
  int iterations = 0;
  std::uint8_t solver_status = 0;     // the controller's own code (built-ins: MpcSolution::Status)
  bool solver_infeasible = false;     // the primary problem was infeasible this tick
  bool solved = false;                // the applied command came from a solved problem
  bool fallback = false;              // a fallback policy produced the command
  // Controllers with a field-of-view constraint (ibvs_ltv_mpc) set
  // reports_fov, and fov_active when a feature's image bound was active in
  // the solution this tick (in the working set, or violated at its penalty).
  bool reports_fov = false;
  bool fov_active = false;
  // A NaN/Inf the controller met (the command is then a safe hover); the
  // vehicle is switched off and the run reports numerical_error with `cause`.
  bool numerical_error = false;
  std::string_view numerical_cause;   // static text
};

// The diagnostics of one tick of VisualServoController (the built-ins, and
// the velocity level's inner loop).
[[nodiscard]] StepReport ToStepReport(const ControlOutput& out);

class Controller {
 public:
  virtual ~Controller() = default;
  // Once before the first tick, with the first segment's goal.
  virtual Status Reset(const ControllerSetup& setup) = 0;
  // One control tick. The returned command must stay valid until the next call.
  virtual const Command& Step(const Observation& observation) = 0;
  // Diagnostics of the last Step (the default reports nothing).
  [[nodiscard]] virtual const StepReport& report() const;
};

// What a controller type is created from: its own `params` (already
// accepted by the type's `validate`) and servobench's own loops (the
// IBVS law, MPC, PID and limits of the scenario's controller section, with
// the believed model and period filled in). Built-in types read `servo`;
// a plugin's type reads `params` and may use `servo`'s limits.
struct ControllerConfig {
  const Params& params;
  const VisualServoOptions& servo;
};

// A type's `create` fails with code SetupFailure::kInvalidOptions (bad
// options: a scenario error) or SetupFailure::kIllConditioned (a believed
// model the controller cannot be built for: a result of the run, the vehicle
// reports numerical_error, e.g. a Monte Carlo sample); mpc_qp.h.

struct ControllerType {
  std::string name;         // what `controller.type` names
  std::string summary;      // one line, for `--help` and errors
  CommandLevel level = CommandLevel::kWrench;
  // Checks `params` (null when the scenario gives none); errors name the
  // field relative to params. Absent: the type takes no params.
  std::function<Status(const Params&)> validate;
  std::function<Result<std::unique_ptr<Controller>>(const ControllerConfig&)> create;
};

// `controller: {type: remote, command: LEVEL}`: a controller driven by a
// client over the protocol (the service provides it); no registry entry may take the name.
inline constexpr std::string_view kRemoteControllerType = "remote";

// Controller types by name. Global() holds the built-ins from the start and
// whatever plugins add (at start-up: it is not synchronised for writes
// while episodes run).
class ControllerRegistry {
 public:
  static ControllerRegistry& Global();

  // Fails when the name is taken or not an identifier ([a-z0-9_], starting with a letter).
  Status Register(ControllerType type);
  [[nodiscard]] const ControllerType* Find(std::string_view name) const;
  [[nodiscard]] std::vector<std::string> Names() const;  // sorted

 private:
  std::map<std::string, ControllerType, std::less<>> types_;
};

// The built-in types (ibvs_mpc, ibvs_mpc_offset_free, ibvs_pid, ibvs_ltv_mpc), as the
// registry holds them; `servo.type` is overridden by the type's name.
std::vector<ControllerType> BuiltinControllerTypes();

}  // namespace servobench::controllers
