// The rendered camera's textured wall (RenderParams::background): the texture
// against a closed form (a triangle wave printed on the plane, seen
// fronto-parallel: each pixel's value is the wave at the plane point of the
// pixel centre, found by intersecting the pinhole ray with the plane here),
// tiling, rays that miss it, the wall seen from behind, and the checks of
// bad input (loading, size).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "servobench/physics/attitude.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/marker_camera.h"
#include "servobench/physics/target.h"
#include "result_value.h"

namespace servobench::physics {
namespace {

using servobench::testing::ErrorText;
using servobench::testing::IsOk;

// Texels alternate 0, 255 along one axis (even: 0): bilinear sampling makes a
// triangle wave of period 2 texels, linear between texel centres.
std::shared_ptr<const WallImage> Stripes(int width, int height, bool along_x) {
  auto image = std::make_shared<WallImage>();
  image->width = width;
  image->height = height;
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) image->reflectance.push_back(((along_x ? c : r) % 2 == 1) ? 1.0f : 0.0f);
  }
  return image;
}

// The wave at continuous texel coordinate f (texel centres at integers).
double Triangle(double f) {
  const double frac = f - std::floor(f);
  return static_cast<long long>(std::floor(f)) % 2 == 0 ? frac : 1.0 - frac;
}

struct Fronto {
  Target target = MakeSquareTarget(0.3, {0.0, 0.0, 1.5}, FacingOrientation({1, 0, 0}));
  VehicleState truth;
  Fronto() { truth.p_W_m = {-1.3, 0.0, 1.5}; }
};

// The point of the target's plane (x_T, y_T) the pinhole ray through pixel centre (u, v) meets.
Eigen::Vector2d PlanePoint(const CameraIntrinsics& in, const TargetInCamera& pose, int u, int v) {
  const Eigen::Vector3d ray((u - in.cx_px) / in.fx_px, (v - in.cy_px) / in.fy_px, 1.0);
  const Eigen::Matrix3d R_TC = pose.R_CT.transpose();
  const Eigen::Vector3d c_T = -(R_TC * pose.p_CT_m);  // camera centre in T
  const Eigen::Vector3d d_T = R_TC * ray;
  const double lambda = -c_T.z() / d_T.z();
  const Eigen::Vector3d p = c_T + lambda * d_T;
  return p.head<2>();
}

RenderParams NoiseFree(const std::shared_ptr<const WallImage>& image, double width_m, double height_m, bool tile) {
  RenderParams r;
  r.photometric.shot_noise = false;
  r.photometric.read_noise_e = 0.0;  // DN = 255 * 0.02 * 10000 rho / 255 = 200 rho
  r.background.image = image;
  r.background.source = "stripes";
  r.background.width_m = width_m;
  r.background.height_m = height_m;
  r.background.tile = tile;
  return r;
}

// Every pixel whose plane point is on the textured wall (off the sheet, off
// the texture's border texels) and whose footprint holds no kink of the wave
// must equal 200 x the wave at its centre, to the 8-bit rounding. Returns the
// number of pixels checked.
int CheckWave(const RenderParams& r, bool along_x, double kink_margin) {
  const CameraParams camera;
  const CameraIntrinsics& in = camera.intrinsics;
  const MarkerRenderer renderer(camera, r);
  const Fronto f;
  const auto poses = renderer.ExposurePoses(f.truth, f.target);
  const GrayImage image = renderer.Render(poses, {0, 0, in.width_px, in.height_px}, 1, 0);
  const WallTexture& w = r.background;
  const double sheet_half = 0.5 * r.marker.size_m + r.marker.quiet_zone_m;
  const double texel_m = along_x ? w.width_m / w.image->width : w.height_m / w.image->height;
  int checked = 0;
  double worst = 0.0;
  for (int v = 0; v < in.height_px; v += 3) {
    for (int u = 0; u < in.width_px; u += 3) {
      const Eigen::Vector2d p = PlanePoint(in, poses[0], u, v);
      if (std::abs(p.x()) < sheet_half + 0.01 && std::abs(p.y()) < sheet_half + 0.01) continue;
      if (!w.tile && (std::abs(p.x()) > 0.5 * w.width_m - texel_m || std::abs(p.y()) > 0.5 * w.height_m - texel_m))
        continue;
      const double f_texel = along_x ? (p.x() + 0.5 * w.width_m) / texel_m - 0.5 : (0.5 * w.height_m - p.y()) / texel_m - 0.5;
      const double to_kink = std::abs(f_texel - std::round(f_texel));
      if (to_kink < kink_margin) continue;
      const double expected = 200.0 * Triangle(f_texel);
      worst = std::max(worst, std::abs(image.at(u, v) - expected));
      ++checked;
    }
  }
  EXPECT_LE(worst, 0.5 + 1e-6);
  return checked;
}

TEST(MarkerTextureTest, StripesAcrossXLandWhereTheProjectionPutsThem) {
  // 160 texels over 1.6 m: 10 mm per texel, 5.4 px at 1.3 m (fx 700), so a
  // pixel spans 0.19 texel and the wave is 37 DN per px: an error of 0.02 px
  // in where the texture lands would show.
  const RenderParams r = NoiseFree(Stripes(160, 2, true), 1.6, 1.2, false);
  EXPECT_GT(CheckWave(r, true, 0.15), 10000);
}

TEST(MarkerTextureTest, StripesAcrossYRunDownTheImage) {
  const RenderParams r = NoiseFree(Stripes(2, 120, false), 1.6, 1.2, false);
  EXPECT_GT(CheckWave(r, false, 0.15), 10000);
}

TEST(MarkerTextureTest, TiledStripesContinueOverTheWholePlane) {
  // One 0.4 m tile of 40 texels, repeated: the wave goes on beyond it (40 is
  // even, so the wrap from texel 39 to texel 0 is a kink like the others).
  const RenderParams r = NoiseFree(Stripes(40, 2, true), 0.4, 0.3, true);
  EXPECT_GT(CheckWave(r, true, 0.15), 30000);
}

TEST(MarkerTextureTest, RaysThatMissTheWallSeeTheBackgroundLevel) {
  const CameraParams camera;
  const RenderParams r = NoiseFree(Stripes(160, 2, true), 1.6, 1.2, false);
  const MarkerRenderer renderer(camera, r);
  const Fronto f;
  const auto poses = renderer.ExposurePoses(f.truth, f.target);
  const GrayImage image = renderer.Render(poses, {0, 0, 1280, 720}, 1, 0);
  // The wall spans +-0.8 m = +-431 px about the centre at 1.3 m; the image's
  // left and right 150 columns are beyond it: background 0.5 -> 100 DN.
  for (int v = 0; v < 720; v += 7) {
    EXPECT_EQ(image.at(5, v), 100);
    EXPECT_EQ(image.at(1274, v), 100);
  }
  // From behind, the wall's back is background, the sheet's back paper white.
  Fronto back;
  back.truth.p_W_m = {1.3, 0.0, 1.5};
  back.truth.q_WB = QuaternionFromEulerZyx({0, 0, M_PI});
  const auto behind = renderer.ExposurePoses(back.truth, back.target);
  const GrayImage b = renderer.Render(behind, {0, 0, 1280, 720}, 1, 0);
  EXPECT_EQ(b.at(640, 360), 180);  // white 0.9
  EXPECT_EQ(b.at(300, 360), 100);  // on the wall, outside the sheet
}

TEST(MarkerTextureTest, WithoutAnImageTheWallIsTheUniformBackground) {
  // The default: the images are those of a renderer that never heard of textures.
  const CameraParams camera;
  RenderParams plain;
  RenderParams sized = plain;
  sized.background.width_m = 2.0;  // a size without an image changes nothing
  sized.background.height_m = 2.0;
  const MarkerRenderer a(camera, plain);
  const MarkerRenderer b(camera, sized);
  const Fronto f;
  const auto poses = a.ExposurePoses(f.truth, f.target);
  EXPECT_TRUE(a.Render(poses, {0, 0, 1280, 720}, 3, 4).pixels == b.Render(poses, {0, 0, 1280, 720}, 3, 4).pixels);
}

TEST(MarkerTextureTest, SizesAreChecked) {
  RenderParams r = NoiseFree(Stripes(4, 4, true), 1.0, 1.0, false);
  EXPECT_TRUE(IsOk(r.Validate("render.")));
  r.background.width_m = 0.0;
  EXPECT_EQ(ErrorText(r.Validate("render."), "ok"), "render.background.size_m: both sides must be > 0, got [0, 1]");
  r.background.width_m = 0.35;  // the sheet is 0.3 + 2 x 0.05 = 0.4 m
  EXPECT_EQ(ErrorText(r.Validate("render."), "ok"),
            "render.background.size_m: must be at least the sheet's side (marker size_m + 2 quiet_zone_m = 0.4 m) "
            "both ways, since the texture surrounds the sheet (or set tile: true), got [0.35, 1]");
  r.background.tile = true;  // a small tile repeats: allowed
  EXPECT_TRUE(IsOk(r.Validate("render.")));
  auto empty = std::make_shared<WallImage>();
  r.background.image = empty;
  EXPECT_EQ(ErrorText(r.Validate("render."), "ok"), "render.background.image: 'stripes' has no pixels");
}

TEST(MarkerTextureTest, LoadsAGreyImageOnceAndNamesTheFieldOnBadFiles) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "servobench_marker_texture_test";
  std::filesystem::create_directories(dir);
  const std::string pgm = (dir / "ramp.pgm").string();
  {
    std::ofstream out(pgm, std::ios::binary);
    out << "P5\n3 2\n255\n";
    const unsigned char px[6] = {0, 51, 255, 102, 153, 204};
    out.write(reinterpret_cast<const char*>(px), 6);
  }
  const auto image = LoadWallImage(pgm, "f");
  ASSERT_TRUE(image) << image.error().message;
  EXPECT_EQ((*image)->width, 3);
  EXPECT_EQ((*image)->height, 2);
  EXPECT_FLOAT_EQ((*image)->reflectance[1], 0.2f);
  EXPECT_FLOAT_EQ((*image)->reflectance[5], 0.8f);

  const auto missing = LoadWallImage((dir / "nope.png").string(), "render.background.image");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().message, "render.background.image: cannot read file '" + (dir / "nope.png").string() +
                                         "': No such file or directory");
  const auto directory = LoadWallImage(dir.string(), "f");
  ASSERT_FALSE(directory);
  EXPECT_EQ(directory.error().message, "f: '" + dir.string() + "' is not a regular file");
  const std::string blank = (dir / "empty.png").string();
  std::ofstream(blank).close();
  const auto empty = LoadWallImage(blank, "f");
  ASSERT_FALSE(empty);
  EXPECT_EQ(empty.error().message,
            "f: cannot read '" + blank + "' as an image (an empty file, or a format OpenCV cannot decode)");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace servobench::physics
