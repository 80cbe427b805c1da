// The MPC reference x* of the paper, Eq. (18)-(19), from the IBVS twist.
//
//   x* = [ R_HB R_BC v_c ;  0 ;  omega*_B ]                  (18)
//   omega*_B = (R_BC omega_c) o [1 1 0]    (kPaper)          (19)
//   omega*_B = 0                           (kZero, default)
//
// Frames: C camera (OpenCV), B body (x fwd, y left, z up), H the vehicle's
// *heading frame*: the world frame rotated about z by the held yaw psi_h.
// The MPC (mpc_qp.h) is linearized about hover with zero yaw, so the
// controller works in H: velocities are expressed in H and the yaw state is
// psi - psi_h. Holding yaw means yaw* = 0 in H. R_HB = Rz(psi - psi_h) Ry(pitch) Rx(roll).
//
// Lever arm (the paper ignores it, an option here): v_c is the velocity of
// the camera centre. The body origin then moves with
//   v_B = R_BC v - omega_B x p_BC,   omega_B = R_BC omega_c,
// which the option `lever_arm` uses instead of v_B = R_BC v. It uses all of
// omega_c, including the yaw rate that the MPC then does not track (yaw is
// held), so it is exact only as far as the commanded rotation happens.
//
// The "Reference attitude and body rates" problem of docs/architecture.md: (19) asks for body rates while (18) asks for
// zero attitude, which a quadrotor cannot do at once (a roll rate held for
// the horizon means a growing roll angle). The default kZero asks for zero
// rates, consistent with the zero attitude; kPaper reproduces (19).
//
// max_speed_mps > 0 scales v* down to that norm, keeping its direction (off
// by default; the paper has no such limit). The kPaper rates are not limited.
//
// R_HB is RotationWB(alpha_H) of quadrotor_model.h (the same ZYX convention).
// Cost: about 0.05 us per call.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/controllers/ibvs.h"
#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

enum class BodyRateReference { kZero, kPaper };
std::string_view ToString(BodyRateReference mode);
std::optional<BodyRateReference> ParseBodyRateReference(std::string_view name);  // "zero", "paper"

struct ReferenceOptions {
  bool lever_arm = false;
  BodyRateReference body_rates = BodyRateReference::kZero;
  double max_speed_mps = 0.0;  // 0: no limit

  [[nodiscard]] Status Validate() const;  // "reference.field: ..."
};

// Camera extrinsics as the controller believes them.
struct CameraMount {
  Eigen::Matrix3d R_BC = Eigen::Matrix3d::Identity();  // camera axes in body coordinates
  Eigen::Vector3d p_BC_m = Eigen::Vector3d::Zero();    // camera centre in body coordinates
};

// x* in the heading frame from the camera twist v_c (camera frame) and the
// attitude estimate alpha_H = [roll, pitch, psi - psi_h].
[[nodiscard]] State VelocityReference(const Twist& v_c, const CameraMount& mount, const Eigen::Vector3d& alpha_H,
                                      const ReferenceOptions& options);

}  // namespace servobench::controllers
