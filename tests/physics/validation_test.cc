// Bad input: a scenario author must learn which field is wrong and what range
// is accepted, before a run starts rather than as a diverged trial.
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "result_value.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/estimator.h"
#include "servobench/physics/target.h"
#include "servobench/physics/world.h"

using servobench::testing::IsOk;

namespace servobench::physics {
namespace {

void ExpectError(const Status& status, const std::string& field, const std::string& range) {
  ASSERT_FALSE(status.ok()) << "expected an error naming " << field;
  const std::string& err = status.error().message;
  EXPECT_NE(err.find(field), std::string::npos) << err;
  EXPECT_NE(err.find(range), std::string::npos) << err;
}

TEST(ValidationTest, DefaultsAreValid) {
  EXPECT_TRUE(IsOk(VehicleParams{}.Validate()));
  EXPECT_TRUE(IsOk(WorldParams{}.Validate()));
  EXPECT_TRUE(IsOk(CameraParams{}.ValidateTiming(0.01)));
  EXPECT_TRUE(IsOk(EstimateNoiseParams{}.Validate()));
}

TEST(ValidationTest, RejectsNonPositiveMass) {
  VehicleParams p;
  p.body.mass_kg = -1;
  ExpectError(p.Validate(), "body.mass_kg", "must be > 0, got -1");
  p.body.mass_kg = 0;
  ExpectError(p.Validate(), "body.mass_kg", "> 0");
}

TEST(ValidationTest, RejectsNonPositiveInertia) {
  VehicleParams p;
  p.body.inertia_kgm2.y() = 0;
  ExpectError(p.Validate(), "body.inertia_kgm2.y", "> 0");
}

TEST(ValidationTest, RejectsInertiaViolatingTriangleInequality) {
  // No rigid body has Izz > Ixx + Iyy.
  VehicleParams p;
  p.body.inertia_kgm2 = {0.03, 0.04, 0.1};
  ExpectError(p.Validate(), "body.inertia_kgm2", "triangle inequality");
  ExpectError(p.Validate(), "body.inertia_kgm2", "Iz <= Ix + Iy");
}

TEST(ValidationTest, PaperInertiaIsRejectedUnlessExplicitlyAllowed) {
  // Sec. IV-A's diag(0.034, 0.046, 0.098) is not a rigid body's; reproducing it is a deliberate choice.
  VehicleParams p;
  p.body.inertia_kgm2 = {0.034, 0.046, 0.098};
  ExpectError(p.Validate(), "body.inertia_kgm2", "allow_nonphysical_inertia");
  p.body.allow_nonphysical_inertia = true;
  EXPECT_TRUE(IsOk(p.Validate()));
}

TEST(ValidationTest, RejectsNonPositiveArmLength) {
  VehicleParams p;
  p.rotor_geometry.arm_length_m = 0;
  ExpectError(p.Validate(), "rotor_geometry.arm_length_m", "> 0");
  VehicleParams q;
  q.mixer.geometry.arm_length_m = -0.1;
  ExpectError(q.Validate(), "mixer.geometry.arm_length_m", "> 0");
}

TEST(ValidationTest, RejectsMaxThrustBelowHoverSayingVehicleCannotHover) {
  VehicleParams p;
  p.rotor.max_thrust_n = 3.0;  // 12 N < 1.5 kg * 9.81
  ExpectError(p.Validate(), "rotor.max_thrust_n", "cannot hover");
  ExpectError(p.Validate(), "rotor.max_thrust_n", ">= 3.67");
}

TEST(ValidationTest, RejectsZeroOrNegativeFocalLength) {
  CameraParams c;
  c.intrinsics.fx_px = 0;
  ExpectError(c.Validate(), "camera.intrinsics.fx_px", "> 0");
  c.intrinsics.fx_px = 700;
  c.intrinsics.fy_px = -5;
  ExpectError(c.Validate(), "camera.intrinsics.fy_px", "> 0");
}

TEST(ValidationTest, RejectsZeroResolution) {
  CameraParams c;
  c.intrinsics.width_px = 0;
  ExpectError(c.Validate(), "camera.intrinsics.width_px", ">= 1");
  c.intrinsics.width_px = 640;
  c.intrinsics.height_px = 0;
  ExpectError(c.Validate(), "camera.intrinsics.height_px", ">= 1");
}

TEST(ValidationTest, RejectsPhysicsStepNotDividingControlPeriod) {
  WorldParams w;
  w.physics_step_s = 0.003;
  ExpectError(w.Validate(), "world.physics_step_s", "must divide control_period_s");
  w.physics_step_s = 0.0025;  // 4 steps: fine
  EXPECT_TRUE(IsOk(w.Validate()));
  w.physics_step_s = -0.001;
  ExpectError(w.Validate(), "world.physics_step_s", "> 0");
}

TEST(ValidationTest, RejectsCameraRateNotAWholeNumberOfControlPeriods) {
  CameraParams c;
  c.frame_rate_hz = 30;  // 3.33 ticks at 100 Hz
  ExpectError(c.ValidateTiming(0.01), "camera.frame_rate_hz", "whole number");
  c.frame_rate_hz = 200;  // faster than the loop
  ExpectError(c.ValidateTiming(0.01), "camera.frame_rate_hz", "whole number");
}

TEST(ValidationTest, RejectsBadCameraNoiseAndDropout) {
  CameraParams c;
  c.dropout_probability = 1.5;
  ExpectError(c.Validate(), "camera.dropout_probability", "[0, 1]");
  CameraParams d;
  d.baseline_m = 0;
  ExpectError(d.Validate(), "camera.baseline_m", "> 0");
  CameraParams r;
  r.R_BC = 2.0 * Eigen::Matrix3d::Identity();
  ExpectError(r.Validate(), "camera.R_BC", "rotation");
}

TEST(ValidationTest, RejectsTargetsWithFewOrCollinearPoints) {
  Target t;
  t.points_T_m = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  ExpectError(t.Validate(), "target.points_T_m", ">= 4");
  t.points_T_m = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  ExpectError(t.Validate(), "target.points_T_m", "collinear");
  t.points_T_m = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0.1}};
  ExpectError(t.Validate(), "target.points_T_m[", "coplanar");
}

// What the constructors of World, VehicleModel, CameraSensor and
// StateEstimator assert (their preconditions), and RunEpisode reports.
TEST(ValidationTest, TheConstructorsPreconditionsNameTheField) {
  WorldParams w;
  w.physics_step_s = 0.003;
  ExpectError(w.Validate(), "world.physics_step_s", "whole number");
  VehicleParams p;
  p.body.mass_kg = -1;
  ExpectError(p.Validate(kStandardGravityMps2), "body.mass_kg", "must be > 0, got -1");
  CameraParams c;
  c.frame_rate_hz = 30;
  ExpectError(c.ValidateTiming(0.01), "camera.frame_rate_hz", "whole number (>= 1) of control periods");
  EstimateNoiseParams n;
  n.velocity_sigma_mps = -1;
  ExpectError(n.Validate(), "estimate_noise.velocity_sigma_mps", "must be >= 0, got -1");
}

}  // namespace
}  // namespace servobench::physics
