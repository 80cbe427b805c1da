// Attitude conversions between the quaternion q_WB the world integrates and
// the ZYX Euler angles alpha = [roll, pitch, yaw] the controller speaks.
//
//   R_WB = Rz(yaw) Ry(pitch) Rx(roll)   (body -> world; world z up, body z up)
//   roll = atan2(R21, R22), pitch = -asin(R20), yaw = atan2(R10, R00)
//
// Limits: ZYX Euler angles are singular at pitch = +-pi/2 (gimbal lock); the
// conversion there still returns a valid triple (roll absorbed into yaw), but
// Euler rates are meaningless. Quaternions are normalised on the way in.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace servobench::physics {

// [roll, pitch, yaw] (rad) of R_WB = Rz(yaw) Ry(pitch) Rx(roll).
[[nodiscard]] Eigen::Vector3d EulerZyxFromQuaternion(const Eigen::Quaterniond& q_WB);

// q_WB from [roll, pitch, yaw] (rad), ZYX convention as above.
[[nodiscard]] Eigen::Quaterniond QuaternionFromEulerZyx(const Eigen::Vector3d& rpy_rad);

// Rotation by the rotation vector theta (axis * angle, rad): exp([theta]_x).
[[nodiscard]] Eigen::Quaterniond QuaternionFromRotationVector(const Eigen::Vector3d& theta_rad);

}  // namespace servobench::physics
