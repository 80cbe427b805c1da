// MarkerRenderer: rendering, noise and detection of marker_camera.h.
#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <list>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>

#include <Eigen/LU>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "servobench/physics/marker_camera.h"

#include "marker_edges.h"
#include "marker_render_internal.h"

namespace servobench::physics {

namespace internal {

// Standard normal quantiles at (i + 0.5) / N (Newton on erfc): a noise
// sample is the entry a hash of (seed, frame, pixel) picks, so it does not
// depend on which region is rendered. N = 4096 truncates at 3.67 sigma (the
// table's variance is 0.99968 instead of 1).
const std::vector<float>& NormalTable() {
  static const std::vector<float> table = [] {
    const int n = 1 << kNoiseTableBits;
    std::vector<float> t(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const double p = (i + 0.5) / n;
      double x = 0.0;
      for (int it = 0; it < 100; ++it) {
        const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI);
        const double step = std::clamp((cdf - p) / pdf, -1.0, 1.0);
        x -= step;
        if (std::abs(step) < 1e-12) break;
      }
      t[static_cast<std::size_t>(i)] = static_cast<float>(x);
    }
    return t;
  }();
  return table;
}

}  // namespace internal

using internal::kGammaLutMax;
using internal::kNoiseTableBits;
using internal::Mix64;
using internal::NormalTable;
using internal::PoseTC;
using internal::SheetSampler;

namespace {

// The reference's exact-area coverage, computed another way than the fast
// renderer's (marker_raster.cc: the pixel square clipped by the pulled-back
// sides of the pieces it may overlap): the pixel's square is mapped onto the
// plane by the homography through its four corner rays (solved here as the
// 8 x 8 linear system of the four correspondences), that quadrilateral is
// clipped on the plane against every piece (the sheet, the marker, each of
// its cells), and each clipped polygon is mapped back into the pixel, where
// its area is taken. Nullopt when a corner's ray misses the plane in front.
Eigen::Matrix3d HomographyFromUnitSquare(const std::array<Eigen::Vector2d, 4>& q) {
  const std::array<Eigen::Vector2d, 4> square = {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 1),
                                                 Eigen::Vector2d(0, 1)};
  Eigen::Matrix<double, 8, 8> a;
  Eigen::Matrix<double, 8, 1> b;
  for (int i = 0; i < 4; ++i) {
    const double s = square[static_cast<std::size_t>(i)].x();
    const double t = square[static_cast<std::size_t>(i)].y();
    const double x = q[static_cast<std::size_t>(i)].x();
    const double y = q[static_cast<std::size_t>(i)].y();
    a.row(2 * i) << s, t, 1, 0, 0, 0, -s * x, -t * x;
    a.row(2 * i + 1) << 0, 0, 0, s, t, 1, -s * y, -t * y;
    b(2 * i) = x;
    b(2 * i + 1) = y;
  }
  const Eigen::Matrix<double, 8, 1> hv = a.fullPivLu().solve(b);
  Eigen::Matrix3d hm;
  hm << hv(0), hv(1), hv(2), hv(3), hv(4), hv(5), hv(6), hv(7), 1.0;
  return hm;
}

std::optional<double> ReferenceAreaReflectance(const SheetSampler& sheet, const PoseTC& p,
                                               const std::array<Eigen::Vector2d, 4>& corner_rays) {
  internal::ConvexPolygon quad;  // the pixel on the plane
  for (const Eigen::Vector2d& r : corner_rays) {
    double x = 0.0;
    double y = 0.0;
    const Eigen::Vector3d a = p.R_TC * Eigen::Vector3d(r.x(), r.y(), 1.0);
    const double lambda = -p.p_TC_m.z() / a.z();
    if (!(lambda > 0.0)) return std::nullopt;
    x = p.p_TC_m.x() + lambda * a.x();
    y = p.p_TC_m.y() + lambda * a.y();
    quad.v[static_cast<std::size_t>(quad.n++)] = {x, y};
  }
  const Eigen::Matrix3d to_pixel = HomographyFromUnitSquare(corner_rays).inverse();
  const Eigen::Matrix3d R_CT = p.R_TC.transpose();
  const Eigen::Vector3d p_CT = -(R_CT * p.p_TC_m);
  // Area, inside the pixel, of the part of the plane [x0, x1] x [y0, y1].
  const auto area = [&](double x0, double x1, double y0, double y1) {
    internal::ConvexPolygon c = quad;
    c = internal::ClipByHalfPlane(c, {1.0, 0.0, -x0});
    c = internal::ClipByHalfPlane(c, {-1.0, 0.0, x1});
    c = internal::ClipByHalfPlane(c, {0.0, 1.0, -y0});
    c = internal::ClipByHalfPlane(c, {0.0, -1.0, y1});
    for (int i = 0; i < c.n; ++i) {
      Eigen::Vector2d& v = c.v[static_cast<std::size_t>(i)];
      const Eigen::Vector3d st = to_pixel * (R_CT * Eigen::Vector3d(v.x(), v.y(), 0.0) + p_CT);
      v = st.head<2>() / st.z();
    }
    return internal::SignedArea(c);
  };
  const PhotometricParams& ph = sheet.ph;
  const double sh = sheet.sheet_half;
  const double a_sheet = area(-sh, sh, -sh, sh);
  if (!(p.p_TC_m.z() > 0.0)) return ph.background_level * (1.0 - a_sheet) + ph.white_level * a_sheet;  // its back
  const double hm = sheet.half;
  const double a_marker = area(-hm, hm, -hm, hm);
  double rho = ph.background_level * (1.0 - a_sheet) + ph.white_level * (a_sheet - a_marker);
  const int cells = sheet.tex.cells;
  for (int r = 0; r < cells; ++r) {
    for (int c = 0; c < cells; ++c) {
      const double a = area(-hm + c * sheet.cell_m, -hm + (c + 1) * sheet.cell_m, hm - (r + 1) * sheet.cell_m,
                            hm - r * sheet.cell_m);
      rho += sheet.Reflectance(r * cells + c) * a;
    }
  }
  return rho;
}


double MicrosSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
}

cv::aruco::PREDEFINED_DICTIONARY_NAME DictionaryName(MarkerFamily family) {
  switch (family) {
    case MarkerFamily::kAruco4x4_50: return cv::aruco::DICT_4X4_50;
    case MarkerFamily::kAruco6x6_250: return cv::aruco::DICT_6X6_250;
    case MarkerFamily::kAprilTag36h11: return cv::aruco::DICT_APRILTAG_36h11;
  }
  return cv::aruco::DICT_4X4_50;
}

// Rotation exp([w]x) (Rodrigues).
Eigen::Matrix3d ExpSo3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// ArUco reports corners top-left, top-right, bottom-right, bottom-left of the
// texture; texture top-left is (-x, +y) of T. Target point i is ArUco corner kToAruco[i].
constexpr std::array<int, 4> kToAruco = {1, 0, 3, 2};

// The normalised ray at every pixel centre of a distorted camera, row-major:
// one cv::undistortPoints solve per pixel (seconds for 1280 x 720), so a
// process-wide cache keyed by the intrinsics keeps the last few tables and
// every episode, video and benchmark with the same camera shares one.
std::shared_ptr<const std::vector<Eigen::Vector2f>> UndistortionTable(const CameraIntrinsics& in) {
  constexpr std::size_t kCachedTables = 4;  // 7.4 MB each at 1280 x 720
  static std::mutex mutex;
  static std::list<std::pair<CameraIntrinsics, std::shared_ptr<const std::vector<Eigen::Vector2f>>>> cache;
  const auto same = [&in](const CameraIntrinsics& c) {
    return c.fx_px == in.fx_px && c.fy_px == in.fy_px && c.cx_px == in.cx_px && c.cy_px == in.cy_px &&
           c.width_px == in.width_px && c.height_px == in.height_px && c.distortion == in.distortion;
  };
  const std::lock_guard lock(mutex);  // held while building: a second episode waits instead of building it again
  for (auto it = cache.begin(); it != cache.end(); ++it) {
    if (same(it->first)) {
      cache.splice(cache.begin(), cache, it);  // most recently used first
      return cache.front().second;
    }
  }
  std::vector<Eigen::Vector2d> centres;
  centres.reserve(static_cast<std::size_t>(in.width_px) * static_cast<std::size_t>(in.height_px));
  for (int v = 0; v < in.height_px; ++v) {
    for (int u = 0; u < in.width_px; ++u) centres.push_back({double(u), double(v)});
  }
  auto table = std::make_shared<std::vector<Eigen::Vector2f>>();
  table->reserve(centres.size());
  for (const auto& r : PixelsToNormalized(in, centres)) table->push_back(r.cast<float>());
  cache.emplace_front(in, std::move(table));
  if (cache.size() > kCachedTables) cache.pop_back();
  return cache.front().second;
}

// The aruco3 search's smallest marker is min_marker_length_ratio_original_img
// times the searched image's longer side: right for the ROI, which is about
// the sheet's size, but in the full frame it would reject the markers the
// ROI search is there for (0.2 of 1280 px: 256 px). A full-frame search (the
// fallback, the video) therefore runs without it.
cv::Ptr<cv::aruco::DetectorParameters> SearchParameters(const cv::Ptr<cv::aruco::DetectorParameters>& detector,
                                                        const CameraIntrinsics& in, const GrayImage& image) {
  const bool full_frame = image.x0 == 0 && image.y0 == 0 && image.width == in.width_px && image.height == in.height_px;
  if (!full_frame || !detector->useAruco3Detection) return detector;
  auto params = cv::makePtr<cv::aruco::DetectorParameters>(*detector);
  params->useAruco3Detection = false;
  return params;
}

}  // namespace

MarkerRenderer::MarkerRenderer(const CameraParams& camera, const RenderParams& params)
    : camera_(camera), params_(params), impl_(std::make_unique<Impl>()) {
  assert(camera.Validate().ok() && params.Validate().ok());
  const CameraIntrinsics& in = camera.intrinsics;
  impl_->texture = MakeMarkerTexture(params.marker);
  impl_->dictionary = cv::aruco::getPredefinedDictionary(DictionaryName(params.marker.family));
  impl_->detector = cv::aruco::DetectorParameters::create();
  cv::aruco::DetectorParameters& d = *impl_->detector;
  const DetectorParams& p = params.detector;
  d.adaptiveThreshWinSizeMin = p.adaptive_thresh_win_size_min;
  d.adaptiveThreshWinSizeMax = p.adaptive_thresh_win_size_max;
  d.adaptiveThreshWinSizeStep = p.adaptive_thresh_win_size_step;
  d.adaptiveThreshConstant = p.adaptive_thresh_constant;
  d.minMarkerPerimeterRate = p.min_marker_perimeter_rate;
  d.maxMarkerPerimeterRate = p.max_marker_perimeter_rate;
  d.polygonalApproxAccuracyRate = p.polygonal_approx_accuracy_rate;
  switch (p.corner_refinement) {
    case CornerRefinement::kNone: d.cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE; break;
    case CornerRefinement::kSubpix: d.cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX; break;
    case CornerRefinement::kContour: d.cornerRefinementMethod = cv::aruco::CORNER_REFINE_CONTOUR; break;
    case CornerRefinement::kAprilTag: d.cornerRefinementMethod = cv::aruco::CORNER_REFINE_APRILTAG; break;
    case CornerRefinement::kLines: d.cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX; break;  // the start
  }
  if (p.corner_refinement == CornerRefinement::kLines) {
    for (int i = 0; i < 256; ++i) impl_->linear.push_back(static_cast<float>(std::pow(i / 255.0, params.photometric.gamma)));
  }
  d.cornerRefinementWinSize = p.corner_refinement_win_size;
  d.cornerRefinementMaxIterations = p.corner_refinement_max_iterations;
  d.cornerRefinementMinAccuracy = p.corner_refinement_min_accuracy;
  d.minMarkerDistanceRate = p.min_marker_distance_rate;
  d.useAruco3Detection = p.use_aruco3_detection;
  d.minSideLengthCanonicalImg = p.min_side_length_canonical_img;
  d.minMarkerLengthRatioOriginalImg = static_cast<float>(p.min_marker_length_ratio_original_img);
  d.markerBorderBits = params.marker.border_bits;
  if (params.background.image != nullptr) impl_->wall.emplace(params.background);
  impl_->pinhole = IsDistortionFree(in);
  if (!impl_->pinhole) {
    impl_->rays = UndistortionTable(in);
  }
  const double cu = std::max(in.cx_px, in.width_px - in.cx_px);
  const double cv_ = std::max(in.cy_px, in.height_px - in.cy_px);
  impl_->corner_radius_sq_px = std::max(1.0, cu * cu + cv_ * cv_);
  if (params.photometric.gamma != 1.0) {
    impl_->gamma_lut.resize(kGammaLutMax + 1);
    for (int i = 0; i <= kGammaLutMax; ++i) {
      impl_->gamma_lut[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(
          std::lround(255.0 * std::pow(double(i) / kGammaLutMax, 1.0 / params.photometric.gamma)));
    }
  }
  (void)NormalTable();
}

MarkerRenderer::~MarkerRenderer() = default;

std::vector<TargetInCamera> MarkerRenderer::ExposurePoses(const VehicleState& truth, const Target& target) const {
  const int n = params_.blur_samples;
  const double exposure_s = params_.photometric.exposure_ms * 1e-3;
  const Eigen::Matrix3d R_WB = truth.q_WB.toRotationMatrix();
  const Eigen::Matrix3d R_WT = target.q_WT.toRotationMatrix();
  std::vector<TargetInCamera> poses(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    // Midpoints of n equal parts of [t - exposure, t]; one sample: the instant t.
    const double tau_s = n == 1 ? 0.0 : -exposure_s + exposure_s * (j + 0.5) / n;
    const Eigen::Matrix3d R_WB_tau = R_WB * ExpSo3(truth.omega_B_radps * tau_s);
    const Eigen::Vector3d p_WB_tau = truth.p_W_m + truth.v_W_mps * tau_s;
    const Eigen::Matrix3d R_WC = R_WB_tau * camera_.R_BC;
    const Eigen::Vector3d p_WC = p_WB_tau + R_WB_tau * camera_.p_BC_m;
    poses[static_cast<std::size_t>(j)].R_CT = R_WC.transpose() * R_WT;
    poses[static_cast<std::size_t>(j)].p_CT_m = R_WC.transpose() * (target.p_WT_m - p_WC);
  }
  return poses;
}

std::array<int, 4> MarkerRenderer::SheetRegion(std::span<const TargetInCamera> poses, int margin_px) const {
  const double half = 0.5 * params_.marker.size_m + params_.marker.quiet_zone_m;
  return PlaneRegion(poses, half, half, margin_px);
}

// The pixels that can differ from background_level: the sheet's, or the
// textured wall's (the full frame when it is tiled over the whole plane).
std::array<int, 4> MarkerRenderer::LitRegion(std::span<const TargetInCamera> poses) const {
  const WallTexture& wall = params_.background;
  if (wall.image == nullptr) return SheetRegion(poses, 1);
  if (wall.tile) return {0, 0, camera_.intrinsics.width_px, camera_.intrinsics.height_px};
  return PlaneRegion(poses, 0.5 * wall.width_m, 0.5 * wall.height_m, 1);  // the texture covers the sheet (Validate)
}

std::array<int, 4> MarkerRenderer::PlaneRegion(std::span<const TargetInCamera> poses, double half_x, double half_y,
                                               int margin_px) const {
  const CameraIntrinsics& in = camera_.intrinsics;
  const std::array<int, 4> full = {0, 0, in.width_px, in.height_px};
  constexpr int kPerEdge = 8;  // the edges bow under distortion: sample them, not only the corners
  std::vector<Eigen::Vector3d> points_C;
  for (const TargetInCamera& pose : poses) {
    for (int e = 0; e < 4; ++e) {
      for (int k = 0; k < kPerEdge; ++k) {
        const double sx = -half_x + 2.0 * half_x * k / kPerEdge;
        const double sy = -half_y + 2.0 * half_y * k / kPerEdge;
        const Eigen::Vector3d p_T = e == 0 ? Eigen::Vector3d(sx, half_y, 0)
                                    : e == 1 ? Eigen::Vector3d(half_x, -sy, 0)
                                    : e == 2 ? Eigen::Vector3d(-sx, -half_y, 0)
                                             : Eigen::Vector3d(-half_x, sy, 0);
        const Eigen::Vector3d p_C = pose.R_CT * p_T + pose.p_CT_m;
        if (!(p_C.z() > camera_.min_depth_m)) return full;
        // Far off-axis rays can fold back under a radial polynomial: be conservative.
        if (std::abs(p_C.x()) > 2.0 * p_C.z() || std::abs(p_C.y()) > 2.0 * p_C.z()) return full;
        points_C.push_back(p_C);
      }
    }
  }
  const std::vector<Eigen::Vector2d> px = ProjectPoints(in, points_C);
  Eigen::Vector2d lo = px.front();
  Eigen::Vector2d hi = px.front();
  for (const auto& p : px) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(lo.x())) - margin_px);
  const int y0 = std::max(0, static_cast<int>(std::floor(lo.y())) - margin_px);
  const int x1 = std::min(in.width_px, static_cast<int>(std::ceil(hi.x())) + 1 + margin_px);
  const int y1 = std::min(in.height_px, static_cast<int>(std::ceil(hi.y())) + 1 + margin_px);
  if (x1 <= x0 || y1 <= y0) return {0, 0, 0, 0};
  return {x0, y0, x1 - x0, y1 - y0};
}

// Radiance (mean reflectance) of each pixel of `rect` (a part of the image
// rectangle `img`), over the poses. A pixel whose four corners hit the same
// convex piece (one marker cell, or all background / quiet zone away from
// the sheet's and marker's corners) in every pose is uniform; any other
// pixel gets, per pose, its exact area coverage (ReferenceAreaReflectance),
// or the mean of N samples in an N-rooks pattern (every sample on its own row
// and column of an N x N grid) where a corner lies on the textured wall (or
// beyond the sheet with a wall) or a corner's ray misses the plane in front.
void MarkerRenderer::RenderSheetReference(std::span<const TargetInCamera> poses, const std::array<int, 4>& rect,
                                 std::vector<float>& radiance, const std::array<int, 4>& img) const {
  const CameraIntrinsics& in = camera_.intrinsics;
  const SheetSampler sheet = impl_->Sheet(params_);
  std::vector<PoseTC> tc;
  for (const TargetInCamera& p : poses) tc.push_back({p.R_CT.transpose(), -(p.R_CT.transpose() * p.p_CT_m)});
  const int w = rect[2];
  const int h = rect[3];
  const std::size_t cw = static_cast<std::size_t>(w) + 1;
  // Hits at the pixel corners (u - 1/2, v - 1/2), per pose.
  std::vector<int> corner_hits(tc.size() * cw * (static_cast<std::size_t>(h) + 1));
  for (std::size_t j = 0; j < tc.size(); ++j) {
    for (int y = 0; y <= h; ++y) {
      for (int x = 0; x <= w; ++x) {
        const Eigen::Vector2d ray = impl_->Ray(in, rect[0] + x - 0.5, rect[1] + y - 0.5);
        corner_hits[(j * (static_cast<std::size_t>(h) + 1) + static_cast<std::size_t>(y)) * cw + static_cast<std::size_t>(x)] =
            sheet.Hit(tc[j], ray);
      }
    }
  }
  // Pixels near a projected corner of the marker or the sheet (non-convex pieces meet there): always integrated.
  std::vector<std::uint8_t> forced(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0);
  MarkForcedPixels(poses, rect, forced);
  const int n = params_.supersampling;
  // Row of sample k: k * stride mod n, stride coprime with n and near sqrt(n) (16: 5), spreading the samples.
  int stride = std::max(1, static_cast<int>(std::lround(std::sqrt(double(n)))));
  while (std::gcd(stride, n) != 1) ++stride;
  const auto PixelCornerRays = [&](const CameraIntrinsics& intr, int u, int v) {
    return std::array<Eigen::Vector2d, 4>{impl_->Ray(intr, u - 0.5, v - 0.5), impl_->Ray(intr, u + 0.5, v - 0.5),
                                          impl_->Ray(intr, u + 0.5, v + 0.5), impl_->Ray(intr, u - 0.5, v + 0.5)};
  };
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int u = rect[0] + x;
      const int v = rect[1] + y;
      double sum = 0.0;
      bool uniform = forced[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)] == 0;
      for (std::size_t j = 0; j < tc.size() && uniform; ++j) {
        const int* row0 = &corner_hits[(j * (static_cast<std::size_t>(h) + 1) + static_cast<std::size_t>(y)) * cw];
        const int* row1 = row0 + cw;
        const int hit = row0[x];
        uniform = hit != internal::kTextured && row0[x + 1] == hit && row1[x] == hit && row1[x + 1] == hit;
        sum += sheet.Reflectance(hit);
      }
      if (uniform) {
        sum /= double(tc.size());
      } else {
        sum = 0.0;
        for (std::size_t j = 0; j < tc.size(); ++j) {
          const int* row0 = &corner_hits[(j * (static_cast<std::size_t>(h) + 1) + static_cast<std::size_t>(y)) * cw];
          const int* row1 = row0 + cw;
          std::optional<double> rho;
          if (!internal::SampledPose(sheet, {row0[x], row0[x + 1], row1[x + 1], row1[x]})) {
            rho = ReferenceAreaReflectance(sheet, tc[j], PixelCornerRays(in, u, v));
          }
          if (!rho) {
            double samples = 0.0;
            for (int k = 0; k < n; ++k) {
              const double du = (k + 0.5) / n - 0.5;
              const double dv = ((k * stride) % n + 0.5) / n - 0.5;
              samples += sheet.SampleReflectance(tc[j], impl_->Ray(in, u + du, v + dv));
            }
            rho = samples / double(n);
          }
          sum += *rho;
        }
        sum /= double(tc.size());
      }
      radiance[static_cast<std::size_t>(v - img[1]) * static_cast<std::size_t>(img[2]) +
               static_cast<std::size_t>(u - img[0])] = static_cast<float>(sum);
    }
  }
}

void MarkerRenderer::MarkForcedPixels(std::span<const TargetInCamera> poses, const std::array<int, 4>& rect,
                                      std::vector<std::uint8_t>& forced) const {
  std::vector<Eigen::Vector3d> points_C;
  const auto add_corners = [&](const TargetInCamera& p, double half_x, double half_y) {
    for (const auto& c : {Eigen::Vector2d(half_x, half_y), Eigen::Vector2d(-half_x, half_y),
                          Eigen::Vector2d(-half_x, -half_y), Eigen::Vector2d(half_x, -half_y)}) {
      const Eigen::Vector3d p_C = p.R_CT * Eigen::Vector3d(c.x(), c.y(), 0.0) + p.p_CT_m;
      if (p_C.z() > camera_.min_depth_m) points_C.push_back(p_C);
    }
  };
  const WallTexture& wall = params_.background;
  for (const TargetInCamera& p : poses) {
    for (const double half : {0.5 * params_.marker.size_m, 0.5 * params_.marker.size_m + params_.marker.quiet_zone_m}) {
      add_corners(p, half, half);
    }
    if (wall.image != nullptr && !wall.tile) add_corners(p, 0.5 * wall.width_m, 0.5 * wall.height_m);
  }
  for (const Eigen::Vector2d& px : ProjectPoints(camera_.intrinsics, points_C)) {
    const int cu = static_cast<int>(std::lround(px.x()));
    const int cv_ = static_cast<int>(std::lround(px.y()));
    for (int y = std::max(cv_ - 2, rect[1]); y <= std::min(cv_ + 2, rect[1] + rect[3] - 1); ++y) {
      for (int x = std::max(cu - 2, rect[0]); x <= std::min(cu + 2, rect[0] + rect[2] - 1); ++x) {
        forced[static_cast<std::size_t>(y - rect[1]) * static_cast<std::size_t>(rect[2]) + static_cast<std::size_t>(x - rect[0])] = 1;
      }
    }
  }
}

// Radiance -> electrons (vignetting, exposure) -> noise -> DN (gain, gamma, 8 bits).
void MarkerRenderer::ExposeReference(const std::vector<float>& radiance, std::uint64_t seed, std::uint64_t frame_index,
                            GrayImage& image) const {
  const CameraIntrinsics& in = camera_.intrinsics;
  const PhotometricParams& ph = params_.photometric;
  const std::vector<float>& normal = NormalTable();
  const std::uint64_t frame_key = Mix64(seed ^ Mix64(frame_index + 0x51ED27A3ULL));
  const bool noisy = ph.shot_noise || ph.read_noise_e > 0.0;
  const double read_var = ph.read_noise_e * ph.read_noise_e;
  const double e_per_level = ph.electrons_per_ms * ph.exposure_ms;
  const double inv_gamma = 1.0 / ph.gamma;
  for (int y = 0; y < image.height; ++y) {
    const int v = image.y0 + y;
    for (int x = 0; x < image.width; ++x) {
      const int u = image.x0 + x;
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) + static_cast<std::size_t>(x);
      double vignette = 1.0;
      if (ph.vignetting > 0.0) {
        const double du = u - in.cx_px;
        const double dv = v - in.cy_px;
        vignette = 1.0 - ph.vignetting * (du * du + dv * dv) / impl_->corner_radius_sq_px;
      }
      double e = radiance[i] * vignette * e_per_level;
      if (noisy) {
        const std::uint64_t pixel = static_cast<std::uint64_t>(v) * static_cast<std::uint64_t>(in.width_px) +
                                    static_cast<std::uint64_t>(u);
        const float n = normal[Mix64(frame_key + pixel) >> (64 - kNoiseTableBits)];
        e += std::sqrt((ph.shot_noise ? std::max(e, 0.0) : 0.0) + read_var) * n;
      }
      const double level = std::clamp(ph.gain_dn_per_e * e / 255.0, 0.0, 1.0);
      image.pixels[i] = inv_gamma == 1.0 ? static_cast<std::uint8_t>(std::lround(255.0 * level))
                                         : impl_->gamma_lut[static_cast<std::size_t>(std::lround(level * kGammaLutMax))];
    }
  }
}

GrayImage MarkerRenderer::Render(std::span<const TargetInCamera> poses, const std::array<int, 4>& region,
                                 std::uint64_t seed, std::uint64_t frame_index) const {
  return RenderWith(poses, region, seed, frame_index, false);
}

GrayImage MarkerRenderer::RenderReference(std::span<const TargetInCamera> poses, const std::array<int, 4>& region,
                                          std::uint64_t seed, std::uint64_t frame_index) const {
  return RenderWith(poses, region, seed, frame_index, true);
}

GrayImage MarkerRenderer::RenderWith(std::span<const TargetInCamera> poses, const std::array<int, 4>& region,
                                     std::uint64_t seed, std::uint64_t frame_index, bool reference) const {
  GrayImage image;
  image.x0 = region[0];
  image.y0 = region[1];
  image.width = region[2];
  image.height = region[3];
  const std::size_t n = static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height);
  image.pixels.assign(n, 0);
  std::vector<float> radiance(n, static_cast<float>(params_.photometric.background_level));
  // Outside the sheet's (or the textured wall's) own box every sample is background: supersample only inside it.
  const std::array<int, 4> sheet = LitRegion(poses);
  const int x0 = std::max(region[0], sheet[0]);
  const int y0 = std::max(region[1], sheet[1]);
  const int x1 = std::min(region[0] + region[2], sheet[0] + sheet[2]);
  const int y1 = std::min(region[1] + region[3], sheet[1] + sheet[3]);
  if (x1 > x0 && y1 > y0) {
    if (reference) {
      RenderSheetReference(poses, {x0, y0, x1 - x0, y1 - y0}, radiance, region);
    } else {
      RenderSheet(poses, {x0, y0, x1 - x0, y1 - y0}, radiance, region);
    }
  }
  if (reference) {
    ExposeReference(radiance, seed, frame_index, image);
  } else {
    Expose(radiance, seed, frame_index, image);
  }
  return image;
}

std::optional<std::array<Eigen::Vector2d, 4>> MarkerRenderer::Detect(const GrayImage& image) const {
  if (image.width <= 0 || image.height <= 0) return std::nullopt;
  const cv::Mat mat(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.pixels.data()));
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<std::vector<cv::Point2f>> rejected;
  std::vector<int> ids;
  cv::aruco::detectMarkers(mat, impl_->dictionary, corners, ids, SearchParameters(impl_->detector, camera_.intrinsics, image), rejected);
  for (std::size_t m = 0; m < ids.size(); ++m) {
    if (ids[m] != params_.marker.id || corners[m].size() != 4) continue;
    std::array<Eigen::Vector2d, 4> out;
    if (!impl_->linear.empty()) {  // `lines`: refine cv::aruco's corners (its order, image-local), then map
      std::array<Eigen::Vector2d, 4> aruco;
      for (std::size_t i = 0; i < 4; ++i) aruco[i] = {corners[m][i].x, corners[m][i].y};
      aruco = internal::RefineCornersByEdgeLines(image, camera_.intrinsics, impl_->linear, aruco, impl_->texture.cells);
      for (std::size_t i = 0; i < 4; ++i) {
        out[i] = aruco[static_cast<std::size_t>(kToAruco[i])] + Eigen::Vector2d(image.x0, image.y0);
      }
      return out;
    }
    for (std::size_t i = 0; i < 4; ++i) {
      const cv::Point2f& c = corners[m][static_cast<std::size_t>(kToAruco[i])];
      out[i] = {c.x + image.x0, c.y + image.y0};  // float arithmetic, as the shipped results were made
    }
    return out;
  }
  return std::nullopt;
}

Detection MarkerRenderer::Capture(const VehicleState& truth, const Target& target, std::uint64_t seed,
                                  std::uint64_t frame_index, GrayImage* image_out) const {
  Detection d;
  const std::vector<TargetInCamera> poses = ExposurePoses(truth, target);
  const CameraIntrinsics& in = camera_.intrinsics;
  const std::array<int, 4> full = {0, 0, in.width_px, in.height_px};
  const auto attempt = [&](const std::array<int, 4>& region) {
    auto start = std::chrono::steady_clock::now();
    GrayImage image = Render(poses, region, seed, frame_index);
    d.render_us += MicrosSince(start);
    start = std::chrono::steady_clock::now();
    const auto corners = Detect(image);
    d.detect_us += MicrosSince(start);
    if (corners) {
      d.detected = true;
      d.corners_px = *corners;
    }
    if (image_out != nullptr) *image_out = std::move(image);
  };
  if (params_.roi) {
    const std::array<int, 4> roi = SheetRegion(poses, params_.roi_margin_px);
    if (roi[2] == 0) {
      if (image_out != nullptr) *image_out = Render(poses, full, seed, frame_index);
      return d;  // nothing of the sheet in view: a uniform frame has no marker
    }
    attempt(roi);
    if (d.detected || roi == full) return d;
    d.used_fallback = true;
  }
  attempt(full);
  return d;
}

}  // namespace servobench::physics
