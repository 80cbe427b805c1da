#include "servobench/controllers/rotor_lag_compensation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>

#include "servobench/common/rotor_split.h"

namespace servobench::controllers {

RotorLagCompensator::RotorLagCompensator(const BelievedRotors& rotors, const RotorLagCompensation& model,
                                         double period_s)
    : rotors_(rotors),
      model_(model),
      period_s_(period_s),
      blend_(1.0 - std::exp(-period_s / model.averaging_time_s)),
      decay_up_(std::exp(-period_s / model.time_constant_up_s)),
      decay_down_(std::exp(-period_s / model.time_constant_down_s)),
      inverse_(rotors.allocation.inverse()),
      hover_shares_(inverse_.col(3)),
      thrust_range_n_(TorqueFreeThrustRange(hover_shares_, rotors.min_thrust_n, rotors.max_thrust_n)) {}

double RotorLagCompensator::MeanSquaredSpeed(double s0, double target, double T, double h, double* s_end) {
  return MeanSquaredSpeed(s0, target, T, h, std::exp(-h / T), s_end);
}

// s(t) = a + d e^(-t/T), d = s0 - a:  s^2 = a^2 + 2 a d e^(-t/T) + d^2 e^(-2t/T),
// integrated over [0, h] and divided by h.
double RotorLagCompensator::MeanSquaredSpeed(double s0, double target, double T, double h, double decay,
                                             double* s_end) {
  const double d = s0 - target;
  const double e1 = decay;
  *s_end = target + d * e1;
  return target * target + 2.0 * target * d * (T / h) * (1.0 - e1) + d * d * (T / (2.0 * h)) * (1.0 - e1 * e1);
}

Eigen::Vector4d RotorLagCompensator::Correct(const Eigen::Vector4d& wrench) {
  const Eigen::Vector4d out = wrench - rotors_.allocation * bias_n_;
  const Eigen::Vector4d f =
      SplitWrench(out, inverse_, hover_shares_, thrust_range_n_, rotors_.min_thrust_n, rotors_.max_thrust_n).thrusts_n;
  for (int i = 0; i < 4; ++i) {
    const double fi = f[i];
    const double u = (fi - rotors_.thrust_offset_n) / rotors_.thrust_scale;
    const double x = u - model_.command_center_n;
    const double target = std::sqrt(std::max(fi + model_.thrust_quad_n_per_n2 * x * x, 0.0));
    if (!started_) speed_[i] = target;
    const bool up = target > speed_[i];
    const double T = up ? model_.time_constant_up_s : model_.time_constant_down_s;
    double next = 0.0;
    const double mean = MeanSquaredSpeed(speed_[i], target, T, period_s_, up ? decay_up_ : decay_down_, &next);
    speed_[i] = next;
    bias_n_[i] += blend_ * ((mean - fi) - bias_n_[i]);
  }
  started_ = true;
  return out;
}

}  // namespace servobench::controllers
