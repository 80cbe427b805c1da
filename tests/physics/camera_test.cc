// Camera sensor: the controller sees only what it reports, so projection,
// culling, noise statistics and timing are checked against hand formulas.
#include "result_value.h"
#include "servobench/physics/camera.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "servobench/physics/attitude.h"
#include "servobench/physics/target.h"

using servobench::testing::IsOk;

namespace servobench::physics {
namespace {

VehicleState Hovering(const Eigen::Vector3d& p_W, double yaw = 0.0) {
  VehicleState s;
  s.p_W_m = p_W;
  s.q_WB = QuaternionFromEulerZyx({0, 0, yaw});
  return s;
}

TEST(CameraTest, ProjectionMatchesHandPinholeWithoutDistortion) {
  // Level vehicle, default camera looking along body x: a point d ahead, y left
  // and z up of the camera is at x_C = -y, y_C = -z, Z = d, so
  // u = cx - fx y / d, v = cy - fy z / d.
  CameraParams p;
  p.intrinsics.fx_px = 700;
  p.intrinsics.fy_px = 650;
  p.intrinsics.cx_px = 631.3;
  p.intrinsics.cy_px = 355.7;
  p.p_BC_m = {0.1, 0.0, -0.05};
  const CameraModel cam(p);
  const VehicleState truth = Hovering({1.0, -2.0, 1.5});
  const Eigen::Vector3d p_WC = truth.p_W_m + p.p_BC_m;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> lateral(-0.4, 0.4), ahead(1.0, 4.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 50; ++i) points.push_back(p_WC + Eigen::Vector3d(ahead(rng), lateral(rng), lateral(rng)));
  std::vector<FeatureObservation> obs;
  cam.Observe(truth, points, obs);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d r = points[i] - p_WC;
    const double u = 631.3 - 700.0 * r.y() / r.x();
    const double v = 355.7 - 650.0 * r.z() / r.x();
    ASSERT_TRUE(obs[i].visible()) << i;
    EXPECT_NEAR(obs[i].pixel_px.x(), u, 1e-9);
    EXPECT_NEAR(obs[i].pixel_px.y(), v, 1e-9);
    EXPECT_NEAR(obs[i].depth_m, r.x(), 1e-12);
  }
}

TEST(CameraTest, CameraTurnsWithVehicleYaw) {
  // Yawed by +90 deg, body x is world +y: a point straight ahead along +y lands on the principal point.
  const CameraModel cam(CameraParams{});
  const VehicleState truth = Hovering({0, 0, 1}, M_PI / 2);
  std::vector<FeatureObservation> obs;
  const std::vector<Eigen::Vector3d> pts = {{0, 2, 1}, {0.1, 2, 1}};
  cam.Observe(truth, pts, obs);
  ASSERT_TRUE(obs[0].visible());
  EXPECT_NEAR(obs[0].pixel_px.x(), 640.0, 1e-9);
  EXPECT_NEAR(obs[0].pixel_px.y(), 360.0, 1e-9);
  // World +x is then to the vehicle's right: image u grows.
  EXPECT_NEAR(obs[1].pixel_px.x(), 640.0 + 700.0 * 0.1 / 2.0, 1e-9);
}

TEST(CameraTest, PointsBehindOrOutsideImageAreLostNotClamped) {
  const CameraModel cam(CameraParams{});
  const VehicleState truth = Hovering({0, 0, 1});
  // u = 640 - 700 y / d: y = -1 at d = 1 gives u = 1340 > 1280.
  const std::vector<Eigen::Vector3d> pts = {
      {-1.0, 0, 1},      // behind
      {1.0, -1.0, 1},    // right of the image
      {1.0, 0, 1.6},     // above: v = 360 - 700 * 0.6 = -60
      {1.0, 0.9, 1},     // u = 10: inside
      {1e-4, 0, 1},      // nearer than min_depth_m
      {-1.0, 0.001, 1}}; // behind, on the axis (would project into the image if not culled)
  std::vector<FeatureObservation> obs;
  cam.Observe(truth, pts, obs);
  EXPECT_EQ(obs[0].status, FeatureStatus::kBehindCamera);
  EXPECT_EQ(obs[1].status, FeatureStatus::kOutOfImage);
  EXPECT_EQ(obs[2].status, FeatureStatus::kOutOfImage);
  EXPECT_EQ(obs[3].status, FeatureStatus::kVisible);
  EXPECT_NEAR(obs[3].pixel_px.x(), 640.0 - 700.0 * 0.9, 1e-9);
  EXPECT_EQ(obs[4].status, FeatureStatus::kBehindCamera);
  EXPECT_EQ(obs[5].status, FeatureStatus::kBehindCamera);
}

TEST(CameraTest, StrongDistortionDoesNotFoldFarRaysIntoImage) {
  // r^2 k1 with k1 < 0 maps a far-off-axis ray back towards the centre; it must still be lost.
  CameraParams p;
  p.intrinsics.distortion = {-0.4, 0.0, 0.0, 0.0, 0.0};
  const CameraModel cam(p);
  const VehicleState truth = Hovering({0, 0, 1});
  // Ray at x/Z = 2.5: 1 + k1 r^2 = -1.5, so the raw polynomial would put it at u = 640 + 700 * (-3.75).
  // and a ray at 1.8 gives 1 + k1 r^2 = -0.296: u = 640 + 700 * 1.8 * (-0.296) = 267, inside.
  const std::vector<Eigen::Vector3d> pts = {{1.0, -1.8, 1.0}};
  std::vector<FeatureObservation> obs;
  cam.Observe(truth, pts, obs);
  EXPECT_EQ(obs[0].status, FeatureStatus::kOutOfImage);
}

TEST(CameraTest, UndistortInvertsDistortedProjection) {
  // Perception undistorts with the believed intrinsics; with the true ones it must recover x/Z, y/Z.
  CameraIntrinsics in;
  in.distortion = {-0.12, 0.03, 0.001, -0.0005, 0.0};
  const std::vector<Eigen::Vector3d> pts = {{0.2, -0.1, 1.5}, {-0.3, 0.25, 1.2}, {0, 0, 2}};
  const auto px = ProjectPoints(in, pts);
  const auto n = PixelsToNormalized(in, px);
  for (size_t i = 0; i < pts.size(); ++i) {
    EXPECT_NEAR(n[i].x(), pts[i].x() / pts[i].z(), 1e-9);
    EXPECT_NEAR(n[i].y(), pts[i].y() / pts[i].z(), 1e-9);
  }
}

TEST(CameraTest, DepthNoiseSampleSigmaMatchesStereoFormulaWithin5Percent) {
  // sigma_Z = Z^2 sigma_d / (f b): at Z = 2 m, sigma_d = 0.5 px, f = 700, b = 0.12: 0.0238 m.
  CameraParams p;
  p.disparity_noise_px = 0.5;
  p.pixel_noise_px = 0.7;
  CameraSensor sensor(p, 0.01, 123);
  const VehicleState truth = Hovering({0, 0, 1});
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 10; ++i) pts.push_back({2.0, 0.05 * i - 0.2, 1.0});  // all at Z = 2
  const double sigma_z = 2.0 * 2.0 * 0.5 / (700.0 * 0.12);
  double sum = 0, sq = 0, sq_u = 0;
  int n = 0;
  for (int k = 0; k < 10000; ++k) {
    const CameraFrame* f = sensor.Tick(k, 0.01 * k, truth, pts);
    ASSERT_NE(f, nullptr);
    for (size_t i = 0; i < pts.size(); ++i) {
      const double dz = f->features[i].depth_m - 2.0;
      const double du = f->features[i].pixel_px.x() - (640.0 - 700.0 * pts[i].y() / 2.0);
      sum += dz;
      sq += dz * dz;
      sq_u += du * du;
      ++n;
    }
  }
  ASSERT_EQ(n, 100000);
  EXPECT_NEAR(std::sqrt(sq / n), sigma_z, 0.05 * sigma_z);
  EXPECT_NEAR(sum / n, 0.0, 5 * sigma_z / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sq_u / n), 0.7, 0.05 * 0.7);
}

TEST(CameraTest, FrameRateAndLatencyDelayDelivery) {
  // 25 Hz on a 100 Hz loop: capture every 4th tick; latency 3 ticks: delivered 3 ticks later.
  CameraParams p;
  p.frame_rate_hz = 25;
  p.latency_ticks = 3;
  CameraSensor sensor(p, 0.01, 1);
  ASSERT_EQ(sensor.ticks_per_frame(), 4);
  const std::vector<Eigen::Vector3d> pts = {{2.0, 0, 1}};
  std::vector<std::int64_t> delivered_at, captured_at;
  for (std::int64_t k = 0; k < 20; ++k) {
    // The vehicle moves sideways: a delivered frame must show the pose of its capture tick.
    const VehicleState truth = Hovering({0, 0.01 * static_cast<double>(k), 1});
    if (const CameraFrame* f = sensor.Tick(k, 0.01 * static_cast<double>(k), truth, pts)) {
      delivered_at.push_back(k);
      captured_at.push_back(f->capture_tick);
      const double y_at_capture = 0.01 * static_cast<double>(f->capture_tick);
      EXPECT_NEAR(f->features[0].pixel_px.x(), 640.0 + 700.0 * y_at_capture / 2.0, 1e-9);
    }
    if (k < 3) {
      EXPECT_FALSE(sensor.latest().has_value());
    }
  }
  EXPECT_EQ(delivered_at, (std::vector<std::int64_t>{3, 7, 11, 15, 19}));
  EXPECT_EQ(captured_at, (std::vector<std::int64_t>{0, 4, 8, 12, 16}));
}

TEST(CameraTest, DropoutRateMatchesProbability) {
  CameraParams p;
  p.dropout_probability = 0.3;
  CameraSensor sensor(p, 0.01, 5);
  const std::vector<Eigen::Vector3d> pts = {{2.0, 0, 1}, {2.0, 0.1, 1}, {2.0, -0.1, 1}, {2.0, 0, 1.1}};
  int dropped = 0, total = 0;
  for (int k = 0; k < 10000; ++k) {
    const CameraFrame* f = sensor.Tick(k, 0.01 * k, Hovering({0, 0, 1}), pts);
    for (const auto& o : f->features) {
      dropped += o.status == FeatureStatus::kDropped;
      ++total;
    }
  }
  // Binomial: sd = sqrt(p (1 - p) / n) = 0.0023 for n = 4e4.
  EXPECT_NEAR(static_cast<double>(dropped) / total, 0.3, 0.012);
}

TEST(CameraTest, SameSeedGivesIdenticalFrames) {
  CameraParams p;
  p.pixel_noise_px = 1.0;
  p.disparity_noise_px = 0.3;
  p.dropout_probability = 0.1;
  CameraSensor a(p, 0.01, 77), b(p, 0.01, 77);
  const std::vector<Eigen::Vector3d> pts = {{2.0, 0, 1}, {2.0, 0.1, 1}};
  for (int k = 0; k < 100; ++k) {
    const CameraFrame* fa = a.Tick(k, 0.01 * k, Hovering({0, 0, 1}), pts);
    const CameraFrame* fb = b.Tick(k, 0.01 * k, Hovering({0, 0, 1}), pts);
    for (size_t i = 0; i < pts.size(); ++i) {
      ASSERT_EQ(fa->features[i].status, fb->features[i].status);
      ASSERT_EQ(fa->features[i].pixel_px, fb->features[i].pixel_px);
      ASSERT_EQ(fa->features[i].depth_m, fb->features[i].depth_m);
    }
  }
}

TEST(CameraTest, SquareTargetFacingCameraProjectsAsCentredSquare) {
  // A 0.3 m square 1.3 m ahead (the paper's set-up) is a square of side f 0.3 / 1.3 px.
  const Eigen::Vector3d p_WT(1.3, 0, 1.0);
  const Target t = MakeSquareTarget(0.3, p_WT, FacingOrientation(Eigen::Vector3d::UnitX()));
  ASSERT_TRUE(IsOk(t.Validate()));
  const CameraModel cam(CameraParams{});
  std::vector<FeatureObservation> obs;
  cam.Observe(Hovering({0, 0, 1}), t.PointsW(), obs);
  const double half = 700.0 * 0.15 / 1.3;
  for (const auto& o : obs) {
    ASSERT_TRUE(o.visible());
    EXPECT_NEAR(std::abs(o.pixel_px.x() - 640.0), half, 1e-9);
    EXPECT_NEAR(std::abs(o.pixel_px.y() - 360.0), half, 1e-9);
    EXPECT_NEAR(o.depth_m, 1.3, 1e-12);
  }
}

}  // namespace
}  // namespace servobench::physics

namespace servobench::physics {
namespace {

// The per-tick pixels -> normalised path: the pinhole inverse for
// distortion-free intrinsics must equal cv::undistortPoints (the
// vector-returning PixelsToNormalized) to rounding; with distortion it must
// be cv::undistortPoints itself.
TEST(CameraTest, PerTickNormalizationEqualsUndistortPoints) {
  CameraIntrinsics in;
  in.fx_px = 712.5;
  in.fy_px = 698.25;
  in.cx_px = 640.3;
  in.cy_px = 361.9;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1280.0), v(0.0, 720.0);
  std::vector<Eigen::Vector2d> px;
  for (int i = 0; i < 200; ++i) px.push_back({u(rng), v(rng)});
  ASSERT_TRUE(IsDistortionFree(in));
  std::vector<Eigen::Vector2d> fast;
  PixelsToNormalized(in, px, fast);
  const std::vector<Eigen::Vector2d> reference = PixelsToNormalized(in, std::span<const Eigen::Vector2d>(px));
  ASSERT_EQ(fast.size(), reference.size());
  for (std::size_t i = 0; i < px.size(); ++i) EXPECT_LT((fast[i] - reference[i]).norm(), 1e-12) << i;

  in.distortion = {-0.28, 0.07, 1e-4, -2e-4, 0.0};
  ASSERT_FALSE(IsDistortionFree(in));
  PixelsToNormalized(in, px, fast);
  const std::vector<Eigen::Vector2d> distorted = PixelsToNormalized(in, std::span<const Eigen::Vector2d>(px));
  ASSERT_EQ(fast.size(), distorted.size());
  for (std::size_t i = 0; i < px.size(); ++i) EXPECT_EQ(fast[i], distorted[i]) << i;
}

// ProjectPoint is cv::projectPoints written out: on random points in front
// of the camera, across the image and beyond it, with no distortion, the
// paper_real-like barrel distortion and random coefficients of each sign,
// it must give cv::projectPoints' pixel to 1e-9 px (it is written to give the
// same bits; the tolerance is what the per-tick path needs).
TEST(CameraTest, ProjectPointEqualsCvProjectPoints) {
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> lateral(-1.5, 1.5), depth(0.2, 8.0), coefficient(-0.3, 0.3);
  std::vector<CameraIntrinsics> cameras(3);
  cameras[1].distortion = {-0.28, 0.07, 1e-4, -2e-4, 0.01};
  cameras[2].fx_px = 655.5;
  cameras[2].fy_px = 701.25;
  cameras[2].cx_px = 633.7;
  cameras[2].cy_px = 371.1;
  for (double& k : cameras[2].distortion) k = coefficient(rng);
  const cv::Vec3d zero(0, 0, 0);
  for (const CameraIntrinsics& in : cameras) {
    std::vector<cv::Point3d> object;
    for (int i = 0; i < 2000; ++i) {
      const double z = depth(rng);
      object.push_back({lateral(rng) * z, lateral(rng) * z, z});
    }
    const cv::Matx33d K(in.fx_px, 0, in.cx_px, 0, in.fy_px, in.cy_px, 0, 0, 1);
    std::vector<cv::Point2d> expected;
    cv::projectPoints(object, zero, zero, K, std::vector<double>(in.distortion.begin(), in.distortion.end()), expected);
    ASSERT_EQ(expected.size(), object.size());
    double worst = 0.0;
    for (std::size_t i = 0; i < object.size(); ++i) {
      const Eigen::Vector2d px = ProjectPoint(in, {object[i].x, object[i].y, object[i].z});
      worst = std::max(worst, (px - Eigen::Vector2d(expected[i].x, expected[i].y)).norm());
    }
    EXPECT_LE(worst, 1e-9) << "k1 = " << in.distortion[0];
  }
}

}  // namespace
}  // namespace servobench::physics
