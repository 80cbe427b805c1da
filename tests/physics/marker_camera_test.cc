// Rendered camera: what the controller sees in rendered mode is what the
// detector finds in these images, so the renderer is checked against the
// analytic projection (cv::projectPoints of the true corners), the noise
// model against its formula, and the ROI shortcut against the full frame.
#include "random_wall.h"
#include "result_value.h"
#include "servobench/physics/marker_camera.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/target.h"

using servobench::testing::IsOk;

namespace servobench::physics {
namespace {

constexpr double kSide = 0.3;

// A level vehicle at the origin looking along +x at a marker `distance_m`
// ahead, optionally seen from `angle_deg` around the vertical (the vehicle
// moves on a circle and yaws to keep the marker centred).
struct Scene {
  Target target;
  VehicleState truth;
};

Scene FacingScene(double distance_m, double angle_deg = 0.0, double left_m = 0.0, double up_m = 0.0) {
  Scene s;
  const Eigen::Vector3d p_WT(0.0, 0.0, 1.5);
  s.target = MakeSquareTarget(kSide, p_WT, FacingOrientation({1, 0, 0}));
  const double a = angle_deg * M_PI / 180.0;
  s.truth.p_W_m = p_WT - distance_m * Eigen::Vector3d(std::cos(a), std::sin(a), 0) + Eigen::Vector3d(0, left_m, up_m);
  s.truth.q_WB = QuaternionFromEulerZyx({0, 0, a});
  return s;
}

RenderParams NoiseFree() {
  RenderParams r;
  r.marker.size_m = kSide;
  r.photometric.shot_noise = false;
  r.photometric.read_noise_e = 0.0;
  return r;
}

std::vector<Eigen::Vector2d> TruePixels(const CameraParams& camera, const Scene& s) {
  const CameraModel model(camera);
  std::vector<Eigen::Vector3d> points_C;
  for (const auto& p_W : s.target.PointsW()) points_C.push_back(model.PointInCamera(s.truth, p_W));
  return ProjectPoints(camera.intrinsics, points_C);
}

double MaxCornerError(const Detection& d, const std::vector<Eigen::Vector2d>& truth) {
  double worst = 0.0;
  for (std::size_t i = 0; i < 4; ++i) worst = std::max(worst, (d.corners_px[i] - truth[i]).norm());
  return worst;
}

std::uint64_t Fnv1a(const GrayImage& image) {
  std::uint64_t h = 0xCBF29CE484222325ULL;
  for (const std::uint8_t p : image.pixels) h = (h ^ p) * 0x100000001B3ULL;
  return h;
}

// cv::aruco's CORNER_REFINE_SUBPIX (cv::cornerSubPix) pulls the corner of a
// single square towards its inside: the gradients near the vertex of an
// anti-aliased L-corner point along the diagonal. Measured on this image,
// 0.19 px at the default window of 5 px, 0.12 px at 15 px: the issue's
// 0.1 px is a property the detector does not have (docs/rendered_camera.md).
constexpr double kSubpixCornerBiasPx = 0.25;

Eigen::Vector2d Centroid(const std::array<Eigen::Vector2d, 4>& c) { return 0.25 * (c[0] + c[1] + c[2] + c[3]); }

TEST(MarkerCameraTest, FrontoParallelCornersMatchTheProjection) {
  // The paper's geometry (1.3 m, fx 700): the corners, in the target's
  // point order, sit where cv::projectPoints puts the true corners, up to
  // the detector's symmetric inward bias; their centroid (bias cancels) to
  // 0.02 px, which checks the renderer's geometry itself.
  const CameraParams camera;
  const Scene s = FacingScene(1.3, 0.0, 0.05, -0.03);
  const MarkerRenderer renderer(camera, NoiseFree());
  const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
  ASSERT_TRUE(d.detected);
  const std::vector<Eigen::Vector2d> truth = TruePixels(camera, s);
  EXPECT_LT(MaxCornerError(d, truth), kSubpixCornerBiasPx);
  const std::array<Eigen::Vector2d, 4> t = {truth[0], truth[1], truth[2], truth[3]};
  EXPECT_LT((Centroid(d.corners_px) - Centroid(t)).norm(), 0.02);
}

// A noise-free frame of scene s (one exposure pose, the sheet's region plus 4
// px) and the grey levels of the sheet's white and of its ink.
struct NoiseFreeFrame {
  GrayImage image;
  double white = 0.0;
  double black = 0.0;
};

NoiseFreeFrame RenderNoiseFree(const CameraParams& camera, const Scene& s) {
  const RenderParams r = NoiseFree();
  const MarkerRenderer renderer(camera, r);
  const auto poses = renderer.ExposurePoses(s.truth, s.target);
  const double e = r.photometric.electrons_per_ms * r.photometric.exposure_ms * r.photometric.gain_dn_per_e;
  return {renderer.Render(poses, renderer.SheetRegion(poses, 4), 1, 0), r.photometric.white_level * e,
          r.photometric.black_level * e};
}

TEST(MarkerCameraTest, EdgePixelsCarryTheirAreaCoverage) {
  // Anti-aliasing, independent of the detector: a pixel cut by the marker's
  // vertical outer edge has the ink-covered fraction of its area, exactly
  // (exact-area coverage: only the 8-bit rounding remains).
  const CameraParams camera;
  const Scene s = FacingScene(1.3, 0.0, 0.05, -0.03);
  const std::vector<Eigen::Vector2d> truth = TruePixels(camera, s);
  const auto& [img, white, black] = RenderNoiseFree(camera, s);
  for (const std::size_t corner : {std::size_t{0}, std::size_t{1}}) {  // right and left edges
    const double edge_u = truth[corner].x();
    const int u = static_cast<int>(std::lround(edge_u));
    const double ink = corner == 0 ? std::clamp(edge_u - (u - 0.5), 0.0, 1.0) : std::clamp(u + 0.5 - edge_u, 0.0, 1.0);
    const int v = static_cast<int>(std::lround(0.5 * (truth[0].y() + truth[3].y())));
    EXPECT_NEAR(img.at(u, v), white - ink * (white - black), 0.5 + 1e-9) << "corner " << corner;
  }
}

// The fraction of pixel (u, v) (centre at integers) on the side of the line
// through a and b (|slope| < 1) that holds `inside`, by the midpoint rule
// over 20000 columns of the pixel: each column's covered part is a clamped
// length, so the rule is exact to about 1e-8 (an independent closed-form
// reference for the renderer's polygon clipping).
double CoverageByColumns(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& inside, int u,
                         int v) {
  const double slope = (b.y() - a.y()) / (b.x() - a.x());
  const auto line_v = [&](double x) { return a.y() + (x - a.x()) * slope; };
  const bool below = inside.y() > line_v(inside.x());  // image v grows downwards
  constexpr int kColumns = 20000;
  double covered = 0.0;
  for (int k = 0; k < kColumns; ++k) {
    const double x = u - 0.5 + (k + 0.5) / kColumns;
    const double l = line_v(x);
    covered += below ? std::clamp(v + 0.5 - l, 0.0, 1.0) : std::clamp(l - (v - 0.5), 0.0, 1.0);
  }
  return covered / kColumns;
}

TEST(MarkerCameraTest, ObliqueEdgePixelsCarryTheirAreaCoverage) {
  // The camera rolled 20 degrees: the marker's outer edges cross the pixel
  // grid obliquely. Pixels along the middle of the flatter edges (away from
  // the corners, the border cell's inner edges a cell away) carry the inked
  // fraction of their area, to the 8-bit rounding.
  const CameraParams camera;
  Scene s = FacingScene(1.3, 0.0, 0.04, -0.02);
  s.truth.q_WB = QuaternionFromEulerZyx({20.0 * M_PI / 180.0, 0.0, 0.0});
  const std::vector<Eigen::Vector2d> truth = TruePixels(camera, s);
  const auto& [img, white, black] = RenderNoiseFree(camera, s);
  const Eigen::Vector2d centre = 0.25 * (truth[0] + truth[1] + truth[2] + truth[3]);
  int partial = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = truth[i];
    const Eigen::Vector2d& b = truth[(i + 1) % 4];
    if (std::abs(b.y() - a.y()) >= std::abs(b.x() - a.x())) continue;  // the steeper edges: by rows, not done here
    for (double t = 0.3; t <= 0.7; t += 0.01) {
      const Eigen::Vector2d p = a + t * (b - a);
      const int u = static_cast<int>(std::lround(p.x()));
      for (int v = static_cast<int>(std::lround(p.y())) - 1; v <= static_cast<int>(std::lround(p.y())) + 1; ++v) {
        const double ink = CoverageByColumns(a, b, centre, u, v);
        partial += ink > 0.05 && ink < 0.95 ? 1 : 0;
        EXPECT_NEAR(img.at(u, v), white - ink * (white - black), 0.5 + 1e-6) << "edge " << i << " pixel " << u << ", " << v;
      }
    }
  }
  EXPECT_GT(partial, 40);  // many pixels are cut by the edge, not just inside or outside it
}

TEST(MarkerCameraTest, EveryFamilyIsDetectedWithItsId) {
  // Each supported dictionary must render a marker its own detector decodes.
  for (const MarkerFamily f : {MarkerFamily::kAruco4x4_50, MarkerFamily::kAruco6x6_250, MarkerFamily::kAprilTag36h11}) {
    RenderParams r = NoiseFree();
    r.marker.family = f;
    r.marker.id = 7;
    const CameraParams camera;
    const Scene s = FacingScene(1.3);
    const MarkerRenderer renderer(camera, r);
    const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
    ASSERT_TRUE(d.detected) << ToString(f);
    EXPECT_LT(MaxCornerError(d, TruePixels(camera, s)), kSubpixCornerBiasPx) << ToString(f);
  }
}

TEST(MarkerCameraTest, DistortedCornersMatchAfterUndistortion) {
  // With lens distortion the image is warped through the true model; after
  // undistortion with the same model the corners must still be where the
  // pinhole says (in pixels of the undistorted image), up to the detector's
  // corner bias; the edges are curved here, so a little more than fronto.
  CameraParams camera;
  camera.intrinsics.distortion = {-0.12, 0.03, 0.0005, -0.0003, 0.0};
  const Scene s = FacingScene(1.3, 0.0, 0.12, 0.08);
  const MarkerRenderer renderer(camera, NoiseFree());
  const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
  ASSERT_TRUE(d.detected);
  const std::vector<Eigen::Vector2d> detected(d.corners_px.begin(), d.corners_px.end());
  const std::vector<Eigen::Vector2d> n_det = PixelsToNormalized(camera.intrinsics, detected);
  const std::vector<Eigen::Vector2d> n_true = PixelsToNormalized(camera.intrinsics, TruePixels(camera, s));
  for (std::size_t i = 0; i < 4; ++i) {
    const Eigen::Vector2d err_px((n_det[i] - n_true[i]).x() * camera.intrinsics.fx_px,
                                 (n_det[i] - n_true[i]).y() * camera.intrinsics.fy_px);
    EXPECT_LT(err_px.norm(), kSubpixCornerBiasPx + 0.05) << "corner " << i;
  }
}

// The accuracy checks, with the `lines` refinement (each side fitted
// as a line through sub-pixel edge points, the sides intersected): noise-free,
// no blur, fronto-parallel at 1.3 m, every corner within 0.1 px of the
// analytic projection; with distortion, within 0.15 px after undistortion.
RenderParams LineFit() {
  RenderParams r = NoiseFree();
  r.detector.corner_refinement = CornerRefinement::kLines;
  return r;
}

TEST(MarkerCameraTest, LineFitCornersAreWithinATenthOfAPixel) {
  const CameraParams camera;
  for (const auto& [left, up] : {std::pair{0.05, -0.03}, std::pair{0.0, 0.0}, std::pair{-0.11, 0.07}}) {
    const Scene s = FacingScene(1.3, 0.0, left, up);
    const MarkerRenderer renderer(camera, LineFit());
    const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
    ASSERT_TRUE(d.detected);
    EXPECT_LT(MaxCornerError(d, TruePixels(camera, s)), 0.1) << "left " << left << " up " << up;
  }
  // The same views with cv::aruco's subpix alone miss 0.1 px (its inward bias, above).
  const Scene s = FacingScene(1.3, 0.0, 0.05, -0.03);
  const Detection subpix = MarkerRenderer(camera, NoiseFree()).Capture(s.truth, s.target, 1, 0);
  EXPECT_GT(MaxCornerError(subpix, TruePixels(camera, s)), 0.1);
}

TEST(MarkerCameraTest, LineFitCornersWithDistortionAreWithin015PxAfterUndistortion) {
  CameraParams camera;
  camera.intrinsics.distortion = {-0.12, 0.03, 0.0005, -0.0003, 0.0};
  const Scene s = FacingScene(1.3, 0.0, 0.12, 0.08);
  const MarkerRenderer renderer(camera, LineFit());
  const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
  ASSERT_TRUE(d.detected);
  const std::vector<Eigen::Vector2d> detected(d.corners_px.begin(), d.corners_px.end());
  const std::vector<Eigen::Vector2d> n_det = PixelsToNormalized(camera.intrinsics, detected);
  const std::vector<Eigen::Vector2d> n_true = PixelsToNormalized(camera.intrinsics, TruePixels(camera, s));
  for (std::size_t i = 0; i < 4; ++i) {
    const Eigen::Vector2d err_px((n_det[i] - n_true[i]).x() * camera.intrinsics.fx_px,
                                 (n_det[i] - n_true[i]).y() * camera.intrinsics.fy_px);
    EXPECT_LT(err_px.norm(), 0.15) << "corner " << i;
  }
}

TEST(MarkerCameraTest, LineFitHoldsAtAnAngleWithGammaAndAtRange) {
  // Off-axis (40 degrees) and a display gamma of 2.2 (the refinement
  // linearises with it): 0.1 px; a 26 px marker at 8 m (18 edge points a
  // side, a 1.7 px window across the edge): 0.15 px.
  const CameraParams camera;
  RenderParams r = LineFit();
  r.photometric.gamma = 2.2;
  for (const auto& [distance, angle, bound] : {std::tuple{1.3, 40.0, 0.1}, std::tuple{8.0, 0.0, 0.15}}) {
    const Scene s = FacingScene(distance, angle);
    const MarkerRenderer renderer(camera, r);
    const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
    ASSERT_TRUE(d.detected) << distance << " m, " << angle << " deg";
    EXPECT_LT(MaxCornerError(d, TruePixels(camera, s)), bound) << distance << " m, " << angle << " deg";
  }
}

TEST(MarkerCameraTest, UndistortionTablesAreSharedOnlyBetweenEqualIntrinsics) {
  // The per-pixel undistortion table is cached process-wide by the
  // intrinsics: a camera differing only in p2 must get its own table (a
  // different image), the same intrinsics again the same image.
  CameraParams a;
  a.intrinsics.distortion = {-0.12, 0.03, 0.0005, -0.0003, 0.0};
  CameraParams b = a;
  b.intrinsics.distortion[3] = 0.004;
  const Scene s = FacingScene(1.3, 0.0, 0.12, 0.08);
  const auto image = [&s](const CameraParams& camera) {
    const MarkerRenderer renderer(camera, NoiseFree());
    const auto poses = renderer.ExposurePoses(s.truth, s.target);
    return Fnv1a(renderer.Render(poses, renderer.SheetRegion(poses, 4), 1, 0));
  };
  const std::uint64_t first = image(a);
  EXPECT_NE(image(b), first);
  EXPECT_EQ(image(a), first);
}

TEST(MarkerCameraTest, NoiseMatchesShotPlusReadModel) {
  // A uniform grey field (marker out of view): the DN mean is gain * e and
  // the spread gain * sqrt(e + read^2), the documented sensor model.
  RenderParams r = NoiseFree();
  r.photometric.shot_noise = true;
  r.photometric.read_noise_e = 20.0;
  const CameraParams camera;
  const MarkerRenderer renderer(camera, r);
  Scene s = FacingScene(1.3);
  s.truth.q_WB = QuaternionFromEulerZyx({0, 0, M_PI});  // looking away
  const auto poses = renderer.ExposurePoses(s.truth, s.target);
  const GrayImage img = renderer.Render(poses, {100, 100, 400, 300}, 5, 0);
  double sum = 0.0;
  double sum_sq = 0.0;
  for (const std::uint8_t p : img.pixels) {
    sum += p;
    sum_sq += double(p) * p;
  }
  const double n = static_cast<double>(img.pixels.size());
  const double mean = sum / n;
  const double sd = std::sqrt(sum_sq / n - mean * mean);
  const PhotometricParams& ph = r.photometric;
  const double e = ph.background_level * ph.electrons_per_ms * ph.exposure_ms;
  const double expected_sd = ph.gain_dn_per_e * std::sqrt(e + ph.read_noise_e * ph.read_noise_e);
  EXPECT_NEAR(mean, ph.gain_dn_per_e * e, 0.05);
  // 8-bit rounding adds a uniform 1/12 DN^2.
  EXPECT_NEAR(sd, std::sqrt(expected_sd * expected_sd + 1.0 / 12.0), 0.03 * expected_sd);
}

TEST(MarkerCameraTest, SameSeedSameFramesOtherSeedOtherFrames) {
  // Reproducible runs need reproducible images; different seeds must differ.
  RenderParams r = NoiseFree();
  r.photometric.shot_noise = true;
  r.photometric.read_noise_e = 5.0;
  const CameraParams camera;
  const MarkerRenderer renderer(camera, r);
  const Scene s = FacingScene(1.5, 10.0);
  GrayImage a, b, c, d;
  (void)renderer.Capture(s.truth, s.target, 42, 3, &a);
  (void)renderer.Capture(s.truth, s.target, 42, 3, &b);
  (void)renderer.Capture(s.truth, s.target, 43, 3, &c);
  (void)renderer.Capture(s.truth, s.target, 42, 4, &d);
  EXPECT_EQ(Fnv1a(a), Fnv1a(b));
  EXPECT_NE(Fnv1a(a), Fnv1a(c));
  EXPECT_NE(Fnv1a(a), Fnv1a(d));
}

TEST(MarkerCameraTest, RoiAndFullFrameAgreeOnASampleOfViews) {
  // The ROI is a speed-up only: on a sample of noisy views the detection
  // and its corners must equal the full-frame search, with either refinement
  // (`lines` on a textured wall).
  for (const CornerRefinement method : {CornerRefinement::kSubpix, CornerRefinement::kLines}) {
    SCOPED_TRACE(std::string(ToString(method)));
    RenderParams r = NoiseFree();
    r.detector.corner_refinement = method;
    r.photometric.shot_noise = true;
    r.photometric.read_noise_e = 5.0;
    if (method == CornerRefinement::kLines) {  // and on a textured wall: random grey texels, 48 x 36 over 1.6 x 1.2 m
      const auto wall = RandomWall(48, 36, 99u);
      r.background = {wall, "random", 1.6, 1.2, false};
    }
    RenderParams full = r;
    full.roi = false;
    const CameraParams camera;
    const MarkerRenderer with_roi(camera, r);
    const MarkerRenderer without(camera, full);
    int detected = 0;
    for (int k = 0; k < 8; ++k) {
      const Scene s = FacingScene(1.0 + 0.4 * k, -30.0 + 8.0 * k, 0.1 * (k % 3), -0.05 * (k % 2));
      const Detection a = with_roi.Capture(s.truth, s.target, 9, static_cast<std::uint64_t>(k));
      const Detection b = without.Capture(s.truth, s.target, 9, static_cast<std::uint64_t>(k));
      ASSERT_EQ(a.detected, b.detected) << "view " << k;
      if (!a.detected) continue;
      ++detected;
      for (std::size_t i = 0; i < 4; ++i) EXPECT_LT((a.corners_px[i] - b.corners_px[i]).norm(), 1e-3) << "view " << k;
    }
    EXPECT_GE(detected, 6);
  }
}

TEST(MarkerCameraTest, DetectionFailsFarAway) {
  // A 0.3 m marker at 60 m is about 3 px wide: nothing to decode.
  const CameraParams camera;
  const MarkerRenderer renderer(camera, NoiseFree());
  const Scene s = FacingScene(60.0);
  EXPECT_FALSE(renderer.Capture(s.truth, s.target, 1, 0).detected);
}

TEST(MarkerCameraTest, YawRateBlurShiftsCornersToTheMeanPose) {
  // A known body rate during the exposure: the integrated image's edges sit
  // at the time-averaged projection (the mid-exposure pose, to first order),
  // not at the capture pose, and they spread over the swept distance.
  RenderParams r = NoiseFree();
  r.photometric.exposure_ms = 10.0;
  r.photometric.electrons_per_ms = 1000.0;  // white at 180 DN: no saturation
  r.blur_samples = 32;
  const CameraParams camera;
  const MarkerRenderer renderer(camera, r);
  Scene s = FacingScene(1.3);
  s.truth.omega_B_radps = {0.0, 0.0, 1.0};  // 1 rad/s yaw: 700 * 0.01 = 7 px over the exposure
  const Detection d = renderer.Capture(s.truth, s.target, 1, 0);
  ASSERT_TRUE(d.detected);
  Scene mid = s;
  mid.truth.q_WB = s.truth.q_WB * Eigen::Quaterniond(Eigen::AngleAxisd(-0.005, Eigen::Vector3d::UnitZ()));
  const std::vector<Eigen::Vector2d> at_mid = TruePixels(camera, mid);
  const std::vector<Eigen::Vector2d> at_end = TruePixels(camera, s);
  EXPECT_GT((at_mid[0] - at_end[0]).norm(), 3.0);  // the check below can tell the two apart
  EXPECT_LT(MaxCornerError(d, at_mid), 0.6);
  // The left outer edge of the marker on its middle row: a ramp 7 px wide.
  GrayImage img;
  (void)renderer.Capture(s.truth, s.target, 1, 0, &img);
  const int row = static_cast<int>(std::lround(0.5 * (at_mid[1].y() + at_mid[2].y())));
  const double e_full = r.photometric.electrons_per_ms * r.photometric.exposure_ms;
  const double white = r.photometric.gain_dn_per_e * r.photometric.white_level * e_full;
  const double black = r.photometric.gain_dn_per_e * r.photometric.black_level * e_full;
  int ramp = 0;
  const int edge = static_cast<int>(std::lround(at_mid[1].x()));
  for (int u = edge - 12; u <= edge + 12; ++u) {
    const double p = img.at(u, row);
    if (p > black + 0.1 * (white - black) && p < white - 0.1 * (white - black)) ++ramp;
  }
  EXPECT_NEAR(ramp, 0.8 * 7.0, 1.5);
}

TEST(MarkerCameraTest, RejectsIdOutsideTheDictionary) {
  // A typo in the id must be an error naming the field and the range.
  MarkerSpec m;
  m.id = 50;
  const auto err = m.Validate();
  ASSERT_FALSE(err.ok());
  EXPECT_NE(err.error().message.find("marker.id: must be in [0, 49] for aruco_4x4_50"), std::string::npos) << err.error().message;
  PhotometricParams ph;
  ph.exposure_ms = 0.0;
  ASSERT_FALSE(ph.Validate().ok());
  EXPECT_NE(ph.Validate().error().message.find("exposure_ms: must be > 0"), std::string::npos);
}

TEST(MarkerCameraTest, Aruco3SearchesTheRoiAndTheFullFrameFindsTheMarkerToo) {
  // With the aruco3 search the smallest accepted marker is a fraction (0.2)
  // of the searched image: 56 px of the 1.3 m ROI (the marker is about
  // 160 px), but 256 px of the full frame, so the full-frame search runs
  // without it and still finds the marker, within 0.5 px of the ROI's corners.
  const CameraParams camera;
  const Scene s = FacingScene(1.3, 0.0, 0.05, -0.03);
  RenderParams r = NoiseFree();
  r.detector.use_aruco3_detection = true;
  r.detector.min_marker_length_ratio_original_img = 0.2;
  const MarkerRenderer renderer(camera, r);
  const Detection roi = renderer.Capture(s.truth, s.target, 1, 0);
  ASSERT_TRUE(roi.detected);
  EXPECT_FALSE(roi.used_fallback);
  r.roi = false;
  const Detection full = MarkerRenderer(camera, r).Capture(s.truth, s.target, 1, 0);
  ASSERT_TRUE(full.detected);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_LT((roi.corners_px[i] - full.corners_px[i]).norm(), 0.5);
}

TEST(MarkerCameraTest, RejectsBadAruco3Options) {
  DetectorParams d;
  EXPECT_TRUE(IsOk(d.Validate()));
  d.min_side_length_canonical_img = 0;
  ASSERT_FALSE(d.Validate().ok());
  EXPECT_NE(d.Validate().error().message.find("detector.min_side_length_canonical_img: must be in [1, 4096]"), std::string::npos)
      << d.Validate().error().message;
  d = DetectorParams{};
  d.min_marker_length_ratio_original_img = 1.5;
  ASSERT_FALSE(d.Validate().ok());
  EXPECT_NE(d.Validate().error().message.find("detector.min_marker_length_ratio_original_img: must be in [0, 1]"), std::string::npos)
      << d.Validate().error().message;
}

}  // namespace
}  // namespace servobench::physics
