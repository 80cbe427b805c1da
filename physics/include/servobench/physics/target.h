// Visual targets: planar markers of N >= 4 points, fixed at a world pose.
//   p_W,i = R_WT p_T,i + p_WT        (marker points given in the target frame T)
// A square marker of side s lies in the target's x-y plane, centred on p_WT,
// its normal +z_T; make z_T point towards the camera to face it.
// Several vehicles may observe the same Target (it is plain const data).
//
// Limits: targets are not physical (no collision); points only, no appearance.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "servobench/common/result.h"

namespace servobench::physics {

struct Target {
  std::vector<Eigen::Vector3d> points_T_m;
  Eigen::Quaterniond q_WT = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_WT_m = Eigen::Vector3d::Zero();

  // >= 4 points, coplanar (within 1e-9 m), not all collinear.
  [[nodiscard]] Status Validate(std::string_view prefix = "target.") const;
  [[nodiscard]] std::vector<Eigen::Vector3d> PointsW() const;
};

// Square marker of side side_m; corners in the order (+x,+y), (-x,+y), (-x,-y), (+x,-y) of T.
[[nodiscard]] Target MakeSquareTarget(double side_m, const Eigen::Vector3d& p_WT_m,
                                      const Eigen::Quaterniond& q_WT);

// Orientation that makes a target at p_WT face a viewer looking along the
// world direction view_dir_W (its normal +z_T points back at the viewer,
// x_T horizontal). Precondition: view_dir_W not vertical.
[[nodiscard]] Eigen::Quaterniond FacingOrientation(const Eigen::Vector3d& view_dir_W);

}  // namespace servobench::physics
