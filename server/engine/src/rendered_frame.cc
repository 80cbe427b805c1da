#include "rendered_frame.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace servobench::server {

namespace phy = servobench::physics;

RenderedFrameRecord CaptureRenderedFrame(const phy::MarkerRenderer& renderer, const phy::CameraModel& model,
                                         const phy::Target& target, std::span<const Eigen::Vector3d> points_W,
                                         const phy::VehicleState& truth,
                                         std::span<const phy::FeatureObservation> truth_obs, std::uint64_t seed,
                                         std::int64_t k, int segment, std::vector<phy::FeatureObservation>& out) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const phy::Detection d = renderer.Capture(truth, target, seed, static_cast<std::uint64_t>(k));
  RenderedFrameRecord f;
  f.tick = k;
  f.segment = segment;
  f.detected = d.detected;
  f.used_fallback = d.used_fallback;
  f.render_us = d.render_us;
  f.detect_us = d.detect_us;
  f.corners_px = d.corners_px;
  f.distance_m = model.PointInCamera(truth, target.p_WT_m).norm();
  const Eigen::Vector3d to_camera_W =
      truth.p_W_m + truth.q_WB.toRotationMatrix() * model.params().p_BC_m - target.p_WT_m;
  const Eigen::Vector3d normal_W = target.q_WT * Eigen::Vector3d::UnitZ();
  f.view_angle_deg = std::acos(std::clamp(normal_W.dot(to_camera_W.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
  out.assign(truth_obs.begin(), truth_obs.end());
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    phy::FeatureObservation& o = out[i];
    if (!d.detected) {
      f.corner_error_px[i] = kNaN;
      o = {phy::FeatureStatus::kNotDetected, Eigen::Vector2d::Zero(), 0.0};
      continue;
    }
    // A corner detected while its capture-instant projection is just outside
    // the image (blur can do that) has no reference: its error is NaN.
    const double err = o.visible() ? (d.corners_px[i] - o.pixel_px).norm() : kNaN;
    if (o.visible()) sum_sq += err * err;
    f.corner_error_px[i] = err;
    o = {phy::FeatureStatus::kVisible, d.corners_px[i], model.PointInCamera(truth, points_W[i]).z()};
  }
  const auto with_reference = std::count_if(f.corner_error_px.begin(), f.corner_error_px.end(),
                                            [](double e) { return std::isfinite(e); });
  f.corner_rms_px = with_reference > 0 ? std::sqrt(sum_sq / static_cast<double>(with_reference)) : kNaN;
  return f;
}

}  // namespace servobench::server
