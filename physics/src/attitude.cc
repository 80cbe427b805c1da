#include "servobench/physics/attitude.h"

#include <algorithm>
#include <cmath>

namespace servobench::physics {

Eigen::Vector3d EulerZyxFromQuaternion(const Eigen::Quaterniond& q_WB) {
  const Eigen::Matrix3d R = q_WB.normalized().toRotationMatrix();
  const double roll = std::atan2(R(2, 1), R(2, 2));
  const double pitch = -std::asin(std::clamp(R(2, 0), -1.0, 1.0));
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  return {roll, pitch, yaw};
}

Eigen::Quaterniond QuaternionFromEulerZyx(const Eigen::Vector3d& rpy_rad) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(rpy_rad.z(), Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(rpy_rad.y(), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rpy_rad.x(), Eigen::Vector3d::UnitX());
  return q.normalized();
}

Eigen::Quaterniond QuaternionFromRotationVector(const Eigen::Vector3d& theta_rad) {
  const double angle = theta_rad.norm();
  if (angle < 1e-300) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, theta_rad / angle));
}

}  // namespace servobench::physics
