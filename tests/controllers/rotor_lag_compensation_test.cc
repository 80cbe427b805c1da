// RotorLagCompensator (controllers/rotor_lag_compensation.h): the closed-form
// mean of the lagged speed squared against a fine numerical integration, and
// the averaged bias against a brute-force simulation of the same rotors
// (1 us steps) driven by the corrected commands.
#include <cmath>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "servobench/common/rotor_geometry.h"
#include "servobench/common/rotor_split.h"
#include "servobench/controllers/rotor_lag_compensation.h"

namespace servobench::controllers {
namespace {

TEST(RotorLagCompensator, MeanSquaredSpeedMatchesNumericalIntegration) {
  for (const auto& [s0, target, T] : {std::tuple{1.0, 2.0, 0.0125}, {2.0, 1.0, 0.025}, {1.9, 1.9, 0.02}, {0.0, 3.0, 0.001}}) {
    const double h = 0.01;
    double s_end = 0.0;
    const double mean = RotorLagCompensator::MeanSquaredSpeed(s0, target, T, h, &s_end);
    constexpr int n = 200000;  // midpoint rule
    double sum = 0.0;
    for (int k = 0; k < n; ++k) {
      const double t = (k + 0.5) * h / n;
      const double s = target + (s0 - target) * std::exp(-t / T);
      sum += s * s;
    }
    EXPECT_NEAR(mean, sum / n, 1e-9 * (1 + mean)) << s0 << " " << target << " " << T;
    EXPECT_NEAR(s_end, target + (s0 - target) * std::exp(-h / T), 1e-15);
  }
}

BelievedRotors Iris() {
  RotorGeometry g;
  g.layout = RotorLayout::kList;
  g.positions_m = {Eigen::Vector3d(0.13, -0.22, 0.023), Eigen::Vector3d(-0.13, 0.20, 0.023),
                   Eigen::Vector3d(0.13, 0.22, 0.023), Eigen::Vector3d(-0.13, -0.20, 0.023)};
  g.spin = {-1.0, -1.0, 1.0, 1.0};
  g.yaw_moment_per_thrust_m = 0.05;
  BelievedRotors r;
  r.max_thrust_n = Eigen::Vector4d::Constant(7.07);
  r.allocation = Allocation(g);
  r.thrust_scale = 0.9;
  r.thrust_offset_n = 0.4;
  return r;
}

// A steady wrench: no dither, no bias (up to the curvature term, zero at the
// command centre); the first output is the input (nothing predicted yet).
TEST(RotorLagCompensator, SteadyWrenchIsLeftAlone) {
  const BelievedRotors rotors = Iris();
  RotorLagCompensation model;
  RotorLagCompensator c(rotors, model, 0.01);
  const Eigen::Vector4d w(0.0, 0.0, 0.0, 14.7);
  EXPECT_EQ(c.Correct(w), w);
  for (int k = 0; k < 500; ++k) c.Correct(w);
  EXPECT_LT(c.bias_n().cwiseAbs().maxCoeff(), 1e-12);
}

// A thrust command dithering +-0.5 N every tick on rotors that spin up twice
// as fast as down: the true mean thrust (1 us simulation of the same speed
// lag and curve, fed the rotor commands the corrected wrench gives) exceeds
// the believed linear map by the bias; the compensator's averaged prediction
// must match it, and the corrected mean wrench must be the one asked for.
TEST(RotorLagCompensator, PredictedBiasMatchesABruteForceRotorSimulation) {
  const BelievedRotors rotors = Iris();
  RotorLagCompensation model;
  model.thrust_quad_n_per_n2 = 0.02;
  model.command_center_n = 4.0;
  model.averaging_time_s = 0.5;
  const double h = 0.01;
  RotorLagCompensator c(rotors, model, h);
  const Eigen::Matrix4d inverse = rotors.allocation.inverse();
  Eigen::Vector4d speed = Eigen::Vector4d::Constant(-1.0);
  Eigen::Vector4d sum_true_wrench = Eigen::Vector4d::Zero(), sum_bias = Eigen::Vector4d::Zero();
  Eigen::Vector4d sum_predicted = Eigen::Vector4d::Zero();
  int counted = 0;
  for (int k = 0; k < 600; ++k) {
    const Eigen::Vector4d asked(0.02 * std::sin(0.3 * k), 0.0, 0.0, 14.7 + (k % 2 == 0 ? 2.0 : -2.0));
    const Eigen::Vector4d sent = c.Correct(asked);
    const Eigen::Vector4d f = inverse * sent;
    Eigen::Vector4d mean_thrust = Eigen::Vector4d::Zero();
    for (int i = 0; i < 4; ++i) {
      const double u = (f[i] - rotors.thrust_offset_n) / rotors.thrust_scale;
      const double x = u - model.command_center_n;
      const double target = std::sqrt(f[i] + model.thrust_quad_n_per_n2 * x * x);
      if (speed[i] < 0) speed[i] = target;
      constexpr int n = 10000;
      double acc = 0.0;
      for (int s = 0; s < n; ++s) {  // exact exponential steps of h / n, thrust at the step's midpoint
        const double T = target > speed[i] ? model.time_constant_up_s : model.time_constant_down_s;
        const double mid = target + (speed[i] - target) * std::exp(-0.5 * h / n / T);
        acc += mid * mid;
        speed[i] = target + (speed[i] - target) * std::exp(-h / n / T);
      }
      mean_thrust[i] = acc / n;
    }
    if (k >= 300) {
      sum_true_wrench += rotors.allocation * mean_thrust - asked;
      sum_bias += mean_thrust - f;
      sum_predicted += c.bias_n();  // its average follows the alternation; compare means
      ++counted;
    }
  }
  const Eigen::Vector4d true_bias = sum_bias / counted;
  EXPECT_GT(true_bias.minCoeff(), 0.01);  // the rectification is there
  const Eigen::Vector4d predicted = sum_predicted / counted;
  EXPECT_LT((predicted - true_bias).cwiseAbs().maxCoeff(), 0.02 * true_bias.maxCoeff())
      << predicted.transpose() << " vs " << true_bias.transpose();
  // The corrected commands give the asked wrench on average (thrust to 1% of the bias).
  EXPECT_LT(std::abs(sum_true_wrench[3] / counted), 0.01 * 4 * true_bias.mean());
}


// The split the compensator predicts with is the mixer's (common/rotor_split.h
// SplitWrench): checked here against its definition, by brute force on the
// Iris frame. Unsaturated it is A^-1 w; a roll/pitch torque too large for
// the rotors keeps the total thrust and its direction, scaled by the largest
// a the limits allow (a 1e-9 larger one leaves a rotor outside); a thrust
// outside the torque-free range is clamped to it, where a rotor sits at its limit.
TEST(SplitWrench, IsTheMixersPrioritySplit) {
  const BelievedRotors rotors = Iris();
  const Eigen::Matrix4d inverse = rotors.allocation.inverse();
  const Eigen::Vector4d h = inverse.col(3);
  const Eigen::Vector2d range = TorqueFreeThrustRange(h, rotors.min_thrust_n, rotors.max_thrust_n);
  const auto split = [&](const Eigen::Vector4d& w) {
    return SplitWrench(w, inverse, h, range, rotors.min_thrust_n, rotors.max_thrust_n);
  };
  const auto within = [&](const Eigen::Vector4d& f) {
    return (f.array() >= rotors.min_thrust_n).all() && (f.array() <= rotors.max_thrust_n.array()).all();
  };

  const Eigen::Vector4d small(0.05, -0.03, 0.01, 14.7);
  const RotorSplit s0 = split(small);
  EXPECT_LT((s0.thrusts_n - inverse * small).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(s0.roll_pitch_scale, 1.0);
  EXPECT_EQ(s0.yaw_scale, 1.0);
  EXPECT_FALSE(s0.thrust_clamped);

  const Eigen::Vector4d big_roll(3.0, 1.0, 0.0, 14.7);
  const RotorSplit s1 = split(big_roll);
  ASSERT_LT(s1.roll_pitch_scale, 1.0);
  EXPECT_TRUE(within(s1.thrusts_n));
  const Eigen::Vector4d achieved = rotors.allocation * s1.thrusts_n;
  EXPECT_NEAR(achieved[3], 14.7, 1e-12);
  EXPECT_NEAR(achieved[0], s1.roll_pitch_scale * 3.0, 1e-12);
  EXPECT_NEAR(achieved[1], s1.roll_pitch_scale * 1.0, 1e-12);
  const Eigen::Vector4d d_rp = inverse.col(0) * 3.0 + inverse.col(1) * 1.0;
  EXPECT_FALSE(within(h * 14.7 + (s1.roll_pitch_scale + 1e-9) * d_rp));

  const RotorSplit s2 = split(Eigen::Vector4d(0.0, 0.0, 0.0, 100.0));
  EXPECT_TRUE(s2.thrust_clamped);
  EXPECT_NEAR((rotors.allocation * s2.thrusts_n)[3], range[1], 1e-12);
  EXPECT_NEAR((rotors.max_thrust_n - s2.thrusts_n).minCoeff(), 0.0, 1e-12);
}
}  // namespace
}  // namespace servobench::controllers
