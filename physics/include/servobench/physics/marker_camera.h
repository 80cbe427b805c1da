// Rendered camera: a printed fiducial marker drawn into an 8-bit image from
// the TRUE pose, then found by a real detector (cv::aruco, OpenCV contrib).
// The point camera (camera.h) stays the default; this replaces its geometry
// by what a detector reports (docs/rendered_camera.md).
//
// Geometry. The marker lies in the target's x-y plane, centred on p_WT, seen
// from +z_T: texture columns run along +x_T, rows along -y_T. Its four outer
// corners ARE the target's four points (MakeSquareTarget order (+x,+y),
// (-x,+y), (-x,-y), (+x,-y)), so the features keep the order the IBVS law
// uses. A white quiet zone of quiet_zone_m surrounds the marker; beyond it
// is the background: uniform (background_level), or a texture image printed
// on the same plane around the sheet (RenderParams::background).
//
// Rendering (per pixel (u, v), pixel centres at integers as in OpenCV):
//   integrate N sample points p of the pixel (an N-rooks pattern: each on
//   its own row and column of an N x N grid; uniform pixels, whose four
//   corners see the same marker cell in every pose, take one value); for
//   each, the ray
//   r = undistort(p) (true intrinsics, a per-pixel table of
//   cv::undistortPoints, bilinear between pixel centres), intersect r with
//   the plane z_T = 0 of the sub-frame pose, look up the reflectance
//   (ink black_level, paper white_level, background background_level, or
//   the wall texture, bilinear, at the plane point) and average:
//   box-filtered area coverage, never nearest-neighbour; pixels touching the
//   textured wall are always integrated.
// Motion blur: the average over blur_samples sub-frame poses spread evenly
//   over the exposure [t - exposure, t], each the true pose at capture moved
//   back along the true twist (v_W, omega_B held over the exposure).
// Photometry (linear sensor, then a display curve):
//   e   = rho * V(r) * electrons_per_ms * exposure_ms       signal, electrons
//         V(r) = 1 - vignetting * (r / r_corner)^2         (r from the principal point)
//   e  += sqrt(e + read_noise_e^2) * n,  n ~ N(0, 1)         shot (Poisson, Gaussian
//                                                          limit) + read noise
//   DN  = 255 * clamp(gain_dn_per_e * e / 255, 0, 1)^(1/gamma), rounded to 8 bits
//   (saturation at 255). n is a fixed function of (seed, frame, pixel), so a
//   pixel gets the same noise whatever region is rendered (ROI invariance).
// Detection: cv::aruco::detectMarkers with CORNER_REFINE_SUBPIX; the
//   marker with the scenario's id gives four corners (pixels); any other
//   outcome is "not detected" and all four features are lost.
// ROI: the region that can contain the sheet (projection of the quiet-zone
//   corners over every sub-frame pose, plus margin_px) is rendered and
//   searched; when the marker is not found there, the full frame is rendered
//   and searched (the fallback), so the ROI changes speed, not results.
//   When no part of the sheet projects into the image the frame is uniform
//   background and is reported undetected without a search.
//
// Limits: global shutter; constant twist over the exposure (not the physics
// substeps); no occlusion, specular light or defocus; the AprilTag family is
// OpenCV's aruco dictionary of it (one detector, one refinement path).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"
#include "servobench/physics/camera.h"
#include "servobench/physics/target.h"
#include "servobench/physics/vehicle.h"

namespace servobench::physics {

enum class MarkerFamily { kAruco4x4_50, kAruco6x6_250, kAprilTag36h11 };
[[nodiscard]] std::string_view ToString(MarkerFamily family);
[[nodiscard]] int DictionarySize(MarkerFamily family);  // ids are [0, size)

struct MarkerSpec {
  MarkerFamily family = MarkerFamily::kAruco4x4_50;
  int id = 0;
  double size_m = 0.3;        // side of the black outer border (corner to corner)
  int border_bits = 1;        // black border width in cells
  double quiet_zone_m = 0.05; // white margin around the marker

  [[nodiscard]] Status Validate(std::string_view prefix = "marker.") const;
};

// Reflectance grid of the marker: cells x cells, row-major, 1 = white, 0 = black.
struct MarkerTexture {
  int cells = 0;
  std::vector<std::uint8_t> white;
};
// cv::aruco::drawMarker of the spec, one pixel per cell. Precondition: spec valid.
[[nodiscard]] MarkerTexture MakeMarkerTexture(const MarkerSpec& spec);

struct PhotometricParams {
  double background_level = 0.5;    // reflectance of the background, [0, 1]
  double white_level = 0.9;         // paper
  double black_level = 0.05;        // ink
  double vignetting = 0.0;          // [0, 1): relative loss at the image corner
  double exposure_ms = 5.0;         // > 0; also the motion-blur window
  double electrons_per_ms = 2000.0; // electrons per ms for reflectance 1 at the centre, > 0
  double gain_dn_per_e = 0.02;      // > 0
  double gamma = 1.0;               // > 0; 1 = linear output
  double read_noise_e = 0.0;        // >= 0
  bool shot_noise = false;

  [[nodiscard]] Status Validate(std::string_view prefix = "") const;
};

// A grey image printed on the target's plane (the wall the marker sheet hangs
// on), centred on the target: texel value / 255 is its reflectance. Columns
// run along +x_T, rows along -y_T, as the marker's. The sheet covers it.
struct WallImage {
  int width = 0;
  int height = 0;
  std::vector<float> reflectance;  // row-major, [0, 1]
};
// Reads `file` as grey (cv::imread, IMREAD_GRAYSCALE), once: the result is
// shared by every renderer given it. Errors (no such file, not a regular
// file, not an image OpenCV can decode, no pixels) start with `field`.
[[nodiscard]] Result<std::shared_ptr<const WallImage>> LoadWallImage(const std::string& file, std::string_view field);

// `background` of a rendered camera: the uniform `background_level` when
// `image` is null; else `image` stretched over width_m x height_m of the
// target's plane around the sheet (tile: repeated over the whole plane),
// sampled bilinearly at every supersample. Rays that miss the textured area
// (or see the plane from behind) see background_level.
struct WallTexture {
  std::shared_ptr<const WallImage> image;
  std::string source;     // the file, for messages
  double width_m = 0.0;   // printed size (one tile when tiled), > 0
  double height_m = 0.0;
  bool tile = false;

  // sheet_side_m: the marker plus both quiet zones; an untiled texture must cover it.
  [[nodiscard]] Status Validate(std::string_view prefix, double sheet_side_m) const;
  // The size alone (Validate's first part): checkable before the image is read.
  [[nodiscard]] Status ValidateSize(std::string_view prefix, double sheet_side_m) const;
};

// cv::aruco's corner refinement methods (CORNER_REFINE_*), and kLines:
// cv::aruco's subpix corners refined by fitting each side of the marker as a
// line through sub-pixel edge points and intersecting adjacent sides
// (physics/src/marker_edges.h; undistorts the edge points with the camera's
// intrinsics and linearises the pixel values with its gamma).
enum class CornerRefinement { kNone, kSubpix, kContour, kAprilTag, kLines };
[[nodiscard]] std::string_view ToString(CornerRefinement method);

// The subset of cv::aruco::DetectorParameters a scenario sets (same names, in snake case).
struct DetectorParams {
  CornerRefinement corner_refinement = CornerRefinement::kSubpix;
  // One adaptive-threshold window of 13 px, not OpenCV's three (3, 13, 23):
  // each window is a threshold and a contour search of the whole region, and
  // the marker's border is found by the middle one alone from 0.35 to 12 m
  // (docs/rendered_camera.md, "The detector's windows").
  int adaptive_thresh_win_size_min = 13;
  int adaptive_thresh_win_size_max = 13;
  int adaptive_thresh_win_size_step = 10;
  double adaptive_thresh_constant = 7.0;
  double min_marker_perimeter_rate = 0.03;
  double max_marker_perimeter_rate = 4.0;
  double polygonal_approx_accuracy_rate = 0.03;
  // Candidates whose corners are closer than this times the perimeter are
  // merged (the larger kept): a quiet zone narrower than about 0.05 x the
  // marker's perimeter / sqrt(2) makes the sheet's outline swallow the marker.
  double min_marker_distance_rate = 0.05;
  int corner_refinement_win_size = 5;
  int corner_refinement_max_iterations = 30;
  double corner_refinement_min_accuracy = 0.01;
  // OpenCV 4.6's faster search (Romero-Ramirez et al. 2021): candidates are
  // looked for in the image scaled so that the smallest accepted marker has
  // a side of min_side_length_canonical_img px, and only contours longer
  // than min_marker_length_ratio_original_img x the image's longer side.
  bool use_aruco3_detection = false;
  int min_side_length_canonical_img = 32;
  double min_marker_length_ratio_original_img = 0.0;

  [[nodiscard]] Status Validate(std::string_view prefix = "detector.") const;
};

struct RenderParams {
  MarkerSpec marker;
  PhotometricParams photometric;
  DetectorParams detector;
  WallTexture background;  // no image: the uniform background_level
  int supersampling = 16;  // N: samples per pixel on the textured wall (N-rooks pattern), [1, 256]; edges: exact area
  int blur_samples = 1;    // sub-frame poses over the exposure, [1, 64]; 1 = no motion blur
  bool roi = true;         // render and search the marker's region first
  int roi_margin_px = 24;  // around the projected sheet, >= 0

  [[nodiscard]] Status Validate(std::string_view prefix = "render.") const;
};

// An 8-bit grey image: `rect` of the full frame (x0, y0, width, height), row-major.
struct GrayImage {
  int x0 = 0;
  int y0 = 0;
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;
  [[nodiscard]] std::uint8_t at(int u, int v) const {
    return pixels[static_cast<std::size_t>(v - y0) * static_cast<std::size_t>(width) + static_cast<std::size_t>(u - x0)];
  }
};

// The camera pose relative to the target at one instant: p_C = R_CT p_T + p_CT.
struct TargetInCamera {
  Eigen::Matrix3d R_CT = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_CT_m = Eigen::Vector3d::Zero();
};

struct Detection {
  bool detected = false;
  std::array<Eigen::Vector2d, 4> corners_px{};  // in target-point order when detected
  bool used_fallback = false;                   // found (or searched) in the full frame
  double render_us = 0.0;
  double detect_us = 0.0;
};

// Const, shareable: the marker, the camera and the undistortion table.
class MarkerRenderer {
 public:
  // Precondition: camera.Validate() and params.Validate() are ok (asserted in debug builds).
  MarkerRenderer(const CameraParams& camera, const RenderParams& params);
  ~MarkerRenderer();
  MarkerRenderer(const MarkerRenderer&) = delete;
  MarkerRenderer& operator=(const MarkerRenderer&) = delete;

  [[nodiscard]] const RenderParams& params() const { return params_; }
  [[nodiscard]] const CameraParams& camera() const { return camera_; }

  // Sub-frame poses of the exposure ending at `truth` (oldest first).
  [[nodiscard]] std::vector<TargetInCamera> ExposurePoses(const VehicleState& truth, const Target& target) const;
  // The full-frame pixel rectangle that can contain the sheet in any of the
  // poses (x0, y0, width, height), clipped to the image; empty (width 0) when
  // none of it is in view; the full frame when a sheet corner is behind the camera.
  [[nodiscard]] std::array<int, 4> SheetRegion(std::span<const TargetInCamera> poses, int margin_px) const;
  // Renders `region` of the frame. frame_index and seed select the noise.
  [[nodiscard]] GrayImage Render(std::span<const TargetInCamera> poses, const std::array<int, 4>& region,
                                 std::uint64_t seed, std::uint64_t frame_index) const;
  // The same image by the unoptimised renderer (every pixel corner's hit
  // computed, edge pixels' exact areas computed another way, lround per
  // pixel): kept as the reference the fast renderer is tested against, to
  // 1 grey level (tests/physics/marker_raster_test.cc); not for the loop.
  [[nodiscard]] GrayImage RenderReference(std::span<const TargetInCamera> poses, const std::array<int, 4>& region,
                                          std::uint64_t seed, std::uint64_t frame_index) const;
  // Detects the marker in an image (a region or the full frame).
  [[nodiscard]] std::optional<std::array<Eigen::Vector2d, 4>> Detect(const GrayImage& image) const;

  // Render + detect one frame: the ROI first, then the full frame when the
  // marker is not found (params().roi false: the full frame only).
  // `image_out`, when given, receives the image that was searched last.
  [[nodiscard]] Detection Capture(const VehicleState& truth, const Target& target, std::uint64_t seed,
                                  std::uint64_t frame_index, GrayImage* image_out = nullptr) const;

 private:
  struct Impl;
  // The bounding box (plus margin_px) of the rectangle |x| <= half_x, |y| <= half_y of the target's plane in
  // any of the poses, as SheetRegion; LitRegion: the box outside which every pixel is background_level.
  [[nodiscard]] std::array<int, 4> PlaneRegion(std::span<const TargetInCamera> poses, double half_x, double half_y,
                                               int margin_px) const;
  [[nodiscard]] std::array<int, 4> LitRegion(std::span<const TargetInCamera> poses) const;
  [[nodiscard]] GrayImage RenderWith(std::span<const TargetInCamera> poses, const std::array<int, 4>& region,
                                     std::uint64_t seed, std::uint64_t frame_index, bool reference) const;
  // Fast (marker_raster.cc) and reference (marker_renderer.cc) versions of the same images.
  void RenderSheet(std::span<const TargetInCamera> poses, const std::array<int, 4>& rect, std::vector<float>& radiance,
                   const std::array<int, 4>& image_rect) const;
  void RenderSheetReference(std::span<const TargetInCamera> poses, const std::array<int, 4>& rect,
                            std::vector<float>& radiance, const std::array<int, 4>& image_rect) const;
  void MarkForcedPixels(std::span<const TargetInCamera> poses, const std::array<int, 4>& rect,
                        std::vector<std::uint8_t>& forced) const;
  void Expose(const std::vector<float>& radiance, std::uint64_t seed, std::uint64_t frame_index,
              GrayImage& image) const;
  void ExposeReference(const std::vector<float>& radiance, std::uint64_t seed, std::uint64_t frame_index,
                       GrayImage& image) const;

  CameraParams camera_;
  RenderParams params_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace servobench::physics
