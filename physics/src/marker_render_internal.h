// Internal to physics/: what the reference renderer (marker_renderer.cc) and
// the fast one (marker_raster.cc) of the rendered camera share: the
// renderer's state, the ray-to-sheet intersection, the noise table.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/aruco.hpp>

#include "servobench/physics/marker_camera.h"

namespace servobench::physics {

namespace internal {

// SplitMix64's finaliser: the noise hash (inline: Expose calls it per pixel).
inline std::uint64_t Mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// Standard normal quantiles at (i + 0.5) / 2^kNoiseTableBits: 4096 floats
// (16 KB, so Expose's random look-ups stay in L1), truncated at 3.67 sigma.
constexpr int kNoiseTableBits = 12;
const std::vector<float>& NormalTable();

// The display curve as a table over 2^16 linear levels.
constexpr int kGammaLutMax = 65535;

struct PoseTC {
  Eigen::Matrix3d R_TC;
  Eigen::Vector3d p_TC_m;  // camera centre in T
};

// What a ray hits: a marker cell (>= 0, row-major), or one of these.
constexpr int kBackground = -1;
constexpr int kQuietZone = -2;
constexpr int kSheetBack = -3;
constexpr int kTextured = -4;  // the textured wall around the sheet: its reflectance depends on the point

// WallTexture on the plane: the image's texels over width_m x height_m centred
// on the target (texel centres at (i + 1/2) of the texel pitch), bilinear.
struct WallSampler {
  const WallImage& image;
  double half_w;
  double half_h;
  bool tile;
  double texels_per_m_x;
  double texels_per_m_y;

  explicit WallSampler(const WallTexture& t)
      : image(*t.image), half_w(0.5 * t.width_m), half_h(0.5 * t.height_m), tile(t.tile),
        texels_per_m_x(t.image->width / t.width_m), texels_per_m_y(t.image->height / t.height_m) {}
  // Beyond these (either side) the plane is background: the textured area's half-extent.
  [[nodiscard]] double ExtentX() const { return tile ? std::numeric_limits<double>::infinity() : half_w; }
  [[nodiscard]] double ExtentY() const { return tile ? std::numeric_limits<double>::infinity() : half_h; }
  [[nodiscard]] bool Covers(double x, double y) const { return tile || (std::abs(x) <= half_w && std::abs(y) <= half_h); }
  // Texel index along one axis: wrapped (tiled) or clamped to the border.
  [[nodiscard]] int Index(double i, int n) const {
    if (tile) return static_cast<int>(i - n * std::floor(i / n));
    return static_cast<int>(std::clamp(i, 0.0, n - 1.0));
  }
  // Bilinear reflectance at the plane point (x, y) (Covers(x, y)).
  [[nodiscard]] double At(double x, double y) const {
    const double fu = (x + half_w) * texels_per_m_x - 0.5;
    const double fv = (half_h - y) * texels_per_m_y - 0.5;
    const double u0 = std::floor(fu);
    const double v0 = std::floor(fv);
    const double a = fu - u0;
    const double b = fv - v0;
    const int c0 = Index(u0, image.width);
    const int c1 = Index(u0 + 1.0, image.width);
    const int r0 = Index(v0, image.height);
    const int r1 = Index(v0 + 1.0, image.height);
    const auto t = [&](int r, int c) {
      return double(image.reflectance[static_cast<std::size_t>(r) * static_cast<std::size_t>(image.width) +
                                      static_cast<std::size_t>(c)]);
    };
    return (1 - a) * (1 - b) * t(r0, c0) + a * (1 - b) * t(r0, c1) + (1 - a) * b * t(r1, c0) + a * b * t(r1, c1);
  }
};

// The sheet (and the wall around it) as seen along rays: cell ids and their reflectance.
struct SheetSampler {
  const MarkerTexture& tex;
  const PhotometricParams& ph;
  double half;
  double sheet_half;
  double cell_m;
  const WallSampler* wall = nullptr;  // null: a uniform background

  // The hit, and the plane point (x, y) in T when the ray meets the plane.
  [[nodiscard]] int Intersect(const PoseTC& p, const Eigen::Vector2d& ray, double& x, double& y) const {
    const Eigen::Vector3d a = p.R_TC * Eigen::Vector3d(ray.x(), ray.y(), 1.0);
    const double lambda = -p.p_TC_m.z() / a.z();
    if (!(lambda > 0.0)) return kBackground;
    x = p.p_TC_m.x() + lambda * a.x();
    y = p.p_TC_m.y() + lambda * a.y();
    return HitAt(p, x, y);
  }
  [[nodiscard]] int Hit(const PoseTC& p, const Eigen::Vector2d& ray) const {
    double x = 0.0;
    double y = 0.0;
    return Intersect(p, ray, x, y);
  }
  [[nodiscard]] int HitAt(const PoseTC& p, double x, double y) const {
    if (std::abs(x) > sheet_half || std::abs(y) > sheet_half) {
      // The texture is printed on the wall's front: seen from behind, the wall is background.
      return wall != nullptr && p.p_TC_m.z() > 0.0 && wall->Covers(x, y) ? kTextured : kBackground;
    }
    if (!(p.p_TC_m.z() > 0.0)) return kSheetBack;
    if (std::abs(x) >= half || std::abs(y) >= half) return kQuietZone;
    const int col = std::clamp(static_cast<int>((x + half) / cell_m), 0, tex.cells - 1);
    const int row = std::clamp(static_cast<int>((half - y) / cell_m), 0, tex.cells - 1);
    return row * tex.cells + col;
  }
  // The reflectance of a hit that has one (kTextured: none, so no pixel is uniform on it).
  [[nodiscard]] double Reflectance(int hit) const {
    if (hit == kBackground || hit == kTextured) return ph.background_level;
    if (hit < 0) return ph.white_level;
    return tex.white[static_cast<std::size_t>(hit)] ? ph.white_level : ph.black_level;
  }
  // The reflectance one sample ray sees (the texture's at the point on the textured wall).
  [[nodiscard]] double SampleReflectance(const PoseTC& p, const Eigen::Vector2d& ray) const {
    if (wall == nullptr) return Reflectance(Hit(p, ray));
    double x = 0.0;
    double y = 0.0;
    const int hit = Intersect(p, ray, x, y);
    return hit == kTextured ? wall->At(x, y) : Reflectance(hit);
  }
};

// A convex polygon (a pixel square or a piece of the plane, clipped by a few
// half-planes): the exact-area coverage of edge pixels (both renderers).
struct ConvexPolygon {
  static constexpr int kMaxVertices = 16;  // 4 + one per clip, at most 8 clips
  std::array<Eigen::Vector2d, kMaxVertices> v;
  int n = 0;
};

// The part of `poly` where l(0) x + l(1) y + l(2) >= 0 (Sutherland-Hodgman, one edge).
inline ConvexPolygon ClipByHalfPlane(const ConvexPolygon& poly, const Eigen::Vector3d& l) {
  ConvexPolygon out;
  for (int i = 0; i < poly.n; ++i) {
    const Eigen::Vector2d& a = poly.v[static_cast<std::size_t>(i)];
    const Eigen::Vector2d& b = poly.v[static_cast<std::size_t>((i + 1) % poly.n)];
    const double fa = l(0) * a.x() + l(1) * a.y() + l(2);
    const double fb = l(0) * b.x() + l(1) * b.y() + l(2);
    if (fa >= 0.0) out.v[static_cast<std::size_t>(out.n++)] = a;
    if ((fa >= 0.0) != (fb >= 0.0)) out.v[static_cast<std::size_t>(out.n++)] = a + (fa / (fa - fb)) * (b - a);
  }
  return out;
}

// Signed area (shoelace; positive for the pixel square's corner order (0,0), (1,0), (1,1), (0,1)).
inline double SignedArea(const ConvexPolygon& poly) {
  double twice = 0.0;
  for (int i = 0; i < poly.n; ++i) {
    const Eigen::Vector2d& a = poly.v[static_cast<std::size_t>(i)];
    const Eigen::Vector2d& b = poly.v[static_cast<std::size_t>((i + 1) % poly.n)];
    twice += a.x() * b.y() - b.x() * a.y();
  }
  return 0.5 * twice;
}

inline ConvexPolygon UnitSquare() {
  ConvexPolygon p;
  p.v[0] = {0.0, 0.0};
  p.v[1] = {1.0, 0.0};
  p.v[2] = {1.0, 1.0};
  p.v[3] = {0.0, 1.0};
  p.n = 4;
  return p;
}

// Whether a pixel is integrated by its N-rooks samples in a pose rather than
// by exact area: with a textured wall, when one of its corners (`hits`) lies
// on the wall or beyond the sheet (the texture varies inside the pixel).
inline bool SampledPose(const SheetSampler& s, const std::array<int, 4>& hits) {
  if (s.wall == nullptr) return false;
  return std::any_of(hits.begin(), hits.end(), [](int h) { return h == kTextured || h == kBackground; });
}

// The undistorted ray through image point (u, v) (pixel units, centres at
// integers): pinhole when `table` is null, else `table` (the normalised ray
// at every pixel centre, row-major) interpolated bilinearly.
inline Eigen::Vector2d UndistortedRay(const CameraIntrinsics& in, const std::vector<Eigen::Vector2f>* table, double u,
                                      double v) {
  if (table == nullptr) return {(u - in.cx_px) / in.fx_px, (v - in.cy_px) / in.fy_px};
  const double uc = std::clamp(u, 0.0, in.width_px - 1.0);
  const double vc = std::clamp(v, 0.0, in.height_px - 1.0);
  const int iu = std::min(static_cast<int>(uc), in.width_px - 2 < 0 ? 0 : in.width_px - 2);
  const int iv = std::min(static_cast<int>(vc), in.height_px - 2 < 0 ? 0 : in.height_px - 2);
  const double a = uc - iu;
  const double b = vc - iv;
  const auto at = [&](int x, int y) {
    const int xx = std::min(x, in.width_px - 1);
    const int yy = std::min(y, in.height_px - 1);
    return (*table)[static_cast<std::size_t>(yy) * static_cast<std::size_t>(in.width_px) + static_cast<std::size_t>(xx)]
        .cast<double>();
  };
  Eigen::Vector2d r = (1 - a) * (1 - b) * at(iu, iv) + a * (1 - b) * at(iu + 1, iv) + (1 - a) * b * at(iu, iv + 1) +
                      a * b * at(iu + 1, iv + 1);
  // Outside the table (a sample beyond the border pixel centre): extrapolate linearly.
  if (u != uc || v != vc) r += Eigen::Vector2d((u - uc) / in.fx_px, (v - vc) / in.fy_px);
  return r;
}

}  // namespace internal

struct MarkerRenderer::Impl {
  MarkerTexture texture;
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  cv::Ptr<cv::aruco::DetectorParameters> detector;
  bool pinhole = true;
  // Normalised ray (x, y) at every pixel centre, row-major (distorted cameras only).
  std::shared_ptr<const std::vector<Eigen::Vector2f>> rays;
  double corner_radius_sq_px = 1.0;
  std::vector<std::uint8_t> gamma_lut;  // 8-bit output of the linear level i / kGammaLutMax (gamma != 1)
  std::vector<float> linear;            // `lines` refinement: linear level of each 8-bit value (the inverse display curve)
  std::optional<internal::WallSampler> wall;  // RenderParams::background with an image

  // The sampler both renderers use (the sheet of `params`, the wall when textured).
  [[nodiscard]] internal::SheetSampler Sheet(const RenderParams& params) const {
    return {texture, params.photometric, 0.5 * params.marker.size_m,
            0.5 * params.marker.size_m + params.marker.quiet_zone_m, params.marker.size_m / texture.cells,
            wall ? &*wall : nullptr};
  }

  // The undistorted ray through image point (u, v) (pixel units, centres at integers).
  Eigen::Vector2d Ray(const CameraIntrinsics& in, double u, double v) const {
    return internal::UndistortedRay(in, pinhole ? nullptr : rays.get(), u, v);
  }
};

}  // namespace servobench::physics
