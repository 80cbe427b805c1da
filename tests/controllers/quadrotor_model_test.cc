#include "result_value.h"
#include "servobench/controllers/quadrotor_model.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

using servobench::testing::IsOk;

namespace servobench::controllers {
namespace {

QuadrotorParams PaperVehicle() { return QuadrotorParams{}; }

// The MPC is only as good as its linear model: A_c, B_c must be the exact
// Jacobians of Eq. (6) at hover in our frames (the paper's (11) fits z down).
TEST(QuadrotorModel, LinearizationMatchesFiniteDifferencesOfNonlinearModel) {
  const QuadrotorParams params = PaperVehicle();
  const ContinuousLinearModel lin = LinearizeAtHover(params);
  const State x_eq = State::Zero();
  const Input u_eq(0.0, 0.0, 0.0, params.HoverThrustN());
  ASSERT_LT(NonlinearDynamics(params, x_eq, u_eq).norm(), 1e-12) << "hover must be an equilibrium";
  const double eps = 1e-6;
  for (int j = 0; j < kNx; ++j) {
    State dx = State::Zero();
    dx[j] = eps;
    const State col = (NonlinearDynamics(params, x_eq + dx, u_eq) - NonlinearDynamics(params, x_eq - dx, u_eq)) / (2 * eps);
    for (int i = 0; i < kNx; ++i) EXPECT_NEAR(lin.A_c(i, j), col[i], 1e-7) << "A_c(" << i << "," << j << ")";
  }
  for (int j = 0; j < kNu; ++j) {
    Input du = Input::Zero();
    du[j] = eps;
    const State col = (NonlinearDynamics(params, x_eq, u_eq + du) - NonlinearDynamics(params, x_eq, u_eq - du)) / (2 * eps);
    for (int i = 0; i < kNx; ++i) EXPECT_NEAR(lin.B_c(i, j), col[i], 1e-7) << "B_c(" << i << "," << j << ")";
  }
}

// Frame sanity independent of the code under test: pitching nose down
// (positive pitch about body y, which points left) tilts thrust towards +x.
TEST(QuadrotorModel, PositivePitchAcceleratesForwardAndPositiveRollAcceleratesRight) {
  const QuadrotorParams params = PaperVehicle();
  const Input hover(0.0, 0.0, 0.0, params.HoverThrustN());
  State x = State::Zero();
  x[4] = 0.1;  // pitch
  EXPECT_GT(NonlinearDynamics(params, x, hover)[0], 0.0);
  x.setZero();
  x[3] = 0.1;  // roll about x forward: right side down, thrust towards -y (y is left)
  EXPECT_LT(NonlinearDynamics(params, x, hover)[1], 0.0);
}

// Eq. (6c) carries the gyroscopic term; spinning about two axes at once
// must produce it exactly: omega_dot_x = -(M_z - M_y) w_y w_z / M_x.
TEST(QuadrotorModel, GyroscopicTermMatchesEulerEquations) {
  const QuadrotorParams params = PaperVehicle();
  State x = State::Zero();
  x[7] = 2.0;  // w_y
  x[8] = 3.0;  // w_z
  const State xd = NonlinearDynamics(params, x, Input(0, 0, 0, params.HoverThrustN()));
  const Eigen::Vector3d M = params.inertia_kgm2;
  EXPECT_NEAR(xd[6], -(M.z() - M.y()) * 2.0 * 3.0 / M.x(), 1e-12);
}

TEST(QuadrotorModel, RotationIsOrthonormalAndMatchesZyxComposition) {
  const Eigen::Vector3d alpha(0.3, -0.2, 1.1);
  const Eigen::Matrix3d R = RotationWB(alpha);
  EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(alpha[2], Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(alpha[1], Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(alpha[0], Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
  EXPECT_LT((R - expected).norm(), 1e-14);
}

// T(alpha) of (6b) is d(alpha)/dt for a body rate: check it by rotating
// R_WB with the body rate over a tiny step and differentiating the angles.
TEST(QuadrotorModel, EulerRateMatrixMatchesNumericalAttitudeKinematics) {
  const Eigen::Vector3d alpha(0.2, -0.3, 0.7), omega(0.4, -1.2, 0.9);
  const double dt = 1e-7;
  const Eigen::Matrix3d R = RotationWB(alpha);
  const Eigen::Matrix3d R_next = R * Eigen::AngleAxisd(omega.norm() * dt, omega.normalized()).toRotationMatrix();
  // ZYX angles of R_next.
  const double pitch = -std::asin(R_next(2, 0));
  const double roll = std::atan2(R_next(2, 1), R_next(2, 2));
  const double yaw = std::atan2(R_next(1, 0), R_next(0, 0));
  const Eigen::Vector3d rate = (Eigen::Vector3d(roll, pitch, yaw) - alpha) / dt;
  EXPECT_LT((EulerRateMatrix(alpha) * omega - rate).norm(), 1e-5);
}

TEST(QuadrotorModel, RejectsNonPositiveMassAndInertia) {
  QuadrotorParams params;
  params.mass_kg = -1.0;
  ASSERT_FALSE(params.Validate().ok());
  EXPECT_EQ(params.Validate().error().message, "mass_kg: must be > 0 and finite, got -1");
  params = QuadrotorParams{};
  params.inertia_kgm2[1] = 0.0;
  ASSERT_FALSE(params.Validate().ok());
  EXPECT_NE(params.Validate().error().message.find("inertia_kgm2[1]"), std::string::npos);
  EXPECT_TRUE(IsOk(QuadrotorParams{}.Validate()));
}

}  // namespace
}  // namespace servobench::controllers
