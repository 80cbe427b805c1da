// Cascaded PID baseline (`ibvs_pid`): the classic approach the paper argues
// against, tracking the same velocity reference x* as the MPC with the same
// limits enforced by saturation. All quantities in the heading frame H
// (see velocity_reference.h); state x = [v_H, alpha_H, omega_B] as in the MPC.
//
//   velocity loop (PI):  a_cmd = Kp_v (v* - v) + I,   I = Ki_v int(e_I) dt, |I| <= I_max
//   thrust and attitude (exact inversion of (6a) with yaw* = 0):
//       f = a_cmd + [0 0 g]                          desired specific force
//       nu_z = m f_z / (cos roll cos pitch),          clamped to [nu_min, nu_max]
//       pitch* = atan2(f_x, f_z),  roll* = atan2(-f_y, sqrt(f_x^2 + f_z^2)),  clamped to +-tilt_limit
//       (small angles: pitch* = a_x / g, roll* = -a_y / g: R_WB e_z = [sp cr, -sr, cp cr],
//        so positive pitch accelerates +x, positive roll accelerates -y)
//   attitude loop (P on Euler angles, yaw error wrapped to (-pi, pi]):
//       alpha_dot* = Kp_att (alpha* - alpha),  omega* = T(alpha)^-1 alpha_dot*   (T of (6b), exact)
//       clamped per axis to +-max_rate
//   rate loop (PID, derivative on measurement, scaled by the believed inertia):
//       tau = M (Kp_w e_w + Ki_w int e_w - Kd_w d omega/dt) [+ omega x M omega]
//       |tau_x| <= nu_z k_x, |tau_y| <= nu_z k_y,  |tau_z| <= yaw_torque_limit    (the MPC's (8),
//       k = a_l / 4 or torque_per_thrust_m, as in MpcOptions)
//
// Output is the absolute wrench [tau_x, tau_y, tau_z, nu_z] (N m, N).
//
// Integral action and anti-windup (a choice; why): a PI whose integrator is
// fed by the plain error v* - v must overshoot every velocity step, because
// the velocity plant is an integrator: the integrator ends where it started
// (zero, without disturbance), so the error must integrate to zero over the
// response, i.e. change sign. With gains that remove a thrust error within
// about 2 s that overshoot is ~15% and settling takes ~3 s (measured in the
// test). So by default (`integral_on_model_error`) the integrator is fed by
// e_I = v_m - v, where v_m is the nominal closed-loop response to v*:
//       v_m' = a_m,   model_lag a_m' = Kp_v (v* - v_m) - a_m
// (the P loop with the attitude loop's lag). A reference step then leaves the
// integrator near zero, while a disturbance (thrust-scale error, wind) is
// rejected exactly as by the classic PI: v_m does not depend on v, so the
// loop from disturbance to v is the same. `integral_on_model_error = false`
// is the textbook PI on v* - v (it keeps the same anti-windup).
// Anti-windup: the term is clamped to +-velocity_integral_limit_mps2; on an
// axis that saturates (tilt box on x/y, thrust box on z) it is frozen and the
// model restarts from the vehicle (v_m = v, a_m = the acceleration the
// believed model predicts for the command at the measured attitude), so a
// saturated transient neither winds up the integrator nor lets the model run
// ahead of the vehicle. The rate integrator (off by default) is frozen while
// its torque saturates.
//
// Default gains (m = 1.5 kg, M = diag(0.034, 0.046, 0.098), h = 0.01 s ZOH):
//   rate loop:      Kp_w = 25, 25, 10 1/s   (discrete pole 1 - Kp_w h = 0.75, 0.9)
//   attitude loop:  Kp_att = 12, 12, 3 1/s  (roll/pitch: s^2 + Kp_w s + Kp_w Kp_att,
//                   zeta ~ 0.7; lower Kp_att gives a 5-12% velocity overshoot)
//   velocity loop:  Kp_v = 4, 4, 6 1/s, Ki_v = 3, 3, 9 1/s^2 (disturbance poles of
//                   s^2 + Kp s + Ki: -1 and -3 (x, y), double -3 (z)),
//                   model_lag = 0.07, 0.07, 0.01 s (fitted to the P-loop response)
// Measured in tests/controllers/pid_test.cc on the believed model (RK4, 1 ms
// substeps, 10 ms hold), 0.25 m/s step: x/y 10-90% rise 0.32 s, inside 2%
// after 0.61 s, overshoot 0.1%; z rise 0.35 s, inside 2% after 0.57 s,
// overshoot 0.6%. A 2 m/s step (tilt saturated for ~0.4 s) is inside 2% after
// 0.9 s without overshoot. A 3% weaker true thrust costs at most 0.04 m/s of
// vertical velocity and is removed within 3 s.
//
// Limits: the tilt box bounds the attitude *reference*; the attitude itself
// overshoots it by up to ~0.6 deg in a saturated step (the MPC bounds the
// predicted state instead). The attitude loop works on Euler angles (fine
// inside the tilt box); no feedforward of d v*/dt; the thrust
// mapping is what the believed model says (errors in it are what the integral
// removes).
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

struct CascadedPidOptions {
  Eigen::Vector3d velocity_kp{4.0, 4.0, 6.0};  // 1/s, > 0
  Eigen::Vector3d velocity_ki{3.0, 3.0, 9.0};  // 1/s^2, >= 0
  double velocity_integral_limit_mps2 = 2.0;   // |I| per axis, in acceleration (m/s^2)
  bool integral_on_model_error = true;         // e_I = v_m - v (default) or v* - v (textbook)
  Eigen::Vector3d model_lag_s{0.07, 0.07, 0.01};  // s, acceleration lag of the inner loops in v_m
  Eigen::Vector3d attitude_kp{12.0, 12.0, 3.0};  // 1/s, > 0
  Eigen::Vector3d rate_kp{25.0, 25.0, 10.0};   // 1/s, > 0 and < 1 / control period
  Eigen::Vector3d rate_ki{0.0, 0.0, 0.0};      // 1/s^2, >= 0
  Eigen::Vector3d rate_kd{0.0, 0.0, 0.0};      // 1 (dimensionless), >= 0
  double rate_integral_limit_radps2 = 5.0;     // |Ki_w int e_w| per axis (angular acceleration)
  bool gyroscopic_compensation = true;         // add omega x M omega to tau
  double max_rate_radps = 3.0;
  // Limits (same meaning as in MpcOptions)
  double tilt_limit_rad = 0.3490658503988659;  // pi/9, on |roll| and |pitch|
  double min_thrust_n = 0.0;
  double max_thrust_to_weight = 4.0;
  double arm_length_m = 0.25;
  std::optional<std::array<double, 2>> torque_per_thrust_m;  // as in MpcOptions; nullopt: a_l / 4
  double yaw_torque_limit_nm = 0.2;

  // Field by field: "pid.field: reason, got value".
  [[nodiscard]] Status Validate() const;
  // Validate() and the checks that need the vehicle and the loop rate, i.e.
  // everything CascadedPid::Create requires: control_period_s > 0,
  // rate_kp * control_period_s < 1 (the discrete rate loop is stable) and
  // min_thrust_n below the believed hover thrust m g.
  [[nodiscard]] Status Validate(const QuadrotorParams& believed, double control_period_s) const;
};

class CascadedPid {
 public:
  // Fails, with its message, when `believed.Validate()` or
  // `options.Validate(believed, control_period_s)` does not pass.
  static Result<std::unique_ptr<CascadedPid>> Create(const CascadedPidOptions& options, const QuadrotorParams& believed,
                                                     double control_period_s);

  // One control period: state estimate x and reference x* (only the velocity
  // part of x* is tracked; attitude and rate references come from the cascade).
  [[nodiscard]] Eigen::Vector4d Update(const State& x, const State& x_ref);
  // The attitude and rate loops alone (the `attitude_thrust` command level of
  // controller.h): roll*, pitch* (clamped to +-tilt_limit), a yaw-rate
  // reference in place of the yaw loop, and the thrust nu (clamped to
  // [min_thrust_n, max_thrust_to_weight m g]). x = [v, alpha, omega_B]; only
  // alpha and omega are used. Returns the wrench [tau; nu].
  [[nodiscard]] Eigen::Vector4d TrackAttitude(const State& x, double roll_rad, double pitch_rad, double yaw_rate_radps,
                                              double thrust_n);
  void Reset();  // integrators, reference model and derivative memory

  [[nodiscard]] const CascadedPidOptions& options() const { return options_; }
  // Integral term I of the velocity loop (m/s^2), for logs and tests.
  [[nodiscard]] const Eigen::Vector3d& velocity_integral() const { return velocity_integral_; }

 private:
  CascadedPid(const CascadedPidOptions& options, const QuadrotorParams& believed, double control_period_s);
  // The pieces of Update() (pid.cc), in call order.
  void UpdateVelocityLoopState(const bool saturated[3], const Eigen::Vector3d& v, const Eigen::Vector3d& v_ref,
                               const Eigen::Vector3d& error, const Eigen::Vector3d& a_now);
  Eigen::Vector3d RateLoop(const Eigen::Vector3d& omega_ref, const Eigen::Vector3d& omega, double nu);

  CascadedPidOptions options_;
  QuadrotorParams params_;
  double h_;
  Eigen::Vector3d velocity_integral_ = Eigen::Vector3d::Zero();  // I (m/s^2)
  Eigen::Vector3d model_velocity_ = Eigen::Vector3d::Zero();     // v_m
  Eigen::Vector3d model_acceleration_ = Eigen::Vector3d::Zero(); // a_m = d v_m / dt
  Eigen::Vector3d rate_integral_ = Eigen::Vector3d::Zero();      // Ki_w int e_w (rad/s^2)
  Eigen::Vector3d previous_rate_ = Eigen::Vector3d::Zero();
  bool has_previous_ = false;
};

}  // namespace servobench::controllers
