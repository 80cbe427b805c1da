// State estimate: the controller's view of the truth. Noise must have the
// configured statistics and be reproducible from the seed.
#include "servobench/physics/estimator.h"

#include <cmath>

#include <gtest/gtest.h>

#include "servobench/physics/attitude.h"

namespace servobench::physics {
namespace {

VehicleState SomeTruth() {
  VehicleState s;
  s.p_W_m = {1, 2, 3};
  s.v_W_mps = {0.1, -0.2, 0.3};
  s.q_WB = QuaternionFromEulerZyx({0.1, -0.05, 0.7});
  s.omega_B_radps = {0.01, 0.02, -0.03};
  return s;
}

TEST(EstimatorTest, ZeroNoiseReturnsTruth) {
  StateEstimator est(EstimateNoiseParams{}, 1);
  const VehicleState truth = SomeTruth();
  ImuSample imu;
  imu.specific_force_B_mps2 = {0.1, 0.2, 9.8};
  const StateEstimate e = est.Estimate(truth, imu);
  EXPECT_EQ(e.v_W_mps, truth.v_W_mps);
  EXPECT_EQ(e.omega_B_radps, truth.omega_B_radps);
  EXPECT_EQ(e.specific_force_B_mps2, imu.specific_force_B_mps2);
  EXPECT_LT(e.q_WB.angularDistance(truth.q_WB), 1e-12);
  EXPECT_LT((e.euler_rpy_rad - Eigen::Vector3d(0.1, -0.05, 0.7)).norm(), 1e-12);
}

TEST(EstimatorTest, NoiseSampleStatisticsMatchSigmas) {
  // Monte Carlo robustness claims rest on the noise having the stated sigma.
  EstimateNoiseParams n;
  n.velocity_sigma_mps = 0.05;
  n.attitude_sigma_rad = 0.01;
  n.body_rate_sigma_radps = 0.02;
  n.specific_force_sigma_mps2 = 0.3;
  StateEstimator est(n, 42);
  const VehicleState truth = SomeTruth();
  constexpr int kN = 100000;
  Eigen::Vector3d sum_v = Eigen::Vector3d::Zero(), sq_v = Eigen::Vector3d::Zero();
  double sq_att = 0, sq_w = 0, sq_f = 0;
  for (int i = 0; i < kN; ++i) {
    const StateEstimate e = est.Estimate(truth, ImuSample{});
    const Eigen::Vector3d dv = e.v_W_mps - truth.v_W_mps;
    sum_v += dv;
    sq_v += dv.cwiseAbs2();
    const Eigen::AngleAxisd err(truth.q_WB.conjugate() * e.q_WB);
    sq_att += (err.angle() * err.angle()) / 3.0;
    sq_w += (e.omega_B_radps - truth.omega_B_radps).squaredNorm() / 3.0;
    sq_f += e.specific_force_B_mps2.squaredNorm() / 3.0;
  }
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(std::sqrt(sq_v[a] / kN), 0.05, 0.05 * 0.02);
    EXPECT_NEAR(sum_v[a] / kN, 0.0, 5 * 0.05 / std::sqrt(kN));
  }
  EXPECT_NEAR(std::sqrt(sq_att / kN), 0.01, 0.01 * 0.02);
  EXPECT_NEAR(std::sqrt(sq_w / kN), 0.02, 0.02 * 0.02);
  EXPECT_NEAR(std::sqrt(sq_f / kN), 0.3, 0.3 * 0.02);
}

TEST(EstimatorTest, SameSeedGivesSameStreamAndEulerMatchesQuaternion) {
  EstimateNoiseParams n;
  n.velocity_sigma_mps = 0.1;
  n.attitude_sigma_rad = 0.05;
  StateEstimator a(n, 9), b(n, 9), c(n, 10);
  const VehicleState truth = SomeTruth();
  const StateEstimate ea = a.Estimate(truth, {}), eb = b.Estimate(truth, {}), ec = c.Estimate(truth, {});
  EXPECT_EQ(ea.v_W_mps, eb.v_W_mps);
  EXPECT_NE(ea.v_W_mps, ec.v_W_mps);
  EXPECT_LT((EulerZyxFromQuaternion(ea.q_WB) - ea.euler_rpy_rad).norm(), 1e-15);
}

}  // namespace
}  // namespace servobench::physics
