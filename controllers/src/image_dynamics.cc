#include "servobench/controllers/image_dynamics.h"

#include <Eigen/Geometry>

namespace servobench::controllers {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d S;
  S << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return S;
}

}  // namespace

Twist CameraTwist(const CameraMount& mount, const State& x) {
  const Eigen::Matrix3d R_HB = RotationWB(x.segment<3>(3));
  const Eigen::Vector3d omega = x.segment<3>(6);
  Twist v_c;
  v_c.head<3>() = mount.R_BC.transpose() * (R_HB.transpose() * x.head<3>() + omega.cross(mount.p_BC_m));
  v_c.tail<3>() = mount.R_BC.transpose() * omega;
  return v_c;
}

// With R_HB = Rz(psi) Ry(theta) Rx(phi), b = R_HB^T v = Rx^T Ry^T Rz^T v and
// d(R^T)/dangle = -[e]x R^T for each elementary rotation:
//   db/dphi   = -[e_x]x Rx^T Ry^T Rz^T v
//   db/dtheta = Rx^T (-[e_y]x) Ry^T Rz^T v
//   db/dpsi   = Rx^T Ry^T (-[e_z]x) Rz^T v
Eigen::Matrix<double, 6, kNx> CameraTwistJacobian(const CameraMount& mount, const State& x) {
  const Eigen::Vector3d alpha = x.segment<3>(3);
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(alpha(0), Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(alpha(1), Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(alpha(2), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d a = Rz.transpose() * x.head<3>();
  const Eigen::Vector3d b = Ry.transpose() * a;
  Eigen::Matrix3d dbody;
  dbody.col(0) = -Eigen::Vector3d::UnitX().cross(Rx.transpose() * b);
  dbody.col(1) = Rx.transpose() * (-Eigen::Vector3d::UnitY().cross(b));
  dbody.col(2) = Rx.transpose() * Ry.transpose() * (-Eigen::Vector3d::UnitZ().cross(a));
  const Eigen::Matrix3d R_CB = mount.R_BC.transpose();
  Eigen::Matrix<double, 6, kNx> J = Eigen::Matrix<double, 6, kNx>::Zero();
  J.block<3, 3>(0, 0) = R_CB * (Rz * Ry * Rx).transpose();
  J.block<3, 3>(0, 3) = R_CB * dbody;
  J.block<3, 3>(0, 6) = -R_CB * Skew(mount.p_BC_m);  // omega x p = -[p]x omega
  J.block<3, 3>(3, 6) = R_CB;
  return J;
}

PointRate PointFeatureRate(const Eigen::Vector2d& s, double depth_m, const Twist& v_c) {
  PointRate r;
  r.s_dot = InteractionMatrix(s.x(), s.y(), depth_m) * v_c;
  r.depth_dot = -v_c(2) - s.y() * depth_m * v_c(3) + s.x() * depth_m * v_c(4);
  return r;
}

Eigen::Matrix2d PointRateJacobianS(const Eigen::Vector2d& s, double depth_m, const Twist& v_c) {
  const double x = s.x(), y = s.y(), vz = v_c(2) / depth_m;
  const double wx = v_c(3), wy = v_c(4), wz = v_c(5);
  Eigen::Matrix2d J;
  J << vz + y * wx - 2.0 * x * wy, x * wx + wz,  //
      -y * wy - wz, vz + 2.0 * y * wx - x * wy;
  return J;
}

CameraTwistLinearization LinearizeCameraTwist(const CameraMount& mount, const State& x) {
  return {CameraTwist(mount, x), CameraTwistJacobian(mount, x)};
}

PointLinearization LinearizePoint(const CameraTwistLinearization& twist, const Eigen::Vector2d& s, double depth_m) {
  PointLinearization lin;
  lin.rate = PointFeatureRate(s, depth_m, twist.v_c);
  lin.J_x.noalias() = InteractionMatrix(s.x(), s.y(), depth_m) * twist.J;
  lin.J_s = PointRateJacobianS(s, depth_m, twist.v_c);
  return lin;
}

PointLinearization LinearizePoint(const CameraMount& mount, const State& x, const Eigen::Vector2d& s,
                                  double depth_m) {
  return LinearizePoint(LinearizeCameraTwist(mount, x), s, depth_m);
}

}  // namespace servobench::controllers
