// MarkerRenderer::RenderSheet and Expose: the fast renderer. It computes the
// same images as the reference (RenderSheetReference, ExposeReference in
// marker_renderer.cc; test tests/physics/marker_raster_test.cc) with less
// work. An edge pixel gets its exact area coverage (AreaReflectance; the
// reference computes the same areas another way, so the two agree to the
// rounding, not bit for bit); the shortcuts below decide which pixels are
// uniform exactly as the reference does:
//
// - Tiles. The pixel corners are grouped in tiles of kTile x kTile pixels.
//   For a pinhole camera, image -> target plane is a projective map: where
//   the ray direction keeps its side of the plane over a tile, the tile maps
//   to the convex hull of its four corners' plane points. When those four
//   lie, with a margin of kMarginM, inside one convex piece of the sheet's
//   plane (a marker cell, one straight strip of the quiet zone, the half-plane
//   beyond one sheet edge, the back of the sheet), every pixel corner and
//   every sample inside the tile hits that piece: the reference would find
//   the pixels uniform, and they take that piece's value without a single
//   per-corner intersection. The margin (1e-9 m) is far above the rounding
//   error of the intersection (about 1e-15 m), so the shortcut decides
//   exactly as the reference does. Other tiles compute every corner's hit as
//   the reference does.
// - Per pose and pixel, the same test on the pixel's own corners: with motion
//   blur, a pose whose four pixel corners lie in one piece takes that piece's
//   reflectance; so does a pixel whose corners lie in a rectangle of marker
//   cells of one colour (an edge between two black or two white cells: the
//   reference integrates it, and gets that colour to the rounding).
// - Rays of a pinhole camera from per-column and per-row tables (the same
//   arithmetic as the reference, computed once per frame).
// - Uniform tiles (one piece in every pose, no forced pixel) are filled per
//   row span with the value each of their pixels would get (FillUniformTile).
// - Expose: whole-row Eigen array expressions (the reference's operations in
//   its order; SSE2 sqrt and division round as the scalar ones do), a
//   rounding that equals std::lround on [0, 2^31).
// - A textured wall (RenderParams::background) is no piece: its tiles have
//   every corner classified and its pixels are integrated with the reference's
//   N-rooks samples (the texture varies inside a pixel); the half-planes
//   beyond an untiled texture are pieces.
// Distorted cameras: the pixel -> ray map is the table interpolation, not
// projective, so no tile shortcut (every corner is computed, as before).
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <vector>

#include "servobench/physics/marker_camera.h"

#include "marker_render_internal.h"

namespace servobench::physics {
namespace {

using internal::kBackground;
using internal::kQuietZone;
using internal::kSheetBack;
using internal::kTextured;
using internal::PoseTC;
using internal::SheetSampler;

// Convex pieces of the target's plane: a marker cell (>= 0, its hit id), or one of these.
constexpr int kUnknown = std::numeric_limits<int>::min();  // within the margin of an outline, or a grazing ray
constexpr int kBeyondRight = -10;
constexpr int kBeyondLeft = -11;
constexpr int kBeyondTop = -12;
constexpr int kBeyondBottom = -13;
constexpr int kQuietTop = -20;
constexpr int kQuietBottom = -21;
constexpr int kQuietRight = -22;
constexpr int kQuietLeft = -23;
constexpr int kBack = -30;
constexpr double kMarginM = 1e-9;
constexpr double kMaxLambda = 1e5;  // beyond: the plane point's rounding error could approach the margin

int PieceHit(int piece) {
  if (piece >= 0) return piece;
  if (piece <= kBeyondRight && piece >= kBeyondBottom) return kBackground;
  if (piece <= kQuietTop && piece >= kQuietLeft) return kQuietZone;
  return kSheetBack;
}

// The convex piece that holds the plane point (x, y) with kMarginM to spare,
// or kUnknown. The textured wall around the sheet is no piece (its
// reflectance varies): kUnknown, so its pixels are always integrated; the
// half-planes beyond it (beyond the sheet when there is no texture) are.
int Piece(const SheetSampler& s, const PoseTC& p, double x, double y) {
  const double sh = s.sheet_half;
  const double h = s.half;
  const double e = kMarginM;
  const double wx = s.wall != nullptr ? s.wall->ExtentX() : sh;
  const double wy = s.wall != nullptr ? s.wall->ExtentY() : sh;
  if (x > wx + e) return kBeyondRight;
  if (x < -wx - e) return kBeyondLeft;
  if (y > wy + e) return kBeyondTop;
  if (y < -wy - e) return kBeyondBottom;
  if (!(std::abs(x) < sh - e && std::abs(y) < sh - e)) return kUnknown;
  if (!(p.p_TC_m.z() > 0.0)) return kBack;
  if (y > h + e) return kQuietTop;
  if (y < -h - e) return kQuietBottom;
  if (x > h + e) return kQuietRight;
  if (x < -h - e) return kQuietLeft;
  if (!(std::abs(x) < h - e && std::abs(y) < h - e)) return kUnknown;
  const double cu = (x + h) / s.cell_m;
  const double cv = (h - y) / s.cell_m;
  const double ec = e / s.cell_m;
  const int col = static_cast<int>(cu);
  const int row = static_cast<int>(cv);
  if (col >= s.tex.cells || row >= s.tex.cells) return kUnknown;
  if (cu - col < ec || col + 1 - cu < ec || cv - row < ec || row + 1 - cv < ec) return kUnknown;
  return row * s.tex.cells + col;
}

struct Corner {
  int hit = kBackground;  // SheetSampler::Hit, bit for bit
  int piece = kUnknown;
};

constexpr int kTile = 4;  // pixels; distorted cameras: 2 kTile (fewer corners computed twice)

Corner Classify(const SheetSampler& s, const PoseTC& p, const Eigen::Vector2d& ray, bool projective) {
  const Eigen::Vector3d a = p.R_TC * Eigen::Vector3d(ray.x(), ray.y(), 1.0);
  const double lambda = -p.p_TC_m.z() / a.z();
  if (!(lambda > 0.0)) return {kBackground, kUnknown};
  const double x = p.p_TC_m.x() + lambda * a.x();
  const double y = p.p_TC_m.y() + lambda * a.y();
  const bool safe = projective && lambda > 1e-9 && lambda < kMaxLambda;
  return {s.HitAt(p, x, y), safe ? Piece(s, p, x, y) : kUnknown};
}

// The piece shared by four corners, or kUnknown.
int Common(int a, int b, int c, int d) { return a == b && a == c && a == d ? a : kUnknown; }

// The reflectance every sample of a pixel must have when its four corners lie
// (with the margin) in marker cells whose index rectangle is all one colour:
// that rectangle of cells is convex and holds the four corners, so it holds
// the pixel; a sample near an inner cell edge may hit either cell, but both
// have that colour. NaN when it cannot be decided so.
double SameColourReflectance(const SheetSampler& s, const std::array<int, 4>& pieces) {
  constexpr double kUndecided = std::numeric_limits<double>::quiet_NaN();
  const int cells = s.tex.cells;
  int c0 = cells, c1 = -1, r0 = cells, r1 = -1;
  for (const int p : pieces) {
    if (p < 0) return kUndecided;  // not a cell (or unknown)
    c0 = std::min(c0, p % cells);
    c1 = std::max(c1, p % cells);
    r0 = std::min(r0, p / cells);
    r1 = std::max(r1, p / cells);
  }
  const std::uint8_t colour = s.tex.white[static_cast<std::size_t>(r0 * cells + c0)];
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) {
      if (s.tex.white[static_cast<std::size_t>(r * cells + c)] != colour) return kUndecided;
    }
  }
  return s.Reflectance(r0 * cells + c0);
}

// Exactly std::lround(x) for x in [0, 2^31): x + 0.5 rounds up only for the
// largest double below 0.5 (then the answer is 0).
int RoundNonNegative(double x) { return x < 0.5 ? 0 : static_cast<int>(x + 0.5); }

// Rays at pixel corners and samples, as the reference's Impl::Ray computes them.
struct RayGrid {
  const std::vector<Eigen::Vector2f>* table;  // null: pinhole
  const CameraIntrinsics& in;
  std::array<int, 4> rect;
  int n;
  int stride;
  std::vector<double> corner_x, corner_y, sample_x, sample_y;  // pinhole only

  RayGrid(const std::vector<Eigen::Vector2f>* t, const CameraIntrinsics& intrinsics, const std::array<int, 4>& r,
          int samples, int s)
      : table(t), in(intrinsics), rect(r), n(samples), stride(s) {
    if (table != nullptr) return;
    for (int x = 0; x <= rect[2]; ++x) corner_x.push_back(Ray(rect[0] + x - 0.5, 0.0).x());
    for (int y = 0; y <= rect[3]; ++y) corner_y.push_back(Ray(0.0, rect[1] + y - 0.5).y());
    for (int x = 0; x < rect[2]; ++x) {
      for (int k = 0; k < n; ++k) sample_x.push_back(Ray((rect[0] + x) + Du(k), 0.0).x());
    }
    for (int y = 0; y < rect[3]; ++y) {
      for (int k = 0; k < n; ++k) sample_y.push_back(Ray(0.0, (rect[1] + y) + Dv(k)).y());
    }
  }
  [[nodiscard]] Eigen::Vector2d Ray(double u, double v) const { return internal::UndistortedRay(in, table, u, v); }
  [[nodiscard]] double Du(int k) const { return (k + 0.5) / n - 0.5; }
  [[nodiscard]] double Dv(int k) const { return ((k * stride) % n + 0.5) / n - 0.5; }
  // Corner (x, y) of the rect's pixel grid: image point (rect0 + x - 1/2, rect1 + y - 1/2).
  [[nodiscard]] Eigen::Vector2d Corner(int x, int y) const {
    if (table == nullptr) return {corner_x[static_cast<std::size_t>(x)], corner_y[static_cast<std::size_t>(y)]};
    return Ray(rect[0] + x - 0.5, rect[1] + y - 0.5);
  }
  [[nodiscard]] Eigen::Vector2d Sample(int x, int y, int k) const {
    if (table == nullptr) {
      return {sample_x[static_cast<std::size_t>(x * n + k)], sample_y[static_cast<std::size_t>(y * n + k)]};
    }
    return Ray((rect[0] + x) + Du(k), (rect[1] + y) + Dv(k));
  }
};

// Exact-area coverage of an edge pixel. Inside one pixel, image -> plane is
// taken as the projective map through the rays at the pixel's four corners
// (exact for a pinhole camera; for a distorted one it replaces the bilinear
// ray table inside the pixel). In the pixel's own coordinates (s, t) in
// [0, 1]^2 it is (s, t, 1) -> (X, Y, W), the plane point (X / W, Y / W), so a
// side x >= x0 of an axis-aligned rectangle of the plane is the half-plane
// X - x0 W >= 0, a straight line in (s, t): the covered part of the pixel is
// the unit square clipped by four lines, its area the shoelace formula.

// Heckbert's square-to-quad map: (s, t, 1) -> homogeneous normalised ray, with
// (0,0), (1,0), (1,1), (0,1) -> q[0], q[1], q[2], q[3].
Eigen::Matrix3d SquareToQuad(const std::array<Eigen::Vector2d, 4>& q) {
  const Eigen::Vector2d sum = q[0] - q[1] + q[2] - q[3];
  const Eigen::Vector2d d1 = q[1] - q[2];
  const Eigen::Vector2d d2 = q[3] - q[2];
  const double den = d1.x() * d2.y() - d2.x() * d1.y();
  const double g = (sum.x() * d2.y() - d2.x() * sum.y()) / den;
  const double h = (d1.x() * sum.y() - sum.x() * d1.y()) / den;
  Eigen::Matrix3d m;
  m << q[1].x() - q[0].x() + g * q[1].x(), q[3].x() - q[0].x() + h * q[3].x(), q[0].x(),
      q[1].y() - q[0].y() + g * q[1].y(), q[3].y() - q[0].y() + h * q[3].y(), q[0].y(), g, h, 1.0;
  return m;
}

// Homogeneous ray (camera frame) -> (X, Y, W) of its plane point, W = 1 / lambda
// (positive where the ray meets the plane in front). Null when the camera centre is in the plane.
std::optional<Eigen::Matrix3d> RayToPlane(const PoseTC& p) {
  const double z = p.p_TC_m.z();
  if (z == 0.0) return std::nullopt;
  const Eigen::RowVector3d r2 = p.R_TC.row(2);
  Eigen::Matrix3d m;
  m.row(0) = p.R_TC.row(0) - (p.p_TC_m.x() / z) * r2;
  m.row(1) = p.R_TC.row(1) - (p.p_TC_m.y() / z) * r2;
  m.row(2) = -r2 / z;
  return m;
}

// The area of the pixel (map `m`) whose plane point lies in [x0, x1] x [y0, y1].
// A side that keeps (or cuts off) the whole square is not clipped: the
// common case, an edge pixel that one side of the rectangle crosses.
double RectangleArea(const Eigen::Matrix3d& m, double x0, double x1, double y0, double y1) {
  const std::array<Eigen::Vector3d, 4> sides = {(m.row(0) - x0 * m.row(2)).transpose(),
                                                (x1 * m.row(2) - m.row(0)).transpose(),
                                                (m.row(1) - y0 * m.row(2)).transpose(),
                                                (y1 * m.row(2) - m.row(1)).transpose()};
  internal::ConvexPolygon p = internal::UnitSquare();
  for (const Eigen::Vector3d& l : sides) {
    // At the corners (0,0), (1,0), (1,1), (0,1), as ClipByHalfPlane evaluates them.
    const double f00 = l(2);
    const double f10 = l(0) + l(2);
    const double f11 = (l(0) + l(1)) + l(2);
    const double f01 = l(1) + l(2);
    if (f00 < 0.0 && f10 < 0.0 && f11 < 0.0 && f01 < 0.0) return 0.0;
    if (f00 >= 0.0 && f10 >= 0.0 && f11 >= 0.0 && f01 >= 0.0) continue;
    p = internal::ClipByHalfPlane(p, l);
  }
  return internal::SignedArea(p);
}

// The pixel's mean reflectance in one pose from the areas of the sheet and of
// the black cells it overlaps (the cells within the bounding box of its
// corners' plane points); nullopt when a corner's ray misses the plane in front.
std::optional<double> AreaReflectance(const SheetSampler& s, const PoseTC& p, const Eigen::Matrix3d& ray_to_plane,
                                      const std::array<Eigen::Vector2d, 4>& corner_rays) {
  const Eigen::Matrix3d m = ray_to_plane * SquareToQuad(corner_rays);
  double x_lo = std::numeric_limits<double>::infinity();
  double x_hi = -x_lo;
  double y_lo = x_lo;
  double y_hi = -x_lo;
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 1), Eigen::Vector3d(1, 1, 1),
                                   Eigen::Vector3d(0, 1, 1)}) {
    const Eigen::Vector3d q = m * c;
    if (!(q.z() > 0.0)) return std::nullopt;
    x_lo = std::min(x_lo, q.x() / q.z());
    x_hi = std::max(x_hi, q.x() / q.z());
    y_lo = std::min(y_lo, q.y() / q.z());
    y_hi = std::max(y_hi, q.y() / q.z());
  }
  const double sh = s.sheet_half;
  const double sheet = RectangleArea(m, -sh, sh, -sh, sh);
  double black = 0.0;
  const double h = s.half;
  if (p.p_TC_m.z() > 0.0 && sheet > 0.0 && x_hi > -h && x_lo < h && y_hi > -h && y_lo < h) {
    const int last = s.tex.cells - 1;
    const int c0 = std::clamp(static_cast<int>(std::floor((x_lo + h) / s.cell_m)), 0, last);
    const int c1 = std::clamp(static_cast<int>(std::floor((x_hi + h) / s.cell_m)), 0, last);
    const int r0 = std::clamp(static_cast<int>(std::floor((h - y_hi) / s.cell_m)), 0, last);
    const int r1 = std::clamp(static_cast<int>(std::floor((h - y_lo) / s.cell_m)), 0, last);
    for (int r = r0; r <= r1; ++r) {
      for (int c = c0; c <= c1; ++c) {
        if (s.tex.white[static_cast<std::size_t>(r * s.tex.cells + c)]) continue;
        black += RectangleArea(m, -h + c * s.cell_m, -h + (c + 1) * s.cell_m, h - (r + 1) * s.cell_m, h - r * s.cell_m);
      }
    }
  }
  // Weighted so that a pixel wholly in one piece gets that piece's reflectance exactly.
  return s.ph.background_level * (1.0 - sheet) + s.ph.white_level * (sheet - black) + s.ph.black_level * black;
}

// The mean reflectance of pixel (rx, ry) in one pose, not uniform in it: its
// exact area coverage, or the mean over the N-rooks samples where a corner
// hits the textured wall (or, with a wall, the plane beyond the sheet) or a
// corner's ray misses the plane in front. `hits`: the corners in the order
// (0,0), (1,0), (1,1), (0,1) of the pixel.
double PoseReflectance(const SheetSampler& sheet, const PoseTC& p, const std::optional<Eigen::Matrix3d>& ray_to_plane,
                       const RayGrid& rays, int rx, int ry, const std::array<int, 4>& hits) {
  if (ray_to_plane && !internal::SampledPose(sheet, hits)) {
    const std::array<Eigen::Vector2d, 4> corners = {rays.Corner(rx, ry), rays.Corner(rx + 1, ry),
                                                    rays.Corner(rx + 1, ry + 1), rays.Corner(rx, ry + 1)};
    if (const auto rho = AreaReflectance(sheet, p, *ray_to_plane, corners)) return *rho;
  }
  double sum = 0.0;
  for (int k = 0; k < rays.n; ++k) sum += sheet.SampleReflectance(p, rays.Sample(rx, ry, k));
  return sum / double(rays.n);
}

struct TileScratch {
  std::vector<Corner> corners;  // per pose, the tile's (width + 1) x (height + 1) pixel corners
  std::vector<int> pose_piece;  // per pose: the piece of the whole tile, or kUnknown
  std::vector<int> pixel_piece; // per pose: the piece of the whole pixel, or kUnknown
};

// A tile whose every pose lies in one piece and which holds no forced pixel:
// every pixel is uniform, with the value the per-pixel loop below would
// compute (the same sum in the same order, then the same division), written
// once per row span. False (nothing written) for any other tile.
bool FillUniformTile(const SheetSampler& sheet, const std::vector<int>& pose_piece, const std::array<int, 4>& t,
                     const std::array<int, 4>& rect, const std::vector<std::uint8_t>& forced,
                     std::vector<float>& radiance, const std::array<int, 4>& img) {
  double sum = 0.0;
  for (const int piece : pose_piece) {
    if (piece == kUnknown) return false;
    sum += sheet.Reflectance(PieceHit(piece));
  }
  for (int y = 0; y < t[3]; ++y) {
    const std::uint8_t* f = &forced[static_cast<std::size_t>(t[1] + y) * static_cast<std::size_t>(rect[2]) +
                                    static_cast<std::size_t>(t[0])];
    for (int x = 0; x < t[2]; ++x) {
      if (f[x] != 0) return false;
    }
  }
  const float value = static_cast<float>(sum / double(pose_piece.size()));
  for (int y = 0; y < t[3]; ++y) {
    float* row = &radiance[static_cast<std::size_t>(rect[1] + t[1] + y - img[1]) * static_cast<std::size_t>(img[2]) +
                           static_cast<std::size_t>(rect[0] + t[0] - img[0])];
    std::fill(row, row + t[2], value);
  }
  return true;
}

// One tile `t` (x, y, width, height in rect-local pixels) of RenderSheet.
void RenderTile(const SheetSampler& sheet, std::span<const PoseTC> tc,
                const std::vector<std::optional<Eigen::Matrix3d>>& ray_to_plane, const RayGrid& rays,
                const std::array<int, 4>& t, const std::vector<std::uint8_t>& forced, TileScratch& scratch, std::vector<float>& radiance,
                const std::array<int, 4>& img, bool projective) {
  const std::array<int, 4>& rect = rays.rect;
  const std::size_t np = tc.size();
  const int cw = t[2] + 1;
  const std::size_t per_pose = static_cast<std::size_t>(cw) * static_cast<std::size_t>(t[3] + 1);
  // Corners of the poses whose piece is not known for the whole tile.
  for (std::size_t j = 0; j < np; ++j) {
    if (scratch.pose_piece[j] != kUnknown) continue;
    for (int y = 0; y <= t[3]; ++y) {
      for (int x = 0; x <= t[2]; ++x) {
        scratch.corners[j * per_pose + static_cast<std::size_t>(y * cw + x)] =
            Classify(sheet, tc[j], rays.Corner(t[0] + x, t[1] + y), projective);
      }
    }
  }
  if (FillUniformTile(sheet, scratch.pose_piece, t, rect, forced, radiance, img)) return;
  std::vector<int>& known = scratch.pixel_piece;  // per pose: the piece of the whole pixel, or kUnknown
  known.resize(np);
  for (int y = 0; y < t[3]; ++y) {
    for (int x = 0; x < t[2]; ++x) {
      const int rx = t[0] + x;
      const int ry = t[1] + y;
      bool uniform = forced[static_cast<std::size_t>(ry) * static_cast<std::size_t>(rect[2]) + static_cast<std::size_t>(rx)] == 0;
      double sum = 0.0;
      for (std::size_t j = 0; j < np; ++j) {
        if (scratch.pose_piece[j] != kUnknown) {
          known[j] = scratch.pose_piece[j];
          sum += sheet.Reflectance(PieceHit(known[j]));
          continue;
        }
        const Corner* c0 = &scratch.corners[j * per_pose + static_cast<std::size_t>(y * cw + x)];
        const Corner* c1 = c0 + cw;
        known[j] = Common(c0[0].piece, c0[1].piece, c1[0].piece, c1[1].piece);
        uniform = uniform && c0[0].hit != kTextured && c0[1].hit == c0[0].hit && c1[0].hit == c0[0].hit &&
                  c1[1].hit == c0[0].hit;
        sum += sheet.Reflectance(c0[0].hit);
      }
      if (uniform) {
        sum /= double(np);
      } else {
        sum = 0.0;
        for (std::size_t j = 0; j < np; ++j) {
          if (known[j] != kUnknown) {
            sum += sheet.Reflectance(PieceHit(known[j]));
            continue;
          }
          const Corner* c0 = &scratch.corners[j * per_pose + static_cast<std::size_t>(y * cw + x)];
          const Corner* c1 = c0 + cw;
          const double same = SameColourReflectance(sheet, {c0[0].piece, c0[1].piece, c1[0].piece, c1[1].piece});
          sum += !std::isnan(same) ? same
                                   : PoseReflectance(sheet, tc[j], ray_to_plane[j], rays, rx, ry,
                                                     {c0[0].hit, c0[1].hit, c1[1].hit, c1[0].hit});
        }
        sum /= double(np);
      }
      radiance[static_cast<std::size_t>(rect[1] + ry - img[1]) * static_cast<std::size_t>(img[2]) +
               static_cast<std::size_t>(rect[0] + rx - img[0])] = static_cast<float>(sum);
    }
  }
}

}  // namespace

// The same radiance as RenderSheetReference (see the top of this file).
void MarkerRenderer::RenderSheet(std::span<const TargetInCamera> poses, const std::array<int, 4>& rect,
                                 std::vector<float>& radiance, const std::array<int, 4>& img) const {
  const SheetSampler sheet = impl_->Sheet(params_);
  std::vector<PoseTC> tc;
  for (const TargetInCamera& p : poses) tc.push_back({p.R_CT.transpose(), -(p.R_CT.transpose() * p.p_CT_m)});
  const int n = params_.supersampling;
  int stride = std::max(1, static_cast<int>(std::lround(std::sqrt(double(n)))));
  while (std::gcd(stride, n) != 1) ++stride;
  const RayGrid rays(impl_->pinhole ? nullptr : impl_->rays.get(), camera_.intrinsics, rect, n, stride);
  std::vector<std::uint8_t> forced(static_cast<std::size_t>(rect[2]) * static_cast<std::size_t>(rect[3]), 0);
  MarkForcedPixels(poses, rect, forced);
  const bool projective = impl_->pinhole;
  const int tile = projective ? kTile : 2 * kTile;
  const int tw = (rect[2] + tile - 1) / tile;
  const int th = (rect[3] + tile - 1) / tile;
  // Pieces at the tile corners, per pose.
  const std::size_t tiles_row = static_cast<std::size_t>(tw) + 1;
  std::vector<int> tile_piece(tc.size() * tiles_row * (static_cast<std::size_t>(th) + 1), kUnknown);
  if (projective) {
    for (std::size_t j = 0; j < tc.size(); ++j) {
      for (int ty = 0; ty <= th; ++ty) {
        for (int tx = 0; tx <= tw; ++tx) {
          const Eigen::Vector2d ray = rays.Corner(std::min(tx * tile, rect[2]), std::min(ty * tile, rect[3]));
          tile_piece[(j * (static_cast<std::size_t>(th) + 1) + static_cast<std::size_t>(ty)) * tiles_row +
                     static_cast<std::size_t>(tx)] = Classify(sheet, tc[j], ray, true).piece;
        }
      }
    }
  }
  std::vector<std::optional<Eigen::Matrix3d>> ray_to_plane;
  for (const PoseTC& p : tc) ray_to_plane.push_back(RayToPlane(p));
  TileScratch scratch;
  scratch.corners.resize(tc.size() * static_cast<std::size_t>(tile + 1) * static_cast<std::size_t>(tile + 1));
  scratch.pose_piece.resize(tc.size());
  for (int ty = 0; ty < th; ++ty) {
    for (int tx = 0; tx < tw; ++tx) {
      for (std::size_t j = 0; j < tc.size(); ++j) {
        const int* row0 = &tile_piece[(j * (static_cast<std::size_t>(th) + 1) + static_cast<std::size_t>(ty)) * tiles_row];
        const int* row1 = row0 + tiles_row;
        scratch.pose_piece[j] = Common(row0[tx], row0[tx + 1], row1[tx], row1[tx + 1]);
      }
      const std::array<int, 4> t = {tx * tile, ty * tile, std::min(tile, rect[2] - tx * tile),
                                    std::min(tile, rect[3] - ty * tile)};
      RenderTile(sheet, tc, ray_to_plane, rays, t, forced, scratch, radiance, img, projective);
    }
  }
}

// The same DN as ExposeReference: the same double operations per pixel, in
// the same order, as whole-row Eigen array expressions (SSE2: two pixels per
// instruction; IEEE sqrt and division are correctly rounded, so the lanes
// give the reference's bits), the noise table look-up per pixel, and
// RoundNonNegative for std::lround.
void MarkerRenderer::Expose(const std::vector<float>& radiance, std::uint64_t seed, std::uint64_t frame_index,
                            GrayImage& image) const {
  const CameraIntrinsics& in = camera_.intrinsics;
  const PhotometricParams& ph = params_.photometric;
  const std::vector<float>& normal = internal::NormalTable();
  const std::uint64_t frame_key = internal::Mix64(seed ^ internal::Mix64(frame_index + 0x51ED27A3ULL));
  const bool noisy = ph.shot_noise || ph.read_noise_e > 0.0;
  const double read_var = ph.read_noise_e * ph.read_noise_e;
  const double e_per_level = ph.electrons_per_ms * ph.exposure_ms;
  const bool linear = 1.0 / ph.gamma == 1.0;  // as the reference decides
  const Eigen::Index w = image.width;
  if (w <= 0 || image.height <= 0) return;
  Eigen::ArrayXd du2(w);
  for (Eigen::Index x = 0; x < w; ++x) {
    const double du = image.x0 + static_cast<int>(x) - in.cx_px;
    du2[x] = du * du;
  }
  Eigen::ArrayXd e(w);
  Eigen::ArrayXd nz(w);  // the table's floats, widened (exact): a double expression vectorises
  Eigen::ArrayXd level(w);
  for (int y = 0; y < image.height; ++y) {
    const int v = image.y0 + y;
    const Eigen::Map<const Eigen::ArrayXf> rad(&radiance[static_cast<std::size_t>(y) * static_cast<std::size_t>(w)], w);
    if (ph.vignetting > 0.0) {
      const double dv = v - in.cy_px;
      const double dv2 = dv * dv;
      e = rad.cast<double>() * (1.0 - ph.vignetting * (du2 + dv2) / impl_->corner_radius_sq_px) * e_per_level;
    } else {
      e = rad.cast<double>() * e_per_level;  // rad * 1.0 * e_per_level: the factor 1.0 is exact
    }
    if (noisy) {
      const std::uint64_t row_key = frame_key + static_cast<std::uint64_t>(v) * static_cast<std::uint64_t>(in.width_px) +
                                    static_cast<std::uint64_t>(image.x0);
      for (Eigen::Index x = 0; x < w; ++x) {
        nz[x] = normal[internal::Mix64(row_key + static_cast<std::uint64_t>(x)) >> (64 - internal::kNoiseTableBits)];
      }
      if (ph.shot_noise) {
        e += (e.max(0.0) + read_var).sqrt() * nz;
      } else {
        e += std::sqrt(0.0 + read_var) * nz;
      }
    }
    level = (ph.gain_dn_per_e * e / 255.0).max(0.0).min(1.0);
    std::uint8_t* out = &image.pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(w)];
    if (linear) {
      for (Eigen::Index x = 0; x < w; ++x) out[x] = static_cast<std::uint8_t>(RoundNonNegative(255.0 * level[x]));
    } else {
      const std::uint8_t* lut = impl_->gamma_lut.data();
      for (Eigen::Index x = 0; x < w; ++x) out[x] = lut[RoundNonNegative(level[x] * internal::kGammaLutMax)];
    }
  }
}

}  // namespace servobench::physics
