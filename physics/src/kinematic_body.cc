#include "servobench/physics/kinematic_body.h"

#include <cmath>

#include <Eigen/Geometry>

namespace servobench::physics {
namespace {

Eigen::Matrix3d Hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

}  // namespace

VehicleState StepKinematicBody(const VehicleState& state, const Eigen::Matrix3d& R_BC, const Eigen::Vector3d& p_BC_m,
                               const Eigen::Matrix<double, 6, 1>& v_c, double h) {
  const Eigen::Matrix3d R_WB = state.q_WB.toRotationMatrix();
  const Eigen::Matrix3d R_WC = R_WB * R_BC;
  const Eigen::Vector3d p_WC = state.p_W_m + R_WB * p_BC_m;
  const Eigen::Vector3d w = v_c.tail<3>() * h;
  const Eigen::Vector3d u = v_c.head<3>() * h;
  const double theta = w.norm();
  const Eigen::Matrix3d W = Hat(w);
  Eigen::Matrix3d V = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d dR = Eigen::Matrix3d::Identity();
  if (theta > 1e-12) {
    dR += std::sin(theta) / theta * W + (1 - std::cos(theta)) / (theta * theta) * W * W;
    V += (1 - std::cos(theta)) / (theta * theta) * W + (theta - std::sin(theta)) / (theta * theta * theta) * W * W;
  }
  const Eigen::Matrix3d R_WC_next = R_WC * dR;
  const Eigen::Vector3d p_WC_next = p_WC + R_WC * V * u;
  const Eigen::Matrix3d R_WB_next = R_WC_next * R_BC.transpose();
  VehicleState next = state;
  next.q_WB = Eigen::Quaterniond(R_WB_next).normalized();
  next.p_W_m = p_WC_next - R_WB_next * p_BC_m;
  next.v_W_mps = R_WC * v_c.head<3>();
  next.omega_B_radps = R_BC * v_c.tail<3>();
  return next;
}

}  // namespace servobench::physics
