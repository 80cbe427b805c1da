// Multisine excitation for identification flights: a small,
// known signal added to the commanded wrench so that a recorded flight
// excites what identification must estimate (inertia from the torques,
// thrust scale vs offset from a varying total thrust, the rotor lag from
// the higher frequencies).
//
//   u_e,c(t) = w(t) sum_{k=1}^{K} a_c sin(2 pi f_{c,k} (t - t_0) + phi_k),   c = tau_x, tau_y, tau_z, nu_z
//   phi_k = -pi k (k - 1) / K                                   (Schroeder 1970, low crest factor)
//   a_c = rms_c sqrt(2 / K)                                     (so the channel's RMS is rms_c)
//   f_{c,k}: the 4K lines of a uniform grid over [min_frequency_hz, max_frequency_hz],
//            line j belongs to channel j mod 4
// so the four channels never share a frequency and are uncorrelated over
// windows of a few periods of the grid spacing: identification can tell
// the axes apart although all four are excited at once. w(t) is 1 inside
// [start_s, end_s] and fades in and out with a raised cosine over ramp_s at
// both ends (no step into the rotors), 0 outside.
//
// Not in the paper (Sec. IV-B identifies nothing); a standard choice for
// closed-loop identification: the excitation enters at the plant input,
// and the logged commands include it (the episode runner adds it to the
// controller's wrench before the mixer), so the identification sees the
// inputs the rotors actually got.
//
// Evaluate() is allocation-free; the options are validated by Create().
#pragma once

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "servobench/common/result.h"

namespace servobench::controllers {

struct ExcitationOptions {
  Eigen::Vector3d torque_rms_nm = Eigen::Vector3d::Zero();  // RMS of tau_x, tau_y, tau_z excitation (N m), >= 0
  double thrust_rms_n = 0.0;                                // RMS of the total-thrust excitation (N), >= 0
  double min_frequency_hz = 0.2;                            // lowest line, > 0
  double max_frequency_hz = 8.0;                            // highest line, <= control rate / 4
  int components = 6;                                       // K, sines per channel, [1, 64]
  double start_s = 0.0;                                     // >= 0
  double end_s = std::numeric_limits<double>::infinity();   // > start_s (infinity: to the end)
  double ramp_s = 1.0;                                      // fade in/out, >= 0, 2 ramp_s <= end_s - start_s

  // ok when valid, else the Error "excitation.field: reason, got value". The
  // control period bounds max_frequency_hz (a quarter of the control rate:
  // at least four samples per period of the fastest line).
  [[nodiscard]] Status Validate(double control_period_s) const;
};

class Multisine {
 public:
  // Fails on invalid options (the Error names the field).
  static Result<std::unique_ptr<Multisine>> Create(const ExcitationOptions& options, double control_period_s);

  // [tau_x, tau_y, tau_z (N m), nu_z (N)] at time t_s. Allocation-free.
  [[nodiscard]] Eigen::Vector4d Evaluate(double t_s) const;
  // The window w(t) in [0, 1].
  [[nodiscard]] double Window(double t_s) const;

  // Frequency (Hz) and phase (rad) of component k of channel c (for tests and reports).
  [[nodiscard]] double frequency_hz(int channel, int k) const;
  [[nodiscard]] double phase_rad(int k) const { return phases_rad_[static_cast<std::size_t>(k)]; }
  [[nodiscard]] double amplitude(int channel) const { return amplitude_[channel]; }
  [[nodiscard]] const ExcitationOptions& options() const { return options_; }

 private:
  Multisine() = default;
  ExcitationOptions options_;
  Eigen::Vector4d amplitude_ = Eigen::Vector4d::Zero();  // a_c per sine
  std::vector<double> omega_radps_;                      // 4K, channel-major: [c * K + k]
  std::vector<double> phases_rad_;                       // K
};

}  // namespace servobench::controllers
