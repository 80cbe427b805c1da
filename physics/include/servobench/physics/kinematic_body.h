// A kinematic body: a vehicle without dynamics whose camera follows the
// commanded camera twist exactly (the `kinematic` vehicle kind, for testing an
// IBVS law alone). One control period is the exact SE(3) exponential of the
// twist held constant over the period:
//
//   T_WC(t + h) = T_WC(t) * exp(h [v_c]^),   v_c = [v; w] in the camera frame,
//
// with exp's rotation dR = I + sin(th)/th W + (1 - cos(th))/th^2 W^2 and its
// translation V u, V = I + (1 - cos(th))/th^2 W + (th - sin(th))/th^3 W^2,
// th = |w h|, W = [w h]_x, u = v h (Rodrigues; the series limit I below
// th = 1e-12). The body pose follows from the fixed mount (R_BC, p_BC).
#pragma once

#include <Eigen/Core>

#include "servobench/physics/vehicle.h"

namespace servobench::physics {

// The state after one period h of camera twist v_c = [v (m/s); w (rad/s)]
// (camera frame): pose by the exponential above; velocity R_WC v and body
// rates R_BC w, the twist's (constant over the period), in the state's frames.
[[nodiscard]] VehicleState StepKinematicBody(const VehicleState& state, const Eigen::Matrix3d& R_BC,
                                             const Eigen::Vector3d& p_BC_m, const Eigen::Matrix<double, 6, 1>& v_c,
                                             double h);

}  // namespace servobench::physics
