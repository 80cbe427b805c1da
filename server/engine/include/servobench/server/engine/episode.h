// The episode runner: one scenario, every vehicle, tick by tick, as in
// docs/architecture.md "The control tick".
//
// Per control tick k (t_k = k h, h = 1 / control_rate_hz), for each vehicle:
//   1. segment bookkeeping: at a segment's first tick the goal pose gives the
//      taught image: s*_px = projection of the target from the goal pose with
//      the TRUE camera (what a teach-and-repeat image would record), Z* its
//      depths; the controller gets s* through its BELIEVED intrinsics, like s.
//   2. camera sensor (rate, latency, noise, FOV, dropout; physics/camera.h)
//      on the true state at t_k; a delivered frame's pixels are converted to
//      normalised coordinates with the believed intrinsics (cv::undistortPoints,
//      or the pinhole inverse when the believed distortion is zero);
//   3. state estimate = truth + noise (physics/estimator.h);
//   4. controller (controllers/controller.h, found by name in the registry)
//      -> a command, checked, clipped and turned into a wrench or rotor
//      thrusts (controllers/command_tracker.h); remote vehicles get theirs
//      in one exchange with the client after the others (RemoteControllers);
//   then, serially, the mixer of every vehicle; then one control period of
//   Bullet physics (1 kHz substeps by default), the world's cells (groups of
//   vehicles that cannot touch in that period, physics/world.h) stepped on
//   the same workers.
// Steps 1-4 of different vehicles are independent (own sensor, estimator,
// controller, seeded generators), so they run on `threads` workers, and so
// do the cells. Results do not depend on the number of
// threads (each vehicle's work is the same sequence of operations whichever
// thread does it).
//
// Vehicle model `kinematic`: no rigid body; an ideal 6-DoF camera follows
// the IBVS twist v_c exactly (exact SE(3) exponential over each tick), the
// textbook IBVS simulation that isolates the law.
//
// Recording (recording.h), one row per vehicle per tick at t_k: the true
// state at t_k, the true (noise-free) feature pixels, and the command
// computed at t_k (held over [t_k, t_k + h)). A row is complete once the
// mixer ran; it is committed at the vehicle's next tick (and after the
// loop): kept (EpisodeOptions::keep_series; buffers reserved before the
// loop) and/or fed to the online metrics (EpisodeOptions::metrics).
//
// Envelope: a vehicle is `diverged` when its state turns non-finite, it
// turns upside down (body z below the horizon) or its speed exceeds 30 m/s;
// it has a `numerical_error` when its controller meets a NaN/Inf in its
// input (estimate, features, goal) or its output (ControlOutput::
// numerical_error), or the commanded wrench is not finite. Either way it is
// switched off (rotor commands 0, never NaN) and keeps being recorded, with
// the time and the cause; contacts crash it (physics/world.h).
//
// Seeds: each vehicle's camera and estimator generators are seeded from the
// run seed and the vehicle's name (FNV-1a + SplitMix64), so adding,
// removing or reordering vehicles does not change the noise of the others,
// and a vehicle run alone reproduces its run among others.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string_view>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"

#include "servobench/server/engine/metrics.h"
#include "servobench/server/engine/recording.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::server {

// The controllers of `type: remote` vehicles, driven by a client (the
// service's lockstep connection, PROTOCOL.md). Called on the runner's
// thread: Start once before the first tick, then one Exchange per tick with
// the observations of the remote vehicles still flying, after the other
// vehicles' controllers ran. The simulation waits for it (lockstep), so a
// run does not depend on how fast the client answers. A failed call ends
// every remote vehicle with the status of its code (controller_error,
// controller_timeout, controller_disconnected) and stops the episode.
class RemoteControllers {
 public:
  enum class Failure { kError = 1, kTimeout = 2, kDisconnected = 3 };  // Error::code
  struct Vehicle {
    int index = 0;                       // in Scenario::vehicles
    std::string_view name;
    controllers::CommandLevel level = controllers::CommandLevel::kWrench;
    const controllers::ControllerSetup* setup = nullptr;  // complete at Exchange time (tick 0)
  };
  virtual ~RemoteControllers() = default;
  virtual Status Start(std::span<const Vehicle> vehicles) = 0;
  // commands[i] for vehicles[i] (observations[i]); same sizes.
  virtual Status Exchange(std::span<const Vehicle> vehicles, std::span<const controllers::Observation* const> observations,
                          std::span<controllers::Command> commands) = 0;
};

struct EpisodeOptions {
  std::optional<std::uint64_t> seed;  // overrides Scenario::seed
  std::optional<int> threads;         // overrides Scenario::threads; 0: automatic (one per 16 vehicles, at most the cores)
  // Called on the calling thread about every 1% of the run: (simulated s, total s).
  std::function<void(double, double)> progress;
  const std::atomic<bool>* cancel = nullptr;  // checked every tick; a cancelled run returns what it has
  RemoteControllers* remote = nullptr;        // required when a vehicle has controller type remote
  // When set, the metrics (with the scenario's MetricsSpec) are computed
  // online, row by row as the loop produces them (VehicleMetricsAccumulator),
  // into *metrics: bit-identical to ComputeMetrics on the kept series.
  RunMetrics* metrics = nullptr;
  // False: no time series is kept (the vehicles' ticks and feature_px stay
  // empty; segments, outcome and rendered frames are kept), so memory does
  // not grow with the flight; ask for `metrics` then. True: every row is
  // kept, preallocated, for the outputs that need it (CSV, plots, logs, video).
  bool keep_series = true;
};

// The recording, or the Error of a scenario the run cannot fly: one check of
// the whole scenario before anything is built (the world, the targets, each
// vehicle's physics, a remote controller without `options.remote`), then
// the controllers' factories; the message names the vehicle, e.g.
// "vehicles[2].controller.mpc.horizon: ...". A loaded (validated) scenario
// fails only for a remote controller without a client.
[[nodiscard]] Result<EpisodeRecording> RunEpisode(const Scenario& scenario, const EpisodeOptions& options = {});

// The seed of a vehicle's generator `stream` (0 camera, 1 estimator).
[[nodiscard]] std::uint64_t VehicleSeed(std::uint64_t run_seed, std::string_view vehicle_name, int stream);

}  // namespace servobench::server
