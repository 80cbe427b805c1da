// World: the rigid-body truth every controller is judged against. Each test
// compares Bullet's trajectory with an analytic solution (or an independent
// integrator), never with the simulator itself.
#include "servobench/physics/world.h"

#include <atomic>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "servobench/physics/attitude.h"

namespace servobench::physics {
namespace {

constexpr double kG = kStandardGravityMps2;

WorldParams NoGround() {
  WorldParams p;
  p.ground_enabled = false;
  return p;
}

VehicleParams NoLag() {
  VehicleParams p;
  p.rotor.time_constant_s = 0.0;
  return p;
}

InitialState At(double x, double y, double z, RotorThrusts thrust) {
  InitialState s;
  s.p_W_m = {x, y, z};
  s.rotor_thrust_n = thrust;
  return s;
}

TEST(WorldTest, FreeFallVelocityIsExactAndPositionWithinEulerBound) {
  // With no thrust the body must fall with v = -g t; semi-implicit Euler puts
  // the position g h t / 2 below the parabola (z_k = z0 - g h^2 k(k+1)/2).
  World world(NoGround());
  const VehicleId id = world.AddVehicle(NoLag(), At(0, 0, 100, RotorThrusts::Zero()));
  world.SetRotorCommands(id, RotorThrusts::Zero());
  const double h = world.params().physics_step_s;
  for (int k = 0; k < 100; ++k) world.Step();
  const double t = world.time_s();
  ASSERT_NEAR(t, 1.0, 1e-12);
  const VehicleState& s = world.state(id);
  EXPECT_NEAR(s.v_W_mps.z(), -kG * t, 1e-9);
  EXPECT_NEAR(s.v_W_mps.head<2>().norm(), 0.0, 1e-12);
  const double parabola = 100.0 - 0.5 * kG * t * t;
  EXPECT_LE(std::abs(s.p_W_m.z() - parabola), 0.5 * kG * h * t + 1e-9);
  EXPECT_LT(s.p_W_m.z(), parabola);  // symplectic Euler falls slightly faster
  // IMU in free fall reads zero specific force.
  EXPECT_LT(world.imu(id).specific_force_B_mps2.norm(), 1e-9);
}

TEST(WorldTest, HoverAtExactWeightHoldsAltitudeWithin1mmOver5s) {
  // Total thrust m g, balanced rotors: the equilibrium the MPC linearises about.
  World world(NoGround());
  VehicleParams p;  // default lag: rotors start at hover and are commanded hover
  const double f = p.body.mass_kg * kG / 4.0;
  const VehicleId id = world.AddVehicle(p, At(0, 0, 2.0, RotorThrusts::Constant(f)));
  world.SetRotorCommands(id, RotorThrusts::Constant(f));
  for (int k = 0; k < 500; ++k) {
    world.Step();
    ASSERT_LT((world.state(id).p_W_m - Eigen::Vector3d(0, 0, 2.0)).norm(), 1e-3) << "t = " << world.time_s();
  }
  EXPECT_LT(world.state(id).omega_B_radps.norm(), 1e-9);
  // The IMU of a hovering vehicle reads +g along body z.
  EXPECT_NEAR(world.imu(id).specific_force_B_mps2.z(), kG, 1e-9);
}

TEST(WorldTest, ConstantRollTorqueGivesAngularAccelerationTauOverMx) {
  // + layout: rotors 1 (left) and 0 (right) differ by 2 d, so tau_x = 2 a_l d by
  // geometry; about a principal axis omega x M omega = 0, so w_x = tau / M_x t.
  World world(NoGround());
  VehicleParams p = NoLag();
  p.rotor_geometry.layout = RotorLayout::kPlus;
  const double f = p.body.mass_kg * kG / 4.0, d = 0.1;
  const RotorThrusts cmd(f - d, f + d, f, f);
  const VehicleId id = world.AddVehicle(p, At(0, 0, 50, cmd));
  world.SetRotorCommands(id, cmd);
  for (int k = 0; k < 30; ++k) world.Step();
  const double tau = 2.0 * p.rotor_geometry.arm_length_m * d;
  const double t = world.time_s();
  const Eigen::Vector3d w = world.state(id).omega_B_radps;
  EXPECT_NEAR(w.x(), tau / p.body.inertia_kgm2.x() * t, 1e-9);
  EXPECT_NEAR(w.y(), 0.0, 1e-12);
  EXPECT_NEAR(w.z(), 0.0, 1e-12);
  // Roll angle: semi-implicit Euler gives alpha h^2 k(k+1)/2 vs alpha t^2/2.
  const double alpha = tau / p.body.inertia_kgm2.x();
  EXPECT_NEAR(world.state(id).EulerRpy().x(), 0.5 * alpha * t * t, 0.5 * alpha * 0.001 * t + 1e-9);
}

TEST(WorldTest, RollTorqueThroughMixerMatchesTauOverMxOnXLayout) {
  // Same property through the mixer: the wrench command is what the body feels.
  World world(NoGround());
  const VehicleParams p = NoLag();
  const VehicleId id = world.AddVehicle(p, At(0, 0, 50, RotorThrusts::Zero()));
  const double tau = 0.05;
  const MixResult r = world.SetWrenchCommand(id, Wrench(tau, 0, 0, p.body.mass_kg * kG));
  ASSERT_FALSE(r.saturated());
  for (int k = 0; k < 20; ++k) world.Step();
  const Eigen::Vector3d w = world.state(id).omega_B_radps;
  EXPECT_NEAR(w.x(), tau / p.body.inertia_kgm2.x() * world.time_s(), 1e-9);
  EXPECT_NEAR(w.y(), 0.0, 1e-9);
  EXPECT_NEAR(w.z(), 0.0, 1e-9);
}

TEST(WorldTest, ListedRotorPushesWithItsOwnLeverArmAndSpin) {
  // A listed (Iris-type) frame: one rotor above the others gives the torque
  // p x [0 0 df] + [0 0 sigma c df] of that rotor's position and spin,
  // computed here by hand, not through the allocation matrix. Equal
  // moments of inertia keep omega x M omega at zero for the first steps' check.
  World world(NoGround());
  VehicleParams p = NoLag();
  p.body.inertia_kgm2 = Eigen::Vector3d(0.03, 0.03, 0.05);
  p.rotor_geometry.layout = RotorLayout::kList;
  p.rotor_geometry.positions_m = {Eigen::Vector3d(0.13, -0.22, 0.02), Eigen::Vector3d(-0.13, 0.20, 0.02),
                                  Eigen::Vector3d(0.13, 0.22, 0.02), Eigen::Vector3d(-0.13, -0.20, 0.02)};
  p.rotor_geometry.spin = {-1.0, -1.0, 1.0, 1.0};
  p.rotor_geometry.yaw_moment_per_thrust_m = 0.05;
  p.mixer.geometry = p.rotor_geometry;
  const double f = p.body.mass_kg * kG / 4.0, d = 0.05;
  const RotorThrusts cmd(f, f + d, f, f);  // rotor 1: rear-left, CCW
  const VehicleId id = world.AddVehicle(p, At(0, 0, 50, cmd));
  world.SetRotorCommands(id, cmd);
  world.Step();
  const Eigen::Vector3d tau(0.20 * d, 0.13 * d, -0.05 * d);  // [p_y df, -p_x df, sigma c df]
  const Eigen::Vector3d w = world.state(id).omega_B_radps;
  const Eigen::Vector3d expected = tau.cwiseQuotient(p.body.inertia_kgm2) * world.time_s();
  EXPECT_LT((w - expected).norm(), 1e-6 * expected.norm()) << w.transpose() << " vs " << expected.transpose();
}

TEST(WorldTest, HoverWithUnequalRotorYawMomentsYawsAsSumOfSigmaCiFi) {
  // Per-rotor c_i (PX4's CA_ROTOR{i}_KM differ between propellers): equal
  // thrusts on the X frame written as a list give no roll or pitch torque,
  // and the yaw reaction sum_i sigma_i c_i f must spin the body up at
  // tau_z / Izz (pure z spin: omega x M omega = 0), computed here by hand.
  World world(NoGround());
  VehicleParams p = NoLag();
  const std::array<double, 4> c = {0.05, 0.03, 0.04, 0.045};
  p.rotor_geometry.layout = RotorLayout::kList;
  const double d = 0.25 / std::sqrt(2.0);
  p.rotor_geometry.positions_m = {Eigen::Vector3d(d, -d, 0), Eigen::Vector3d(-d, d, 0), Eigen::Vector3d(d, d, 0),
                                  Eigen::Vector3d(-d, -d, 0)};
  p.rotor_geometry.spin = {-1.0, -1.0, 1.0, 1.0};
  for (std::size_t i = 0; i < 4; ++i) p.rotor_geometry.rotor_yaw_moment_per_thrust_m[i] = c[i];
  p.mixer.geometry = p.rotor_geometry;
  const double f = p.body.mass_kg * kG / 4.0;
  const VehicleId id = world.AddVehicle(p, At(0, 0, 50, RotorThrusts::Constant(f)));
  world.SetRotorCommands(id, RotorThrusts::Constant(f));
  for (int k = 0; k < 50; ++k) world.Step();
  const double tau_z = (-c[0] - c[1] + c[2] + c[3]) * f;  // +0.005 f N m
  const Eigen::Vector3d w = world.state(id).omega_B_radps;
  const double expected = tau_z / p.body.inertia_kgm2.z() * world.time_s();
  EXPECT_NEAR(w.z(), expected, 1e-6 * std::abs(expected));
  EXPECT_LT(w.head<2>().norm(), 1e-9);
  EXPECT_NEAR(world.state(id).p_W_m.z(), 50.0, 1e-6);  // still hovering
}

TEST(WorldTest, RotorWithItsOwnLimitSaturatesThere) {
  // A listed rotor's own max_thrust_n clamps that rotor alone: the other
  // three keep the common limit.
  World world(NoGround());
  VehicleParams p = NoLag();
  p.rotor_geometry.layout = RotorLayout::kList;
  const double d = 0.25 / std::sqrt(2.0);
  p.rotor_geometry.positions_m = {Eigen::Vector3d(d, -d, 0), Eigen::Vector3d(-d, d, 0), Eigen::Vector3d(d, d, 0),
                                  Eigen::Vector3d(-d, -d, 0)};
  p.rotor_geometry.rotor_max_thrust_n[2] = 6.0;
  p.mixer.geometry = p.rotor_geometry;
  const VehicleId id = world.AddVehicle(p, At(0, 0, 50, RotorThrusts::Constant(4.0)));
  world.SetRotorCommands(id, RotorThrusts::Constant(8.0));
  world.Step();
  const RotorThrusts f = world.rotor_thrusts_n(id);
  EXPECT_EQ(f[2], 6.0);
  EXPECT_EQ(f[0], 8.0);
  EXPECT_EQ(f[3], 8.0);
}

// Torque-free Euler equations M w_dot = -w x M w, integrated with RK4 (independent of Bullet).
Eigen::Vector3d EulerRk4(const Eigen::Vector3d& M, Eigen::Vector3d w, double t_end, double dt) {
  auto f = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d {
    return -(x.cross(M.cwiseProduct(x))).cwiseQuotient(M);
  };
  const int n = static_cast<int>(std::lround(t_end / dt));
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d k1 = f(w), k2 = f(w + 0.5 * dt * k1), k3 = f(w + 0.5 * dt * k2), k4 = f(w + dt * k3);
    w += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return w;
}

TEST(WorldTest, SpinAboutNonPrincipalAxisFollowsEulerEquations) {
  // The gyroscopic term must be on and correct: an off-axis spin precesses.
  // Bullet's implicit gyroscopic step is first order in h, so the tolerance is
  // relative to |w|: 0.3% over 2 s at 1 kHz for this 3.3 rad/s spin (measured
  // 0.064%; RK4 at 1e-5 s is exact to ~1e-12 here, so the error is Bullet's).
  World world(NoGround());
  const VehicleParams p = NoLag();
  InitialState init = At(0, 0, 100, RotorThrusts::Zero());
  init.omega_B_radps = {3.0, 0.4, 1.0};
  const VehicleId id = world.AddVehicle(p, init);
  world.SetRotorCommands(id, RotorThrusts::Zero());
  const Eigen::Vector3d M = p.body.inertia_kgm2;
  double max_rel_err = 0.0;
  for (int k = 1; k <= 200; ++k) {
    world.Step();
    if (k % 20 != 0) continue;
    const Eigen::Vector3d ref = EulerRk4(M, init.omega_B_radps, world.time_s(), 1e-5);
    const double err = (world.state(id).omega_B_radps - ref).norm() / ref.norm();
    max_rel_err = std::max(max_rel_err, err);
  }
  EXPECT_LT(max_rel_err, 3e-3);
  // And the precession is real: the rate differs from its initial value by much more.
  EXPECT_GT((EulerRk4(M, init.omega_B_radps, 2.0, 1e-5) - init.omega_B_radps).norm(), 0.5);
}

TEST(WorldTest, ThrustScaleErrorAcceleratesByScaleMinusOneTimesG) {
  // The paper's force-to-thrust error: hover commands with true scale s give a_z = (s - 1) g.
  World world(NoGround());
  VehicleParams p = NoLag();
  p.rotor.thrust_scale = 1.02;
  const double f = p.body.mass_kg * kG / 4.0;
  const VehicleId id = world.AddVehicle(p, At(0, 0, 10, RotorThrusts::Constant(f)));
  world.SetRotorCommands(id, RotorThrusts::Constant(f));
  for (int k = 0; k < 100; ++k) world.Step();
  EXPECT_NEAR(world.state(id).v_W_mps.z(), 0.02 * kG * world.time_s(), 1e-9);
  EXPECT_NEAR(world.imu(id).specific_force_B_mps2.z(), 1.02 * kG, 1e-9);
}

TEST(WorldTest, RotorLagInWorldMatchesExponential) {
  World world(NoGround());
  VehicleParams p;
  p.rotor.time_constant_s = 0.05;
  const VehicleId id = world.AddVehicle(p, At(0, 0, 10, RotorThrusts::Zero()));
  world.SetRotorCommands(id, RotorThrusts::Constant(4.0));
  for (int k = 0; k < 10; ++k) {
    world.Step();
    EXPECT_NEAR(world.rotor_thrusts_n(id)[2], 4.0 * (1 - std::exp(-world.time_s() / 0.05)), 1e-12);
  }
}

TEST(WorldTest, LinearDragDecaysVelocityExponentially) {
  // m v_dot = -c v: v(t) = v0 exp(-c t / m); Euler's error is O(c h / m) relative.
  World world(NoGround());
  VehicleParams p = NoLag();
  p.body.linear_drag_ns_per_m = 0.3;
  const double f = p.body.mass_kg * kG / 4.0;
  InitialState init = At(0, 0, 10, RotorThrusts::Constant(f));
  init.v_W_mps = {2.0, 0, 0};
  const VehicleId id = world.AddVehicle(p, init);
  world.SetRotorCommands(id, RotorThrusts::Constant(f));
  for (int k = 0; k < 200; ++k) world.Step();
  const double expected = 2.0 * std::exp(-0.3 * world.time_s() / p.body.mass_kg);
  EXPECT_NEAR(world.state(id).v_W_mps.x(), expected, 1e-3 * expected);
}

TEST(WorldTest, TiltedHoverImuReadsThrustAlongBodyZ) {
  // The accelerometer sees only non-gravitational force: T / m along z_B, whatever the attitude.
  World world(NoGround());
  const VehicleParams p = NoLag();
  const double f = p.body.mass_kg * kG / 4.0;
  InitialState init = At(0, 0, 10, RotorThrusts::Constant(f));
  init.q_WB = QuaternionFromEulerZyx({0.2, -0.1, 0.5});
  const VehicleId id = world.AddVehicle(p, init);
  world.SetRotorCommands(id, RotorThrusts::Constant(f));
  world.Step();
  EXPECT_LT((world.imu(id).specific_force_B_mps2 - Eigen::Vector3d(0, 0, kG)).norm(), 1e-9);
}

TEST(WorldTest, GroundContactCrashesOnlyThatVehicle) {
  // A crash ends one vehicle's flight, not the episode.
  World world(WorldParams{});
  const VehicleParams p = NoLag();
  const double f = p.body.mass_kg * kG / 4.0;
  const VehicleId falling = world.AddVehicle(p, At(0, 0, 0.5, RotorThrusts::Zero()));
  const VehicleId hovering = world.AddVehicle(p, At(5, 0, 1.0, RotorThrusts::Constant(f)));
  world.SetRotorCommands(falling, RotorThrusts::Zero());
  world.SetRotorCommands(hovering, RotorThrusts::Constant(f));
  for (int k = 0; k < 100; ++k) world.Step();
  const VehicleStatus& s = world.status(falling);
  ASSERT_EQ(s.status, FlightStatus::kCrashed);
  EXPECT_EQ(s.cause, "ground contact");
  // The box bottom (half height 0.05 m) reaches z = 0 after sqrt(2 (0.5 - 0.05) / g).
  const double t_hit = std::sqrt(2.0 * (0.5 - p.body.collision_half_extents_m.z()) / kG);
  EXPECT_NEAR(s.crash_time_s, t_hit, 0.005);
  EXPECT_EQ(world.state(falling).v_W_mps, Eigen::Vector3d::Zero());
  EXPECT_EQ(world.status(hovering).status, FlightStatus::kFlying);
  EXPECT_NEAR(world.state(hovering).p_W_m.z(), 1.0, 1e-3);
}

TEST(WorldTest, VehiclesCollidingCrashBothAndNameEachOther) {
  World world(NoGround());
  const VehicleParams p = NoLag();
  const double f = p.body.mass_kg * kG / 4.0;
  InitialState a = At(0, 0, 5, RotorThrusts::Constant(f)), b = At(1.0, 0, 5, RotorThrusts::Constant(f));
  a.v_W_mps = {1, 0, 0};
  b.v_W_mps = {-1, 0, 0};
  const VehicleId ia = world.AddVehicle(p, a), ib = world.AddVehicle(p, b);
  const VehicleId bystander = world.AddVehicle(p, At(0, 5, 5, RotorThrusts::Constant(f)));
  for (VehicleId id : {ia, ib, bystander}) world.SetRotorCommands(id, RotorThrusts::Constant(f));
  for (int k = 0; k < 50; ++k) world.Step();
  // Gap 1.0 - 2 * 0.2 m closes at 2 m/s: contact at 0.3 s.
  ASSERT_EQ(world.status(ia).status, FlightStatus::kCrashed);
  ASSERT_EQ(world.status(ib).status, FlightStatus::kCrashed);
  EXPECT_EQ(world.status(ia).cause, "collision with vehicle 1");
  EXPECT_EQ(world.status(ib).cause, "collision with vehicle 0");
  EXPECT_NEAR(world.status(ia).crash_time_s, 0.3, 0.005);
  EXPECT_EQ(world.status(bystander).status, FlightStatus::kFlying);
}

// Vehicle 0 lives in the first cell (16 vehicles), vehicle 16 in the
// second; they fly at each other. The cells merge before the contact, which
// is found and reported as in one Bullet world.
TEST(WorldTest, VehiclesOfDifferentCellsCollideAndNameEachOther) {
  World world(NoGround());
  const VehicleParams p = NoLag();
  const double f = p.body.mass_kg * kG / 4.0;
  InitialState a = At(0, 0, 5, RotorThrusts::Constant(f));
  a.v_W_mps = {1, 0, 0};
  world.AddVehicle(p, a);
  for (int i = 1; i < 16; ++i) world.AddVehicle(p, At(0, 10.0 * i, 5, RotorThrusts::Constant(f)));
  InitialState b = At(1.0, 0, 5, RotorThrusts::Constant(f));
  b.v_W_mps = {-1, 0, 0};
  const VehicleId ib = world.AddVehicle(p, b);
  const VehicleId far = world.AddVehicle(p, At(100, 0, 5, RotorThrusts::Constant(f)));
  ASSERT_EQ(world.num_cells(), 2);
  for (VehicleId id = 0; id < world.num_vehicles(); ++id) world.SetRotorCommands(id, RotorThrusts::Constant(f));
  world.Step();
  EXPECT_EQ(world.num_cells(), 2);  // 1 m apart, closing at 2 m/s: not yet within reach
  for (int k = 1; k < 50; ++k) world.Step();
  EXPECT_EQ(world.num_cells(), 1);
  ASSERT_EQ(world.status(0).status, FlightStatus::kCrashed);
  ASSERT_EQ(world.status(ib).status, FlightStatus::kCrashed);
  EXPECT_EQ(world.status(0).cause, "collision with vehicle 16");
  EXPECT_EQ(world.status(ib).cause, "collision with vehicle 0");
  EXPECT_NEAR(world.status(0).crash_time_s, 0.3, 0.005);  // gap 0.6 m closing at 2 m/s
  EXPECT_EQ(world.status(far).status, FlightStatus::kFlying);
  EXPECT_EQ(world.status(1).status, FlightStatus::kFlying);
}

// 20 vehicles in two cells whose x order changes every few periods, two of
// them (0 in cell 0 at x = 0, +1.5 m/s, and 16 in cell 1) closing at 3 m/s:
// the cells merge and both crash. For the tests of World's stepping in parts.
std::unique_ptr<World> TwoCrossingCells() {
  auto world = std::make_unique<World>(NoGround());
  const VehicleParams p = NoLag();
  const double f = p.body.mass_kg * kG / 4.0;
  for (int i = 0; i < 20; ++i) {
    InitialState init = At(0.2 * i, i == 16 ? 0.0 : 3.0 * i, 5, RotorThrusts::Constant(f));
    init.v_W_mps = {i % 2 == 0 ? 1.5 : -1.5, 0, 0};
    if (i == 16) {
      init.p_W_m.x() = 1.2;
      init.v_W_mps.x() = -1.5;
    }
    world->AddVehicle(p, init);
  }
  return world;
}

// Vehicle id's small wrench at period k in TwoCrossingCells.
Wrench CrossingWrench(VehicleId id, int k) {
  const double phase = 0.05 * k + id;
  return Wrench(0.002 * std::sin(phase), 0.002 * std::cos(phase), 0.0, NoLag().body.mass_kg * kG);
}

// Every vehicle's state and status equal, bit for bit.
void ExpectSameVehicles(const World& whole, const World& parts) {
  ASSERT_EQ(whole.num_vehicles(), parts.num_vehicles());
  for (VehicleId id = 0; id < whole.num_vehicles(); ++id) {
    const VehicleState& a = whole.state(id);
    const VehicleState& b = parts.state(id);
    ASSERT_EQ(a.p_W_m, b.p_W_m) << id;
    ASSERT_EQ(a.v_W_mps, b.v_W_mps) << id;
    ASSERT_EQ(a.q_WB.coeffs(), b.q_WB.coeffs()) << id;
    ASSERT_EQ(a.omega_B_radps, b.omega_B_radps) << id;
    ASSERT_EQ(whole.status(id).status, parts.status(id).status) << id;
    ASSERT_EQ(whole.status(id).crash_time_s, parts.status(id).crash_time_s) << id;
  }
}

// 40 vehicles in three cells: stepping the cells on threads, in reverse
// order, gives the serial states bit for bit.
TEST(WorldTest, CellsSteppedConcurrentlyGiveTheSerialStates) {
  auto make = [] {
    auto world = std::make_unique<World>(WorldParams{});
    for (int i = 0; i < 40; ++i) {
      InitialState init;
      init.p_W_m = {3.0 * (i % 8), 3.0 * (i / 8), 1.0 + 0.01 * i};
      init.omega_B_radps = {0.01 * i, -0.05, 0.02};
      world->AddVehicle(VehicleParams{}, init);
    }
    return world;
  };
  auto serial = make();
  auto threaded = make();
  ASSERT_EQ(serial->num_cells(), 3);
  const ParallelFor on_threads = [](int count, const std::function<void(int)>& task) {
    std::vector<std::thread> threads;
    for (int i = count - 1; i >= 0; --i) threads.emplace_back(task, i);
    for (auto& t : threads) t.join();
  };
  for (int k = 0; k < 100; ++k) {
    for (World* w : {serial.get(), threaded.get()}) {
      for (VehicleId id = 0; id < w->num_vehicles(); ++id) {
        const double phase = 0.05 * k + id;
        w->SetWrenchCommand(id, Wrench(0.02 * std::sin(phase), 0.02 * std::cos(phase), 0.0, 1.5 * kG));
      }
    }
    serial->Step();
    threaded->Step(on_threads);
  }
  for (VehicleId id = 0; id < 40; ++id) {
    const VehicleState& a = serial->state(id);
    const VehicleState& b = threaded->state(id);
    ASSERT_EQ(a.p_W_m, b.p_W_m) << id;
    ASSERT_EQ(a.v_W_mps, b.v_W_mps) << id;
    ASSERT_EQ(a.q_WB.coeffs(), b.q_WB.coeffs()) << id;
    ASSERT_EQ(a.omega_B_radps, b.omega_B_radps) << id;
    ASSERT_EQ(serial->imu(id).specific_force_B_mps2, threaded->imu(id).specific_force_B_mps2) << id;
  }
  EXPECT_EQ(serial->status(39).status, FlightStatus::kFlying);
  EXPECT_EQ(serial->num_cells(), 3);  // 3 m apart: no merge
}

// Step() in parts, as the episode runner schedules them: the merge sweep
// (PrepareStep) on one thread while another sets every vehicle's wrench,
// then the cells in reverse order on threads, then FinishStep. 20 vehicles
// in two cells whose x order changes every few periods (the sweep's
// insertion sort repairs it), and two of them, of different cells, on a
// collision course (the cells merge, both crash): the states, statuses and
// cells equal Step()'s bit for bit.
TEST(WorldTest, StepInPartsWithWrenchesSetDuringTheMergeEqualsStep) {
  auto whole = TwoCrossingCells();
  auto parts = TwoCrossingCells();
  ASSERT_EQ(whole->num_cells(), 2);
  for (int k = 0; k < 60; ++k) {
    for (VehicleId id = 0; id < whole->num_vehicles(); ++id) whole->SetWrenchCommand(id, CrossingWrench(id, k));
    whole->Step();
    std::thread merge([&] { parts->PrepareStep(); });
    for (VehicleId id = 0; id < parts->num_vehicles(); ++id) parts->SetWrenchCommand(id, CrossingWrench(id, k));
    merge.join();
    std::vector<std::thread> cells;
    for (int c = parts->num_cells() - 1; c >= 0; --c) cells.emplace_back([&parts, c] { parts->StepCell(c); });
    for (auto& t : cells) t.join();
    parts->FinishStep();
    ASSERT_EQ(whole->num_cells(), parts->num_cells()) << k;
  }
  EXPECT_EQ(parts->tick(), 60);
  EXPECT_EQ(whole->num_cells(), 1);
  EXPECT_EQ(whole->status(0).cause, "collision with vehicle 16");
  ExpectSameVehicles(*whole, *parts);
  if (::testing::Test::HasFatalFailure()) return;
  EXPECT_EQ(whole->status(16).status, FlightStatus::kCrashed);
  EXPECT_EQ(whole->status(19).status, FlightStatus::kFlying);
}

// The episode runner's pipelined tick: after PrepareStep, two threads
// command the vehicles (alternating ids) and whichever commands the last
// vehicle of a cell (a countdown from cell_size, by cell_of) steps that
// cell at once, while the other thread is still commanding vehicles of
// other cells. The same 20 vehicles as above (two cells that merge, a
// collision across them): states, statuses and cells equal Step()'s bit
// for bit, and cell_of / cell_size describe a partition of the vehicles.
TEST(WorldTest, CellSteppedOnceItsVehiclesAreCommandedEqualsStep) {
  auto whole = TwoCrossingCells();
  auto parts = TwoCrossingCells();
  for (int k = 0; k < 60; ++k) {
    for (VehicleId id = 0; id < whole->num_vehicles(); ++id) whole->SetWrenchCommand(id, CrossingWrench(id, k));
    whole->Step();
    parts->PrepareStep();
    const int cells = parts->num_cells();
    std::vector<std::atomic<int>> remaining(static_cast<std::size_t>(cells));
    int total = 0;
    for (int c = 0; c < cells; ++c) {
      remaining[static_cast<std::size_t>(c)] = parts->cell_size(c);
      total += parts->cell_size(c);
    }
    ASSERT_EQ(total, parts->num_vehicles()) << k;
    auto command = [&](int first) {
      for (VehicleId id = first; id < parts->num_vehicles(); id += 2) {
        parts->SetWrenchCommand(id, CrossingWrench(id, k));
        const int c = parts->cell_of(id);
        ASSERT_GE(c, 0);
        ASSERT_LT(c, cells);
        if (remaining[static_cast<std::size_t>(c)].fetch_sub(1, std::memory_order_acq_rel) == 1) parts->StepCell(c);
      }
    };
    std::thread odd(command, 1);
    command(0);
    odd.join();
    parts->FinishStep();
    ASSERT_EQ(whole->num_cells(), parts->num_cells()) << k;
  }
  EXPECT_EQ(parts->num_cells(), 1);
  EXPECT_EQ(parts->cell_of(0), parts->cell_of(16));
  ExpectSameVehicles(*whole, *parts);
  if (::testing::Test::HasFatalFailure()) return;
  EXPECT_EQ(parts->status(16).status, FlightStatus::kCrashed);
  EXPECT_THROW((void)parts->cell_size(1), std::out_of_range);
}

// Runs a fixed scenario and returns every state bit.
std::vector<double> RunScenario(World& world) {
  std::vector<double> out;
  for (int k = 0; k < 300; ++k) {
    for (VehicleId id = 0; id < world.num_vehicles(); ++id) {
      const double phase = 0.05 * k + id;
      world.SetWrenchCommand(id, Wrench(0.02 * std::sin(phase), 0.02 * std::cos(phase), 0.001 * id,
                                        1.5 * kG * (1.0 + 0.01 * std::sin(0.3 * phase))));
    }
    world.Step();
  }
  for (VehicleId id = 0; id < world.num_vehicles(); ++id) {
    const VehicleState& s = world.state(id);
    for (double v : {s.p_W_m.x(), s.p_W_m.y(), s.p_W_m.z(), s.v_W_mps.x(), s.v_W_mps.y(), s.v_W_mps.z(),
                     s.q_WB.w(), s.q_WB.x(), s.q_WB.y(), s.q_WB.z(), s.omega_B_radps.x(), s.omega_B_radps.y(),
                     s.omega_B_radps.z()})
      out.push_back(v);
  }
  return out;
}

std::unique_ptr<World> MakeScenarioWorld() {
  auto world = std::make_unique<World>(WorldParams{});
  for (int i = 0; i < 3; ++i) {
    InitialState init;
    init.p_W_m = {1.5 * i, 0.3 * i, 1.0 + 0.2 * i};
    init.omega_B_radps = {0.1 * i, -0.05, 0.02};
    world->AddVehicle(VehicleParams{}, init);
  }
  return world;
}

TEST(WorldTest, SameInputsGiveBitIdenticalTrajectoriesWhateverOtherWorldsExist) {
  // Monte Carlo trials must be reproducible from their seed alone.
  auto first = MakeScenarioWorld();
  const std::vector<double> a = RunScenario(*first);
  // A second world created while the first still lives, with an unrelated world stepped in between.
  World unrelated(WorldParams{});
  unrelated.AddVehicle(VehicleParams{}, InitialState{});
  for (int k = 0; k < 37; ++k) unrelated.Step();
  auto second = MakeScenarioWorld();
  const std::vector<double> b = RunScenario(*second);
  first.reset();
  auto third = MakeScenarioWorld();
  const std::vector<double> c = RunScenario(*third);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(a.data(), c.data(), a.size() * sizeof(double)));
}

TEST(WorldTest, TimeIsTickTimesControlPeriod) {
  World world(WorldParams{});
  for (int k = 0; k < 1000; ++k) world.Step();
  EXPECT_EQ(world.tick(), 1000);
  EXPECT_DOUBLE_EQ(world.time_s(), 1000 * 0.01);
}

}  // namespace
}  // namespace servobench::physics
