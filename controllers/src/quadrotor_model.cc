#include "servobench/controllers/quadrotor_model.h"

#include <cmath>

#include <Eigen/Geometry>

#include "field_error.h"

namespace servobench::controllers {

using internal::FieldError;

Status QuadrotorParams::Validate() const {
  if (!(mass_kg > 0.0) || !std::isfinite(mass_kg)) return Error(FieldError("mass_kg", "must be > 0 and finite", mass_kg));
  const char* names[3] = {"inertia_kgm2[0]", "inertia_kgm2[1]", "inertia_kgm2[2]"};
  for (int i = 0; i < 3; ++i) {
    if (!(inertia_kgm2[i] > 0.0) || !std::isfinite(inertia_kgm2[i]))
      return Error(FieldError(names[i], "must be > 0 and finite", inertia_kgm2[i]));
  }
  if (!(gravity_mps2 > 0.0) || !std::isfinite(gravity_mps2))
    return Error(FieldError("gravity_mps2", "must be > 0 and finite", gravity_mps2));
  return {};
}

Eigen::Matrix3d RotationWB(const Eigen::Vector3d& alpha) {
  const double cr = std::cos(alpha[0]), sr = std::sin(alpha[0]);
  const double cp = std::cos(alpha[1]), sp = std::sin(alpha[1]);
  const double cy = std::cos(alpha[2]), sy = std::sin(alpha[2]);
  Eigen::Matrix3d R;
  R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return R;
}

Eigen::Matrix3d EulerRateMatrix(const Eigen::Vector3d& alpha) {
  const double cr = std::cos(alpha[0]), sr = std::sin(alpha[0]);
  const double cp = std::cos(alpha[1]), tp = std::tan(alpha[1]);
  Eigen::Matrix3d T;
  T << 1.0, sr * tp, cr * tp,  //
      0.0, cr, -sr,            //
      0.0, sr / cp, cr / cp;
  return T;
}

State NonlinearDynamics(const QuadrotorParams& params, const State& x, const Input& u_abs) {
  const Eigen::Vector3d alpha = x.segment<3>(3);
  const Eigen::Vector3d omega = x.segment<3>(6);
  const Eigen::Vector3d M = params.inertia_kgm2;
  State x_dot;
  x_dot.head<3>() = RotationWB(alpha).col(2) * (u_abs[3] / params.mass_kg) -
                    Eigen::Vector3d(0.0, 0.0, params.gravity_mps2);
  x_dot.segment<3>(3) = EulerRateMatrix(alpha) * omega;
  const Eigen::Vector3d M_omega = M.cwiseProduct(omega);
  x_dot.segment<3>(6) = (u_abs.head<3>() - omega.cross(M_omega)).cwiseQuotient(M);
  return x_dot;
}

ContinuousLinearModel LinearizeAtHover(const QuadrotorParams& params) {
  const double g = params.gravity_mps2;
  ContinuousLinearModel model;
  model.A_c.setZero();
  // d(R_WB e_z)/d(roll) = [0, -1, 0], d/d(pitch) = [1, 0, 0] at alpha = 0;
  // times the hover specific force g.
  model.A_c(0, 4) = g;
  model.A_c(1, 3) = -g;
  model.A_c.block<3, 3>(3, 6).setIdentity();  // T(0) = I
  model.B_c.setZero();
  model.B_c(2, 3) = 1.0 / params.mass_kg;
  for (int i = 0; i < 3; ++i) model.B_c(6 + i, i) = 1.0 / params.inertia_kgm2[i];
  return model;
}

}  // namespace servobench::controllers
