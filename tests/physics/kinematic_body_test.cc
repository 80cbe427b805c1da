// The kinematic body (physics/kinematic_body.h) against independent
// references: closed forms for a pure translation and a pure rotation, the
// group property exp(2h v) = exp(h v) exp(h v) for a constant twist, and a
// finite difference of the pose for a small period.
#include "servobench/physics/kinematic_body.h"

#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"

namespace servobench::physics {
namespace {

using Twist = Eigen::Matrix<double, 6, 1>;

VehicleState Start() {
  VehicleState s;
  s.p_W_m = {0.3, -1.2, 1.5};
  s.q_WB = QuaternionFromEulerZyx({0.05, -0.1, 0.7});
  return s;
}

const Eigen::Vector3d kP_BC(0.1, 0.02, -0.05);

TEST(KinematicBodyTest, PureTranslationMovesTheCameraAlongItsAxes) {
  const VehicleState s = Start();
  Twist v_c;
  v_c << 0.2, -0.1, 0.4, 0, 0, 0;
  const double h = 0.5;
  const Eigen::Matrix3d R_BC = ForwardLookingR_BC();
  const VehicleState next = StepKinematicBody(s, R_BC, kP_BC, v_c, h);
  const Eigen::Matrix3d R_WC = s.q_WB.toRotationMatrix() * R_BC;
  // No rotation: the body moves by R_WC v h, the attitude is unchanged.
  EXPECT_LT((next.p_W_m - (s.p_W_m + R_WC * v_c.head<3>() * h)).norm(), 1e-14);
  EXPECT_LT(next.q_WB.angularDistance(s.q_WB), 1e-14);
  EXPECT_LT((next.v_W_mps - R_WC * v_c.head<3>()).norm(), 1e-14);
  EXPECT_LT(next.omega_B_radps.norm(), 1e-15);
}

TEST(KinematicBodyTest, PureRotationAboutTheOpticalAxisKeepsTheCameraCentre) {
  const VehicleState s = Start();
  Twist v_c;
  const double rate = 0.8, h = 0.25;
  v_c << 0, 0, 0, 0, 0, rate;  // about z_C, the optical axis
  const Eigen::Matrix3d R_BC = ForwardLookingR_BC();
  const VehicleState next = StepKinematicBody(s, R_BC, kP_BC, v_c, h);
  const Eigen::Matrix3d R_WB = s.q_WB.toRotationMatrix();
  const Eigen::Matrix3d R_WB_next = next.q_WB.toRotationMatrix();
  // The camera centre stays put; the camera turns by rate*h about its own z.
  EXPECT_LT(((next.p_W_m + R_WB_next * kP_BC) - (s.p_W_m + R_WB * kP_BC)).norm(), 1e-14);
  const Eigen::Matrix3d expected = R_WB * R_BC * Eigen::AngleAxisd(rate * h, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((R_WB_next * R_BC - expected).norm(), 1e-14);
  // Body x is the optical axis: a rotation about it is a body roll rate.
  EXPECT_LT((next.omega_B_radps - Eigen::Vector3d(rate, 0, 0)).norm(), 1e-15);
}

TEST(KinematicBodyTest, TwoHalfPeriodsEqualOnePeriod) {
  const VehicleState s = Start();
  Twist v_c;
  v_c << 0.3, -0.2, 0.5, 0.4, -0.7, 0.9;
  const Eigen::Matrix3d R_BC = ForwardLookingR_BC();
  const VehicleState once = StepKinematicBody(s, R_BC, kP_BC, v_c, 0.2);
  const VehicleState twice = StepKinematicBody(StepKinematicBody(s, R_BC, kP_BC, v_c, 0.1), R_BC, kP_BC, v_c, 0.1);
  EXPECT_LT((once.p_W_m - twice.p_W_m).norm(), 1e-13);
  EXPECT_LT(once.q_WB.angularDistance(twice.q_WB), 1e-13);
}

TEST(KinematicBodyTest, SmallPeriodMovesTheCameraAtTheTwist) {
  const VehicleState s = Start();
  Twist v_c;
  v_c << 0.3, -0.2, 0.5, 0.4, -0.7, 0.9;
  const Eigen::Matrix3d R_BC = ForwardLookingR_BC();
  const double h = 1e-6;
  const VehicleState next = StepKinematicBody(s, R_BC, kP_BC, v_c, h);
  const Eigen::Matrix3d R_WC = s.q_WB.toRotationMatrix() * R_BC;
  const Eigen::Vector3d p_WC = s.p_W_m + s.q_WB.toRotationMatrix() * kP_BC;
  const Eigen::Vector3d p_WC_next = next.p_W_m + next.q_WB.toRotationMatrix() * kP_BC;
  // Forward difference of the camera position: R_WC v, error O(h).
  EXPECT_LT(((p_WC_next - p_WC) / h - R_WC * v_c.head<3>()).norm(), 1e-5);
  // Forward difference of the camera attitude: the rotation vector over h is w (camera frame).
  const Eigen::AngleAxisd d(R_WC.transpose() * next.q_WB.toRotationMatrix() * R_BC);
  EXPECT_LT((d.axis() * d.angle() / h - v_c.tail<3>()).norm(), 1e-5);
}

}  // namespace
}  // namespace servobench::physics
