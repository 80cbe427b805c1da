#include "servobench/controllers/excitation.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace servobench::controllers {
namespace {

std::string Field(const char* name, const std::string& reason) {
  return std::string("excitation.") + name + ": " + reason;
}

template <typename T>
std::string Got(const T& value) {
  std::ostringstream os;
  os << ", got " << value;
  return os.str();
}

}  // namespace

Status ExcitationOptions::Validate(double control_period_s) const {
  for (int i = 0; i < 3; ++i) {
    if (!(torque_rms_nm[i] >= 0.0) || !std::isfinite(torque_rms_nm[i])) {
      std::ostringstream os;
      os << "excitation.torque_rms_nm[" << i << "]: must be >= 0, got " << torque_rms_nm[i];
      return Error(os.str());
    }
    // Above 1 N m RMS a small quadrotor's attitude loop no longer holds it.
    if (torque_rms_nm[i] > 1.0) {
      std::ostringstream os;
      os << "excitation.torque_rms_nm[" << i << "]: must be <= 1 (a small signal), got " << torque_rms_nm[i];
      return Error(os.str());
    }
  }
  if (!(thrust_rms_n >= 0.0) || !(thrust_rms_n <= 20.0))
    return Error(Field("thrust_rms_n", "must be in [0, 20]" + Got(thrust_rms_n)));
  if (!(control_period_s > 0.0) || !std::isfinite(control_period_s))
    return Error(Field("control_period_s", "must be > 0" + Got(control_period_s)));
  const double nyquist_quarter_hz = 0.25 / control_period_s;
  if (!(min_frequency_hz > 0.0) || !std::isfinite(min_frequency_hz))
    return Error(Field("min_frequency_hz", "must be > 0" + Got(min_frequency_hz)));
  if (!(max_frequency_hz > min_frequency_hz) || !(max_frequency_hz <= nyquist_quarter_hz)) {
    std::ostringstream os;
    os << "must be in (min_frequency_hz = " << min_frequency_hz << ", " << nyquist_quarter_hz
       << "] (a quarter of the control rate)";
    return Error(Field("max_frequency_hz", os.str() + Got(max_frequency_hz)));
  }
  if (components < 1 || components > 64) return Error(Field("components", "must be in [1, 64]" + Got(components)));
  if (!(start_s >= 0.0) || !std::isfinite(start_s)) return Error(Field("start_s", "must be >= 0" + Got(start_s)));
  if (!(end_s > start_s)) return Error(Field("end_s", "must be > start_s" + Got(end_s)));
  if (!(ramp_s >= 0.0) || !std::isfinite(ramp_s)) return Error(Field("ramp_s", "must be >= 0" + Got(ramp_s)));
  if (std::isfinite(end_s) && !(2.0 * ramp_s <= end_s - start_s))
    return Error(Field("ramp_s", "must be <= (end_s - start_s) / 2" + Got(ramp_s)));
  return {};
}

Result<std::unique_ptr<Multisine>> Multisine::Create(const ExcitationOptions& options, double control_period_s) {
  if (Status e = options.Validate(control_period_s); !e) return e.error();
  std::unique_ptr<Multisine> m(new Multisine());
  m->options_ = options;
  const int K = options.components;
  const double a = std::sqrt(2.0 / K);
  m->amplitude_ << options.torque_rms_nm * a, options.thrust_rms_n * a;
  const int lines = 4 * K;
  const double df = (options.max_frequency_hz - options.min_frequency_hz) / (lines - 1);
  m->omega_radps_.resize(static_cast<std::size_t>(lines));
  for (int c = 0; c < 4; ++c) {
    for (int k = 0; k < K; ++k) {
      const int line = 4 * k + c;  // interleaved: channel c owns lines c, c + 4, ...
      m->omega_radps_[static_cast<std::size_t>(c * K + k)] =
          2.0 * std::numbers::pi * (options.min_frequency_hz + df * line);
    }
  }
  m->phases_rad_.resize(static_cast<std::size_t>(K));
  for (int k = 1; k <= K; ++k) {
    m->phases_rad_[static_cast<std::size_t>(k - 1)] = -std::numbers::pi * k * (k - 1) / K;
  }
  return m;
}

double Multisine::frequency_hz(int channel, int k) const {
  return omega_radps_[static_cast<std::size_t>(channel * options_.components + k)] / (2.0 * std::numbers::pi);
}

double Multisine::Window(double t_s) const {
  const ExcitationOptions& o = options_;
  if (!(t_s >= o.start_s) || !(t_s <= o.end_s)) return 0.0;
  if (o.ramp_s <= 0.0) return 1.0;
  const double from_start = t_s - o.start_s;
  const double to_end = o.end_s - t_s;
  const double edge = std::min(from_start, to_end);
  if (edge >= o.ramp_s) return 1.0;
  return 0.5 * (1.0 - std::cos(std::numbers::pi * edge / o.ramp_s));
}

Eigen::Vector4d Multisine::Evaluate(double t_s) const {
  Eigen::Vector4d u = Eigen::Vector4d::Zero();
  const double w = Window(t_s);
  if (w == 0.0) return u;
  const double tau = t_s - options_.start_s;
  const int K = options_.components;
  for (int c = 0; c < 4; ++c) {
    if (amplitude_[c] == 0.0) continue;
    double sum = 0.0;
    for (int k = 0; k < K; ++k) {
      sum += std::sin(omega_radps_[static_cast<std::size_t>(c * K + k)] * tau + phases_rad_[static_cast<std::size_t>(k)]);
    }
    u[c] = w * amplitude_[c] * sum;
  }
  return u;
}

}  // namespace servobench::controllers
