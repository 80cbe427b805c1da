// Rotor actuator: the lag and the true thrust mapping are where the simulated
// vehicle departs from what the controller believes (paper Sec. IV-B).
#include "servobench/physics/rotor.h"

#include <cmath>

#include <gtest/gtest.h>

#include "servobench/physics/vehicle.h"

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
