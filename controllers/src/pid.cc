#include "servobench/controllers/pid.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>
#include <sstream>

#include <Eigen/Geometry>

#include "field_error.h"

namespace servobench::controllers {
namespace {

template <typename T>
std::string FieldError(std::string_view field, std::string_view reason, const T& value) {
  return internal::FieldError("pid." + std::string(field), reason, value);
}

std::string Indexed(const char* name, int i) { return std::string(name) + "[" + std::to_string(i) + "]"; }

// ok when every component is finite and > 0 (strict) or >= 0.
Status CheckGains(const char* name, const Eigen::Vector3d& gains, bool strict) {
  for (int i = 0; i < 3; ++i) {
    const double g = gains[i];
    const bool ok = std::isfinite(g) && (strict ? g > 0.0 : g >= 0.0);
    if (!ok) return Error(FieldError(Indexed(name, i), strict ? "must be > 0 and finite" : "must be >= 0 and finite", g));
  }
  return {};
}

Status CheckPositive(const char* name, double value) {
  if (!(value > 0.0) || !std::isfinite(value)) return Error(FieldError(name, "must be > 0 and finite", value));
  return {};
}

double WrapAngle(double a) { return std::remainder(a, 2.0 * std::numbers::pi); }  // in [-pi, pi]

// omega_B = T(alpha)^-1 alpha_dot for ZYX Euler angles (inverse of
// EulerRateMatrix; unlike T it is defined for every attitude).
Eigen::Matrix3d EulerRateToBodyRate(const Eigen::Vector3d& alpha) {
  const double cr = std::cos(alpha[0]), sr = std::sin(alpha[0]);
  const double cp = std::cos(alpha[1]), sp = std::sin(alpha[1]);
  Eigen::Matrix3d W;
  W << 1.0, 0.0, -sp,  //
      0.0, cr, sr * cp,  //
      0.0, -sr, cr * cp;
  return W;
}

}  // namespace

Status CascadedPidOptions::Validate() const {
  if (Status e = CheckGains("velocity_kp", velocity_kp, true); !e) return e;
  if (Status e = CheckGains("velocity_ki", velocity_ki, false); !e) return e;
  if (!(velocity_integral_limit_mps2 >= 0.0) || !std::isfinite(velocity_integral_limit_mps2))
    return Error(FieldError("velocity_integral_limit_mps2", "must be >= 0 and finite", velocity_integral_limit_mps2));
  if (Status e = CheckGains("model_lag_s", model_lag_s, false); !e) return e;
  if (Status e = CheckGains("attitude_kp", attitude_kp, true); !e) return e;
  if (Status e = CheckGains("rate_kp", rate_kp, true); !e) return e;
  if (Status e = CheckGains("rate_ki", rate_ki, false); !e) return e;
  if (Status e = CheckGains("rate_kd", rate_kd, false); !e) return e;
  if (!(rate_integral_limit_radps2 >= 0.0) || !std::isfinite(rate_integral_limit_radps2))
    return Error(FieldError("rate_integral_limit_radps2", "must be >= 0 and finite", rate_integral_limit_radps2));
  if (Status e = CheckPositive("max_rate_radps", max_rate_radps); !e) return e;
  if (!(tilt_limit_rad > 0.0) || !(tilt_limit_rad < 1.5))
    return Error(FieldError("tilt_limit_rad", "must be in (0, 1.5)", tilt_limit_rad));
  if (!(min_thrust_n >= 0.0) || !std::isfinite(min_thrust_n))
    return Error(FieldError("min_thrust_n", "must be >= 0 and finite", min_thrust_n));
  if (!(max_thrust_to_weight > 1.0) || !std::isfinite(max_thrust_to_weight))
    return Error(FieldError("max_thrust_to_weight", "must be > 1 (the vehicle must be able to hover)", max_thrust_to_weight));
  if (Status e = CheckPositive("arm_length_m", arm_length_m); !e) return e;
  static constexpr const char* kTorquePerThrust[2] = {"torque_per_thrust_m[0]", "torque_per_thrust_m[1]"};
  for (int i = 0; torque_per_thrust_m && i < 2; ++i)
    if (Status e = CheckPositive(kTorquePerThrust[i], (*torque_per_thrust_m)[i]); !e) return e;
  if (Status e = CheckPositive("yaw_torque_limit_nm", yaw_torque_limit_nm); !e) return e;
  return {};
}

namespace {

// The checks of CascadedPidOptions::Validate(believed, h) that Validate()
// does not make.
Status CheckAcrossFields(const CascadedPidOptions& o, const QuadrotorParams& believed, double h) {
  if (!(h > 0.0) || !std::isfinite(h)) return Error(FieldError("control_period_s", "must be > 0 and finite", h));
  for (int i = 0; i < 3; ++i) {
    // The rate loop is an integrator closed through a zero-order hold: its
    // discrete pole is 1 - Kp_w h, which must stay inside (0, 1).
    if (!(o.rate_kp[i] * h < 1.0)) {
      std::ostringstream reason;
      reason << "must be < 1 / control_period_s = " << 1.0 / h << " (the discrete rate loop is unstable otherwise)";
      return Error(FieldError(Indexed("rate_kp", i), reason.str(), o.rate_kp[i]));
    }
  }
  if (!(o.min_thrust_n < believed.HoverThrustN())) {
    std::ostringstream reason;
    reason << "must be below the believed hover thrust m g = " << believed.HoverThrustN();
    return Error(FieldError("min_thrust_n", reason.str(), o.min_thrust_n));
  }
  return {};
}

}  // namespace

Status CascadedPidOptions::Validate(const QuadrotorParams& believed, double control_period_s) const {
  if (Status e = Validate(); !e) return e;
  return CheckAcrossFields(*this, believed, control_period_s);
}

Result<std::unique_ptr<CascadedPid>> CascadedPid::Create(const CascadedPidOptions& options,
                                                         const QuadrotorParams& believed, double control_period_s) {
  if (Status e = options.Validate(); !e) return e.error();
  if (Status e = believed.Validate(); !e) return e.error();
  if (Status e = CheckAcrossFields(options, believed, control_period_s); !e) return e.error();
  return std::unique_ptr<CascadedPid>(new CascadedPid(options, believed, control_period_s));
}

// Precondition: the arguments passed Create's checks.
CascadedPid::CascadedPid(const CascadedPidOptions& options, const QuadrotorParams& believed, double control_period_s)
    : options_(options), params_(believed), h_(control_period_s) {}

void CascadedPid::Reset() {
  velocity_integral_.setZero();
  model_velocity_.setZero();
  model_acceleration_.setZero();
  rate_integral_.setZero();
  previous_rate_.setZero();
  has_previous_ = false;
}

Eigen::Vector4d CascadedPid::Update(const State& x, const State& x_ref) {
  const CascadedPidOptions& o = options_;
  const double m = params_.mass_kg;
  const double g = params_.gravity_mps2;
  const Eigen::Vector3d v = x.head<3>();
  const Eigen::Vector3d alpha = x.segment<3>(3);
  const Eigen::Vector3d omega = x.segment<3>(6);
  const Eigen::Vector3d v_ref = x_ref.head<3>();
  assert(x.allFinite() && x_ref.allFinite());
  if (!has_previous_) previous_rate_ = omega;

  // --- velocity loop -> desired specific force f (m/s^2, heading frame)
  const Eigen::Vector3d error = v_ref - v;
  const Eigen::Vector3d a_cmd = o.velocity_kp.cwiseProduct(error) + velocity_integral_;
  Eigen::Vector3d f = a_cmd + Eigen::Vector3d(0.0, 0.0, g);

  // --- thrust: hold the vertical component under the current tilt. The floor
  // on cos roll cos pitch (tilt > 45 deg, outside any sane box) keeps a badly
  // tilted vehicle from commanding full thrust sideways.
  const double nu_min = o.min_thrust_n;
  const double nu_max = o.max_thrust_to_weight * params_.HoverThrustN();
  const double tilt_cos = std::max(std::cos(alpha[0]) * std::cos(alpha[1]), 0.5);
  const double nu_raw = m * f[2] / tilt_cos;
  const double nu = std::clamp(nu_raw, nu_min, nu_max);
  const bool saturated_z = nu != nu_raw;

  // --- attitude reference: R* e_z parallel to f, yaw* = 0. When the thrust is
  // clamped, tilt for the vertical force actually produced; never tilt over.
  f[2] = std::max(nu * tilt_cos / m, 0.1 * g);
  const double pitch_raw = std::atan2(f[0], f[2]);
  const double roll_raw = std::atan2(-f[1], std::hypot(f[0], f[2]));
  const double tilt = o.tilt_limit_rad;
  const Eigen::Vector3d alpha_ref(std::clamp(roll_raw, -tilt, tilt), std::clamp(pitch_raw, -tilt, tilt), 0.0);
  const bool saturated_x = alpha_ref[1] != pitch_raw;
  const bool saturated_y = alpha_ref[0] != roll_raw;

  // --- anti-windup and integrator update (for the next period)
  // Acceleration the believed model predicts for this command at the
  // measured attitude: where the nominal response restarts after saturation.
  const Eigen::Vector3d a_now = RotationWB(alpha).col(2) * (nu / m) - Eigen::Vector3d(0.0, 0.0, g);
  const bool saturated[3] = {saturated_x, saturated_y, saturated_z};
  UpdateVelocityLoopState(saturated, v, v_ref, error, a_now);

  // --- attitude loop -> body-rate reference
  Eigen::Vector3d alpha_error = alpha_ref - alpha;
  alpha_error[2] = WrapAngle(alpha_error[2]);
  const Eigen::Vector3d euler_rate_ref = o.attitude_kp.cwiseProduct(alpha_error);
  const Eigen::Vector3d omega_ref =
      (EulerRateToBodyRate(alpha) * euler_rate_ref).cwiseMax(-o.max_rate_radps).cwiseMin(o.max_rate_radps);

  // --- rate loop -> torque
  const Eigen::Vector3d tau = RateLoop(omega_ref, omega, nu);
  previous_rate_ = omega;
  has_previous_ = true;

  return Eigen::Vector4d(tau[0], tau[1], tau[2], nu);
}

Eigen::Vector4d CascadedPid::TrackAttitude(const State& x, double roll_rad, double pitch_rad, double yaw_rate_radps,
                                           double thrust_n) {
  const CascadedPidOptions& o = options_;
  const Eigen::Vector3d alpha = x.segment<3>(3);
  const Eigen::Vector3d omega = x.segment<3>(6);
  assert(x.allFinite());
  if (!has_previous_) previous_rate_ = omega;
  const double nu = std::clamp(thrust_n, o.min_thrust_n, o.max_thrust_to_weight * params_.HoverThrustN());
  const double tilt = o.tilt_limit_rad;
  Eigen::Vector3d euler_rate_ref(o.attitude_kp[0] * (std::clamp(roll_rad, -tilt, tilt) - alpha[0]),
                                 o.attitude_kp[1] * (std::clamp(pitch_rad, -tilt, tilt) - alpha[1]), yaw_rate_radps);
  const Eigen::Vector3d omega_ref =
      (EulerRateToBodyRate(alpha) * euler_rate_ref).cwiseMax(-o.max_rate_radps).cwiseMin(o.max_rate_radps);
  const Eigen::Vector3d tau = RateLoop(omega_ref, omega, nu);
  previous_rate_ = omega;
  has_previous_ = true;
  return Eigen::Vector4d(tau[0], tau[1], tau[2], nu);
}

// Anti-windup and the velocity integrator (for the next period), and one
// step of the nominal response the integrator compares with.
void CascadedPid::UpdateVelocityLoopState(const bool saturated[3], const Eigen::Vector3d& v,
                                          const Eigen::Vector3d& v_ref, const Eigen::Vector3d& error,
                                          const Eigen::Vector3d& a_now) {
  const CascadedPidOptions& o = options_;
  for (int i = 0; i < 3; ++i) {
    if (saturated[i] || !has_previous_) {
      model_velocity_[i] = v[i];
      model_acceleration_[i] = a_now[i];
    }
    if (!saturated[i]) {
      const double input = o.integral_on_model_error ? model_velocity_[i] - v[i] : error[i];
      velocity_integral_[i] = std::clamp(velocity_integral_[i] + o.velocity_ki[i] * input * h_,
                                         -o.velocity_integral_limit_mps2, o.velocity_integral_limit_mps2);
    }
    // Advance the nominal response: v_m' = a_m, lag a_m' = Kp (v* - v_m) - a_m.
    const double a_target = o.velocity_kp[i] * (v_ref[i] - model_velocity_[i]);
    if (o.model_lag_s[i] > 0.0) {
      model_velocity_[i] += h_ * model_acceleration_[i];
      model_acceleration_[i] += std::min(h_ / o.model_lag_s[i], 1.0) * (a_target - model_acceleration_[i]);
    } else {
      model_acceleration_[i] = a_target;
      model_velocity_[i] += (1.0 - std::exp(-o.velocity_kp[i] * h_)) * (v_ref[i] - model_velocity_[i]);
    }
  }
}

// The rate loop: torque for the body-rate reference, clamped to what the
// thrust nu allows; the rate integrator freezes while the torque saturates.
Eigen::Vector3d CascadedPid::RateLoop(const Eigen::Vector3d& omega_ref, const Eigen::Vector3d& omega, double nu) {
  const CascadedPidOptions& o = options_;
  const Eigen::Vector3d M = params_.inertia_kgm2;
  const Eigen::Vector3d rate_error = omega_ref - omega;
  const Eigen::Vector3d omega_dot =
      has_previous_ ? Eigen::Vector3d((omega - previous_rate_) / h_) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d angular_accel =
      o.rate_kp.cwiseProduct(rate_error) + rate_integral_ - o.rate_kd.cwiseProduct(omega_dot);
  Eigen::Vector3d tau_raw = M.cwiseProduct(angular_accel);
  if (o.gyroscopic_compensation) tau_raw += omega.cross(M.cwiseProduct(omega));
  const double tau_xy_max = nu * o.arm_length_m / 4.0;
  const Eigen::Vector3d tau_max = o.torque_per_thrust_m
                                      ? Eigen::Vector3d(nu * (*o.torque_per_thrust_m)[0],
                                                        nu * (*o.torque_per_thrust_m)[1], o.yaw_torque_limit_nm)
                                      : Eigen::Vector3d(tau_xy_max, tau_xy_max, o.yaw_torque_limit_nm);
  const Eigen::Vector3d tau = tau_raw.cwiseMax(-tau_max).cwiseMin(tau_max);
  for (int i = 0; i < 3; ++i) {
    if (tau[i] != tau_raw[i]) continue;  // anti-windup: freeze while the torque saturates
    rate_integral_[i] = std::clamp(rate_integral_[i] + o.rate_ki[i] * rate_error[i] * h_,
                                   -o.rate_integral_limit_radps2, o.rate_integral_limit_radps2);
  }
  return tau;
}

}  // namespace servobench::controllers
