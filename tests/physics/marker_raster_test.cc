// The fast renderer (physics/src/marker_raster.cc) against the reference
// (MarkerRenderer::RenderReference). Both give an edge pixel its exact area
// coverage, computed two ways: the fast one clips the pixel square by the
// sides of the pieces it may overlap, pulled back into the pixel through a
// closed-form square-to-quad map; the reference maps the pixel onto the
// target's plane through a homography solved as a linear system, clips it
// there against every piece of the sheet, maps the pieces back and takes
// their areas in the pixel. The images must agree to 1 grey level (measured:
// every pixel equal) and the detected corners to 1e-3 px, over views that
// exercise every shortcut: fronto-parallel and steep views, rolled views
// (cell edges diagonal to the tiles), the sheet cut by the image border, the
// camera behind the sheet, motion blur, distortion, gamma, vignetting, noise
// and other sample counts (used on the textured wall). A fast renderer that
// still took 16 N-rooks samples per edge pixel differs by up to 12 levels.
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/target.h"
#include "random_wall.h"
#include "sanitized.h"

namespace servobench::physics {
namespace {

// Under AddressSanitizer the textured-wall comparisons render fewer full
// frames: the same code paths (every variant, the ROI of every view, the
// wall's border and its back in full frames) at about a third of the cost;
// the Release tree runs the full set.
using servobench::testing::kSanitized;

struct View {
  std::string name;
  Eigen::Vector3d p_W_m;
  Eigen::Vector3d euler_zyx;  // roll, pitch, yaw of the vehicle
  Eigen::Vector3d v_W_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
};

// The marker at (0, 0, 1.5) facing -x (towards a vehicle on the -x side).
Target MarkerTarget() { return MakeSquareTarget(0.3, {0.0, 0.0, 1.5}, FacingOrientation({1, 0, 0})); }

VehicleState StateOf(const View& v) {
  VehicleState s;
  s.p_W_m = v.p_W_m;
  s.q_WB = QuaternionFromEulerZyx(v.euler_zyx);
  s.v_W_mps = v.v_W_mps;
  s.omega_B_radps = v.omega_B_radps;
  return s;
}

std::vector<View> Views() {
  const double deg = M_PI / 180.0;
  return {
      {"fronto_1.3m", {-1.3, 0.0, 1.5}, {0, 0, 0}},
      {"fronto_offset", {-1.3, 0.05, 1.47}, {0, 0, 0}},
      {"rolled_20deg", {-1.6, 0.1, 1.4}, {20 * deg, 0, 0}},
      {"rolled_45deg_pitched", {-2.0, -0.2, 1.6}, {45 * deg, 3 * deg, -2 * deg}},
      {"steep_60deg", {-2.0 * std::cos(60 * deg), -2.0 * std::sin(60 * deg), 1.5}, {0, 0, 60 * deg}},
      {"near_fills_frame", {-0.35, 0.02, 1.5}, {0, 0, 0}},
      {"cut_by_border", {-1.0, 0.0, 1.5}, {0, 0, 25 * deg}},
      {"far_8m", {-8.0, 0.3, 1.2}, {0, 0, 2 * deg}},
      {"behind_the_sheet", {1.3, 0.0, 1.5}, {0, 0, 180 * deg}},
      {"blur_rates", {-1.3, 0.05, 1.47}, {0.1, -0.05, 0.02}, {0.4, 0.3, -0.1}, {0.5, 1.0, 2.0}},
  };
}

// Two exact-area computations differ by rounding (about 1e-15 of a pixel's
// radiance), which can move an 8-bit value across a rounding boundary.
constexpr int kToleranceDn = 1;

int MaxAbsDifference(const GrayImage& a, const GrayImage& b) {
  int worst = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) worst = std::max(worst, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
  return worst;
}

struct Variant {
  std::string name;
  RenderParams render;
  CameraParams camera;
};

std::vector<Variant> Variants() {
  std::vector<Variant> out;
  RenderParams plain;
  out.push_back({"noise_free", plain, CameraParams{}});
  RenderParams zed = plain;  // the camera of scenarios/paper_real_rendered.yaml
  zed.marker.quiet_zone_m = 0.06;
  zed.photometric.background_level = 0.35;
  zed.photometric.white_level = 0.85;
  zed.photometric.electrons_per_ms = 2400;
  zed.photometric.gamma = 2.2;
  zed.photometric.read_noise_e = 5;
  zed.photometric.shot_noise = true;
  zed.photometric.vignetting = 0.15;
  out.push_back({"zed_like", zed, CameraParams{}});
  RenderParams blur = zed;
  blur.blur_samples = 4;
  out.push_back({"zed_like_blur4", blur, CameraParams{}});
  RenderParams odd = plain;
  odd.supersampling = 7;
  odd.blur_samples = 3;
  odd.photometric.exposure_ms = 8.0;
  out.push_back({"supersampling7_blur3", odd, CameraParams{}});
  RenderParams one = plain;
  one.supersampling = 1;
  out.push_back({"supersampling1", one, CameraParams{}});
  CameraParams distorted;
  distorted.intrinsics.distortion = {-0.12, 0.03, 0.001, -0.0005, 0.0};
  out.push_back({"distorted_zed_like", zed, distorted});
  return out;
}

// Renders each non-empty region with the fast and the reference renderer:
// the pixels must agree to kToleranceDn and the detected corners to 1e-3 px. Adds the
// compared pixels and the detected frames to the counters.
void ExpectFastEqualsReference(const MarkerRenderer& renderer, const std::vector<TargetInCamera>& poses,
                               const std::vector<std::array<int, 4>>& regions, int& compared_pixels, int& detected) {
  for (const auto& region : regions) {
    if (region[2] == 0) continue;
    const GrayImage fast = renderer.Render(poses, region, 7, 11);
    const GrayImage reference = renderer.RenderReference(poses, region, 7, 11);
    ASSERT_EQ(fast.pixels.size(), reference.pixels.size());
    EXPECT_LE(MaxAbsDifference(fast, reference), kToleranceDn);
    compared_pixels += static_cast<int>(fast.pixels.size());
    const auto a = renderer.Detect(fast);
    const auto b = renderer.Detect(reference);
    ASSERT_EQ(a.has_value(), b.has_value());
    if (!a) continue;
    ++detected;
    for (std::size_t i = 0; i < 4; ++i) EXPECT_LT(((*a)[i] - (*b)[i]).norm(), 1e-3);
  }
}

TEST(MarkerRasterTest, FastImagesEqualTheReferencePixelForPixel) {
  const Target target = MarkerTarget();
  int compared_pixels = 0;
  int detected = 0;
  for (const Variant& variant : Variants()) {
    const MarkerRenderer renderer(variant.camera, variant.render);
    const CameraIntrinsics& in = variant.camera.intrinsics;
    for (const View& view : Views()) {
      SCOPED_TRACE(variant.name + " / " + view.name);
      const auto poses = renderer.ExposurePoses(StateOf(view), target);
      // The ROI the loop renders, and the full frame (the fallback, the video).
      ExpectFastEqualsReference(renderer, poses,
                                {renderer.SheetRegion(poses, variant.render.roi_margin_px),
                                 std::array<int, 4>{0, 0, in.width_px, in.height_px}},
                                compared_pixels, detected);
    }
  }
  EXPECT_GT(compared_pixels, 50'000'000);  // 60 full frames plus their ROIs
  EXPECT_GE(detected, 60);  // most views are detected: the corner check is not vacuous
}

// A cluttered wall texture: random grey texels, 96 x 72.
std::shared_ptr<const WallImage> Clutter() { return RandomWall(96, 72, 12345u); }

// Textured walls: untiled (1.6 x 1.2 m, so its outer border is in most
// views) without noise and with distortion, tiled (0.25 m tiles over the
// whole plane) with noise and blur.
std::vector<Variant> TexturedVariants() {
  std::vector<Variant> out;
  for (const Variant& v : Variants()) {
    Variant t = v;
    if (v.name == "noise_free" || v.name == "distorted_zed_like") {
      t.name = "wall_" + v.name;
      t.render.background = {Clutter(), "clutter", 1.6, 1.2, false};
    } else if (v.name == "zed_like_blur4") {
      t.name = "tiled_" + v.name;
      t.render.background = {Clutter(), "clutter", 0.25, 0.19, true};
    } else {
      continue;
    }
    out.push_back(t);
  }
  return out;
}

// The views whose full frame the textured tests render too (a textured full
// frame integrates most of its pixels: the reference takes about a second).
// Sanitized: the back of the wall, and for the untiled walls the view cut by
// the image border (the wall's edges and the border; the tiled wall covers
// every pixel of a full frame, the costliest case, and its ROIs stay).
bool FullFrameToo(const Variant& variant, const View& view) {
  if (kSanitized) {
    return view.name == "behind_the_sheet" || (!variant.render.background.tile && view.name == "cut_by_border");
  }
  return view.name == "rolled_45deg_pitched" || view.name == "cut_by_border" || view.name == "behind_the_sheet" ||
         view.name == "blur_rates";
}

TEST(MarkerRasterTest, TexturedFastImagesEqualTheReferencePixelForPixel) {
  // The textured wall has no uniform pieces: the fast renderer must integrate
  // exactly the pixels the reference does, with the same samples.
  const Target target = MarkerTarget();
  int compared_pixels = 0;
  int detected = 0;
  for (const Variant& variant : TexturedVariants()) {
    const MarkerRenderer renderer(variant.camera, variant.render);
    const CameraIntrinsics& in = variant.camera.intrinsics;
    for (const View& view : Views()) {
      SCOPED_TRACE(variant.name + " / " + view.name);
      const auto poses = renderer.ExposurePoses(StateOf(view), target);
      std::vector<std::array<int, 4>> regions = {renderer.SheetRegion(poses, variant.render.roi_margin_px)};
      if (FullFrameToo(variant, view)) regions.push_back({0, 0, in.width_px, in.height_px});
      ExpectFastEqualsReference(renderer, poses, regions, compared_pixels, detected);
    }
  }
  EXPECT_GT(compared_pixels, kSanitized ? 4'500'000 : 11'000'000);  // 5 (sanitized) or 12 full frames plus 30 ROIs
  EXPECT_GE(detected, 25);
}

// The pixels of a region, compared with the same pixels of the full frame: the number that differ.
int RoiPixelsThatDiffer(const GrayImage& part, const GrayImage& full) {
  int differ = 0;
  for (int v = part.y0; v < part.y0 + part.height; ++v) {
    for (int u = part.x0; u < part.x0 + part.width; ++u) differ += part.at(u, v) != full.at(u, v) ? 1 : 0;
  }
  return differ;
}

TEST(MarkerRasterTest, TexturedRoiPixelsEqualTheFullFrameAndTheTextureShows) {
  // The ROI changes which pixels are rendered, never their values; and the
  // texture does change them (the test is not comparing two blank walls).
  const Target target = MarkerTarget();
  for (const Variant& variant : TexturedVariants()) {
    const MarkerRenderer renderer(variant.camera, variant.render);
    RenderParams untextured = variant.render;
    untextured.background = {};
    const MarkerRenderer plain(variant.camera, untextured);
    const CameraIntrinsics& in = variant.camera.intrinsics;
    for (const View& view : Views()) {
      const bool extra = !kSanitized && (view.name == "fronto_offset" || view.name == "far_8m");
      if (!FullFrameToo(variant, view) && !extra) continue;
      SCOPED_TRACE(variant.name + " / " + view.name);
      const auto poses = renderer.ExposurePoses(StateOf(view), target);
      const auto roi = renderer.SheetRegion(poses, variant.render.roi_margin_px);
      if (roi[2] == 0) continue;
      const GrayImage part = renderer.Render(poses, roi, 5, 3);
      const GrayImage full = renderer.Render(poses, {0, 0, in.width_px, in.height_px}, 5, 3);
      EXPECT_EQ(RoiPixelsThatDiffer(part, full), 0);
      if (view.name == "behind_the_sheet") continue;  // the wall's back is background
      const GrayImage blank = plain.Render(poses, roi, 5, 3);
      int textured = 0;
      for (std::size_t i = 0; i < part.pixels.size(); ++i) textured += part.pixels[i] != blank.pixels[i] ? 1 : 0;
      EXPECT_GT(textured, static_cast<int>(part.pixels.size()) / 20);
    }
  }
}

TEST(MarkerRasterTest, RoiPixelsEqualTheFullFrame) {
  // The fast renderer's tiles start at the rendered rectangle's corner, so the
  // ROI and the full frame take different shortcuts for the same pixel; its
  // value may not depend on which (a pixel wholly inside one piece gets that
  // piece's reflectance exactly from the area computation too).
  const Target target = MarkerTarget();
  for (const Variant& variant : Variants()) {
    const MarkerRenderer renderer(variant.camera, variant.render);
    const CameraIntrinsics& in = variant.camera.intrinsics;
    for (const View& view : Views()) {
      SCOPED_TRACE(variant.name + " / " + view.name);
      const auto poses = renderer.ExposurePoses(StateOf(view), target);
      const auto roi = renderer.SheetRegion(poses, variant.render.roi_margin_px);
      if (roi[2] == 0) continue;
      const GrayImage full = renderer.Render(poses, {0, 0, in.width_px, in.height_px}, 5, 3);
      EXPECT_EQ(RoiPixelsThatDiffer(renderer.Render(poses, roi, 5, 3), full), 0);
      // An odd offset: other tile boundaries again.
      const std::array<int, 4> shifted = {roi[0] + 3, roi[1] + 1, std::max(0, roi[2] - 5), std::max(0, roi[3] - 2)};
      EXPECT_EQ(RoiPixelsThatDiffer(renderer.Render(poses, shifted, 5, 3), full), 0);
    }
  }
}

TEST(MarkerRasterTest, ViewsCoverTheShortcutsCases) {
  // The view list must contain a view with no sheet pixel in front (the back)
  // and one where the sheet leaves the image: otherwise the test above
  // would not exercise those pieces.
  const RenderParams r;
  const CameraParams camera;
  const MarkerRenderer renderer(camera, r);
  const Target target = MarkerTarget();
  bool cut = false;
  for (const View& view : Views()) {
    const auto poses = renderer.ExposurePoses(StateOf(view), target);
    const auto region = renderer.SheetRegion(poses, 0);
    if (region[2] > 0 && (region[0] == 0 || region[1] == 0 || region[0] + region[2] == camera.intrinsics.width_px ||
                          region[1] + region[3] == camera.intrinsics.height_px)) {
      cut = true;
    }
  }
  EXPECT_TRUE(cut);
  const auto behind = renderer.ExposurePoses(StateOf(Views()[8]), target);
  const auto region = renderer.SheetRegion(behind, 0);
  ASSERT_GT(region[2], 0);  // the sheet is in view...
  const GrayImage blank = renderer.Render(behind, region, 1, 0);
  EXPECT_FALSE(renderer.Detect(blank).has_value());  // ...from behind: its blank back
  const std::uint8_t paper = static_cast<std::uint8_t>(std::lround(r.photometric.white_level * 255.0 * r.photometric.electrons_per_ms *
                                                                  r.photometric.exposure_ms * r.photometric.gain_dn_per_e / 255.0));
  EXPECT_EQ(blank.at(region[0] + region[2] / 2, region[1] + region[3] / 2), paper);
}

}  // namespace
}  // namespace servobench::physics
