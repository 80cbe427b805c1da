// Offset-free MPC (`ibvs_mpc_offset_free`): a disturbance estimate in the
// MPC, the controller variant the "No integral action" problem of docs/architecture.md, asks to compare
// with model identification. The paper's MPC (28) has no integral action,
// so a constant force error (the paper's inaccurate force-to-thrust mapping,
// a wrong mass, a steady wind) leaves a steady-state velocity error, which
// the IBVS loop balances with an image error (Sec. IV-B, Fig. 4).
//
// Disturbance model (the classic offset-free construction: Muske & Badgwell
// 2002, Pannocchia & Rawlings 2003): a constant acceleration d (heading
// frame H, m/s^2) on the velocity dynamics,
//   x_{k+1} = A x_k + B du_k + G d_k,   d_{k+1} = d_k,   G = ZOH of [I_3; 0; 0]
// (for the hover model G = [h I_3; 0; 0], checked at setup).
//
// Observer (Luenberger, per axis, on the measured velocity only: attitude
// and rates are measured directly and enter as known inputs):
//   predict  v- = [A x_{k-1} + B du_{k-1}]_v + h d_{k-1}    (x_{k-1} with velocity v^_{k-1})
//   correct  v^ = v- + l_1 (v_k - v-),   d^ = d^_{k-1} + l_2 (v_k - v-)
// Its error e = [v - v^, d - d^] obeys e_k = (I - L C) F e_{k-1},
// F = [[1, h], [0, 1]], with characteristic polynomial
// z^2 - (2 - l_1 - l_2 h) z + (1 - l_1). Both poles at p = exp(-h / T)
// (T = observer_time_constant_s) give l_1 = 1 - p^2, l_2 = (1 - p)^2 / h.
// |d^| is clamped per axis to max_disturbance_mps2 (anti-windup while the
// vehicle is on the ground or saturated).
//
// Target calculation: the steady state (Delta, u_s) that holds the vehicle
// still under d^, with Delta = [0, roll_s, pitch_s, 0, 0] (only tilt can
// cancel a horizontal force) and u_s = [tau_s; thrust_s]:
//   (A - I) Delta + B u_s + G d^ = 0   (9 equations, 6 unknowns, exact: tau_s = 0,
//                                        thrust_s = -m d_z, tilt from d_x, d_y)
// solved with a pseudo-inverse computed at setup. With z = x - Delta and
// du = du' + u_s the disturbed model becomes z_{k+1} = A z_k + B du'_k, the
// paper's model: the unchanged QP (28) is solved from z_0 = x_0 - Delta for
// the same reference x*, and du'_0 + u_s is applied. At a closed-loop steady
// state the observer's innovation is zero, so the model is exact there and
// the MPC's fixed point is z = x* in velocity: the velocity error vanishes
// and with it (through the IBVS loop, v* = -eta L^+ e = v = 0) the image
// error. Departure and its cost: the QP's bounds apply to z and du', i.e. the
// tilt box is centred on the disturbance tilt and the thrust box is on the
// *effective* thrust m g + du'_3 (what the vehicle gets after the
// disturbance), not on the commanded one; the applied thrust is clamped to
// the box again.
//
// Limits: d absorbs every constant force error (thrust mapping, mass, drag
// at a constant speed); torque errors (inertia) leave no steady-state
// offset and are not estimated. Allocation-free after Create().
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/controllers/discretization.h"
#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

struct OffsetFreeOptions {
  double observer_time_constant_s = 0.3;  // T: both observer poles at exp(-h / T); >= 2 h, <= 100 s
  double max_disturbance_mps2 = 3.0;      // clamp of |d^| per axis, (0, 20]

  // ok when valid, else the Error "offset_free.field: reason, got value".
  [[nodiscard]] Status Validate(double control_period_s) const;
};

class DisturbanceObserver {
 public:
  // For the believed continuous model (the discrete one must be its ZOH
  // with period_s). Fails on invalid options or a model whose velocity
  // block is not the hover model's (A_vv = I, G_v = h I).
  static Result<std::unique_ptr<DisturbanceObserver>> Create(const ContinuousLinearModel& continuous,
                                                             const DiscreteLinearModel& model,
                                                             const OffsetFreeOptions& options);

  // Starts from the measured velocity with d^ = 0.
  void Reset(const Eigen::Vector3d& v_H_mps);
  // One tick: x_prev / du_prev = the state and the applied input deviation of
  // the previous tick, v_H_mps the velocity measured now. The first call
  // after Create()/Reset() only initialises.
  void Update(const State& x_prev, const Input& du_prev, const Eigen::Vector3d& v_H_mps);
  // Rotates the estimates when the heading frame turns by delta_yaw_rad.
  void RotateHeading(double delta_yaw_rad);

  [[nodiscard]] const Eigen::Vector3d& disturbance_mps2() const { return d_; }
  [[nodiscard]] const Eigen::Vector3d& velocity_mps() const { return v_; }
  // Target of the current d^: state offset Delta and input offset u_s.
  [[nodiscard]] const State& state_offset() const { return delta_; }
  [[nodiscard]] const Input& input_offset() const { return u_s_; }
  [[nodiscard]] double l1() const { return l1_; }
  [[nodiscard]] double l2() const { return l2_; }
  // G of the model above (9 x 3).
  [[nodiscard]] const Eigen::Matrix<double, kNx, 3>& disturbance_input() const { return G_; }

 private:
  DisturbanceObserver() = default;
  void UpdateTarget();

  OffsetFreeOptions options_;
  DiscreteLinearModel model_;
  Eigen::Matrix<double, kNx, 3> G_ = Eigen::Matrix<double, kNx, 3>::Zero();
  Eigen::Matrix<double, 6, kNx> target_pinv_ = Eigen::Matrix<double, 6, kNx>::Zero();  // [roll, pitch, u] = -pinv G d
  double h_ = 0.01;
  double l1_ = 0.0, l2_ = 0.0;
  bool initialised_ = false;
  Eigen::Vector3d v_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d d_ = Eigen::Vector3d::Zero();
  State delta_ = State::Zero();
  Input u_s_ = Input::Zero();
};

}  // namespace servobench::controllers
