// Attitude conversions: the controller receives Euler angles derived from the
// world's quaternion, so a convention slip here would tilt every controller.
#include "servobench/physics/attitude.h"

#include <cmath>

#include <gtest/gtest.h>

namespace servobench::physics {
namespace {

Eigen::Matrix3d Rx(double a) {
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return R;
}
Eigen::Matrix3d Ry(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return R;
}
Eigen::Matrix3d Rz(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return R;
}

TEST(AttitudeTest, QuaternionFromEulerIsRzRyRxBuiltByHand) {
  // ZYX is the convention shared with controllers/quadrotor_model.h.
  const Eigen::Vector3d rpy(0.3, -0.2, 1.1);
  const Eigen::Matrix3d expected = Rz(rpy.z()) * Ry(rpy.y()) * Rx(rpy.x());
  EXPECT_LT((QuaternionFromEulerZyx(rpy).toRotationMatrix() - expected).norm(), 1e-14);
}

TEST(AttitudeTest, EulerRoundTripInsideGimbalRange) {
  // The estimate reports Euler angles from a quaternion; they must be the ones that built it.
  for (double roll : {-2.5, -0.4, 0.0, 0.7, 3.0}) {
    for (double pitch : {-1.4, -0.3, 0.0, 0.5, 1.4}) {
      for (double yaw : {-3.0, -1.0, 0.0, 2.0}) {
        const Eigen::Vector3d rpy(roll, pitch, yaw);
        EXPECT_LT((EulerZyxFromQuaternion(QuaternionFromEulerZyx(rpy)) - rpy).norm(), 1e-12)
            << roll << " " << pitch << " " << yaw;
      }
    }
  }
}

TEST(AttitudeTest, PositivePitchTiltsThrustAxisTowardsWorldX) {
  // z up, body x forward: pitching "forward" (positive pitch) must accelerate +x.
  const Eigen::Vector3d z_B_in_W = QuaternionFromEulerZyx({0, 0.1, 0}).toRotationMatrix().col(2);
  EXPECT_GT(z_B_in_W.x(), 0.0);
  const Eigen::Vector3d z_B_roll = QuaternionFromEulerZyx({0.1, 0, 0}).toRotationMatrix().col(2);
  EXPECT_LT(z_B_roll.y(), 0.0);  // positive roll accelerates -y
}

TEST(AttitudeTest, RotationVectorMatchesAngleAxis) {
  const Eigen::Vector3d theta(0.1, -0.2, 0.05);
  const Eigen::Quaterniond q = QuaternionFromRotationVector(theta);
  const Eigen::AngleAxisd aa(theta.norm(), theta.normalized());
  EXPECT_LT((q.toRotationMatrix() - aa.toRotationMatrix()).norm(), 1e-15);
  EXPECT_TRUE(QuaternionFromRotationVector(Eigen::Vector3d::Zero()).isApprox(Eigen::Quaterniond::Identity()));
}

}  // namespace
}  // namespace servobench::physics
