#include "result_value.h"
#include "servobench/controllers/velocity_reference.h"

#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

using servobench::testing::IsOk;
using servobench::testing::ErrorText;

namespace servobench::controllers {
namespace {

// The default forward-looking camera (docs/architecture.md): z_C = x_B (optical axis
// forward), x_C = -y_B (right), y_C = -z_B (down). Columns are C's axes in B.
Eigen::Matrix3d ForwardMount() {
  Eigen::Matrix3d R_BC;
  R_BC << 0, 0, 1,  //
      -1, 0, 0,     //
      0, -1, 0;
  return R_BC;
}

Twist MakeTwist(const Eigen::Vector3d& v, const Eigen::Vector3d& omega) {
  Twist t;
  t << v, omega;
  return t;
}

// R_HB = Rz(yaw) Ry(pitch) Rx(roll), built from elementary rotations.
Eigen::Matrix3d ZyxRotation(const Eigen::Vector3d& alpha) {
  return (Eigen::AngleAxisd(alpha[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(alpha[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(alpha[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// With the camera on the body axes and the vehicle level, x* is v_c itself,
// zero attitude, and (by default) zero rates.
TEST(VelocityReference, IdentityMountLevelPassesVelocityThrough) {
  const Twist v_c = MakeTwist({0.1, -0.2, 0.3}, {0.4, -0.5, 0.6});
  const State x = VelocityReference(v_c, CameraMount{}, Eigen::Vector3d::Zero(), ReferenceOptions{});
  EXPECT_TRUE(x.head<3>().isApprox(Eigen::Vector3d(0.1, -0.2, 0.3), 1e-15));
  EXPECT_TRUE(x.tail<6>().isZero());
}

// The convention check that matters in flight: a forward camera moving along
// its optical axis must make the vehicle fly forward (+x_B), a camera moving
// right (+x_C) must fly to the vehicle's right (-y_B), down (+y_C) down (-z).
TEST(VelocityReference, ForwardMountMapsOpticalAxisToForward) {
  CameraMount mount;
  mount.R_BC = ForwardMount();
  ASSERT_TRUE((mount.R_BC.transpose() * mount.R_BC).isIdentity(1e-15));
  ASSERT_NEAR(mount.R_BC.determinant(), 1.0, 1e-15);
  const Eigen::Vector3d level = Eigen::Vector3d::Zero();
  const ReferenceOptions o;
  EXPECT_TRUE(VelocityReference(MakeTwist({0, 0, 0.5}, {0, 0, 0}), mount, level, o)
                  .head<3>()
                  .isApprox(Eigen::Vector3d(0.5, 0, 0), 1e-15));
  EXPECT_TRUE(VelocityReference(MakeTwist({0.5, 0, 0}, {0, 0, 0}), mount, level, o)
                  .head<3>()
                  .isApprox(Eigen::Vector3d(0, -0.5, 0), 1e-15));
  EXPECT_TRUE(VelocityReference(MakeTwist({0, 0.5, 0}, {0, 0, 0}), mount, level, o)
                  .head<3>()
                  .isApprox(Eigen::Vector3d(0, 0, -0.5), 1e-15));
}

// A heading offset rotates the body velocity into H: yawed +90 degrees (left),
// flying forward along x_B is +y in H.
TEST(VelocityReference, YawRotatesBodyVelocityIntoHeadingFrame) {
  CameraMount mount;
  mount.R_BC = ForwardMount();
  const State x = VelocityReference(MakeTwist({0, 0, 1.0}, {0, 0, 0}), mount, {0.0, 0.0, M_PI / 2}, ReferenceOptions{});
  EXPECT_NEAR(x[0], 0.0, 1e-15);
  EXPECT_NEAR(x[1], 1.0, 1e-15);
  EXPECT_NEAR(x[2], 0.0, 1e-15);
}

// The full attitude enters as ZYX Euler angles: compare with a rotation
// composed from elementary axis rotations (not the code's own RotationWB).
TEST(VelocityReference, AttitudeUsesZyxEulerAngles) {
  CameraMount mount;
  mount.R_BC = ForwardMount();
  const Eigen::Vector3d alpha(0.2, -0.3, 0.7);
  const Twist v_c = MakeTwist({0.1, 0.2, 0.8}, {0.0, 0.0, 0.0});
  const State x = VelocityReference(v_c, mount, alpha, ReferenceOptions{});
  const Eigen::Vector3d expected = ZyxRotation(alpha) * mount.R_BC * v_c.head<3>();
  EXPECT_LT((x.head<3>() - expected).norm(), 1e-15);
  // Pitch down (positive pitch about y_B, z up) tilts forward flight downwards.
  const State pitched = VelocityReference(MakeTwist({0, 0, 1.0}, {0, 0, 0}), mount, {0.0, 0.1, 0.0}, {});
  EXPECT_LT(pitched[2], 0.0);
}

// Lever arm: v_c is the velocity of the camera centre. Reference: move a
// rigid body with origin velocity v_B and rate omega_B, differentiate the
// camera centre's world position numerically, express it in C. The option
// must recover the origin velocity; without it the difference is omega x p.
TEST(VelocityReference, LeverArmRecoversBodyOriginVelocity) {
  CameraMount mount;
  mount.R_BC = ForwardMount();
  mount.p_BC_m = {0.12, -0.03, -0.05};
  const Eigen::Vector3d alpha(0.05, -0.08, 0.3);
  const Eigen::Matrix3d R_HB = ZyxRotation(alpha);
  const Eigen::Vector3d v_B(0.3, -0.1, 0.2);       // origin velocity, body axes
  const Eigen::Vector3d omega_B(0.4, -0.7, 0.9);   // body rates
  const auto camera_centre_H = [&](double t) {
    const Eigen::Matrix3d R = R_HB * Eigen::AngleAxisd(omega_B.norm() * t, omega_B.normalized()).toRotationMatrix();
    const Eigen::Vector3d p = t * (R_HB * v_B);  // a straight path of the origin: same tangent at t = 0
    return Eigen::Vector3d(p + R * mount.p_BC_m);
  };
  const double h = 1e-6;
  const Eigen::Vector3d v_camera_H = (camera_centre_H(h) - camera_centre_H(-h)) / (2.0 * h);
  const Twist v_c = MakeTwist(mount.R_BC.transpose() * R_HB.transpose() * v_camera_H, mount.R_BC.transpose() * omega_B);

  ReferenceOptions with;
  with.lever_arm = true;
  const State x = VelocityReference(v_c, mount, alpha, with);
  EXPECT_LT((x.head<3>() - R_HB * v_B).norm(), 1e-8);

  const State without = VelocityReference(v_c, mount, alpha, ReferenceOptions{});
  EXPECT_LT((without.head<3>() - R_HB * (v_B + omega_B.cross(mount.p_BC_m))).norm(), 1e-8);
  EXPECT_GT((without.head<3>() - x.head<3>()).norm(), 0.05);
}

// (19) reproduced by kPaper: body rates R_BC omega_c with the z rate dropped;
// kZero asks for none. The attitude reference is zero either way (18).
TEST(VelocityReference, BodyRateOptions) {
  CameraMount mount;
  mount.R_BC = ForwardMount();
  const Twist v_c = MakeTwist({0.1, 0.2, 0.3}, {0.4, -0.5, 0.6});
  const Eigen::Vector3d alpha(0.1, -0.1, 0.2);
  ReferenceOptions o;
  o.body_rates = BodyRateReference::kPaper;
  const State paper = VelocityReference(v_c, mount, alpha, o);
  // omega_B = R_BC [0.4, -0.5, 0.6] = [0.6, -0.4, 0.5]; z dropped.
  EXPECT_LT((paper.tail<3>() - Eigen::Vector3d(0.6, -0.4, 0.0)).norm(), 1e-15);
  EXPECT_TRUE(paper.segment<3>(3).isZero());
  const State zero = VelocityReference(v_c, mount, alpha, ReferenceOptions{});
  EXPECT_TRUE(zero.tail<6>().isZero());
  EXPECT_EQ(paper.head<3>(), zero.head<3>());
}

// max_speed_mps caps the norm of v* and keeps its direction; 0 means no cap.
TEST(VelocityReference, MaxSpeedClampsNormAndKeepsDirection) {
  CameraMount mount;
  mount.R_BC = ForwardMount();
  const Twist fast = MakeTwist({0.6, -0.8, 1.2}, {0, 0, 0});
  const Eigen::Vector3d alpha(0.0, 0.0, 0.4);
  const State free_x = VelocityReference(fast, mount, alpha, ReferenceOptions{});
  ReferenceOptions o;
  o.max_speed_mps = 0.5;
  const State capped = VelocityReference(fast, mount, alpha, o);
  EXPECT_NEAR(capped.head<3>().norm(), 0.5, 1e-15);
  EXPECT_LT((capped.head<3>().normalized() - free_x.head<3>().normalized()).norm(), 1e-15);
  const Twist slow = MakeTwist({0.1, 0.0, 0.2}, {0, 0, 0});
  EXPECT_EQ(VelocityReference(slow, mount, alpha, o), VelocityReference(slow, mount, alpha, ReferenceOptions{}));
}

TEST(VelocityReference, ValidationNamesTheField) {
  EXPECT_TRUE(IsOk(ReferenceOptions{}.Validate()));
  ReferenceOptions o;
  o.max_speed_mps = -1.0;
  EXPECT_EQ(ErrorText(o.Validate(), "valid"), "reference.max_speed_mps: must be >= 0 and finite (0: no limit), got -1");
  o.max_speed_mps = std::numeric_limits<double>::infinity();
  EXPECT_EQ(ErrorText(o.Validate(), "valid"), "reference.max_speed_mps: must be >= 0 and finite (0: no limit), got inf");
}

TEST(VelocityReference, BodyRateNamesRoundTrip) {
  for (BodyRateReference mode : {BodyRateReference::kZero, BodyRateReference::kPaper})
    EXPECT_EQ(ParseBodyRateReference(ToString(mode)), mode);
  EXPECT_EQ(ParseBodyRateReference("Paper"), std::nullopt);
}

}  // namespace
}  // namespace servobench::controllers
