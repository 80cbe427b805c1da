#include "render_reader.h"

#include <cmath>
#include <filesystem>
#include <optional>

#include "schema_blocks.h"
#include "yaml_reader.h"

namespace servobench::server {
namespace {

using yaml::Fail;
using yaml::MapReader;

// The side of a square target (MakeSquareTarget's four points), else nullopt.
std::optional<double> SquareSide(const physics::Target& target) {
  if (target.points_T_m.size() != 4) return std::nullopt;
  const double side = 2.0 * std::abs(target.points_T_m[0].x());
  const physics::Target square = physics::MakeSquareTarget(side, target.p_WT_m, target.q_WT);
  for (std::size_t i = 0; i < 4; ++i) {
    if ((square.points_T_m[i] - target.points_T_m[i]).norm() > 1e-9) return std::nullopt;
  }
  return side;
}

void ParseMarker(const YAML::Node& node, const std::string& path, double target_side_m, physics::MarkerSpec& m) {
  const MapReader r(node, path, schema::RenderMarker());
  r.EnumValue("family", m.family,
              {{"aruco_4x4_50", physics::MarkerFamily::kAruco4x4_50},
               {"aruco_6x6_250", physics::MarkerFamily::kAruco6x6_250},
               {"apriltag_36h11", physics::MarkerFamily::kAprilTag36h11}});
  r.Integer("id", m.id);
  m.size_m = target_side_m;
  if (r.Number("size_m", m.size_m) && std::abs(m.size_m - target_side_m) > 1e-9) {
    Fail(r.Path("size_m"), "must equal the target's side_m (" + yaml::Str(target_side_m) +
                               "): the marker's outer corners are the target's four points, got " +
                               yaml::Str(m.size_m));
  }
  r.Integer("border_bits", m.border_bits);
  r.Number("quiet_zone_m", m.quiet_zone_m);
}

void ParseDetector(const YAML::Node& node, const std::string& path, physics::DetectorParams& d) {
  const MapReader r(node, path, schema::RenderDetector());
  r.EnumValue("corner_refinement", d.corner_refinement,
              {{"subpix", physics::CornerRefinement::kSubpix},
               {"contour", physics::CornerRefinement::kContour},
               {"apriltag", physics::CornerRefinement::kAprilTag},
               {"none", physics::CornerRefinement::kNone},
               {"lines", physics::CornerRefinement::kLines}});
  r.Integer("adaptive_thresh_win_size_min", d.adaptive_thresh_win_size_min);
  r.Integer("adaptive_thresh_win_size_max", d.adaptive_thresh_win_size_max);
  r.Integer("adaptive_thresh_win_size_step", d.adaptive_thresh_win_size_step);
  r.Number("adaptive_thresh_constant", d.adaptive_thresh_constant);
  r.Number("min_marker_perimeter_rate", d.min_marker_perimeter_rate);
  r.Number("max_marker_perimeter_rate", d.max_marker_perimeter_rate);
  r.Number("polygonal_approx_accuracy_rate", d.polygonal_approx_accuracy_rate);
  r.Number("min_marker_distance_rate", d.min_marker_distance_rate);
  r.Integer("corner_refinement_win_size", d.corner_refinement_win_size);
  r.Integer("corner_refinement_max_iterations", d.corner_refinement_max_iterations);
  r.Number("corner_refinement_min_accuracy", d.corner_refinement_min_accuracy);
  r.Bool("use_aruco3_detection", d.use_aruco3_detection);
  r.Integer("min_side_length_canonical_img", d.min_side_length_canonical_img);
  r.Number("min_marker_length_ratio_original_img", d.min_marker_length_ratio_original_img);
}

// `background`: the printed size (checked against the sheet first: that
// needs no file), then the image, read here once, relative to the scenario file.
void ParseBackground(const YAML::Node& node, const std::string& path, const std::optional<std::filesystem::path>& file_dir,
                     const physics::MarkerSpec& marker, physics::WallTexture& wall) {
  const MapReader r(node, path, schema::RenderBackground());
  const std::string file = yaml::ReadString(r.Require("image"), r.Path("image"));
  const Eigen::Vector2d size_m = yaml::ReadVector<2>(r.Require("size_m"), r.Path("size_m"));
  wall.width_m = size_m.x();
  wall.height_m = size_m.y();
  r.Bool("tile", wall.tile);
  yaml::Check(wall.ValidateSize("", marker.size_m + 2.0 * marker.quiet_zone_m), "", path);
  if (!file_dir) {
    Fail(r.Path("image"), "got the file name '" + file +
                              "', but a server opens no file a client names (fly the scenario locally: "
                              "`servobench submit` sends no images)");
  }
  const std::filesystem::path resolved = (*file_dir / file).lexically_normal();  // an absolute `file` stays itself
  auto image = physics::LoadWallImage(resolved.string(), r.Path("image"));
  if (!image) Fail("", image.error().message);
  wall.image = std::move(*image);
  wall.source = file;
}

void ParsePhotometric(const MapReader& r, physics::PhotometricParams& p) {
  r.Number("background_level", p.background_level);
  r.Number("white_level", p.white_level);
  r.Number("black_level", p.black_level);
  r.Number("vignetting", p.vignetting);
  r.Number("exposure_ms", p.exposure_ms);
  r.Number("electrons_per_ms", p.electrons_per_ms);
  r.Number("gain_dn_per_e", p.gain_dn_per_e);
  r.Number("gamma", p.gamma);
  r.Number("read_noise_e", p.read_noise_e);
  r.Bool("shot_noise", p.shot_noise);
}

}  // namespace

void ParseRender(const YAML::Node& node, const std::string& path, const physics::Target& target,
                 const std::optional<std::filesystem::path>& file_dir, physics::RenderParams& out) {
  const std::optional<double> side = SquareSide(target);
  if (!side) Fail(path, "a rendered camera needs a target of type square (its four points are the marker's corners)");
  const MapReader r(node, path, schema::Render());
  ParseMarker(r.Has("marker") ? r.Get("marker") : YAML::Node(YAML::NodeType::Null), r.Path("marker"), *side,
              out.marker);
  if (r.Has("detector")) ParseDetector(r.Get("detector"), r.Path("detector"), out.detector);
  if (r.Has("background")) ParseBackground(r.Get("background"), r.Path("background"), file_dir, out.marker, out.background);
  ParsePhotometric(r, out.photometric);
  r.Integer("supersampling", out.supersampling);
  r.Integer("blur_samples", out.blur_samples);
  r.Bool("roi", out.roi);
  r.Integer("roi_margin_px", out.roi_margin_px);
  // Validate() names fields as marker.id, exposure_ms, detector.x: the YAML's own spelling under `path`.
  yaml::Check(out.Validate(""), "", path);
}

}  // namespace servobench::server
