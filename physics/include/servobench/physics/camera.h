// Camera sensor rigidly mounted on a vehicle (docs/architecture.md "The control tick").
//
// Geometry: R_WC = R_WB R_BC, p_WC = p_WB + R_WB p_BC; a world point p_W has
// camera coordinates p_C = R_WC^T (p_W - p_WC), depth Z = z_C (along the
// optical axis, what stereo measures), and pixel
//   [u v] = K * distort(x_C / Z, y_C / Z)      (ProjectPoint = cv::projectPoints, true intrinsics)
// Camera frame C is OpenCV's: x right, y down, z optical axis. The default
// R_BC looks forward along body x: z_C = x_B, x_C = -y_B, y_C = -z_B.
//
// A feature is lost, never clamped, when Z <= min_depth_m (behind the
// camera), when it is outside the image (pixel outside [0, width) x [0, height)),
// or when dropped at random (dropout_probability). Measurement noise:
//   pixel += N(0, pixel_noise_px^2) per axis;
//   Z     += N(0, sigma_Z^2),  sigma_Z = Z^2 sigma_disparity_px / (f_x baseline_m)
// (stereo depth from disparity d = f b / Z, first order).
// Timing: a frame is captured every control tick k with k % ticks_per_frame == 0
// (ticks_per_frame = 1 / (frame_rate_hz * control period), must be integral) and
// delivered latency_ticks later; noise is drawn at capture from a seeded
// per-camera generator, a fixed number of draws per feature per frame.
//
// The inverse, pixel -> normalised image coordinates with *given* intrinsics
// (the controller's belief), is PixelsToNormalized (cv::undistortPoints).
//
// Limits: a global-shutter pinhole; no motion blur, no occlusion between
// points, no rolling shutter. Points far outside the field of view are culled
// on the undistorted ray first (a 10%-widened box around the image border),
// because a radial polynomial can fold such rays back into the image.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"
#include "servobench/physics/vehicle.h"

namespace servobench::physics {

struct CameraIntrinsics {
  double fx_px = 700.0;  // ZED-like default (docs/architecture.md)
  double fy_px = 700.0;
  double cx_px = 640.0;
  double cy_px = 360.0;
  int width_px = 1280;
  int height_px = 720;
  std::array<double, 5> distortion{0, 0, 0, 0, 0};  // OpenCV order k1, k2, p1, p2, k3

  [[nodiscard]] Status Validate(std::string_view prefix = "intrinsics.") const;
};

// z_C = x_B, x_C = -y_B, y_C = -z_B: columns are the camera axes in body coordinates.
[[nodiscard]] Eigen::Matrix3d ForwardLookingR_BC();

struct CameraParams {
  CameraIntrinsics intrinsics;
  Eigen::Matrix3d R_BC = ForwardLookingR_BC();
  Eigen::Vector3d p_BC_m = Eigen::Vector3d::Zero();
  double frame_rate_hz = 100.0;
  int latency_ticks = 0;              // control ticks between capture and delivery
  double pixel_noise_px = 0.0;        // sigma per image axis
  double disparity_noise_px = 0.0;    // sigma of the stereo disparity
  double baseline_m = 0.12;           // stereo baseline
  double dropout_probability = 0.0;   // per feature per frame
  double min_depth_m = 1e-3;          // nearer than this (or behind) is lost

  [[nodiscard]] Status Validate(std::string_view prefix = "camera.") const;
  // Checks frame_rate_hz against the control period (integral ticks per frame).
  [[nodiscard]] Status ValidateTiming(double control_period_s,
                                                          std::string_view prefix = "camera.") const;
  // sigma_Z at depth Z (m).
  [[nodiscard]] double DepthSigmaM(double depth_m) const {
    return depth_m * depth_m * disparity_noise_px / (intrinsics.fx_px * baseline_m);
  }
};

// kNotDetected: a rendered camera's detector did not find the marker (marker_camera.h).
enum class FeatureStatus { kVisible, kBehindCamera, kOutOfImage, kDropped, kNotDetected };

struct FeatureObservation {
  FeatureStatus status = FeatureStatus::kOutOfImage;
  Eigen::Vector2d pixel_px = Eigen::Vector2d::Zero();  // meaningful when visible
  double depth_m = 0.0;                                // meaningful when visible
  [[nodiscard]] bool visible() const { return status == FeatureStatus::kVisible; }
};

struct CameraFrame {
  std::int64_t capture_tick = 0;
  double capture_time_s = 0.0;
  std::vector<FeatureObservation> features;  // one per target point, same order
  [[nodiscard]] int NumVisible() const;
};

// The pixel of a camera-frame point (Z > 0 assumed): the pinhole and the
// Brown-Conrady distortion of cv::projectPoints (camera at the origin),
// computed in OpenCV's order of operations without its cv::Mat set-up, so
// it gives cv::projectPoints' bits (camera_test compares the two on random
// points, with and without distortion). The per-tick camera uses it; OpenCV
// stays for undistortion (no closed form) and the rendered camera.
[[nodiscard]] Eigen::Vector2d ProjectPoint(const CameraIntrinsics& intrinsics, const Eigen::Vector3d& p_C);
// ProjectPoint of each point.
[[nodiscard]] std::vector<Eigen::Vector2d> ProjectPoints(const CameraIntrinsics& intrinsics,
                                                         std::span<const Eigen::Vector3d> points_C);
// cv::undistortPoints: pixels -> normalised coordinates [x/Z, y/Z] with these intrinsics.
[[nodiscard]] std::vector<Eigen::Vector2d> PixelsToNormalized(const CameraIntrinsics& intrinsics,
                                                              std::span<const Eigen::Vector2d> pixels_px);

// True when every distortion coefficient is zero: pixels <-> normalised
// coordinates is then the pinhole map alone.
[[nodiscard]] bool IsDistortionFree(const CameraIntrinsics& intrinsics);

// The per-tick form of PixelsToNormalized, into `out` (resized, so a
// reserved vector costs no allocation). Distortion-free intrinsics take the
// pinhole inverse [(u - c_x) / f_x, (v - c_y) / f_y] with no OpenCV call
// (equal to cv::undistortPoints to rounding: camera_test); otherwise
// cv::undistortPoints as above.
void PixelsToNormalized(const CameraIntrinsics& intrinsics, std::span<const Eigen::Vector2d> pixels_px,
                        std::vector<Eigen::Vector2d>& out);

// Const, shareable: geometry of one camera model (no noise, no timing).
class CameraModel {
 public:
  // Precondition: params.Validate() is ok (asserted in debug builds).
  explicit CameraModel(const CameraParams& params);

  [[nodiscard]] const CameraParams& params() const { return params_; }
  // p_C of world points seen from a vehicle in state `truth`.
  [[nodiscard]] Eigen::Vector3d PointInCamera(const VehicleState& truth, const Eigen::Vector3d& p_W) const;
  // Noise-free observation: status, true pixel and true depth per point.
  void Observe(const VehicleState& truth, std::span<const Eigen::Vector3d> points_W,
               std::vector<FeatureObservation>& out) const;

 private:
  CameraParams params_;
  Eigen::Vector2d normalized_min_;  // culling box on the undistorted ray
  Eigen::Vector2d normalized_max_;
};

// Stateful sensor of one vehicle: frame rate, latency, noise, dropout.
class CameraSensor {
 public:
  // Precondition: params.ValidateTiming(control_period_s) is ok (asserted in debug builds).
  CameraSensor(const CameraParams& params, double control_period_s, std::uint64_t seed);

  // Call once per control tick, ticks strictly increasing, with the true
  // state at that tick and the target points in the world. Returns the frame
  // delivered at this tick (captured latency_ticks earlier), or nullptr.
  const CameraFrame* Tick(std::int64_t tick, double time_s, const VehicleState& truth,
                          std::span<const Eigen::Vector3d> points_W);
  // The same, given the noise-free observation of this tick (model().Observe
  // of the same truth and points), for a caller that needs the true pixels
  // anyway: saves the second projection. Identical results.
  const CameraFrame* TickObserved(std::int64_t tick, double time_s, std::span<const FeatureObservation> noise_free);
  // Most recently delivered frame, if any (what the controller currently sees).
  [[nodiscard]] const std::optional<CameraFrame>& latest() const { return latest_; }
  [[nodiscard]] const CameraModel& model() const { return model_; }
  [[nodiscard]] int ticks_per_frame() const { return ticks_per_frame_; }

 private:
  const CameraFrame* Capture(std::int64_t tick, double time_s, const VehicleState* truth,
                             std::span<const Eigen::Vector3d> points_W, std::span<const FeatureObservation> noise_free);

  CameraModel model_;
  int ticks_per_frame_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_normal_{0.0, 1.0};
  std::uniform_real_distribution<double> unit_uniform_{0.0, 1.0};
  std::deque<CameraFrame> in_flight_;
  std::optional<CameraFrame> latest_;
  std::vector<std::vector<FeatureObservation>> spare_;  // recycled feature buffers: no allocation per frame
};

}  // namespace servobench::physics
