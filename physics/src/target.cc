#include "servobench/physics/target.h"

#include <sstream>

namespace servobench::physics {

Status Target::Validate(std::string_view prefix) const {
  std::ostringstream os;
  if (points_T_m.size() < 4) {
    os << prefix << "points_T_m: need >= 4 points, got " << points_T_m.size();
    return Error(os.str());
  }
  // Plane through the first point spanned by the two most spread directions.
  const Eigen::Vector3d o = points_T_m[0];
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  for (size_t i = 1; i < points_T_m.size(); ++i) {
    for (size_t j = i + 1; j < points_T_m.size(); ++j) {
      const Eigen::Vector3d n = (points_T_m[i] - o).cross(points_T_m[j] - o);
      if (n.norm() > normal.norm()) normal = n;
    }
  }
  if (normal.norm() < 1e-12) {
    os << prefix << "points_T_m: points are collinear, need a planar non-collinear set";
    return Error(os.str());
  }
  normal.normalize();
  for (size_t i = 0; i < points_T_m.size(); ++i) {
    const double d = normal.dot(points_T_m[i] - o);
    if (std::abs(d) > 1e-9) {
      os << prefix << "points_T_m[" << i << "]: must be coplanar with the others (within 1e-9 m), got "
         << d << " m off the plane";
      return Error(os.str());
    }
  }
  return {};
}

std::vector<Eigen::Vector3d> Target::PointsW() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(points_T_m.size());
  const Eigen::Matrix3d R_WT = q_WT.normalized().toRotationMatrix();
  for (const auto& p : points_T_m) out.push_back(R_WT * p + p_WT_m);
  return out;
}

Target MakeSquareTarget(double side_m, const Eigen::Vector3d& p_WT_m, const Eigen::Quaterniond& q_WT) {
  const double h = 0.5 * side_m;
  Target t;
  t.points_T_m = {{h, h, 0}, {-h, h, 0}, {-h, -h, 0}, {h, -h, 0}};
  t.q_WT = q_WT;
  t.p_WT_m = p_WT_m;
  return t;
}

Eigen::Quaterniond FacingOrientation(const Eigen::Vector3d& view_dir_W) {
  const Eigen::Vector3d z_T = -view_dir_W.normalized();
  const Eigen::Vector3d x_T = Eigen::Vector3d::UnitZ().cross(z_T).normalized();
  const Eigen::Vector3d y_T = z_T.cross(x_T);
  Eigen::Matrix3d R;
  R << x_T, y_T, z_T;
  return Eigen::Quaterniond(R).normalized();
}

}  // namespace servobench::physics
