// Mixer: stands in for PX4. Inside the limits it must deliver exactly the
// wrench the MPC asked for; at the limits it must sacrifice yaw first.
#include "result_value.h"
#include "servobench/physics/mixer.h"

#include <array>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

using servobench::testing::IsOk;

namespace servobench::physics {
namespace {

// An Iris-type frame (front rotors wider apart than the rear ones), PX4 order.
std::array<Eigen::Vector3d, 4> IrisPositions() {
  return {Eigen::Vector3d(0.13, -0.22, 0.02), Eigen::Vector3d(-0.13, 0.20, 0.02), Eigen::Vector3d(0.13, 0.22, 0.02),
          Eigen::Vector3d(-0.13, -0.20, 0.02)};
}

MixerParams Params(RotorLayout layout) {
  MixerParams p;
  p.geometry.layout = layout;
  if (layout == RotorLayout::kList) p.geometry.positions_m = IrisPositions();
  p.geometry.arm_length_m = 0.25;
  p.geometry.yaw_moment_per_thrust_m = 0.016;
  p.min_rotor_thrust_n = 0.0;
  p.max_rotor_thrust_n = 9.0;
  return p;
}

class MixerLayoutTest : public ::testing::TestWithParam<RotorLayout> {};

TEST_P(MixerLayoutTest, MixThenAllocateIsIdentityInsideLimits) {
  // Inside the rotor limits, mixing is A^-1: allocation of the mixed thrusts returns the command.
  const Mixer mixer(Params(GetParam()));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> thrust(10.0, 26.0), torque(-0.3, 0.3), yaw(-0.05, 0.05);
  int checked = 0;
  for (int i = 0; i < 1000; ++i) {
    const Wrench w(torque(rng), torque(rng), yaw(rng), thrust(rng));
    const MixResult r = mixer.Mix(w);
    if (r.saturated()) continue;
    ++checked;
    EXPECT_LT((mixer.Allocate(r.thrusts_n) - w).norm(), 1e-12);
    EXPECT_LT((r.achieved - w).norm(), 1e-12);
  }
  EXPECT_GT(checked, 900);
}

TEST_P(MixerLayoutTest, AllocateThenMixIsIdentityForFeasibleThrusts) {
  const Mixer mixer(Params(GetParam()));
  const RotorThrusts f(3.0, 4.5, 5.0, 6.5);
  EXPECT_LT((mixer.Mix(mixer.Allocate(f)).thrusts_n - f).norm(), 1e-12);
}

TEST_P(MixerLayoutTest, YawGivesWayBeforeThrustAndRollPitch) {
  // A yaw torque no rotor set can produce must not cost altitude or attitude control.
  const Mixer mixer(Params(GetParam()));
  const Wrench w(0.2, -0.1, 5.0, 20.0);
  const MixResult r = mixer.Mix(w);
  EXPECT_TRUE(r.saturated());
  EXPECT_DOUBLE_EQ(r.roll_pitch_scale, 1.0);
  EXPECT_LT(r.yaw_scale, 1.0);
  EXPECT_NEAR(r.achieved[3], 20.0, 1e-12);
  EXPECT_NEAR(r.achieved[0], 0.2, 1e-12);
  EXPECT_NEAR(r.achieved[1], -0.1, 1e-12);
  EXPECT_GT(r.achieved[2], 0.0);
  EXPECT_LT(r.achieved[2], 5.0);
  EXPECT_GE(r.thrusts_n.minCoeff(), 0.0);
  EXPECT_LE(r.thrusts_n.maxCoeff(), 9.0);
  // Yaw is pushed as far as the limits allow: some rotor sits on a bound.
  EXPECT_TRUE(std::abs(r.thrusts_n.minCoeff()) < 1e-9 || std::abs(r.thrusts_n.maxCoeff() - 9.0) < 1e-9);
}

TEST_P(MixerLayoutTest, ExcessRollPitchIsScaledKeepingDirectionAndThrust) {
  const Mixer mixer(Params(GetParam()));
  const Wrench w(3.0, 2.0, 0.0, 18.0);
  const MixResult r = mixer.Mix(w);
  EXPECT_LT(r.roll_pitch_scale, 1.0);
  EXPECT_GT(r.roll_pitch_scale, 0.0);
  EXPECT_NEAR(r.achieved[3], 18.0, 1e-12);
  EXPECT_NEAR(r.achieved[0] / r.achieved[1], 3.0 / 2.0, 1e-12);
  EXPECT_NEAR(r.achieved[2], 0.0, 1e-12);
  EXPECT_GE(r.thrusts_n.minCoeff(), -1e-12);
  EXPECT_LE(r.thrusts_n.maxCoeff(), 9.0 + 1e-12);
}

TEST_P(MixerLayoutTest, TotalThrustIsClampedToFourTimesRotorLimits) {
  const Mixer mixer(Params(GetParam()));
  const MixResult high = mixer.Mix(Wrench(0, 0, 0, 100.0));
  EXPECT_TRUE(high.thrust_clamped);
  EXPECT_NEAR(high.achieved[3], 36.0, 1e-12);
  const MixResult low = mixer.Mix(Wrench(0, 0, 0, -5.0));
  EXPECT_TRUE(low.thrust_clamped);
  EXPECT_NEAR(low.achieved[3], 0.0, 1e-12);
}

TEST_P(MixerLayoutTest, BelievedMappingThatMatchesTheTruthDeliversTheDesiredThrust) {
  // Issue 7: a flight-control layer that knows the true thrust mapping must
  // make the rotors deliver what the mixer allocated, so an identified model
  // removes the thrust error instead of moving it elsewhere.
  MixerParams params = Params(GetParam());
  params.thrust_scale = 0.97;
  params.thrust_offset_n = 0.12;
  const Mixer mixer(params);
  RotorParams truth;
  truth.max_thrust_n = 20.0;  // above the believed 9 N: no true clamp in the way
  truth.thrust_scale = 0.97;
  truth.thrust_offset_n = 0.12;
  const MixResult r = mixer.Mix(Wrench(0.1, -0.05, 0.01, 17.0));
  ASSERT_FALSE(r.saturated());
  for (int i = 0; i < kNumRotors; ++i) {
    EXPECT_NEAR(r.commands_n[i], (r.thrusts_n[i] - 0.12) / 0.97, 1e-12);
    EXPECT_NEAR(TrueThrustTarget(truth, r.commands_n[i]), r.thrusts_n[i], 1e-12);
  }
  // The default belief is 1:1: commands are the thrusts.
  const MixResult one = Mixer(Params(GetParam())).Mix(Wrench(0.1, -0.05, 0.01, 17.0));
  EXPECT_EQ(one.commands_n, one.thrusts_n);
}

TEST(MixerParamsTest, RejectsAnImplausibleBelievedMapping) {
  // A scale outside (0.2, 5] or an offset as large as a rotor's thrust is a
  // typo or a broken identification, never a vehicle; it must be an error.
  MixerParams p = Params(RotorLayout::kX);
  p.thrust_scale = 0.2;
  ASSERT_FALSE(p.Validate("").ok());
  EXPECT_NE(p.Validate("").error().message.find("thrust_scale: must be in (0.2, 5], got 0.2"), std::string::npos);
  p.thrust_scale = 5.5;
  EXPECT_FALSE(p.Validate().ok());
  p.thrust_scale = 5.0;
  EXPECT_TRUE(IsOk(p.Validate()));
  p.thrust_offset_n = -9.0;
  ASSERT_FALSE(p.Validate("").ok());
  EXPECT_NE(p.Validate("").error().message.find("thrust_offset_n"), std::string::npos);
  p.thrust_offset_n = 0.5;
  EXPECT_TRUE(IsOk(p.Validate()));
}

// A listed geometry whose centre of mass is off the rotors' centre: the
// hover split is uneven, and the mixer must still give thrust without torque,
// round-trip feasible thrusts, and clamp the thrust where the most loaded
// rotor reaches its limit.
TEST(MixerListTest, OffsetCentreOfMassRoundTripsAndHoversWithoutTorque) {
  MixerParams p = Params(RotorLayout::kList);
  for (auto& pos : p.geometry.positions_m) pos -= Eigen::Vector3d(0.03, -0.02, 0.0);
  p.geometry.yaw_moment_per_thrust_m = 0.05;
  ASSERT_TRUE(IsOk(p.Validate()));
  const Mixer mixer(p);
  const Eigen::Vector4d h = HoverShares(p.geometry);
  ASSERT_GT(h.maxCoeff() - h.minCoeff(), 0.02);  // really uneven

  const MixResult hover = mixer.Mix(Wrench(0, 0, 0, 15.0));
  EXPECT_FALSE(hover.saturated());
  EXPECT_LT(hover.achieved.head<3>().norm(), 1e-12);
  EXPECT_LT((hover.thrusts_n - 15.0 * h).norm(), 1e-12);

  // Round trip: thrusts the mixer reaches without scaling anything come back
  // exactly (with yaw mixed last, a feasible f can still need step 2 to scale).
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> thrust(2.5, 5.5);
  int checked = 0;
  for (int i = 0; i < 200; ++i) {
    const RotorThrusts f(thrust(rng), thrust(rng), thrust(rng), thrust(rng));
    const MixResult r = mixer.Mix(mixer.Allocate(f));
    if (r.saturated()) continue;
    ++checked;
    EXPECT_LT((r.thrusts_n - f).norm(), 1e-10) << f.transpose();
  }
  EXPECT_GT(checked, 150);
  const MixResult high = mixer.Mix(Wrench(0, 0, 0, 100.0));
  EXPECT_TRUE(high.thrust_clamped);
  EXPECT_NEAR(high.achieved[3], 9.0 / h.maxCoeff(), 1e-9);
  EXPECT_NEAR(high.thrusts_n.maxCoeff(), 9.0, 1e-9);
  EXPECT_LT(high.achieved.head<3>().norm(), 1e-9);
}

// Per-rotor c_i and limits (an Iris-type frame whose propellers differ): the
// allocation's yaw row must be sigma_i c_i, mixing must round-trip inside the
// rotors' own limits, and no rotor may be driven past its own limit, however
// large the command.
TEST(MixerListTest, UnequalRotorYawMomentsAndLimitsRoundTripAndBindPerRotor) {
  MixerParams p = Params(RotorLayout::kList);
  p.geometry.yaw_moment_per_thrust_m = 0.05;
  const std::array<double, 4> c = {0.06, 0.045, 0.05, 0.04};
  const std::array<double, 4> f_max = {8.0, 9.0, 10.0, 7.0};
  for (std::size_t i = 0; i < 4; ++i) {
    p.geometry.rotor_yaw_moment_per_thrust_m[i] = c[i];
    p.geometry.rotor_max_thrust_n[i] = f_max[i];
  }
  ASSERT_TRUE(IsOk(p.Validate()));
  const Mixer mixer(p);
  for (int i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(mixer.Allocate(RotorThrusts::Unit(i))[2],
                     p.geometry.spin[static_cast<std::size_t>(i)] * c[static_cast<std::size_t>(i)]);
  }
  const Eigen::Vector4d h = HoverShares(p.geometry);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> thrust(0.5, 6.5), torque(-0.4, 0.4), yaw(-0.2, 0.2), total(5.0, 40.0);
  int checked = 0;
  for (int i = 0; i < 500; ++i) {
    const RotorThrusts f(thrust(rng), thrust(rng), thrust(rng), thrust(rng));
    const MixResult r = mixer.Mix(mixer.Allocate(f));
    if (r.saturated()) continue;
    ++checked;
    EXPECT_LT((r.thrusts_n - f).norm(), 1e-10) << f.transpose();
  }
  EXPECT_GT(checked, 300);
  for (int i = 0; i < 500; ++i) {
    const MixResult r = mixer.Mix(Wrench(torque(rng), torque(rng), yaw(rng), total(rng)));
    for (int j = 0; j < 4; ++j) {
      EXPECT_LE(r.thrusts_n[j], f_max[static_cast<std::size_t>(j)]) << j;
      EXPECT_GE(r.thrusts_n[j], 0.0) << j;
    }
  }
  // The torque-free thrust tops out where the first rotor meets its own limit.
  const MixResult high = mixer.Mix(Wrench(0, 0, 0, 100.0));
  EXPECT_TRUE(high.thrust_clamped);
  double nu_top = INFINITY;
  for (int j = 0; j < 4; ++j) nu_top = std::min(nu_top, f_max[static_cast<std::size_t>(j)] / h[j]);
  EXPECT_NEAR(high.achieved[3], nu_top, 1e-9);
  EXPECT_LT(high.achieved.head<3>().norm(), 1e-9);
  EXPECT_NEAR((Eigen::Map<const Eigen::Vector4d>(f_max.data()) - high.thrusts_n).minCoeff(), 0.0, 1e-9);
}

TEST(MixerParamsTest, RejectsAPerRotorLimitAtOrBelowTheMinimumNamingTheRotor) {
  MixerParams p = Params(RotorLayout::kList);
  p.min_rotor_thrust_n = 0.5;
  p.geometry.rotor_max_thrust_n[1] = 0.5;
  ASSERT_FALSE(p.Validate().ok());
  EXPECT_NE(p.Validate().error().message.find("mixer.geometry.list[1].max_thrust_n: must be > min_rotor_thrust_n"),
            std::string::npos)
      << p.Validate().error().message;
  p.geometry.rotor_max_thrust_n[1] = std::nan("");
  EXPECT_NE(p.Validate().error().message.find("list[1].max_thrust_n: must be > 0 and finite"), std::string::npos) << p.Validate().error().message;
  p.geometry.rotor_max_thrust_n[1].reset();
  p.geometry.rotor_yaw_moment_per_thrust_m[3] = -0.01;
  EXPECT_NE(p.Validate().error().message.find("list[3].yaw_moment_per_thrust_m: must be > 0"), std::string::npos) << p.Validate().error().message;
}

INSTANTIATE_TEST_SUITE_P(Layouts, MixerLayoutTest,
                         ::testing::Values(RotorLayout::kX, RotorLayout::kPlus, RotorLayout::kList));

}  // namespace
}  // namespace servobench::physics
