// Motor-model stage of identification: the rotors' spin-up and spin-down time
// constants and, with them, the thrust curve in the command, for the motor
// model of physics/rotor.h (Gazebo's motor model when the lag is on speed):
//   target   g(u) = offset + scale (u - u0) + quad (u - u0)^2     (N per rotor, u the rotor command)
//   lag      on thrust f, or on rotor speed w ~ sqrt(f) (thrust = k_f w^2),
//            time constant T_up while the target is above the state, T_down below,
//            exact for a command held over [t_k, t_k+1):
//              x(k+1) = x_tgt(k) + (x(k) - x_tgt(k)) exp(-(t_k+1 - t_k) / T_up|down)
//   residual the body-z specific force of every fitted row, identification.h's (6a):
//              f_z(k) = sum_i f_i(k) / m - (c_d / m) (R_WB^T v_W)_z
// with the mass known and the drag taken from the main fit (Identify()).
//
// Why a second stage and not more parameters of Identify(): Identify() keeps
// the lag linear in the target (one T, thrust lag), so every basis of the
// target is lagged once per T and the rotational residuals stay linear in
// M^-1 tau. Two time constants (the direction depends on the state) and the
// speed lag make the lag nonlinear. Here the whole recursion is one residual
// block that Ceres differentiates automatically (Jets through the lag); it is
// cheap because only the 5 mapping/lag parameters are free.
//
// Identifiability, as in identification.h: weights from the residual level
// (1.4826 x MAD of a first fit), covariance (J^T J)^-1 times the AR(1) factor
// (1 + rho) / (1 - rho) of the residuals; a parameter is identifiable when its
// relative std <= max_relative_std (std / value for T_up, T_down and scale;
// std / (m g / 4) for offset; std / ((m g / 4) / u0^2) for quad) and the
// normalised information matrix is regular (condition <= 1e10). Otherwise the
// failing parameter most involved in the weakest direction (largest component
// of the smallest eigenvector) is fixed at its prior and the fit repeated; a
// fixed parameter reports its prior and says so. The priors: the two time
// constants of MotorFitOptions, the mapping of the main fit.
//
// Limits: the thrust clamps are not modelled (saturation biases the fit);
// one model for all rotors; the rotational channels are not used here, so the
// inertia of Identify() was fitted with its single symmetric T.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "servobench/common/result.h"
#include "servobench/estimation/flight_log.h"
#include "servobench/estimation/identification.h"

namespace servobench::estimation {

enum class MotorLag { kThrust, kSpeed };

struct MotorFitOptions {
  MotorLag lag = MotorLag::kSpeed;
  double prior_time_constant_up_s = 0.02;
  double prior_time_constant_down_s = 0.02;
  double max_relative_std = 0.05;
  int max_iterations = 100;

  [[nodiscard]] Status Validate() const;
};

enum class MotorParameterId : int { kTimeConstantUp = 0, kTimeConstantDown, kScale, kOffset, kQuad };
inline constexpr int kNumMotorParameters = 5;
// "time_constant_up_s", "time_constant_down_s", "thrust_scale", "thrust_offset_n", "thrust_quad_n".
[[nodiscard]] std::string_view ToString(MotorParameterId id);

struct MotorFitResult {
  enum class Status { kConverged, kNoConvergence, kInvalidInput };
  Status status = Status::kInvalidInput;
  std::string message;
  MotorLag lag = MotorLag::kSpeed;
  double command_center = 0.0;   // u0: the mean command over the fitted rows
  std::array<IdentifiedParameter, kNumMotorParameters> parameters{};  // .id unused; see MotorParameterId
  double hover_thrust_n = 0.0;   // g(u0) per rotor: the thrust at the mean command
  double sigma_mps2 = 0.0;       // residual level used as the weight
  double covariance_inflation = 1.0;
  double r2_specific_force_z = 0.0;  // over the fitted rows
  int rows = 0, solves = 0;

  [[nodiscard]] const IdentifiedParameter& at(MotorParameterId id) const {
    return parameters[static_cast<std::size_t>(id)];
  }
  [[nodiscard]] bool ok() const { return status != Status::kInvalidInput; }
};

// `base` is Identify()'s result on the same log with the same options: its
// intervals, actuator, drag and thrust mapping (the start of this fit) are used.
[[nodiscard]] MotorFitResult FitMotor(const FlightLog& log, const IdentificationOptions& options,
                                      const IdentificationResult& base, const MotorFitOptions& motor);

// --- exposed for tests ------------------------------------------------------
// The lag of one rotor: thrust f(k) at each t_k for targets g(k) (N, held over
// [t_k, t_k+1)), starting at the steady state f(0) = g(0). T = 0: no lag.
// J is double or a ceres::Jet (exp, sqrt found by argument-dependent lookup).
template <typename J>
void MotorLagResponse(MotorLag lag, const double* t, const J* target, int n, const J& T_up, const J& T_down, J* f) {
  using std::exp;
  using std::sqrt;
  if (n <= 0) return;
  // The speed lag runs on sqrt(f) (k_f cancels); a tiny floor keeps sqrt differentiable.
  const auto state_of = [lag](const J& thrust) { return lag == MotorLag::kSpeed ? sqrt(thrust + J(1e-12)) : thrust; };
  J x = state_of(target[0]);
  f[0] = target[0];
  for (int k = 0; k + 1 < n; ++k) {
    const J x_target = state_of(target[k]);
    const J& T = x_target > x ? T_up : T_down;
    const J a = T > J(0.0) ? exp(-J(t[k + 1] - t[k]) / T) : J(0.0);
    x = x_target + (x - x_target) * a;
    f[k + 1] = lag == MotorLag::kSpeed ? x * x : x;
  }
}

}  // namespace servobench::estimation
