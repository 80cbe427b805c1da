#include "servobench/controllers/velocity_reference.h"

#include <cmath>

#include <Eigen/Geometry>

#include "field_error.h"

namespace servobench::controllers {

std::string_view ToString(BodyRateReference mode) {
  switch (mode) {
    case BodyRateReference::kZero: return "zero";
    case BodyRateReference::kPaper: return "paper";
  }
  return "unknown";
}

std::optional<BodyRateReference> ParseBodyRateReference(std::string_view name) {
  if (name == "zero") return BodyRateReference::kZero;
  if (name == "paper") return BodyRateReference::kPaper;
  return std::nullopt;
}

Status ReferenceOptions::Validate() const {
  if (!(max_speed_mps >= 0.0) || !std::isfinite(max_speed_mps))
    return Error(internal::FieldError("reference.max_speed_mps", "must be >= 0 and finite (0: no limit)", max_speed_mps));
  if (body_rates != BodyRateReference::kZero && body_rates != BodyRateReference::kPaper)
    return Error(internal::FieldError("reference.body_rates", "must be zero or paper", static_cast<int>(body_rates)));
  return {};
}

State VelocityReference(const Twist& v_c, const CameraMount& mount, const Eigen::Vector3d& alpha_H,
                        const ReferenceOptions& options) {
  const Eigen::Vector3d omega_B = mount.R_BC * v_c.tail<3>();
  Eigen::Vector3d v_B = mount.R_BC * v_c.head<3>();  // velocity of the camera centre, body axes
  // Rigid body: v_camera = v_origin + omega x p_BC (all in body axes).
  if (options.lever_arm) v_B -= omega_B.cross(mount.p_BC_m);

  // R_HB = Rz(psi - psi_h) Ry(pitch) Rx(roll): the same ZYX convention as R_WB.
  Eigen::Vector3d v_H = RotationWB(alpha_H) * v_B;
  if (options.max_speed_mps > 0.0) {
    const double speed = v_H.norm();
    if (speed > options.max_speed_mps) v_H *= options.max_speed_mps / speed;
  }

  State x = State::Zero();
  x.head<3>() = v_H;  // (18); the attitude reference stays 0 (level, yaw held)
  if (options.body_rates == BodyRateReference::kPaper) {
    x.segment<2>(6) = omega_B.head<2>();  // (19): (R_BC omega_c) o [1 1 0]
  }
  return x;
}

}  // namespace servobench::controllers
