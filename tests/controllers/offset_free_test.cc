// Offset-free MPC (docs/architecture.md, "No integral action"): the observer's poles are
// where the header says, its estimate converges to a constant disturbance,
// the target calculation is an exact steady state, and in closed loop a
// constant force is rejected with zero steady-state velocity error where
// the paper's MPC keeps an offset.
#include "servobench/controllers/offset_free.h"

#include <cmath>
#include <numbers>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "allocation_counter.h"
#include "servobench/controllers/mpc_qp.h"
#include "servobench/controllers/visual_servo_controller.h"
#include "result_value.h"

namespace servobench::controllers {
namespace {

struct BelievedSetup {
  QuadrotorParams params;
  ContinuousLinearModel continuous;
  DiscreteLinearModel model;
};

BelievedSetup MakeSetup() {
  BelievedSetup s;
  s.params.mass_kg = 1.73;
  s.params.inertia_kgm2 = {0.04, 0.04, 0.1};
  s.continuous = LinearizeAtHover(s.params);
  s.model = DiscretizeZoh(s.continuous.A_c, s.continuous.B_c, 0.01);
  return s;
}

TEST(OffsetFreeTest, ObserverPolesAreBothAtExpMinusHOverT) {
  const BelievedSetup s = MakeSetup();
  OffsetFreeOptions o;
  o.observer_time_constant_s = 0.4;
  const auto obs = testing::ValueOrFail(DisturbanceObserver::Create(s.continuous, s.model, o));
  ASSERT_TRUE(obs);
  const double h = 0.01;
  Eigen::Matrix2d F;
  F << 1, h, 0, 1;
  Eigen::Matrix2d ImLC;
  ImLC << 1 - obs->l1(), 0, -obs->l2(), 1;
  const Eigen::Matrix2d E = ImLC * F;
  // Characteristic polynomial z^2 - tr z + det = (z - p)^2.
  const double p = std::exp(-h / 0.4);
  EXPECT_NEAR(E.trace(), 2 * p, 1e-12);
  EXPECT_NEAR(E.determinant(), p * p, 1e-12);
  // G is the ZOH of a velocity disturbance: h I on the velocity, nothing elsewhere.
  EXPECT_TRUE(obs->disturbance_input().topRows<3>().isApprox(h * Eigen::Matrix3d::Identity(), 1e-12));
  EXPECT_LT(obs->disturbance_input().bottomRows<6>().norm(), 1e-15);
}

TEST(OffsetFreeTest, ObserverErrorFollowsItsAnalyticDecay) {
  // The plant is the believed model plus a constant d, driven by arbitrary
  // inputs: the estimate error must be (I - L C) F applied k times, exactly
  // (the observer is linear and the model is the plant).
  const BelievedSetup s = MakeSetup();
  OffsetFreeOptions o;
  o.observer_time_constant_s = 0.3;
  const auto obs = testing::ValueOrFail(DisturbanceObserver::Create(s.continuous, s.model, o));
  ASSERT_TRUE(obs);
  const Eigen::Vector3d d(0.25, -0.1, -0.29);  // ~3% thrust deficit on z, a breeze on x, y
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  State x = State::Zero();
  obs->Reset(x.head<3>());
  Eigen::Matrix2d ImLC;
  ImLC << 1 - obs->l1(), 0, -obs->l2(), 1;
  Eigen::Matrix2d F;
  F << 1, 0.01, 0, 1;
  Eigen::Matrix<double, 2, 3> e;  // rows: velocity error, disturbance error; per axis
  e.row(0).setZero();
  e.row(1) = d.transpose();
  for (int k = 0; k < 400; ++k) {
    Input du;
    du << 0.01 * n(rng), 0.01 * n(rng), 0.002 * n(rng), 0.3 * n(rng);
    const State x_next = s.model.A * x + s.model.B * du + obs->disturbance_input() * d;
    obs->Update(x, du, x_next.head<3>());
    x = x_next;
    e = ImLC * F * e;
    const Eigen::Vector3d d_err = d - obs->disturbance_mps2();
    ASSERT_LT((d_err.transpose() - e.row(1)).norm(), 1e-9) << k;
  }
  EXPECT_LT((obs->disturbance_mps2() - d).norm(), 1e-4);  // 4 s = 13 T
}

TEST(OffsetFreeTest, TargetIsAnExactSteadyStateOfTheDisturbedModel) {
  const BelievedSetup s = MakeSetup();
  const auto obs = testing::ValueOrFail(DisturbanceObserver::Create(s.continuous, s.model, OffsetFreeOptions{}));
  ASSERT_TRUE(obs);
  // Feed a constant velocity offset until d^ is what it is; then check the target.
  State x = State::Zero();
  obs->Reset(x.head<3>());
  const Eigen::Vector3d d(-0.3, 0.2, -0.4);
  for (int k = 0; k < 1000; ++k) {
    const State x_next = s.model.A * x + obs->disturbance_input() * d;
    obs->Update(x, Input::Zero(), x_next.head<3>());
    x = x_next;
  }
  const Eigen::Vector3d dh = obs->disturbance_mps2();
  const State& delta = obs->state_offset();
  const Input& u_s = obs->input_offset();
  const State residual = (s.model.A - MatrixA::Identity()) * delta + s.model.B * u_s + obs->disturbance_input() * dh;
  EXPECT_LT(residual.norm(), 1e-12);
  EXPECT_LT(u_s.head<3>().norm(), 1e-12);                    // no steady torque
  EXPECT_NEAR(u_s(3), -1.73 * dh.z(), 1e-9);                 // thrust cancels d_z
  EXPECT_NEAR(delta(4), -dh.x() / 9.81, 1e-9);               // pitch forward accelerates +x
  EXPECT_NEAR(delta(3), dh.y() / 9.81, 1e-9);                // roll right accelerates -y
  EXPECT_LT((delta.head<3>()).norm() + delta.tail<4>().norm(), 1e-15);
}

// A 0.3 m square 1.3 m ahead, seen from the goal: IBVS asks for v* = 0,
// so any steady velocity is the controller's offset.
std::vector<FeatureMeasurement> AtGoal() {
  Eigen::Matrix3d R_BC;
  R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  std::vector<FeatureMeasurement> out;
  for (const auto& [dy, dz] : std::vector<std::pair<double, double>>{{0.15, 0.15}, {-0.15, 0.15}, {-0.15, -0.15}, {0.15, -0.15}}) {
    const Eigen::Vector3d p_C = R_BC.transpose() * Eigen::Vector3d(1.3, dy, dz);
    FeatureMeasurement m;
    m.s = {p_C.x() / p_C.z(), p_C.y() / p_C.z()};
    m.depth_m = p_C.z();
    m.valid = true;
    out.push_back(m);
  }
  return out;
}

// Closed loop on the believed linear model plus a constant force (the
// thrust deficit of paper_real, m * 0.29 m/s^2 down, and a side force):
// returns the final velocity.
Eigen::Vector3d SteadyVelocity(VisualServoType type, int ticks, long* allocations = nullptr) {
  const BelievedSetup s = MakeSetup();
  VisualServoOptions o;
  o.type = type;
  o.believed = s.params;
  o.mount.R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  o.mpc.min_thrust_n = 0.0;
  o.mpc.max_thrust_to_weight = 2.0;
  auto c = testing::ValueOrFail(VisualServoController::Create(o));
  EXPECT_TRUE(c);
  const auto features = AtGoal();
  std::vector<FeatureGoal> goal;
  for (const auto& f : features) goal.push_back({f.s, f.depth_m});
  c->SetGoal(goal);
  const Eigen::Vector3d d(0.15, -0.1, -0.29);
  MatrixB E = MatrixB::Zero();
  E.topLeftCorner<3, 3>().setIdentity();
  const Eigen::Matrix<double, kNx, 3> G = DiscretizeZoh(s.continuous.A_c, E, 0.01).B.leftCols<3>();
  State x = State::Zero();
  long before = servobench::testing::HeapAllocations();
  for (int k = 0; k < ticks; ++k) {
    if (k == 1) before = servobench::testing::HeapAllocations();  // the first call may size buffers
    EstimateInput in;
    in.v_W_mps = x.head<3>();
    in.rpy_rad = x.segment<3>(3);
    in.omega_B_radps = x.tail<3>();
    const ControlOutput& out = c->Update(features, in);
    Input du = out.wrench;
    du(3) -= s.params.HoverThrustN();
    x = s.model.A * x + s.model.B * du + G * d;
  }
  if (allocations != nullptr) *allocations = servobench::testing::HeapAllocations() - before;
  return x.head<3>();
}

TEST(OffsetFreeTest, ConstantForceIsRejectedWithZeroSteadyStateVelocityError) {
  const Eigen::Vector3d plain = SteadyVelocity(VisualServoType::kIbvsMpc, 3000);
  const Eigen::Vector3d offset_free = SteadyVelocity(VisualServoType::kIbvsMpcOffsetFree, 3000);
  // The paper's MPC balances the force with a velocity error (no integral action).
  EXPECT_GT(plain.norm(), 1e-2);
  EXPECT_LT(offset_free.norm(), 1e-8);
}

TEST(OffsetFreeTest, UpdateAllocatesNothing) {
  // Run once to warm up, then count: the observer and target are fixed-size.
  long allocations = -1;
  SteadyVelocity(VisualServoType::kIbvsMpcOffsetFree, 5);
  const long probe = servobench::testing::HeapAllocations();
  auto* p = new std::vector<int>(3);
  delete p;
  ASSERT_GE(servobench::testing::HeapAllocations() - probe, 1);
  // Creation and the first Update may allocate; the helper counts the ticks after those.
  SteadyVelocity(VisualServoType::kIbvsMpcOffsetFree, 200, &allocations);
  EXPECT_EQ(allocations, 0);
}

TEST(OffsetFreeTest, EstimateFollowsTheHeadingFrameWhenTheHeldYawChanges) {
  // A new mission segment may hold another yaw; the disturbance is a world
  // force (e.g. the thrust deficit, a wind), so its estimate must turn with
  // the heading frame instead of being learnt again.
  const BelievedSetup s = MakeSetup();
  const auto obs = testing::ValueOrFail(DisturbanceObserver::Create(s.continuous, s.model, OffsetFreeOptions{}));
  ASSERT_TRUE(obs);
  State x = State::Zero();
  obs->Reset(x.head<3>());
  const Eigen::Vector3d d(0.3, -0.1, -0.29);
  for (int k = 0; k < 1000; ++k) {
    const State x_next = s.model.A * x + obs->disturbance_input() * d;
    obs->Update(x, Input::Zero(), x_next.head<3>());
    x = x_next;
  }
  const Eigen::Vector3d before = obs->disturbance_mps2();
  obs->RotateHeading(std::numbers::pi / 2);  // H turns +90 deg: old +x is new -y
  const Eigen::Vector3d after = obs->disturbance_mps2();
  EXPECT_NEAR(after.x(), before.y(), 1e-12);
  EXPECT_NEAR(after.y(), -before.x(), 1e-12);
  EXPECT_NEAR(after.z(), before.z(), 1e-12);
  // And the target follows: the tilt now cancels the rotated force.
  EXPECT_NEAR(obs->state_offset()(4), -after.x() / 9.81, 1e-9);
  EXPECT_NEAR(obs->state_offset()(3), after.y() / 9.81, 1e-9);
}

TEST(OffsetFreeTest, InvalidOptionsNameTheField) {
  OffsetFreeOptions o;
  o.observer_time_constant_s = 0.01;
  EXPECT_EQ(o.Validate(0.01).error().message,
            "offset_free.observer_time_constant_s: must be in [2 h = 0.02, 100] s, got 0.01");
  o = OffsetFreeOptions{};
  o.max_disturbance_mps2 = 0;
  EXPECT_EQ(o.Validate(0.01).error().message, "offset_free.max_disturbance_mps2: must be in (0, 20], got 0");
  const BelievedSetup s = MakeSetup();
  o = OffsetFreeOptions{};
  o.observer_time_constant_s = -1;
  const auto refused = DisturbanceObserver::Create(s.continuous, s.model, o);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message.rfind("offset_free.observer_time_constant_s", 0), 0u);
}

}  // namespace
}  // namespace servobench::controllers
