// Rotor actuator: the lag and the true thrust mapping are where the simulated
// vehicle departs from what the controller believes (paper Sec. IV-B).
#include "result_value.h"
#include "servobench/physics/rotor.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "servobench/physics/vehicle.h"

using servobench::testing::IsOk;
using servobench::testing::ErrorText;

namespace servobench::physics {
namespace {

TEST(RotorTest, LagStepResponseMatchesExponential) {
  // A first-order lag answers a step with f(t) = f_tgt (1 - exp(-t / T)).
  VehicleParams p;
  p.rotor.time_constant_s = 0.02;
  const double h = 0.001;
  const VehicleModel model(p, h);
  RotorThrusts thrust = RotorThrusts::Zero();
  const RotorThrusts command = RotorThrusts::Constant(5.0);
  for (int k = 1; k <= 200; ++k) {
    model.StepRotors(command, thrust);
    const double expected = 5.0 * (1.0 - std::exp(-k * h / 0.02));
    ASSERT_NEAR(thrust[0], expected, 1e-12) << "step " << k;
  }
}

TEST(RotorTest, ZeroTimeConstantIsInstantaneous) {
  VehicleParams p;
  p.rotor.time_constant_s = 0.0;
  const VehicleModel model(p, 0.001);
  RotorThrusts thrust = RotorThrusts::Zero();
  model.StepRotors(RotorThrusts(1, 2, 3, 4), thrust);
  EXPECT_EQ(thrust, RotorThrusts(1, 2, 3, 4));
}

TEST(RotorTest, SeparateUpAndDownTimeConstantsMatchTheirExponentials) {
  // Gazebo's motor model spins up faster than it spins down (12.5 ms vs 25 ms):
  // a step up follows exp(-t / T_up), the step back down exp(-t / T_down).
  VehicleParams p;
  p.rotor.time_constant_up_s = 0.0125;
  p.rotor.time_constant_down_s = 0.025;
  const double h = 0.001;
  const VehicleModel model(p, h);
  RotorThrusts thrust = RotorThrusts::Zero();
  for (int k = 1; k <= 100; ++k) {
    model.StepRotors(RotorThrusts::Constant(6.0), thrust);
    ASSERT_NEAR(thrust[0], 6.0 * (1.0 - std::exp(-k * h / 0.0125)), 1e-12) << "up, step " << k;
  }
  const double top = thrust[0];
  for (int k = 1; k <= 100; ++k) {
    model.StepRotors(RotorThrusts::Constant(2.0), thrust);
    ASSERT_NEAR(thrust[0], 2.0 + (top - 2.0) * std::exp(-k * h / 0.025), 1e-12) << "down, step " << k;
  }
}

TEST(RotorTest, SpeedLagMakesThrustTheSquareOfAnExponentialInSpeed) {
  // Lag on rotor speed w, thrust k_f w^2: from rest w(t) = w_tgt (1 - exp(-t / T_up)),
  // so f(t) = f_tgt (1 - exp(-t / T_up))^2; downwards sqrt(f) decays towards sqrt(f_tgt) with T_down.
  VehicleParams p;
  p.rotor.lag = RotorLag::kSpeed;
  p.rotor.time_constant_up_s = 0.0125;
  p.rotor.time_constant_down_s = 0.025;
  const double h = 0.001;
  const VehicleModel model(p, h);
  RotorThrusts thrust = RotorThrusts::Zero();
  for (int k = 1; k <= 100; ++k) {
    model.StepRotors(RotorThrusts::Constant(6.0), thrust);
    const double s = 1.0 - std::exp(-k * h / 0.0125);
    ASSERT_NEAR(thrust[1], 6.0 * s * s, 1e-12) << "up, step " << k;
  }
  const double w_top = std::sqrt(thrust[1]);
  for (int k = 1; k <= 100; ++k) {
    model.StepRotors(RotorThrusts::Constant(2.0), thrust);
    const double w = std::sqrt(2.0) + (w_top - std::sqrt(2.0)) * std::exp(-k * h / 0.025);
    ASSERT_NEAR(thrust[1], w * w, 1e-12) << "down, step " << k;
  }
}

TEST(RotorTest, DefaultCurveIsBitIdenticalToTheLinearMapping) {
  // Every shipped scenario must fly exactly as before the thrust curve existed.
  RotorParams r;
  r.thrust_scale = 0.97;
  r.thrust_offset_n = 0.013;
  for (const double c : {-1.0, 0.0, 0.1234567, 3.3, 4.71, 8.999, 9.0, 12.5}) {
    const double before = std::clamp(r.thrust_scale * c + r.thrust_offset_n, r.min_thrust_n, r.max_thrust_n);
    EXPECT_EQ(TrueThrustTarget(r, c), before) << c;
  }
}

TEST(RotorTest, GazeboCurveIsMotorConstantTimesSpeedSquared) {
  // Gazebo's Iris: w = w0 + (w_max - w0) x (rad/s), thrust = k_f w^2 with
  // k_f = 5.84e-6 N s^2, w0 = 100, w_max = 1100; the curve with s0 = w0 / w_max
  // and max_thrust_n = k_f w_max^2 must give the same thrust for every command.
  const double k_f = 5.84e-6, w0 = 100.0, w_max = 1100.0, s0 = w0 / w_max;
  RotorParams r;
  r.max_thrust_n = k_f * w_max * w_max;
  r.thrust_curve = {s0 * s0, 2.0 * s0 * (1.0 - s0), (1.0 - s0) * (1.0 - s0)};
  ASSERT_TRUE(IsOk(r.Validate()));
  for (int i = 0; i <= 20; ++i) {
    const double x = i / 20.0;
    const double w = w0 + (w_max - w0) * x;
    EXPECT_NEAR(TrueThrustTarget(r, x * r.max_thrust_n), k_f * w * w, 1e-12) << x;
  }
  // Commands outside [0, f_max] saturate like a throttle at 0 and 1.
  EXPECT_NEAR(TrueThrustTarget(r, -3.0), k_f * w0 * w0, 1e-12);
  EXPECT_NEAR(TrueThrustTarget(r, 2.0 * r.max_thrust_n), r.max_thrust_n, 1e-12);
}

TEST(RotorTest, Px4ThrustModelFactorCurve) {
  // PX4's THR_MDL_FAC a: relative thrust = (1 - a) x + a x^2.
  RotorParams r;
  const double a = 0.3;
  r.thrust_curve = {0.0, 1.0 - a, a};
  for (const double x : {0.0, 0.25, 0.5, 0.8, 1.0})
    EXPECT_NEAR(TrueThrustTarget(r, x * r.max_thrust_n), r.max_thrust_n * ((1 - a) * x + a * x * x), 1e-12) << x;
}

TEST(RotorTest, RejectsBadMotorModelFieldsNamingThem) {
  RotorParams r;
  r.time_constant_up_s = -0.01;
  EXPECT_EQ(ErrorText(r.Validate(), ""), "rotor.time_constant_up_s: must be >= 0, got -0.01");
  r = RotorParams{};
  r.time_constant_down_s = std::nan("");
  EXPECT_EQ(ErrorText(r.Validate(), ""), "rotor.time_constant_down_s: must be >= 0, got nan");
  r = RotorParams{};
  r.thrust_curve = {0.0, 1.0, -0.6};
  EXPECT_EQ(ErrorText(r.Validate(), ""),
            "rotor.thrust_curve: must not decrease on [0, 1], need k1 >= 0 and k1 + 2 k2 >= 0, got k1 = 1, k2 = -0.6");
  r.thrust_curve = {-0.1, 1.0, 0.0};
  EXPECT_EQ(ErrorText(r.Validate(), ""), "rotor.thrust_curve[0]: must be >= 0 (no negative thrust at zero command), got -0.1");
  r.thrust_curve = {0.0, 0.0, 0.0};
  EXPECT_EQ(ErrorText(r.Validate(), ""), "rotor.thrust_curve: must give thrust at full command, need k0 + k1 + k2 > 0, got 0");
  r.thrust_curve = {0.0, std::numeric_limits<double>::infinity(), 0.0};
  EXPECT_EQ(ErrorText(r.Validate(), ""), "rotor.thrust_curve[1]: must be finite, got inf");
}

TEST(RotorTest, TrueMappingAppliesScaleOffsetAndClamps) {
  // The force-to-thrust error: command c yields scale c + offset within the physical limits.
  RotorParams r;
  r.thrust_scale = 1.1;
  r.thrust_offset_n = -0.2;
  r.min_thrust_n = 0.5;
  r.max_thrust_n = 8.0;
  EXPECT_DOUBLE_EQ(TrueThrustTarget(r, 4.0), 1.1 * 4.0 - 0.2);
  EXPECT_DOUBLE_EQ(TrueThrustTarget(r, 100.0), 8.0);
  EXPECT_DOUBLE_EQ(TrueThrustTarget(r, 0.0), 0.5);
}

TEST(RotorTest, XLayoutRotorsSitOnDiagonalsAtArmLength) {
  RotorGeometryParams g;
  g.arm_length_m = 0.3;
  for (const auto& p : RotorPositionsB(g)) {
    EXPECT_NEAR(p.norm(), 0.3, 1e-15);
    EXPECT_NEAR(std::abs(p.x()), std::abs(p.y()), 1e-15);
  }
  g.layout = RotorLayout::kPlus;
  for (const auto& p : RotorPositionsB(g)) {
    EXPECT_NEAR(p.norm(), 0.3, 1e-15);
    EXPECT_NEAR(std::abs(p.x()) * std::abs(p.y()), 0.0, 1e-15);
  }
}

TEST(RotorTest, AllocationOfOneFrontRightRotorMatchesHandTorques) {
  // X layout rotor 0 at (a/sqrt2, -a/sqrt2), CCW: tau = p x [0 0 f] = [-a f/sqrt2, -a f/sqrt2, 0],
  // yaw reaction -c f (a CCW rotor pushes the body clockwise).
  RotorGeometryParams g;
  g.arm_length_m = 0.25;
  g.yaw_moment_per_thrust_m = 0.02;
  const Eigen::Vector4d w = AllocationMatrix(g) * RotorThrusts(2.0, 0, 0, 0);
  const double d = 0.25 / std::sqrt(2.0);
  EXPECT_NEAR(w[0], -d * 2.0, 1e-15);
  EXPECT_NEAR(w[1], -d * 2.0, 1e-15);
  EXPECT_NEAR(w[2], -0.02 * 2.0, 1e-15);
  EXPECT_NEAR(w[3], 2.0, 1e-15);
}

}  // namespace
}  // namespace servobench::physics
