#include "servobench/physics/camera.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace servobench::physics {
namespace {

cv::Matx33d CameraMatrix(const CameraIntrinsics& in) {
  return cv::Matx33d(in.fx_px, 0, in.cx_px, 0, in.fy_px, in.cy_px, 0, 0, 1);
}

cv::Mat DistortionMat(const CameraIntrinsics& in) {
  return cv::Mat(1, 5, CV_64F, const_cast<double*>(in.distortion.data())).clone();
}

Error Fail(std::string_view prefix, std::string_view field, std::string_view reason, double got) {
  std::ostringstream os;
  os << prefix << field << ": " << reason << ", got " << got;
  return Error(os.str());
}

}  // namespace

Status CameraIntrinsics::Validate(std::string_view prefix) const {
  if (!(fx_px > 0.0) || !std::isfinite(fx_px)) return Fail(prefix, "fx_px", "focal length must be > 0", fx_px);
  if (!(fy_px > 0.0) || !std::isfinite(fy_px)) return Fail(prefix, "fy_px", "focal length must be > 0", fy_px);
  if (width_px <= 0) return Fail(prefix, "width_px", "resolution must be >= 1", width_px);
  if (height_px <= 0) return Fail(prefix, "height_px", "resolution must be >= 1", height_px);
  if (!std::isfinite(cx_px)) return Fail(prefix, "cx_px", "must be finite", cx_px);
  if (!std::isfinite(cy_px)) return Fail(prefix, "cy_px", "must be finite", cy_px);
  for (size_t i = 0; i < distortion.size(); ++i) {
    if (!std::isfinite(distortion[i])) {
      return Fail(prefix, "distortion[" + std::to_string(i) + "]", "must be finite", distortion[i]);
    }
  }
  return {};
}

Eigen::Matrix3d ForwardLookingR_BC() {
  Eigen::Matrix3d R;
  // columns: x_C = -y_B, y_C = -z_B, z_C = x_B
  R << 0, 0, 1,
      -1, 0, 0,
      0, -1, 0;
  return R;
}

Status CameraParams::Validate(std::string_view prefix) const {
  if (Status err = intrinsics.Validate(std::string(prefix) + "intrinsics."); !err) return err;
  const double orth = (R_BC.transpose() * R_BC - Eigen::Matrix3d::Identity()).norm();
  if (!(orth < 1e-9) || !(R_BC.determinant() > 0.0)) {
    return Fail(prefix, "R_BC", "must be a rotation (orthonormal, det +1), orthonormality error", orth);
  }
  if (!p_BC_m.allFinite()) return Fail(prefix, "p_BC_m", "must be finite", p_BC_m.norm());
  if (!(frame_rate_hz > 0.0) || !std::isfinite(frame_rate_hz))
    return Fail(prefix, "frame_rate_hz", "must be > 0", frame_rate_hz);
  if (latency_ticks < 0) return Fail(prefix, "latency_ticks", "must be >= 0", latency_ticks);
  if (!(pixel_noise_px >= 0.0) || !std::isfinite(pixel_noise_px))
    return Fail(prefix, "pixel_noise_px", "must be >= 0", pixel_noise_px);
  if (!(disparity_noise_px >= 0.0) || !std::isfinite(disparity_noise_px))
    return Fail(prefix, "disparity_noise_px", "must be >= 0", disparity_noise_px);
  if (!(baseline_m > 0.0) || !std::isfinite(baseline_m)) return Fail(prefix, "baseline_m", "must be > 0", baseline_m);
  if (!(dropout_probability >= 0.0 && dropout_probability <= 1.0))
    return Fail(prefix, "dropout_probability", "must be in [0, 1]", dropout_probability);
  if (!(min_depth_m > 0.0) || !std::isfinite(min_depth_m))
    return Fail(prefix, "min_depth_m", "must be > 0", min_depth_m);
  return {};
}

Status CameraParams::ValidateTiming(double control_period_s, std::string_view prefix) const {
  if (Status err = Validate(prefix); !err) return err;
  const double ticks = 1.0 / (frame_rate_hz * control_period_s);
  const double rounded = std::round(ticks);
  if (rounded < 1.0 || std::abs(ticks - rounded) > 1e-9 * ticks) {
    std::ostringstream os;
    os << prefix << "frame_rate_hz: the frame period must be a whole number (>= 1) of control periods ("
       << control_period_s << " s), got " << frame_rate_hz << " Hz = " << ticks << " periods";
    return Error(os.str());
  }
  return {};
}

int CameraFrame::NumVisible() const {
  return static_cast<int>(std::count_if(features.begin(), features.end(),
                                        [](const FeatureObservation& f) { return f.visible(); }));
}

Eigen::Vector2d ProjectPoint(const CameraIntrinsics& in, const Eigen::Vector3d& p_C) {
  // OpenCV's cvProjectPoints2Internal (calib3d) with rvec = tvec = 0 and the
  // five coefficients k1 k2 p1 p2 k3, term by term in its order: the terms
  // it adds for the other eight coefficients and the tilt are exact zeros
  // and ones here, so the result has the same bits.
  const double inv_z = p_C.z() != 0.0 ? 1.0 / p_C.z() : 1.0;
  const double x = p_C.x() * inv_z;
  const double y = p_C.y() * inv_z;
  const std::array<double, 5>& k = in.distortion;
  const double r2 = x * x + y * y;
  const double r4 = r2 * r2;
  const double r6 = r4 * r2;
  const double a1 = 2 * x * y;
  const double a2 = r2 + 2 * x * x;
  const double a3 = r2 + 2 * y * y;
  const double radial = 1 + k[0] * r2 + k[1] * r4 + k[4] * r6;
  const double xd = x * radial + k[2] * a1 + k[3] * a2;
  const double yd = y * radial + k[2] * a3 + k[3] * a1;
  return {xd * in.fx_px + in.cx_px, yd * in.fy_px + in.cy_px};
}

std::vector<Eigen::Vector2d> ProjectPoints(const CameraIntrinsics& intrinsics,
                                           std::span<const Eigen::Vector3d> points_C) {
  std::vector<Eigen::Vector2d> out(points_C.size());
  for (size_t i = 0; i < points_C.size(); ++i) out[i] = ProjectPoint(intrinsics, points_C[i]);
  return out;
}

std::vector<Eigen::Vector2d> PixelsToNormalized(const CameraIntrinsics& intrinsics,
                                                std::span<const Eigen::Vector2d> pixels_px) {
  std::vector<Eigen::Vector2d> out(pixels_px.size());
  if (pixels_px.empty()) return out;
  std::vector<cv::Point2d> in(pixels_px.size());
  for (size_t i = 0; i < pixels_px.size(); ++i) in[i] = {pixels_px[i].x(), pixels_px[i].y()};
  std::vector<cv::Point2d> normalized;
  // Explicit criteria: the default 5 iterations leave ~1e-3 px of error under strong distortion.
  cv::undistortPoints(in, normalized, CameraMatrix(intrinsics), DistortionMat(intrinsics), cv::noArray(),
                      cv::noArray(), cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  for (size_t i = 0; i < normalized.size(); ++i) out[i] = {normalized[i].x, normalized[i].y};
  return out;
}

bool IsDistortionFree(const CameraIntrinsics& intrinsics) {
  return std::all_of(intrinsics.distortion.begin(), intrinsics.distortion.end(), [](double d) { return d == 0.0; });
}

void PixelsToNormalized(const CameraIntrinsics& intrinsics, std::span<const Eigen::Vector2d> pixels_px,
                        std::vector<Eigen::Vector2d>& out) {
  if (!IsDistortionFree(intrinsics)) {
    out = PixelsToNormalized(intrinsics, pixels_px);
    return;
  }
  out.resize(pixels_px.size());
  for (std::size_t i = 0; i < pixels_px.size(); ++i) {
    out[i] = {(pixels_px[i].x() - intrinsics.cx_px) / intrinsics.fx_px,
              (pixels_px[i].y() - intrinsics.cy_px) / intrinsics.fy_px};
  }
}

CameraModel::CameraModel(const CameraParams& params) : params_(params) {
  assert(params.Validate().ok());
  const auto& in = params.intrinsics;
  std::vector<Eigen::Vector2d> border;
  constexpr int kSamples = 16;
  for (int i = 0; i <= kSamples; ++i) {
    const double u = in.width_px * i / double(kSamples);
    const double v = in.height_px * i / double(kSamples);
    border.push_back({u, 0.0});
    border.push_back({u, double(in.height_px)});
    border.push_back({0.0, v});
    border.push_back({double(in.width_px), v});
  }
  const auto n = PixelsToNormalized(in, border);
  normalized_min_ = n.front();
  normalized_max_ = n.front();
  for (const auto& p : n) {
    normalized_min_ = normalized_min_.cwiseMin(p);
    normalized_max_ = normalized_max_.cwiseMax(p);
  }
  const Eigen::Vector2d margin = 0.1 * (normalized_max_ - normalized_min_);
  normalized_min_ -= margin;
  normalized_max_ += margin;
}

Eigen::Vector3d CameraModel::PointInCamera(const VehicleState& truth, const Eigen::Vector3d& p_W) const {
  const Eigen::Matrix3d R_WB = truth.q_WB.toRotationMatrix();
  const Eigen::Matrix3d R_WC = R_WB * params_.R_BC;
  const Eigen::Vector3d p_WC = truth.p_W_m + R_WB * params_.p_BC_m;
  return R_WC.transpose() * (p_W - p_WC);
}

void CameraModel::Observe(const VehicleState& truth, std::span<const Eigen::Vector3d> points_W,
                          std::vector<FeatureObservation>& out) const {
  out.assign(points_W.size(), FeatureObservation{});
  const Eigen::Matrix3d R_WB = truth.q_WB.toRotationMatrix();
  const Eigen::Matrix3d R_CW = (R_WB * params_.R_BC).transpose();
  const Eigen::Vector3d p_WC = truth.p_W_m + R_WB * params_.p_BC_m;

  const auto& in = params_.intrinsics;
  for (size_t i = 0; i < points_W.size(); ++i) {
    const Eigen::Vector3d p_C = R_CW * (points_W[i] - p_WC);
    FeatureObservation& f = out[i];
    if (!(p_C.z() > params_.min_depth_m)) {
      f.status = FeatureStatus::kBehindCamera;
      continue;
    }
    const Eigen::Vector2d ray(p_C.x() / p_C.z(), p_C.y() / p_C.z());
    if ((ray.array() < normalized_min_.array()).any() || (ray.array() > normalized_max_.array()).any()) {
      f.status = FeatureStatus::kOutOfImage;
      continue;
    }
    const Eigen::Vector2d px = ProjectPoint(in, p_C);
    if (px.x() >= 0.0 && px.x() < in.width_px && px.y() >= 0.0 && px.y() < in.height_px) {
      f.status = FeatureStatus::kVisible;
      f.pixel_px = px;
      f.depth_m = p_C.z();
    } else {
      f.status = FeatureStatus::kOutOfImage;
    }
  }
}

CameraSensor::CameraSensor(const CameraParams& params, double control_period_s, std::uint64_t seed)
    : model_(params), ticks_per_frame_(0), rng_(seed) {
  assert(params.ValidateTiming(control_period_s).ok());
  ticks_per_frame_ = static_cast<int>(std::lround(1.0 / (params.frame_rate_hz * control_period_s)));
}

const CameraFrame* CameraSensor::Tick(std::int64_t tick, double time_s, const VehicleState& truth,
                                      std::span<const Eigen::Vector3d> points_W) {
  return Capture(tick, time_s, &truth, points_W, {});
}

const CameraFrame* CameraSensor::TickObserved(std::int64_t tick, double time_s,
                                              std::span<const FeatureObservation> noise_free) {
  return Capture(tick, time_s, nullptr, {}, noise_free);
}

const CameraFrame* CameraSensor::Capture(std::int64_t tick, double time_s, const VehicleState* truth,
                                         std::span<const Eigen::Vector3d> points_W,
                                         std::span<const FeatureObservation> noise_free_in) {
  const CameraParams& p = model_.params();
  if (tick % ticks_per_frame_ == 0) {
    CameraFrame frame;
    frame.capture_tick = tick;
    frame.capture_time_s = time_s;
    if (!spare_.empty()) {
      frame.features = std::move(spare_.back());
      spare_.pop_back();
    }
    if (truth != nullptr) {
      model_.Observe(*truth, points_W, frame.features);
    } else {
      frame.features.assign(noise_free_in.begin(), noise_free_in.end());
    }
    const bool noise_free = p.pixel_noise_px == 0.0 && p.disparity_noise_px == 0.0 && p.dropout_probability == 0.0;
    for (FeatureObservation& f : noise_free ? std::span<FeatureObservation>() : std::span<FeatureObservation>(frame.features)) {
      // Fixed number of draws per feature, whatever its status, so that the
      // noise stream does not depend on visibility. (A noise-free camera
      // draws nothing: nothing random can depend on it.)
      const double nu = unit_normal_(rng_);
      const double nv = unit_normal_(rng_);
      const double nz = unit_normal_(rng_);
      const double drop = unit_uniform_(rng_);
      if (!f.visible()) continue;
      if (drop < p.dropout_probability) {
        f = FeatureObservation{FeatureStatus::kDropped, Eigen::Vector2d::Zero(), 0.0};
        continue;
      }
      f.pixel_px += p.pixel_noise_px * Eigen::Vector2d(nu, nv);
      f.depth_m += p.DepthSigmaM(f.depth_m) * nz;
    }
    in_flight_.push_back(std::move(frame));
  }
  const CameraFrame* delivered = nullptr;
  while (!in_flight_.empty() && in_flight_.front().capture_tick + p.latency_ticks <= tick) {
    if (latest_) spare_.push_back(std::move(latest_->features));
    latest_ = std::move(in_flight_.front());
    in_flight_.pop_front();
    delivered = &*latest_;
  }
  return delivered;
}

}  // namespace servobench::physics
