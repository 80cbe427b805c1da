// The believed rotors the command tracker (command_tracker.h) works with, and
// an optional correction for the thrust a dithering command gains through an
// asymmetric rotor lag.
//
// Why: a rotor whose speed rises faster than it falls (Gazebo's motor model:
// 12.5 ms up, 25 ms down) turns a command that dithers about a mean into a
// mean thrust above the static curve at that mean -- the speed spends longer
// near the peaks than near the troughs. The MPC has no integral action, so
// that bias (about 1% of hover with paper_real's sensor noise) is a steady
// image error no static thrust map can remove, and it changes with the
// dither level, which differs from segment to segment
// (docs/identification.md).
//
// The correction predicts the bias from the believed (identified) motor
// model and the vehicle's own commands, nothing else: each tick the wrench
// about to be sent is split into rotor thrusts by the mixer's own split
// (common/rotor_split.h SplitWrench, with its saturation priorities; the
// hover shares from the believed A^-1), turned into the believed target
// thrust T(u) = f + q (u - u_c)^2 (u = (f - offset) / scale: the believed
// linear map plus the identified curvature q about the identified command
// centre u_c), and the rotor speed s = sqrt(T) is advanced over the tick
// by the first-order lag with T_up or T_down (which one: whether the target
// lies above or below the speed). The mean of s^2 over the tick, in closed
// form, minus f is that rotor's rectified bias b_i; its average b over the
// last averaging_time_s (an exponential average) is what the next wrench
// is corrected by: w' = w - A b, so that the mean wrench the rotors give is
// w. Assumptions: the command is held over the tick, and the lag is the
// speed lag FitMotor identifies (estimation/motor_fit.h, MotorLag::kSpeed).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

namespace servobench::controllers {

// The identified motor model the correction uses (`controller.model.rotors.
// lag_compensation`, scenarios/README.md).
struct RotorLagCompensation {
  double time_constant_up_s = 0.0125;    // T_up of the speed lag
  double time_constant_down_s = 0.025;   // T_down
  double thrust_quad_n_per_n2 = 0.0;     // q: target thrust curvature in the command (N / N^2)
  double command_center_n = 0.0;         // u_c: where the believed linear map is the curve's tangent
  double averaging_time_s = 1.0;         // the exponential average of the predicted bias
};

// The believed rotor limits: one lower limit, an upper limit per rotor
// (rotors.list[i].max_thrust_n, else the common one); and, for the lag
// correction only, the believed allocation and linear thrust map.
struct BelievedRotors {
  double min_thrust_n = 0.0;
  Eigen::Vector4d max_thrust_n = Eigen::Vector4d::Constant(10.0);
  Eigen::Matrix4d allocation = Eigen::Matrix4d::Identity();  // w = A f (rotor_geometry.h Allocation)
  double thrust_scale = 1.0;                                  // thrust = scale * command + offset
  double thrust_offset_n = 0.0;
  std::optional<RotorLagCompensation> lag_compensation;       // nullopt: no correction (the default)
};

class RotorLagCompensator {
 public:
  // Precondition: the time constants and averaging_time_s > 0, A invertible,
  // thrust_scale > 0, period_s > 0.
  RotorLagCompensator(const BelievedRotors& rotors, const RotorLagCompensation& model, double period_s);

  // The wrench to send instead of `wrench` (w - A b); then advances the
  // prediction over the tick with the rotor commands that wrench gives.
  Eigen::Vector4d Correct(const Eigen::Vector4d& wrench);

  // b: the averaged predicted bias per rotor (N).
  [[nodiscard]] const Eigen::Vector4d& bias_n() const { return bias_n_; }

  // The mean of s(t)^2 over [0, h] for s(t) = target + (s0 - target) e^(-t/T),
  // and s(h). Closed form.
  static double MeanSquaredSpeed(double s0, double target, double T, double h, double* s_end);

 private:
  // The same with decay = e^(-h/T) given (the constructor computes it for
  // T_up and T_down once).
  static double MeanSquaredSpeed(double s0, double target, double T, double h, double decay, double* s_end);

  BelievedRotors rotors_;
  RotorLagCompensation model_;
  double period_s_;
  double blend_;                 // 1 - e^(-h / averaging_time_s)
  double decay_up_;              // e^(-h / T_up)
  double decay_down_;            // e^(-h / T_down)
  Eigen::Matrix4d inverse_;      // A^-1
  Eigen::Vector4d hover_shares_; // h = A^-1 e_4
  Eigen::Vector2d thrust_range_n_;  // TorqueFreeThrustRange
  Eigen::Vector4d speed_ = Eigen::Vector4d::Zero();   // sqrt(thrust) units
  Eigen::Vector4d bias_n_ = Eigen::Vector4d::Zero();
  bool started_ = false;
};

}  // namespace servobench::controllers
