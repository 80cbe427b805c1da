// Scenario: everything one run needs, loaded from YAML (schema and every
// field's unit, default and range: scenarios/README.md).
//
// A vehicle's `body`, `rotors`, `camera` describe the truth the world
// simulates; its `controller.model` describes what the controller believes
// (every believed field defaults to the truth). That is how model mismatch
// is written.
//
// Missions: a sequence of segments, each a goal pose relative to the
// vehicle's target held for a duration. With n the target normal (horizontal)
// and f = -n the viewer's facing direction (GoalPoseFor):
//   p_WB = p_WT + distance n + left (z_W x f) + up z_W,   q_WB = Rz(atan2(f_y, f_x) + yaw)
//
// A vehicle entry with `replicate` expands at load time into a grid of
// (vehicle, own target) pairs; Scenario::vehicles / targets hold the
// expanded lists, so consumers never see the template.
//
// Loading is strict: unknown keys are errors, every error names the path of
// the offending field and the accepted range, e.g.
//   vehicles[1].body.mass_kg: must be > 0, got -1
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"
#include "servobench/controllers/rotor_lag_compensation.h"
#include "servobench/controllers/excitation.h"
#include "servobench/controllers/visual_servo_controller.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/estimator.h"
#include "servobench/physics/target.h"
#include "servobench/physics/vehicle.h"
#include "servobench/physics/world.h"

namespace servobench::server {

// Goal pose of the vehicle's body relative to its target: `distance_m` in
// front of the target along its normal, `left_m` / `up_m` as seen by a
// vehicle facing the target (left = its body +y, up = world +z), body level,
// facing the target, then yawed by yaw_deg (positive = counter-clockwise seen from above).
struct SegmentGoal {
  double distance_m = 1.3;
  double left_m = 0.0;
  double up_m = 0.0;
  double yaw_deg = 0.0;
};

struct MissionSegment {
  std::string name;       // default "segment<i>"
  SegmentGoal goal;
  double duration_s = 20.0;
};

struct TargetSpec {
  std::string name;       // default "target<i>"
  physics::Target target; // points in the target frame, pose in the world
};

enum class VehicleKind { kQuadrotor, kKinematic };
// What the controller believes. Defaults: the truth of the same vehicle.
struct BelievedModel {
  double mass_kg = 1.5;
  Eigen::Vector3d inertia_kgm2{0.034, 0.046, 0.098};
  physics::MixerParams mixer;              // geometry, per-rotor limits and the believed thrust mapping
                                           // (thrust_scale, thrust_offset_n: default 1:1, NOT the truth)
  std::optional<double> rotor_time_constant_s;  // believed rotor lag; recorded, no controller models it yet
  // rotors.lag_compensation: the identified asymmetric lag the command
  // tracker corrects the wrench for (rotor_lag_compensation.h); nullopt: off.
  std::optional<controllers::RotorLagCompensation> lag_compensation;
  std::string description;                 // the model's `description:` (provenance)
  physics::CameraIntrinsics intrinsics;    // for pixels -> normalised
  controllers::CameraMount mount;          // R_BC, p_BC
  std::string source;                      // "truth" (no overrides), "scenario" (inline model:), or the model file path
};

// A vehicle's controller as the scenario gives it. `type` names a
// controllers::ControllerRegistry entry (the built-ins, or a plugin's) or
// "remote" (a client drives it over the protocol, at `remote_command`).
// `options` are servobench's own loops, read straight into the controllers'
// own option struct (controllers/visual_servo_controller.h: IBVS, reference,
// MPC, fallback, PID, offset-free), so a new option is declared once, in
// controllers/, and read once, in the scenario reader: the built-in types
// are these loops; for a plugin or remote type they are the inner loops of
// the attitude_thrust and velocity command levels (options.type: the
// scenario's `inner_loop`, mpc or pid) and the limits commands are clipped
// to. The loader also fills options.believed (mass, inertia, gravity),
// options.mount and options.control_period_s from `model` and the world.
struct ControllerSpec {
  std::string type = "ibvs_mpc";
  controllers::Params params;  // `params`, accepted by the type's validate (null when absent)
  std::optional<controllers::CommandLevel> remote_command;  // type remote only
  controllers::VisualServoOptions options;
  // Identification flights: a multisine added to the commanded wrench
  // (controllers/excitation.h); absent = none.
  std::optional<controllers::ExcitationOptions> excitation;
  BelievedModel model;
};

struct VehicleSpec {
  std::string name;                     // default "vehicle<i>"
  int target_index = 0;                 // into Scenario::targets
  VehicleKind kind = VehicleKind::kQuadrotor;
  physics::VehicleParams truth;         // body, rotor geometry, rotor actuator (mixer = believed)
  physics::CameraParams camera;         // true camera
  std::optional<physics::RenderParams> render;  // camera.render: the rendered marker camera (absent: point camera)
  physics::EstimateNoiseParams estimate_noise;
  physics::InitialState initial;
  ControllerSpec controller;
  std::vector<MissionSegment> mission;  // >= 1 segment
};

struct MetricsSpec {
  double settle_tolerance_px = 2.0;     // settle_time_s threshold on feature_rms_px
  double steady_state_window_s = 1.0;   // steady_state_px averaging window at the segment end
  double converged_px = 2.0;            // segment `converged` when settled and steady_state_px below this
};

struct Scenario {
  std::string name;
  std::string description;
  std::uint64_t seed = 1;               // base seed; `servobench run --seed` overrides
  physics::WorldParams world;
  std::vector<TargetSpec> targets;      // >= 1
  std::vector<VehicleSpec> vehicles;    // >= 1
  MetricsSpec metrics;
  int threads = 0;                      // worker threads for perception + control (0: automatic, see episode.h)
  std::string source_text;              // the YAML as given
  std::filesystem::path source_path;    // empty when parsed from text

  // Length of the longest mission (s): max over vehicles of the sum of its segment durations.
  [[nodiscard]] double DurationS() const;
};

struct ScenarioLoad {
  std::optional<Scenario> scenario;     // set on success
  std::string error;                    // "path.to.field: reason, got value" otherwise
};

// Parses and validates YAML text. A scenario may name files (a vehicle's
// `controller.model: FILE`); relative names resolve against file_dir. Without
// file_dir, a file reference is an error: a scenario that came over the
// network must not make the server open files (`servobench submit` sends
// them inlined, see InlineFileReferences). Pass an empty path for the
// working directory.
[[nodiscard]] ScenarioLoad ParseScenario(const std::string& yaml_text,
                                         const std::optional<std::filesystem::path>& file_dir = std::nullopt);

struct InlinedScenario {
  std::optional<std::string> yaml;      // set on success
  std::string error;                    // "vehicles[0].controller.model: cannot read file '...'" otherwise
  int files = 0;                        // references replaced
};
// The scenario text with every file reference (`controller.model: FILE` of
// a vehicle or of a Monte Carlo variant, relative to base_dir) replaced by
// the file's content, so that it parses where no file may be read. Text
// without references (or that is no scenario at all: the parser explains
// that) comes back as written; otherwise re-emitted, without its comments.
[[nodiscard]] InlinedScenario InlineFileReferences(const std::string& yaml_text,
                                                   const std::filesystem::path& base_dir);
// A controller's `params` given as YAML text on its own (`servobench fly
// --params`), as the scenario reader turns a vehicle's `controller.params`
// into a Params tree: a map (or empty: no params). Errors start with `what`.
[[nodiscard]] Result<controllers::Params> ParseControllerParams(const std::string& yaml_text, const std::string& what);

// Reads a file and parses it; unreadable files are an error naming the path.
[[nodiscard]] ScenarioLoad LoadScenarioFile(const std::filesystem::path& path);

// World pose of the vehicle body for a goal relative to a target.
struct GoalPose {
  Eigen::Vector3d p_W_m;
  Eigen::Quaterniond q_WB;
};
// The believed rotors the command tracker clips and corrects with: the
// mixer's lower limit, each rotor's upper limit (its own when the believed
// geometry gives one), the believed allocation and thrust map, and
// lag_compensation.
[[nodiscard]] controllers::BelievedRotors BelievedRotorsOf(const BelievedModel& model);

[[nodiscard]] GoalPose GoalPoseFor(const physics::Target& target, const SegmentGoal& goal);

}  // namespace servobench::server
