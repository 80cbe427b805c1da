// RunEpisode (episode.h): the vehicles set up, the tick schedule over the
// vehicles and the physics cells (FlyTicks), and the recording. The steps of
// one vehicle's control tick are episode_tick.cc's (episode_vehicle.h).
#include "servobench/server/engine/episode.h"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <span>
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
#include "episode_vehicle.h"
#include "rendered_frame.h"
#include "tick_pool.h"

namespace servobench::server {
namespace {

namespace ctl = servobench::controllers;
namespace phy = servobench::physics;
using episode::SegmentPlan;
using episode::VehicleRun;
using episode::CommitRow;
using episode::ControlTick;
using episode::CheckEnvelope;
using episode::ApplyWrench;
using episode::RemoteExchange;

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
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

// What the run requires of vehicle i before it is built: the preconditions
// of CameraSensor, MarkerRenderer, VehicleModel and StateEstimator, and a
// controller type the registry knows, in the order they are used.
Status CheckVehicle(const VehicleSpec& spec, const phy::WorldParams& wp) {
  if (Status s = spec.camera.ValidateTiming(wp.control_period_s); !s) return s;
  if (spec.render) {
    if (Status s = spec.render->Validate(); !s) return s;
  }
  if (spec.kind == VehicleKind::kKinematic) return {};
  if (Status s = spec.truth.Validate(wp.gravity_mps2); !s) return s;
  if (Status s = spec.estimate_noise.Validate(); !s) return s;
  const std::string& type = spec.controller.type;
  if (type != ctl::kRemoteControllerType && ctl::ControllerRegistry::Global().Find(type) == nullptr) {
    return Error("controller.type: unknown controller type '" + type + "'");
  }
  return {};
}

// The scenario against what the run needs before anything is built: the
// world, the targets, every vehicle (messages `vehicles[i]: ...`), and a
// client for the remote controllers. A scenario that loaded passes, but for
// the remote controllers (only the service drives them).
Status CheckScenario(const Scenario& scenario, const EpisodeOptions& options) {
  if (Status s = scenario.world.Validate(); !s) return s;
  for (const auto& t : scenario.targets) {
    if (Status s = t.target.Validate(); !s) return s;
  }
  for (std::size_t i = 0; i < scenario.vehicles.size(); ++i) {
    if (Status s = CheckVehicle(scenario.vehicles[i], scenario.world); !s) {
      return Error("vehicles[" + std::to_string(i) + "]: " + s.error().message);
    }
  }
  if (options.remote != nullptr) return {};
  for (std::size_t i = 0; i < scenario.vehicles.size(); ++i) {
    const VehicleSpec& v = scenario.vehicles[i];
    if (v.kind != VehicleKind::kKinematic && v.controller.type == ctl::kRemoteControllerType) {
      return Error("vehicles[" + std::to_string(i) +
                   "].controller.type: remote controllers fly only on servobench-server, driven by a client "
                   "(docs/controllers.md)");
    }
  }
  return {};
}

// An ill-conditioned believed model (valid field by field, e.g. an inertia
// near singular, but too ill-conditioned for the Riccati equation) is a
// result of the run, not bad input: the vehicle never flies and reports
// numerical_error, so that a Monte Carlo trial that samples such a model is
// counted, not fatal. Any other setup failure is returned (bad input).
Status SwitchOffIfIllConditioned(VehicleRun& v, const Error& e) {
  if (e.code_as<ctl::SetupFailure>() != ctl::SetupFailure::kIllConditioned) return e;
  v.switched_off = true;
  v.recording->numerical_error = true;
  v.recording->numerical_error_time_s = 0.0;
  v.recording->numerical_error_cause = "the controller cannot be built: " + e.message;
  return {};
}

// The dynamic vehicle's body, estimator and controller. Precondition: the
// vehicle passed CheckVehicle; the controller's factories report the rest.
Status SetUpQuadrotor(VehicleRun& v, std::uint64_t seed, double h, phy::World& world) {
  const VehicleSpec& spec = *v.spec;
  const ControllerSpec& c = spec.controller;
  v.id = world.AddVehicle(spec.truth, spec.initial);
  v.estimator = std::make_unique<phy::StateEstimator>(spec.estimate_noise, VehicleSeed(seed, spec.name, 1));
  ctl::CommandLevel level = ctl::CommandLevel::kWrench;
  if (c.type == ctl::kRemoteControllerType) {
    v.remote = true;
    level = c.remote_command.value_or(ctl::CommandLevel::kWrench);
  } else {
    const ctl::ControllerType* type = ctl::ControllerRegistry::Global().Find(c.type);
    assert(type != nullptr);  // CheckVehicle
    level = type->level;
    Result<std::unique_ptr<ctl::Controller>> controller = type->create({c.params, c.options});
    if (controller) {
      v.controller = std::move(controller).value();
    } else if (Status s = SwitchOffIfIllConditioned(v, controller.error()); !s) {
      return s;
    }
  }
  v.recording->command_level = std::string(ctl::ToString(level));
  const ctl::BelievedRotors rotors = BelievedRotorsOf(c.model);
  Result<std::unique_ptr<ctl::CommandTracker>> tracker = ctl::CommandTracker::Create(level, c.options, rotors);
  if (tracker) {
    v.tracker = std::move(tracker).value();
  } else if (!v.switched_off) {
    if (Status s = SwitchOffIfIllConditioned(v, tracker.error()); !s) return s;
  }
  if (c.excitation) {
    Result<std::unique_ptr<ctl::Multisine>> excitation = ctl::Multisine::Create(*c.excitation, h);
    if (!excitation) return Error("controller." + excitation.error().message);
    v.excitation = std::move(excitation).value();
  }
  return {};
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

// The sensors, renderer and controller of vehicle v. Precondition: the
// vehicle passed CheckVehicle; the controllers' factories report the rest.
Status SetUpComponents(VehicleRun& v, const Scenario& scenario, std::uint64_t seed, phy::World& world) {
  const double h = scenario.world.control_period_s;
  const VehicleSpec& spec = *v.spec;
  v.camera = std::make_unique<phy::CameraSensor>(spec.camera, h, VehicleSeed(seed, spec.name, 0));
  if (spec.render) {
    v.renderer = std::make_unique<phy::MarkerRenderer>(spec.camera, *spec.render);
    v.target = &scenario.targets.at(static_cast<std::size_t>(spec.target_index)).target;
    v.render_seed = VehicleSeed(seed, spec.name, 2);
  }
  if (!v.kinematic) return SetUpQuadrotor(v, seed, h, world);
  Result<std::unique_ptr<ctl::IbvsLaw>> law = ctl::IbvsLaw::Create(spec.controller.options.ibvs);
  if (!law) return law.error();
  v.kinematic_ibvs = std::move(law).value();
  v.kinematic_state.p_W_m = spec.initial.p_W_m;
  v.kinematic_state.q_WB = spec.initial.q_WB;
  return {};
}

// Vehicle i of the scenario, ready to fly: sensors, controller, buffers and
// mission plan. Returns its mission length in ticks, or the error of a
// controller's factory naming vehicles[i].
Result<std::int64_t> SetUpVehicle(VehicleRun& v, const Scenario& scenario, int i, std::uint64_t seed,
                                  phy::World& world, const std::vector<phy::TargetId>& target_ids) {
  const double h = scenario.world.control_period_s;
  const VehicleSpec& spec = *v.spec;
  v.index = i;
  v.kinematic = spec.kind == VehicleKind::kKinematic;
  v.points_W = &world.target_points_W(target_ids.at(static_cast<std::size_t>(spec.target_index)));
  const std::size_t points = v.points_W->size();
  if (Status s = SetUpComponents(v, scenario, seed, world); !s) {
    return Error("vehicles[" + std::to_string(i) + "]: " + s.error().message);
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

// A cell's vehicles not yet commanded this tick, alone in its cache line:
// the worker that owns the cell counts it down without pulling the line
// from the other workers' caches.
struct alignas(64) Countdown {
  std::atomic<int> vehicles{0};
};

// The fused tick's order of the vehicles, which worker owns which, and the
// cells' countdowns.
struct CellSchedule {
  int cells = -1;                         // World::num_cells() the order was built for
  std::vector<int> order;                 // indices into runs (see PlanCells)
  std::vector<int> bounds;                // worker w owns order[bounds[w], bounds[w + 1]) (TickPool::RunOwned)
  std::vector<int> cell_of_run;           // per run: its cell, -1 for a kinematic vehicle
  std::unique_ptr<Countdown[]> remaining;  // per cell
};

// The groups of vehicles one worker commands together: every cell's
// vehicles, then every kinematic vehicle alone (it holds up no cell); the
// largest first (stable: cells before kinematic vehicles of equal size).
// Fills s.cell_of_run on the way.
std::vector<std::vector<int>> CellGroups(CellSchedule& s, const std::vector<VehicleRun>& runs, const phy::World& world) {
  std::vector<std::vector<int>> groups(static_cast<std::size_t>(world.num_cells()));
  s.cell_of_run.assign(runs.size(), -1);
  for (std::size_t r = 0; r < runs.size(); ++r) {
    if (runs[r].kinematic) continue;
    s.cell_of_run[r] = world.cell_of(runs[r].id);
    groups[static_cast<std::size_t>(s.cell_of_run[r])].push_back(static_cast<int>(r));
  }
  for (std::size_t r = 0; r < runs.size(); ++r) {
    if (runs[r].kinematic) groups.push_back({static_cast<int>(r)});
  }
  std::stable_sort(groups.begin(), groups.end(),
                   [](const std::vector<int>& a, const std::vector<int>& b) { return a.size() > b.size(); });
  return groups;
}

// After World::PrepareStep: the groups (CellGroups) dealt to the workers,
// each to the one with the fewest vehicles so far (the lowest index on a
// tie), so every worker's run is its groups largest first and ends with a
// small one, which the others may take from its back when they are done
// (TickPool::RunOwned); and every cell's countdown. A worker keeps its
// cells from tick to tick, so their vehicles' data and Bullet worlds stay
// in its caches. Cells only ever merge, so the deal changes exactly when
// num_cells() does.
void PlanCells(CellSchedule& s, const std::vector<VehicleRun>& runs, const phy::World& world, int workers) {
  const int cells = world.num_cells();
  if (cells != s.cells) {
    s.cells = cells;
    std::vector<std::vector<int>> dealt(static_cast<std::size_t>(workers));
    for (const std::vector<int>& group : CellGroups(s, runs, world)) {
      auto fewest = std::min_element(dealt.begin(), dealt.end(),
                                     [](const std::vector<int>& a, const std::vector<int>& b) { return a.size() < b.size(); });
      fewest->insert(fewest->end(), group.begin(), group.end());
    }
    s.order.clear();
    s.bounds.assign(1, 0);
    for (const std::vector<int>& run : dealt) {
      s.order.insert(s.order.end(), run.begin(), run.end());
      s.bounds.push_back(static_cast<int>(s.order.size()));
    }
    s.remaining = std::make_unique<Countdown[]>(static_cast<std::size_t>(cells));
  }
  for (int c = 0; c < cells; ++c) {
    s.remaining[static_cast<std::size_t>(c)].vehicles.store(world.cell_size(c), std::memory_order_relaxed);
  }
}

// The ticks of the episode; returns how many were recorded. A tick is the
// merge sweep (World::PrepareStep, serial and short: it reads the states
// after the last step), then one TickPool::RunOwned whose tasks are the
// vehicles in PlanCells' order, each worker starting with the cells it
// owns: a vehicle's task does its envelope check of the last step, its
// control tick (steps 1-4) and its mixer (step 5), and the task that
// commands the last vehicle of a cell steps that cell's control period at
// once (6), while the other workers go on with other vehicles. So a tick
// has two barriers (the pool's start and end), no barrier between control
// and physics, and nothing serial but the sweep, World::FinishStep and the
// progress callback. Each vehicle's work and each cell's step are done by
// one thread in a fixed order, and a cell is stepped only after all its
// vehicles are commanded (an acq_rel countdown), so the results do not
// depend on the number of threads or on which worker does what. With
// remote vehicles, the client's exchange comes between the control tick and
// the mixers: the control ticks on the pool, the exchange, then the mixers
// and World::Step serially.
std::int64_t FlyTicks(std::vector<VehicleRun>& runs, phy::World& world, TickPool& pool, const EpisodeOptions& options,
                      std::int64_t total_ticks, double h, bool has_remote) {
  const int num_vehicles = static_cast<int>(runs.size());
  std::int64_t current_tick = 0;
  double current_time = 0.0;
  bool check_pending = false;  // a step not yet followed by the envelope checks
  double check_time = 0.0;     // the end of that step
  CellSchedule schedule;
  const std::function<void(int)> fused = [&](int i) {
    const int r = schedule.order[static_cast<std::size_t>(i)];
    VehicleRun& v = runs[static_cast<std::size_t>(r)];
    if (check_pending) CheckEnvelope(v, world, check_time);
    ControlTick(v, current_tick, current_time, world, h);
    ApplyWrench(v, world);
    const int c = schedule.cell_of_run[static_cast<std::size_t>(r)];
    if (c >= 0 &&
        schedule.remaining[static_cast<std::size_t>(c)].vehicles.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      world.StepCell(c);
    }
  };
  const std::function<void(int)> control = [&](int i) {
    VehicleRun& v = runs[static_cast<std::size_t>(i)];
    if (check_pending) CheckEnvelope(v, world, check_time);
    ControlTick(v, current_tick, current_time, world, h);
  };
  // A copy: World::Step's ParallelFor reuses the pool's EvenSplit.
  const std::span<const int> split = pool.EvenSplit(num_vehicles);
  const std::vector<int> control_bounds(split.begin(), split.end());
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
      PlanCells(schedule, runs, world, pool.workers());
      pool.RunOwned(schedule.bounds, fused);
      world.FinishStep();
    } else {
      pool.RunOwned(control_bounds, control);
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

Result<EpisodeRecording> RunEpisode(const Scenario& scenario, const EpisodeOptions& options) {
  if (Status s = CheckScenario(scenario, options); !s) return s.error();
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
    const Result<std::int64_t> ticks = SetUpVehicle(v, scenario, i, seed, world, target_ids);
    if (!ticks) return ticks.error();
    total_ticks = std::max(total_ticks, *ticks);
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
  for (const auto& v : runs) has_remote = has_remote || v.remote;

  TickPool pool(threads);
  const auto wall_start = std::chrono::steady_clock::now();
  const std::int64_t k = FlyTicks(runs, world, pool, options, total_ticks, h, has_remote);
  for (auto& v : runs) CommitRow(v);
  const auto wall_end = std::chrono::steady_clock::now();
  out.sim_time_s = static_cast<double>(k) * h;
  out.wall_time_s = std::chrono::duration<double>(wall_end - wall_start).count();
  out.pool_wait_s = pool.wait_s();
  if (options.metrics != nullptr) {
    *options.metrics = RunMetricsHeader(out);
    for (const auto& v : runs) options.metrics->vehicles.push_back(v.metrics->Finish());
  }
  return out;
}

}  // namespace servobench::server
