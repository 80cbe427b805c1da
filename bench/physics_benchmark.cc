// Physics cost: servobench's World (rotor lag + true mapping, mixer, contact
// check, IMU) plus the per-vehicle estimator and 100 Hz camera, next to a bare
// Bullet world doing the same rigid-body work (float64 boxes with the paper's
// mass and inertia, gyroscopic term on, four applied rotor forces per body
// per 1 kHz step, ground plane), measured in the same run. BM_BareBullet
// keeps Bullet's built-in profiler on, as the Debian library ships it;
// BM_BareBulletUnprofiled turns it off, as servobench's World does.
//
// One benchmark iteration = one 10 ms control period = 10 physics steps.
// Counters: us_per_vehicle_step (wall time / (vehicles * physics steps)) and
// realtime_x (simulated seconds per wall second for the whole world).
// Run pinned to one core:  taskset -c 0 ./physics_benchmark
#include <cmath>
#include <memory>
#include <vector>

#include <LinearMath/btQuickprof.h>
#include <benchmark/benchmark.h>
#include <btBulletDynamicsCommon.h>

#include "servobench/physics/camera.h"
#include "servobench/physics/estimator.h"
#include "servobench/physics/target.h"
#include "servobench/physics/world.h"

namespace {

using namespace servobench::physics;

constexpr double kStep = 0.001;
constexpr int kSubsteps = 10;

// Bullet's profiler hooks as the library starts, saved before any World
// replaces them with no-ops (physics/src/world.cc). BM_BareBullet runs with
// them (Bullet as Debian ships it), BM_BareBulletUnprofiled and the World
// benchmarks without, whatever ran before in this process.
btEnterProfileZoneFunc* const kBulletEnterZone = btGetCurrentEnterProfileZoneFunc();
btLeaveProfileZoneFunc* const kBulletLeaveZone = btGetCurrentLeaveProfileZoneFunc();
void NoZoneEnter(const char* /*name*/) {}
void NoZoneLeave() {}
void UseBulletProfiler(bool on) {
  btSetCustomEnterProfileZoneFunc(on ? kBulletEnterZone : &NoZoneEnter);
  btSetCustomLeaveProfileZoneFunc(on ? kBulletLeaveZone : &NoZoneLeave);
}

Eigen::Vector3d GridPosition(int i) {
  // 2 m spacing: no vehicle touches another.
  return {2.0 * (i % 10), 2.0 * (i / 10), 2.0};
}

// A stabilising PD law on the truth (a stand-in for the controller, not
// timed separately): keeps every vehicle level at 2 m for as long as the
// benchmark runs, so that no vehicle crashes and leaves the simulation.
Wrench HoldLevel(const VehicleState& s) {
  const Eigen::Vector3d rpy = s.EulerRpy();
  Wrench w;
  w.head<3>() = -0.6 * rpy - 0.12 * s.omega_B_radps;
  w[3] = 1.5 * 9.81 - 4.0 * (s.p_W_m.z() - 2.0) - 3.0 * s.v_W_mps.z();
  return w;
}

// Fails the benchmark if any vehicle crashed: its cost would no longer be counted.
bool AllFlying(benchmark::State& state, const World& world) {
  for (VehicleId id = 0; id < world.num_vehicles(); ++id) {
    if (world.status(id).status != FlightStatus::kFlying) {
      state.SkipWithError("a vehicle crashed during the benchmark");
      return false;
    }
  }
  return true;
}

void SetCounters(benchmark::State& state, int vehicles) {
  const double vehicle_steps = static_cast<double>(state.iterations()) * vehicles * kSubsteps;
  state.counters["us_per_vehicle_step"] =
      benchmark::Counter(vehicle_steps * 1e-6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["realtime_x"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kStep * kSubsteps, benchmark::Counter::kIsRate);
}

void BareBullet(benchmark::State& state, bool profiler) {
  UseBulletProfiler(profiler);
  const int n = static_cast<int>(state.range(0));
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher(&config);
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world(&dispatcher, &broadphase, &solver, &config);
  world.setGravity(btVector3(0, 0, -9.81));
  btStaticPlaneShape ground_shape(btVector3(0, 0, 1), 0.0);
  btRigidBody ground(btRigidBody::btRigidBodyConstructionInfo(0.0, nullptr, &ground_shape));
  world.addRigidBody(&ground);
  btBoxShape box(btVector3(0.2, 0.2, 0.05));
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  for (int i = 0; i < n; ++i) {
    btRigidBody::btRigidBodyConstructionInfo info(1.5, nullptr, &box, btVector3(0.034, 0.046, 0.080));
    const Eigen::Vector3d p = GridPosition(i);
    info.m_startWorldTransform = btTransform(btQuaternion::getIdentity(), btVector3(p.x(), p.y(), p.z()));
    auto body = std::make_unique<btRigidBody>(info);
    body->setFlags(body->getFlags() | BT_ENABLE_GYROSCOPIC_FORCE_IMPLICIT_BODY);
    body->setActivationState(DISABLE_DEACTIVATION);
    world.addRigidBody(body.get());
    bodies.push_back(std::move(body));
  }
  const double d = 0.25 / std::sqrt(2.0);
  const btVector3 rotor_p[4] = {{d, -d, 0}, {-d, d, 0}, {d, d, 0}, {-d, -d, 0}};
  const double f = 1.5 * 9.81 / 4.0;
  for (auto _ : state) {
    for (int s = 0; s < kSubsteps; ++s) {
      for (auto& body : bodies) {
        const btMatrix3x3& R = body->getWorldTransform().getBasis();
        const btVector3 z = R.getColumn(2);
        for (int i = 0; i < 4; ++i) body->applyForce(z * f, R * rotor_p[i]);
      }
      world.stepSimulation(kStep, 0, kStep);
    }
    benchmark::ClobberMemory();
  }
  // Exact hover keeps every body aloft and contact-free; a body on the ground
  // would add contact solving and make the baseline incomparable.
  bool aloft = true;
  for (auto& body : bodies) {
    aloft = aloft && std::abs(body->getWorldTransform().getOrigin().z() - 2.0) < 0.1;
    world.removeRigidBody(body.get());
  }
  world.removeRigidBody(&ground);
  if (!aloft) {
    state.SkipWithError("a bare Bullet body left its hover altitude");
    return;
  }
  SetCounters(state, n);
}
void BM_BareBullet(benchmark::State& state) { BareBullet(state, true); }
void BM_BareBulletUnprofiled(benchmark::State& state) { BareBullet(state, false); }

// World only: rotors, mixer, contacts, IMU; no estimator, no camera.
void BM_WorldStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  World world(WorldParams{});
  UseBulletProfiler(false);  // as a World leaves it
  const auto model = std::make_shared<const VehicleModel>(VehicleParams{}, kStep);
  for (int i = 0; i < n; ++i) {
    InitialState init;
    init.p_W_m = GridPosition(i);
    world.AddVehicle(model, init);
  }
  for (auto _ : state) {
    for (VehicleId id = 0; id < n; ++id) world.SetWrenchCommand(id, HoldLevel(world.state(id)));
    world.Step();
    benchmark::ClobberMemory();
  }
  if (!AllFlying(state, world)) return;
  SetCounters(state, n);
}

// The full per-tick physics side of an episode: world step, estimate, camera.
void BM_WorldStepEstimateCamera(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  World world(WorldParams{});
  UseBulletProfiler(false);  // as a World leaves it
  const auto model = std::make_shared<const VehicleModel>(VehicleParams{}, kStep);
  std::vector<StateEstimator> estimators;
  std::vector<CameraSensor> cameras;
  std::vector<TargetId> targets;
  EstimateNoiseParams noise;
  noise.velocity_sigma_mps = 0.01;
  noise.attitude_sigma_rad = 0.002;
  noise.body_rate_sigma_radps = 0.005;
  CameraParams camera;
  camera.pixel_noise_px = 0.5;
  camera.disparity_noise_px = 0.2;
  camera.latency_ticks = 2;
  for (int i = 0; i < n; ++i) {
    InitialState init;
    init.p_W_m = GridPosition(i);
    world.AddVehicle(model, init);
    targets.push_back(world.AddTarget(MakeSquareTarget(0.3, init.p_W_m + Eigen::Vector3d(1.3, 0, 0),
                                                       FacingOrientation(Eigen::Vector3d::UnitX()))));
    estimators.emplace_back(noise, 1000 + i);
    cameras.emplace_back(camera, 0.01, 2000 + i);
  }
  int visible = 0;
  for (auto _ : state) {
    for (VehicleId id = 0; id < n; ++id) world.SetWrenchCommand(id, HoldLevel(world.state(id)));
    world.Step();
    for (VehicleId id = 0; id < n; ++id) {
      const StateEstimate e = estimators[static_cast<size_t>(id)].Estimate(world.state(id), world.imu(id));
      benchmark::DoNotOptimize(e);
      const CameraFrame* f = cameras[static_cast<size_t>(id)].Tick(world.tick(), world.time_s(), world.state(id),
                                                                  world.target_points_W(targets[static_cast<size_t>(id)]));
      if (f) visible += f->NumVisible();
    }
  }
  benchmark::DoNotOptimize(visible);
  if (!AllFlying(state, world)) return;
  if (visible == 0 && state.iterations() > 10) {
    state.SkipWithError("no feature was ever visible: the camera path was not exercised");
    return;
  }
  SetCounters(state, n);
}

// Parts of the per-tick cost, per vehicle per control tick.
void BM_CameraTick(benchmark::State& state) {
  CameraParams camera;
  camera.pixel_noise_px = 0.5;
  camera.disparity_noise_px = 0.2;
  camera.latency_ticks = 2;
  CameraSensor sensor(camera, 0.01, 1);
  VehicleState truth;
  truth.p_W_m = {0, 0, 2};
  const auto points = MakeSquareTarget(0.3, {1.3, 0, 2}, FacingOrientation(Eigen::Vector3d::UnitX())).PointsW();
  std::int64_t tick = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(sensor.Tick(tick, 0.01 * static_cast<double>(tick), truth, points));
    ++tick;
  }
}

void BM_EstimatorEstimate(benchmark::State& state) {
  EstimateNoiseParams noise;
  noise.velocity_sigma_mps = 0.01;
  noise.attitude_sigma_rad = 0.002;
  noise.body_rate_sigma_radps = 0.005;
  StateEstimator estimator(noise, 1);
  VehicleState truth;
  for (auto _ : state) benchmark::DoNotOptimize(estimator.Estimate(truth, ImuSample{}));
}

BENCHMARK(BM_CameraTick);
BENCHMARK(BM_EstimatorEstimate);
BENCHMARK(BM_BareBullet)->Arg(1)->Arg(10)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BareBulletUnprofiled)->Arg(1)->Arg(10)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_WorldStep)->Arg(1)->Arg(10)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_WorldStepEstimateCamera)->Arg(1)->Arg(10)->Arg(100)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
