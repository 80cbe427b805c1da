#include "marker_edges.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include <Eigen/Eigenvalues>

namespace servobench::physics::internal {
namespace {

// Bilinear sample of the linearised image at local (x, y), pixel centres at integers; nullopt outside.
std::optional<double> Sample(const GrayImage& img, std::span<const float> linear, double x, double y) {
  if (!(x >= 0.0 && y >= 0.0 && x <= img.width - 1.0 && y <= img.height - 1.0)) return std::nullopt;
  const int ix = std::min(static_cast<int>(x), img.width - 2 < 0 ? 0 : img.width - 2);
  const int iy = std::min(static_cast<int>(y), img.height - 2 < 0 ? 0 : img.height - 2);
  const double a = x - ix;
  const double b = y - iy;
  const auto at = [&](int u, int v) {
    const int uu = std::min(u, img.width - 1);
    const int vv = std::min(v, img.height - 1);
    return static_cast<double>(
        linear[img.pixels[static_cast<std::size_t>(vv) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(uu)]]);
  };
  return (1 - a) * (1 - b) * at(ix, iy) + a * (1 - b) * at(ix + 1, iy) + (1 - a) * b * at(ix, iy + 1) +
         a * b * at(ix + 1, iy + 1);
}

// The edge offset along the outward normal n at p: the profile f(s), s in
// [-w, w] (inside dark, outside bright), normalised by its end levels; a step
// at s_e has integral w - s_e of the normalised profile, so s_e = w - integral.
std::optional<double> EdgeOffset(const GrayImage& img, std::span<const float> linear, const Eigen::Vector2d& p,
                                 const Eigen::Vector2d& n, double w) {
  constexpr double kStep = 0.25;
  const int steps = static_cast<int>(std::lround(2.0 * w / kStep));
  std::vector<double> f(static_cast<std::size_t>(steps) + 1);
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector2d q = p + (-w + i * kStep) * n;
    const auto v = Sample(img, linear, q.x(), q.y());
    if (!v) return std::nullopt;
    f[static_cast<std::size_t>(i)] = *v;
  }
  // End levels: the mean of the outermost half pixel on each side.
  const int ends = 2;
  double dark = 0.0;
  double bright = 0.0;
  for (int i = 0; i <= ends; ++i) {
    dark += f[static_cast<std::size_t>(i)];
    bright += f[static_cast<std::size_t>(steps - i)];
  }
  dark /= ends + 1;
  bright /= ends + 1;
  if (!(bright - dark > 0.1 * std::max(bright, 1e-9))) return std::nullopt;  // no clear dark-to-bright step
  double integral = 0.0;
  for (int i = 0; i < steps; ++i) {
    const double a = std::clamp((f[static_cast<std::size_t>(i)] - dark) / (bright - dark), 0.0, 1.0);
    const double b = std::clamp((f[static_cast<std::size_t>(i) + 1] - dark) / (bright - dark), 0.0, 1.0);
    integral += 0.5 * (a + b) * kStep;
  }
  return w - integral;
}

struct Line {
  Eigen::Vector2d point;
  Eigen::Vector2d normal;  // unit
};

// Total least squares: through the centroid, normal = the covariance's smallest eigenvector.
Line FitLine(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& p : pts) c += p;
  c /= static_cast<double>(pts.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : pts) cov += (p - c) * (p - c).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  return {c, es.eigenvectors().col(0)};
}

std::optional<Eigen::Vector2d> Intersect(const Line& a, const Line& b) {
  Eigen::Matrix2d m;
  m.row(0) = a.normal.transpose();
  m.row(1) = b.normal.transpose();
  if (std::abs(m.determinant()) < 1e-6) return std::nullopt;
  return Eigen::Vector2d(m.inverse() * Eigen::Vector2d(a.normal.dot(a.point), b.normal.dot(b.point)));
}

// Edge points of side a -> b (local pixels) in normalised undistorted coordinates.
std::vector<Eigen::Vector2d> SidePoints(const GrayImage& img, const CameraIntrinsics& in, std::span<const float> linear,
                                        const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                        const Eigen::Vector2d& centre, double w) {
  const Eigen::Vector2d d = b - a;
  const double length = d.norm();
  Eigen::Vector2d n(d.y() / length, -d.x() / length);
  if (n.dot(0.5 * (a + b) - centre) < 0.0) n = -n;  // outwards: from the dark border to the white quiet zone
  const int count = std::clamp(static_cast<int>(0.7 * length), 2, 400);
  std::vector<Eigen::Vector2d> px;
  for (int k = 0; k < count; ++k) {
    const Eigen::Vector2d p = a + (0.15 + 0.7 * (k + 0.5) / count) * d;
    if (const auto e = EdgeOffset(img, linear, p, n, w)) px.push_back(p + *e * n + Eigen::Vector2d(img.x0, img.y0));
  }
  return px.size() < 2 ? std::vector<Eigen::Vector2d>{} : PixelsToNormalized(in, px);
}

}  // namespace

std::array<Eigen::Vector2d, 4> RefineCornersByEdgeLines(const GrayImage& image, const CameraIntrinsics& in,
                                                        std::span<const float> linear,
                                                        const std::array<Eigen::Vector2d, 4>& corners, int cells) {
  const Eigen::Vector2d centre = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
  std::array<Line, 4> lines;
  for (std::size_t i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = corners[i];
    const Eigen::Vector2d& b = corners[(i + 1) % 4];
    // The window across the edge stays within the one-cell border and the quiet zone.
    const double w = std::clamp(0.4 * (b - a).norm() / cells, 1.0, 3.0);
    const std::vector<Eigen::Vector2d> pts = SidePoints(image, in, linear, a, b, centre, w);
    if (pts.size() < 4) return corners;
    lines[i] = FitLine(pts);
  }
  std::vector<Eigen::Vector3d> rays;
  for (std::size_t i = 0; i < 4; ++i) {
    const auto c = Intersect(lines[(i + 3) % 4], lines[i]);  // corner i joins side i-1 and side i
    if (!c) return corners;
    rays.emplace_back(c->x(), c->y(), 1.0);
  }
  const std::vector<Eigen::Vector2d> px = ProjectPoints(in, rays);
  std::array<Eigen::Vector2d, 4> out;
  for (std::size_t i = 0; i < 4; ++i) {
    out[i] = px[i] - Eigen::Vector2d(image.x0, image.y0);
    if (!((out[i] - corners[i]).norm() <= 3.0)) return corners;
  }
  return out;
}

}  // namespace servobench::physics::internal
