// Internal to physics/: the `lines` corner refinement of the rendered camera
// (marker_camera.h). cv::aruco's CORNER_REFINE_SUBPIX (cv::cornerSubPix)
// pulls the vertex of a single dark square inwards along its diagonal (about
// 0.2 px on a 160 px marker, docs/rendered_camera.md); a corner that is the
// intersection of its two sides, each fitted as a line through many
// sub-pixel edge points, has no such bias.
#pragma once

#include <array>
#include <span>

#include <Eigen/Core>

#include "servobench/physics/camera.h"
#include "servobench/physics/marker_camera.h"

namespace servobench::physics::internal {

// `corners`: the detector's four outer corners of one marker, in order
// around the quadrilateral (image-local coordinates of `image`, as
// cv::aruco returns them), the marker `cells` cells across (border
// included). `linear` maps an 8-bit value to a linear signal (the inverse of
// the camera's display curve), 256 entries. Per side: edge points at about
// 1 px spacing over its middle 70 %, each found along the side's normal as
// the step position that preserves the area under the linearised profile
// (exact for a box-filtered step); the points are undistorted with
// `intrinsics`, fitted with a total-least-squares line, and adjacent lines
// intersected; the intersections are mapped back to pixels. Returns the
// input unchanged when a side has too few usable points or a corner would
// move by more than 3 px.
[[nodiscard]] std::array<Eigen::Vector2d, 4> RefineCornersByEdgeLines(const GrayImage& image,
                                                                      const CameraIntrinsics& intrinsics,
                                                                      std::span<const float> linear,
                                                                      const std::array<Eigen::Vector2d, 4>& corners,
                                                                      int cells);

}  // namespace servobench::physics::internal
