#include "servobench/physics/marker_camera.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace servobench::physics {
namespace {

Error Fail(std::string_view prefix, std::string_view field, std::string_view reason, double got) {
  std::ostringstream os;
  os << prefix << field << ": " << reason << ", got " << got;
  return Error(os.str());
}

bool InRange(double v, double lo, double hi) { return v >= lo && v <= hi; }

cv::aruco::PREDEFINED_DICTIONARY_NAME DictionaryName(MarkerFamily family) {
  switch (family) {
    case MarkerFamily::kAruco4x4_50: return cv::aruco::DICT_4X4_50;
    case MarkerFamily::kAruco6x6_250: return cv::aruco::DICT_6X6_250;
    case MarkerFamily::kAprilTag36h11: return cv::aruco::DICT_APRILTAG_36h11;
  }
  return cv::aruco::DICT_4X4_50;
}

}  // namespace

std::string_view ToString(MarkerFamily family) {
  switch (family) {
    case MarkerFamily::kAruco4x4_50: return "aruco_4x4_50";
    case MarkerFamily::kAruco6x6_250: return "aruco_6x6_250";
    case MarkerFamily::kAprilTag36h11: return "apriltag_36h11";
  }
  return "?";
}

std::string_view ToString(CornerRefinement method) {
  switch (method) {
    case CornerRefinement::kNone: return "none";
    case CornerRefinement::kSubpix: return "subpix";
    case CornerRefinement::kContour: return "contour";
    case CornerRefinement::kAprilTag: return "apriltag";
    case CornerRefinement::kLines: return "lines";
  }
  return "?";
}

int DictionarySize(MarkerFamily family) {
  return cv::aruco::getPredefinedDictionary(DictionaryName(family))->bytesList.rows;
}

Status MarkerSpec::Validate(std::string_view prefix) const {
  const int size = DictionarySize(family);
  if (id < 0 || id >= size) {
    return Fail(prefix, "id", "must be in [0, " + std::to_string(size - 1) + "] for " + std::string(ToString(family)),
                id);
  }
  if (!(size_m > 0.0) || !std::isfinite(size_m)) return Fail(prefix, "size_m", "must be > 0", size_m);
  if (border_bits < 1 || border_bits > 4) return Fail(prefix, "border_bits", "must be in [1, 4]", border_bits);
  if (!(quiet_zone_m >= 0.0) || !std::isfinite(quiet_zone_m))
    return Fail(prefix, "quiet_zone_m", "must be >= 0", quiet_zone_m);
  return {};
}

MarkerTexture MakeMarkerTexture(const MarkerSpec& spec) {
  const cv::Ptr<cv::aruco::Dictionary> dict = cv::aruco::getPredefinedDictionary(DictionaryName(spec.family));
  MarkerTexture t;
  t.cells = dict->markerSize + 2 * spec.border_bits;
  cv::Mat img;
  cv::aruco::drawMarker(dict, spec.id, t.cells, img, spec.border_bits);
  t.white.resize(static_cast<std::size_t>(t.cells * t.cells));
  for (int r = 0; r < t.cells; ++r) {
    for (int c = 0; c < t.cells; ++c) t.white[static_cast<std::size_t>(r * t.cells + c)] = img.at<std::uint8_t>(r, c) > 127;
  }
  return t;
}

Status PhotometricParams::Validate(std::string_view prefix) const {
  if (!InRange(background_level, 0.0, 1.0)) return Fail(prefix, "background_level", "must be in [0, 1]", background_level);
  if (!InRange(white_level, 0.0, 1.0)) return Fail(prefix, "white_level", "must be in [0, 1]", white_level);
  if (!InRange(black_level, 0.0, 1.0)) return Fail(prefix, "black_level", "must be in [0, 1]", black_level);
  if (!(vignetting >= 0.0 && vignetting < 1.0)) return Fail(prefix, "vignetting", "must be in [0, 1)", vignetting);
  if (!(exposure_ms > 0.0) || !std::isfinite(exposure_ms)) return Fail(prefix, "exposure_ms", "must be > 0", exposure_ms);
  if (!(electrons_per_ms > 0.0) || !std::isfinite(electrons_per_ms))
    return Fail(prefix, "electrons_per_ms", "must be > 0", electrons_per_ms);
  if (!(gain_dn_per_e > 0.0) || !std::isfinite(gain_dn_per_e))
    return Fail(prefix, "gain_dn_per_e", "must be > 0", gain_dn_per_e);
  if (!(gamma > 0.0) || !std::isfinite(gamma)) return Fail(prefix, "gamma", "must be > 0", gamma);
  if (!(read_noise_e >= 0.0) || !std::isfinite(read_noise_e))
    return Fail(prefix, "read_noise_e", "must be >= 0", read_noise_e);
  return {};
}

Status DetectorParams::Validate(std::string_view prefix) const {
  if (adaptive_thresh_win_size_min < 3)
    return Fail(prefix, "adaptive_thresh_win_size_min", "must be >= 3", adaptive_thresh_win_size_min);
  if (adaptive_thresh_win_size_max < adaptive_thresh_win_size_min)
    return Fail(prefix, "adaptive_thresh_win_size_max", "must be >= adaptive_thresh_win_size_min",
                adaptive_thresh_win_size_max);
  if (adaptive_thresh_win_size_step < 1)
    return Fail(prefix, "adaptive_thresh_win_size_step", "must be >= 1", adaptive_thresh_win_size_step);
  if (!std::isfinite(adaptive_thresh_constant))
    return Fail(prefix, "adaptive_thresh_constant", "must be finite", adaptive_thresh_constant);
  if (!(min_marker_perimeter_rate > 0.0 && min_marker_perimeter_rate < max_marker_perimeter_rate))
    return Fail(prefix, "min_marker_perimeter_rate", "must be in (0, max_marker_perimeter_rate)",
                min_marker_perimeter_rate);
  if (!(max_marker_perimeter_rate <= 8.0))
    return Fail(prefix, "max_marker_perimeter_rate", "must be <= 8", max_marker_perimeter_rate);
  if (!(polygonal_approx_accuracy_rate > 0.0 && polygonal_approx_accuracy_rate < 1.0))
    return Fail(prefix, "polygonal_approx_accuracy_rate", "must be in (0, 1)", polygonal_approx_accuracy_rate);
  if (!(min_marker_distance_rate >= 0.0 && min_marker_distance_rate < 1.0))
    return Fail(prefix, "min_marker_distance_rate", "must be in [0, 1)", min_marker_distance_rate);
  if (corner_refinement_win_size < 1 || corner_refinement_win_size > 32)
    return Fail(prefix, "corner_refinement_win_size", "must be in [1, 32]", corner_refinement_win_size);
  if (corner_refinement_max_iterations < 1)
    return Fail(prefix, "corner_refinement_max_iterations", "must be >= 1", corner_refinement_max_iterations);
  if (!(corner_refinement_min_accuracy > 0.0) || !std::isfinite(corner_refinement_min_accuracy))
    return Fail(prefix, "corner_refinement_min_accuracy", "must be > 0", corner_refinement_min_accuracy);
  if (min_side_length_canonical_img < 1 || min_side_length_canonical_img > 4096)
    return Fail(prefix, "min_side_length_canonical_img", "must be in [1, 4096]", min_side_length_canonical_img);
  if (!(min_marker_length_ratio_original_img >= 0.0 && min_marker_length_ratio_original_img <= 1.0))
    return Fail(prefix, "min_marker_length_ratio_original_img", "must be in [0, 1]",
                min_marker_length_ratio_original_img);
  return {};
}

Status RenderParams::Validate(std::string_view prefix) const {
  const std::string p(prefix);
  if (Status e = marker.Validate(p + "marker."); !e) return e;
  if (Status e = photometric.Validate(p); !e) return e;
  if (Status e = detector.Validate(p + "detector."); !e) return e;
  if (Status e = background.Validate(p + "background.", marker.size_m + 2.0 * marker.quiet_zone_m); !e) return e;
  if (supersampling < 1 || supersampling > 256)
    return Fail(prefix, "supersampling", "must be in [1, 256]", supersampling);
  if (blur_samples < 1 || blur_samples > 64) return Fail(prefix, "blur_samples", "must be in [1, 64]", blur_samples);
  if (roi_margin_px < 0) return Fail(prefix, "roi_margin_px", "must be >= 0", roi_margin_px);
  return {};
}

}  // namespace servobench::physics
