// Internal to engine/: one vehicle of an episode during the loop
// (VehicleRun) and its steps of a control tick, shared by the episode runner
// (episode.cc: set-up, the tick schedule, the recording) and the tick's
// steps (episode_tick.cc). The step numbers are those of
// docs/architecture.md (the control tick).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "servobench/controllers/command_tracker.h"
#include "servobench/controllers/controller.h"
#include "servobench/controllers/excitation.h"
#include "servobench/controllers/ibvs.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/estimator.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/world.h"
#include "servobench/server/engine/episode.h"
#include "servobench/server/engine/metrics.h"

namespace servobench::server::episode {

namespace ctl = servobench::controllers;
namespace phy = servobench::physics;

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
TickRecord& Row(VehicleRun& v);
// The finished row of the previous tick: into the online metrics (it is
// already in the series when that is kept).
void CommitRow(VehicleRun& v);
// One control tick of one vehicle (steps 1-4), recorded as one row; v.wrench
// is its command.
void ControlTick(VehicleRun& v, std::int64_t k, double t, const phy::World& world, double h);
// Envelope check after a world step.
void CheckEnvelope(VehicleRun& v, const phy::World& world, double t);
// Step 5: the wrench of this tick to the world's mixer (a crashed or
// kinematic vehicle has none); the mixer's rotor commands go into the
// tick's row. Touches vehicle v only, so the vehicles' calls may run
// concurrently.
void ApplyWrench(VehicleRun& v, phy::World& world);
// The remote vehicles' commands of this tick, in one exchange with the
// client. Returns false when the exchange failed: every remote vehicle then
// ends with the failure's status and the episode stops.
bool RemoteExchange(std::vector<VehicleRun>& runs, RemoteControllers& remote, bool& started, double t,
                    std::int64_t k);

}  // namespace servobench::server::episode
