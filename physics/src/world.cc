#include "servobench/physics/world.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <LinearMath/btQuickprof.h>
#include <btBulletDynamicsCommon.h>

#include "quadrotor_dynamics_world.h"

namespace servobench::physics {
namespace {

btVector3 ToBt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d FromBt(const btVector3& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Quaterniond FromBt(const btQuaternion& q) { return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()); }

constexpr int kGroundIndex = -1;

// Debian's Bullet is built with its profiler on: every BT_PROFILE zone of a
// step (about 15 per stepSimulation) reads the clock and looks its node up
// by name (CProfileManager): about 0.07 us per substep, 5 % of a
// one-vehicle tick (perf, docs/performance.md), for timings nothing reads.
// The zones' hooks become no-ops, once per process, before the first world
// exists; the physics does not change.
void NoProfileZoneEnter(const char* /*name*/) {}
void NoProfileZoneLeave() {}
void SilenceBulletProfiler() {
  static std::once_flag once;
  std::call_once(once, [] {
    btSetCustomEnterProfileZoneFunc(&NoProfileZoneEnter);
    btSetCustomLeaveProfileZoneFunc(&NoProfileZoneLeave);
  });
}

// Laid out for the merge sweep (MergeCellsThatMayTouch), which reads every
// vehicle on one thread while the cells are stepped by the workers that
// own them: what it reads and nobody writes in flight (set-up, a crash, a
// merge) shares the first cache line, and the state it reads (p_W_m and
// v_W_mps) starts a line of its own, so a vehicle stepped on another core
// costs the sweep one line from that core's cache rather than four. Whole
// lines per vehicle: two vehicles stepped on different cores share none.
struct alignas(64) VehicleData {
  std::shared_ptr<const VehicleModel> model;
  bool in_world = false;
  int cell = 0;                // index into World::Impl::cells
  double radius_m = 0.0;       // bounding sphere of the collision box
  double max_accel_mps2 = 0.0; // bound on |a| at full thrust, without drag (CellsMayTouch)
  alignas(64) VehicleState state;
  std::unique_ptr<btBoxShape> shape;
  std::unique_ptr<btRigidBody> body;
  RotorThrusts command_n = RotorThrusts::Zero();
  RotorThrusts thrust_n = RotorThrusts::Zero();
  ImuSample imu;
  VehicleStatus status;
  std::array<btVector3, kNumRotors> rotor_p_B;  // cached in Bullet types
  btVector3 v_before_last_substep{0, 0, 0};
};

// Vehicles per Bullet world when they are added (a merge may grow a cell
// beyond it). A Bullet step costs a fixed ~0.7 us plus ~0.55 us per body
// (bench/physics_benchmark.cc BM_BareBullet/1, /10, /100), so cells of 16
// keep almost all of one big world's economy and still give a pool of
// workers enough independent cells to share.
constexpr int kVehiclesPerCell = 16;
// Extra distance, beyond the reach of both vehicles in one control period,
// at which two cells merge: more than Bullet's contact breaking threshold
// and collision margins (0.02 + 2 x 0.04 m).
constexpr double kMergeMarginM = 0.25;

// One Bullet world with its own ground plane: the vehicles of one cell.
struct Cell {
  // Declaration order = reverse destruction order: the world goes first.
  std::unique_ptr<btDefaultCollisionConfiguration> collision_config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btBroadphaseInterface> broadphase;
  std::unique_ptr<btSequentialImpulseConstraintSolver> solver;
  std::unique_ptr<QuadrotorDynamicsWorld> world;
  std::unique_ptr<btStaticPlaneShape> ground_shape;
  std::unique_ptr<btRigidBody> ground;
  std::vector<int> members;  // vehicle ids, ascending
  std::vector<std::pair<int, std::string>> crashes;  // scratch
};

}  // namespace

Status WorldParams::Validate() const {
  std::ostringstream os;
  if (!(physics_step_s > 0.0) || !std::isfinite(physics_step_s)) {
    os << "world.physics_step_s: must be > 0, got " << physics_step_s;
    return Error(os.str());
  }
  if (!(control_period_s >= physics_step_s) || !std::isfinite(control_period_s)) {
    os << "world.control_period_s: must be >= physics_step_s = " << physics_step_s << ", got " << control_period_s;
    return Error(os.str());
  }
  const double ratio = control_period_s / physics_step_s;
  if (std::abs(ratio - std::round(ratio)) > 1e-9 * ratio) {
    os << "world.physics_step_s: must divide control_period_s = " << control_period_s
       << " into a whole number of steps, got " << physics_step_s << " (ratio " << ratio << ")";
    return Error(os.str());
  }
  if (!(gravity_mps2 >= 0.0) || !std::isfinite(gravity_mps2)) {
    os << "world.gravity_mps2: must be >= 0 (magnitude, pointing -z), got " << gravity_mps2;
    return Error(os.str());
  }
  if (!std::isfinite(ground_height_m)) {
    os << "world.ground_height_m: must be finite, got " << ground_height_m;
    return Error(os.str());
  }
  return {};
}

int WorldParams::SubstepsPerControlPeriod() const {
  return static_cast<int>(std::lround(control_period_s / physics_step_s));
}

struct World::Impl {
  WorldParams params;
  int substeps = 1;
  std::int64_t tick = 0;
  std::vector<VehicleData> vehicles;
  std::vector<std::unique_ptr<Cell>> cells;  // declared after vehicles: destroyed first
  std::vector<Target> targets;
  std::vector<std::vector<Eigen::Vector3d>> target_points_W;
  // The merge sweep's extents along x, kept sorted from one period to the
  // next (MergeCellsThatMayTouch): the vehicles move little in a period, so
  // the order is nearly right and an insertion sort restores it cheaply.
  struct Extent {
    double lo, hi;
    int id;
  };
  std::vector<Extent> extents;
  std::size_t extents_vehicles = 0;  // vehicles [0, extents_vehicles) have been put into extents

  explicit Impl(const WorldParams& p) : params(p) {
    assert(p.Validate().ok());
    substeps = p.SubstepsPerControlPeriod();
    SilenceBulletProfiler();
  }

  std::unique_ptr<Cell> MakeCell() const {
    auto c = std::make_unique<Cell>();
    // Bullet's default pools (4096 manifolds and 4096 collision algorithms)
    // are memset at construction: ~13 ms per world, which a Monte Carlo run
    // or a server job pays every time. A quadrotor world has one pair per
    // vehicle and the ground, and the pools fall back to the heap when full,
    // so small pools change nothing but the start-up cost.
    btDefaultCollisionConstructionInfo construction;
    construction.m_defaultMaxPersistentManifoldPoolSize = 256;
    construction.m_defaultMaxCollisionAlgorithmPoolSize = 256;
    c->collision_config = std::make_unique<btDefaultCollisionConfiguration>(construction);
    c->dispatcher = std::make_unique<btCollisionDispatcher>(c->collision_config.get());
    c->broadphase = std::make_unique<btDbvtBroadphase>();
    c->solver = std::make_unique<btSequentialImpulseConstraintSolver>();
    c->world = std::make_unique<QuadrotorDynamicsWorld>(c->dispatcher.get(), c->broadphase.get(), c->solver.get(),
                                                         c->collision_config.get());
    c->world->setGravity(btVector3(0, 0, -params.gravity_mps2));
    if (params.ground_enabled) {
      c->ground_shape = std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), params.ground_height_m);
      btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, c->ground_shape.get(), btVector3(0, 0, 0));
      c->ground = std::make_unique<btRigidBody>(info);
      c->ground->setUserIndex(kGroundIndex);
      c->world->addRigidBody(c->ground.get());
    }
    return c;
  }

  // The cell a new vehicle joins: the last one, or a new one when it is full.
  int CellForNewVehicle() {
    if (cells.empty() || static_cast<int>(cells.back()->members.size()) >= kVehiclesPerCell) cells.push_back(MakeCell());
    return static_cast<int>(cells.size()) - 1;
  }

  ~Impl() {
    for (auto& v : vehicles) {
      if (v.in_world) cells[static_cast<std::size_t>(v.cell)]->world->removeRigidBody(v.body.get());
    }
    for (auto& c : cells) {
      if (c->ground) c->world->removeRigidBody(c->ground.get());
    }
  }

  VehicleData& At(VehicleId id) {
    if (id < 0 || id >= static_cast<int>(vehicles.size())) throw std::out_of_range("vehicle id out of range");
    return vehicles[static_cast<size_t>(id)];
  }
  const VehicleData& At(VehicleId id) const { return const_cast<Impl*>(this)->At(id); }

  void ReadState(VehicleData& v) {
    const btTransform& tf = v.body->getWorldTransform();
    v.state.p_W_m = FromBt(tf.getOrigin());
    v.state.q_WB = FromBt(tf.getRotation());
    v.state.v_W_mps = FromBt(v.body->getLinearVelocity());
    v.state.omega_B_radps = FromBt(tf.getBasis().transpose() * v.body->getAngularVelocity());
  }

  void ApplyRotorForces(VehicleData& v) {
    const VehicleModel& m = *v.model;
    m.StepRotors(v.command_n, v.thrust_n);
    const btMatrix3x3& R = v.body->getWorldTransform().getBasis();
    const btVector3 z_W = R.getColumn(2);
    const auto& weight = m.yaw_weights();  // sigma_i c_i / c: sigma_i exactly when c_i is the common c
    double yaw_moment = 0.0;
    for (int i = 0; i < kNumRotors; ++i) {
      v.body->applyForce(z_W * v.thrust_n[i], R * v.rotor_p_B[static_cast<size_t>(i)]);
      yaw_moment += weight[static_cast<size_t>(i)] * v.thrust_n[i];
    }
    v.body->applyTorque(z_W * (yaw_moment * m.params().rotor_geometry.yaw_moment_per_thrust_m));
    const double drag = m.params().body.linear_drag_ns_per_m;
    if (drag > 0.0) v.body->applyCentralForce(-drag * v.body->getLinearVelocity());
  }

  // Touches only the cell's own vehicles: cells run concurrently.
  void DetectCrashes(Cell& cell, double t_s) {
    auto& crashes = cell.crashes;
    crashes.clear();
    const int n = cell.dispatcher->getNumManifolds();
    for (int k = 0; k < n; ++k) {
      const btPersistentManifold* manifold = cell.dispatcher->getManifoldByIndexInternal(k);
      bool touching = false;
      for (int c = 0; c < manifold->getNumContacts(); ++c) {
        if (manifold->getContactPoint(c).getDistance() <= 0.0) {
          touching = true;
          break;
        }
      }
      if (!touching) continue;
      const int a = manifold->getBody0()->getUserIndex();
      const int b = manifold->getBody1()->getUserIndex();
      auto cause = [](int other) {
        return other == kGroundIndex ? std::string("ground contact")
                                     : "collision with vehicle " + std::to_string(other);
      };
      if (a != kGroundIndex) crashes.emplace_back(a, cause(b));
      if (b != kGroundIndex) crashes.emplace_back(b, cause(a));
    }
    for (auto& [id, cause] : crashes) {
      VehicleData& v = At(id);
      if (v.status.status == FlightStatus::kCrashed) continue;
      ReadState(v);
      v.state.v_W_mps.setZero();
      v.state.omega_B_radps.setZero();
      v.imu = ImuSample{};
      v.thrust_n.setZero();
      v.status = VehicleStatus{FlightStatus::kCrashed, t_s, cause};
      cell.world->removeRigidBody(v.body.get());
      v.in_world = false;
    }
  }

  // One control period of one cell: its vehicles only.
  void StepCell(Cell& cell) {
    const double h = params.physics_step_s;
    const double t0 = static_cast<double>(tick) * params.control_period_s;
    for (int s = 0; s < substeps; ++s) {
      const bool last = s + 1 == substeps;
      for (const int id : cell.members) {
        VehicleData& v = vehicles[static_cast<std::size_t>(id)];
        if (!v.in_world) continue;
        if (last) v.v_before_last_substep = v.body->getLinearVelocity();
        ApplyRotorForces(v);
      }
      // maxSubSteps = 0: exactly one internal step of h, no interpolation.
      cell.world->stepSimulation(h, 0, h);
      if (params.ground_enabled || vehicles.size() > 1) DetectCrashes(cell, t0 + (s + 1) * h);
    }
    const btVector3 g_W(0, 0, -params.gravity_mps2);
    for (const int id : cell.members) {
      VehicleData& v = vehicles[static_cast<std::size_t>(id)];
      if (!v.in_world) continue;
      ReadState(v);
      const btVector3 a_W = (v.body->getLinearVelocity() - v.v_before_last_substep) / h;
      v.imu.specific_force_B_mps2 = FromBt(v.body->getWorldTransform().getBasis().transpose() * (a_W - g_W));
      v.imu.omega_B_radps = v.state.omega_B_radps;
    }
  }

  void Step(const ParallelFor* parallel_for) {
    MergeCellsThatMayTouch();
    const int n = static_cast<int>(cells.size());
    if (parallel_for != nullptr && *parallel_for && n > 1) {
      (*parallel_for)(n, [this](int c) { StepCell(*cells[static_cast<std::size_t>(c)]); });
    } else {
      for (auto& c : cells) StepCell(*c);
    }
    ++tick;
  }

  void SortExtents();

  // How far vehicle v can move in one control period: |v| T + a T^2 / 2,
  // with a bound on its acceleration (full thrust of every rotor over its
  // mass, plus gravity, plus the drag at the current speed).
  double Reach(const VehicleData& v) const {
    const double T = params.control_period_s;
    const double speed = v.state.v_W_mps.norm();
    const double drag = v.model->params().body.linear_drag_ns_per_m * speed / v.model->params().body.mass_kg;
    return speed * T + 0.5 * (v.max_accel_mps2 + drag) * T * T;
  }

  void MergeCellsThatMayTouch();
  void MergeCells(int into, int from);
};

// Two vehicles in different cells cannot touch during the next control
// period while their bounding spheres, grown by their reach, stay more than
// kMergeMarginM apart; otherwise their cells become one Bullet world before
// the step, so the collision is found and reported as in a single world.
// Sweep along x over the vehicles still in a world (sorted by x - radius);
// merged cells stay merged.
void World::Impl::MergeCellsThatMayTouch() {
  if (cells.size() < 2) return;
  SortExtents();
  for (std::size_t a = 0; a < extents.size(); ++a) {
    for (std::size_t b = a + 1; b < extents.size() && extents[b].lo <= extents[a].hi; ++b) {
      VehicleData& va = vehicles[static_cast<std::size_t>(extents[a].id)];
      VehicleData& vb = vehicles[static_cast<std::size_t>(extents[b].id)];
      if (va.cell == vb.cell) continue;
      const double reach = va.radius_m + vb.radius_m + Reach(va) + Reach(vb) + kMergeMarginM;
      if ((va.state.p_W_m - vb.state.p_W_m).norm() > reach) continue;
      MergeCells(std::min(va.cell, vb.cell), std::max(va.cell, vb.cell));
    }
  }
}

// The extents of the vehicles still in a world, in ascending (lo, id): a
// strict total order, so the sequence is the one std::sort would give. The
// previous period's order is kept and repaired by insertion sort, O(n) when
// few vehicles overtake one another along x.
void World::Impl::SortExtents() {
  for (; extents_vehicles < vehicles.size(); ++extents_vehicles) {
    extents.push_back({0.0, 0.0, static_cast<int>(extents_vehicles)});
  }
  std::size_t kept = 0;
  for (const Extent& e : extents) {
    const VehicleData& v = vehicles[static_cast<std::size_t>(e.id)];
    if (!v.in_world) continue;
    const double r = v.radius_m + Reach(v) + 0.5 * kMergeMarginM;
    const double x = v.state.p_W_m.x();
    extents[kept++] = {x - r, x + r, e.id};
  }
  extents.resize(kept);
  auto before = [](const Extent& a, const Extent& b) { return a.lo < b.lo || (a.lo == b.lo && a.id < b.id); };
  for (std::size_t i = 1; i < extents.size(); ++i) {
    const Extent e = extents[i];
    std::size_t j = i;
    for (; j > 0 && before(e, extents[j - 1]); --j) extents[j] = extents[j - 1];
    extents[j] = e;
  }
}

// Moves the bodies of cell `from` into cell `into` (from > into) and drops
// `from`; later cells shift down by one. The moved bodies are not touching
// anything (a touching vehicle has crashed and left its world), so they
// carry no contact state.
void World::Impl::MergeCells(int into, int from) {
  Cell& dst = *cells[static_cast<std::size_t>(into)];
  Cell& src = *cells[static_cast<std::size_t>(from)];
  for (const int id : src.members) {
    VehicleData& v = vehicles[static_cast<std::size_t>(id)];
    if (v.in_world) {
      src.world->removeRigidBody(v.body.get());
      dst.world->addRigidBody(v.body.get());
    }
    dst.members.push_back(id);
  }
  std::sort(dst.members.begin(), dst.members.end());
  if (src.ground) src.world->removeRigidBody(src.ground.get());
  cells.erase(cells.begin() + from);
  for (VehicleData& v : vehicles) {
    if (v.cell == from) v.cell = into;
    else if (v.cell > from) --v.cell;
  }
}

World::World(const WorldParams& params) : impl_(std::make_unique<Impl>(params)) {}
World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

VehicleId World::AddVehicle(const VehicleParams& params, const InitialState& initial) {
  return AddVehicle(std::make_shared<const VehicleModel>(params, impl_->params.physics_step_s,
                                                         impl_->params.gravity_mps2),
                    initial);
}

VehicleId World::AddVehicle(std::shared_ptr<const VehicleModel> model, const InitialState& initial) {
  assert(model != nullptr && model->physics_step_s() == impl_->params.physics_step_s &&
         model->gravity_mps2() == impl_->params.gravity_mps2);
  const VehicleParams& p = model->params();
  const VehicleId id = static_cast<VehicleId>(impl_->vehicles.size());
  VehicleData v;
  v.model = std::move(model);
  v.shape = std::make_unique<btBoxShape>(ToBt(p.body.collision_half_extents_m));
  btRigidBody::btRigidBodyConstructionInfo info(p.body.mass_kg, nullptr, v.shape.get(),
                                                ToBt(p.body.inertia_kgm2));
  info.m_linearDamping = 0.0;
  info.m_angularDamping = 0.0;
  info.m_additionalDamping = false;  // QuadrotorDynamicsWorld skips applyDamping for undamped bodies
  info.m_linearSleepingThreshold = 0.0;
  info.m_angularSleepingThreshold = 0.0;
  const Eigen::Quaterniond q = initial.q_WB.normalized();
  info.m_startWorldTransform =
      btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), ToBt(initial.p_W_m));
  v.body = std::make_unique<btRigidBody>(info);
  v.body->setFlags(v.body->getFlags() | BT_ENABLE_GYROSCOPIC_FORCE_IMPLICIT_BODY);
  v.body->setActivationState(DISABLE_DEACTIVATION);
  v.body->setUserIndex(id);
  v.body->setLinearVelocity(ToBt(initial.v_W_mps));
  v.body->setAngularVelocity(ToBt(q.toRotationMatrix() * initial.omega_B_radps));
  const auto& positions = v.model->rotor_positions_B();
  for (int i = 0; i < kNumRotors; ++i) v.rotor_p_B[static_cast<size_t>(i)] = ToBt(positions[static_cast<size_t>(i)]);
  v.thrust_n = initial.rotor_thrust_n.value_or(RotorThrusts::Constant(v.model->hover_thrust_n() / kNumRotors));
  v.command_n = v.thrust_n;
  v.cell = impl_->CellForNewVehicle();
  Cell& cell = *impl_->cells[static_cast<std::size_t>(v.cell)];
  cell.world->addRigidBody(v.body.get());
  cell.members.push_back(id);
  v.in_world = true;
  v.radius_m = p.body.collision_half_extents_m.norm();
  // Every rotor at the largest of the rotors' own limits (rotors.list[j].max_thrust_n may exceed the common one).
  const double rotor_bound_n = std::max(v.model->rotor_max_thrust_n().cwiseAbs().maxCoeff(), std::abs(p.rotor.min_thrust_n));
  v.max_accel_mps2 = kNumRotors * rotor_bound_n / p.body.mass_kg + impl_->params.gravity_mps2;
  impl_->ReadState(v);
  // At rest in the initial state: the IMU reads the rotors' specific force.
  v.imu.specific_force_B_mps2 = Eigen::Vector3d(0, 0, v.thrust_n.sum() / p.body.mass_kg);
  v.imu.omega_B_radps = v.state.omega_B_radps;
  impl_->vehicles.push_back(std::move(v));
  return id;
}

TargetId World::AddTarget(const Target& target) {
  assert(target.Validate().ok());
  impl_->targets.push_back(target);
  impl_->target_points_W.push_back(target.PointsW());
  return static_cast<TargetId>(impl_->targets.size() - 1);
}

void World::SetRotorCommands(VehicleId id, const RotorThrusts& commands_n) { impl_->At(id).command_n = commands_n; }

MixResult World::SetWrenchCommand(VehicleId id, const Wrench& command) {
  VehicleData& v = impl_->At(id);
  MixResult r = v.model->mixer().Mix(command);
  v.command_n = r.commands_n;
  return r;
}

void World::Step() { impl_->Step(nullptr); }
void World::Step(const ParallelFor& parallel_for) { impl_->Step(&parallel_for); }
void World::PrepareStep() { impl_->MergeCellsThatMayTouch(); }
void World::StepCell(int cell) {
  if (cell < 0 || cell >= num_cells()) throw std::out_of_range("cell index out of range");
  impl_->StepCell(*impl_->cells[static_cast<std::size_t>(cell)]);
}
void World::FinishStep() { ++impl_->tick; }
int World::num_cells() const { return static_cast<int>(impl_->cells.size()); }
int World::cell_of(VehicleId id) const { return impl_->At(id).cell; }
int World::cell_size(int cell) const {
  if (cell < 0 || cell >= num_cells()) throw std::out_of_range("cell index out of range");
  return static_cast<int>(impl_->cells[static_cast<std::size_t>(cell)]->members.size());
}

const VehicleState& World::state(VehicleId id) const { return impl_->At(id).state; }
const ImuSample& World::imu(VehicleId id) const { return impl_->At(id).imu; }
const VehicleStatus& World::status(VehicleId id) const { return impl_->At(id).status; }
const RotorThrusts& World::rotor_thrusts_n(VehicleId id) const { return impl_->At(id).thrust_n; }
const RotorThrusts& World::rotor_commands_n(VehicleId id) const { return impl_->At(id).command_n; }
const VehicleModel& World::model(VehicleId id) const { return *impl_->At(id).model; }
const Target& World::target(TargetId id) const { return impl_->targets.at(static_cast<size_t>(id)); }
const std::vector<Eigen::Vector3d>& World::target_points_W(TargetId id) const {
  return impl_->target_points_W.at(static_cast<size_t>(id));
}
int World::num_vehicles() const { return static_cast<int>(impl_->vehicles.size()); }
int World::num_targets() const { return static_cast<int>(impl_->targets.size()); }
std::int64_t World::tick() const { return impl_->tick; }
double World::time_s() const { return static_cast<double>(impl_->tick) * impl_->params.control_period_s; }
const WorldParams& World::params() const { return impl_->params; }

}  // namespace servobench::physics
