// Identification of a quadrotor's thrust mapping, diagonal inertia and (where
// the data allow it) yaw moment coefficient, rotor time constant and linear
// drag from a flight log (flight_log.h), with Ceres.
//
// Model (the simulator's truth, physics/rotor.h + vehicle.h; the paper's (6a), (6c)):
//   rotor i:  target   g_i(k) = scale u_i(k) + offset                (u: rotor command, N)
//             or, for normalised throttle logs (motor<i>_u), centred at the mean throttle u0
//             so that the three coefficients are nearly uncorrelated:
//                      g_i(k) = offset + scale (u_i(k) - u0) + quad (u_i(k) - u0)^2
//             thrust   f_i(t) first-order lag towards g_i with time constant T,
//                      exact for a command held over [t_k, t_k+1):
//                      f_i(k+1) = g_i(k) + (f_i(k) - g_i(k)) a_k,  a_k = exp(-(t_k+1 - t_k) / T)
//   (6a) in the body frame, as the IMU measures it (specific force):
//             f_B(k) = [0, 0, sum_i f_i(k)] / m - (c_d / m) R_WB(k)^T v_W(k)
//   (6c)      M w_dot = tau - w x M w,   tau = sum_i [p_iy, -p_ix, c sigma_i] f_i
// Departure from the paper: (6a) gets the linear drag -c_d v_W of the
// simulator (paper_real has 0.1 N s/m), and (6c) the rotor lag.
//
// Timing convention (server/engine/src/episode.cc): a command logged in row k acts
// during [t_k, t_k+1); the specific force of row k is measured at t_k, i.e. the
// result of the commands of rows < k. Rotor states start at the steady state of
// the first command; the first `burn_in_s` are not fitted (the unknown initial
// rotor state has died out by then for T << burn_in_s).
//
// Residuals (equation error, weighted by a per-channel noise level and a
// Huber loss):
//   translational, every row k after the burn-in: measured f_B(k) - model (6a).
//     The x, y rows carry only drag and are used only when drag is estimated.
//   rotational, on windows of n rows (options.window_rows, default 5 = 50 ms):
//     (w(k+n) - w(k)) / (t_k+n - t_k) - mean over the window of M^-1 (tau - w x M w).
//     This is a boxcar smoothing differentiator applied consistently: the
//     difference quotient IS the window mean of w_dot, and the torque side is
//     averaged over exactly the same interval (the rotor thrust integrated
//     analytically under the lag, the gyroscopic term by the trapezoid rule),
//     so the filter introduces no bias or delay. Windows are disjoint and do
//     not share end rows (one row is skipped between windows), so with white
//     gyro noise their residuals are independent and the covariance holds.
//     Chosen over an output-error (simulation) formulation because it is
//     linear in M^-1 tau, needs no integration inside the solver, and is fast.
// Noise: the residual levels sigma of the six channels (f_x, f_y, f_z,
// w_dot_x, w_dot_y, w_dot_z) are estimated from a first unweighted fit (1.4826
// x median absolute residual) and become the weights of the final fit, so the
// covariance (J^T J)^-1 of ceres::Covariance is in parameter units. The
// levels come from a second, weighted fit with T free (a wrong prior T would
// inflate them). The covariance is then multiplied by the largest AR(1)
// variance factor (1 + rho) / (1 - rho) over the channels, rho the lag-1
// autocorrelation of a channel's residuals: white noise gives 1, while
// residuals dominated by unmodelled dynamics (a noise-free log, saturation,
// aerodynamics) are correlated and would otherwise make the covariance far too
// confident. This correction is approximate and conservative.
//
// What identifies what (and what not):
//   - from the specific force alone: only the total thrust mapping relative to
//     the (given) mass. scale vs offset separate only if the total thrust
//     command varies (climbs, sinks, attitude changes); in hover they are
//     collinear. T needs fast thrust changes. Drag needs velocity and the
//     velocity column.
//   - from the body rates: M_x / scale and M_y / scale from roll / pitch
//     torques, so inertia needs the scale (from (6a)) and roll/pitch excitation.
//   - yaw: c and M_z appear only as c scale / M_z, unless the gyroscopic terms
//     (M_x - M_z) w_x w_z in pitch or (M_z - M_y) w_y w_z in roll are excited.
//     So M_z is identified with c fixed at the geometry value, and c is freed
//     only when the Jacobian says it can be told apart.
//   - the offset cancels in roll and pitch (sum_i p_i = 0 for x and + layouts).
// Identifiability test: at the fitted point the Fisher information F = J^T J
// of the weighted residuals is normalised by each parameter's scale
// (IdentifiedParameter::scale). A parameter is identifiable when its relative
// standard deviation <= max_relative_std (std / |value| for the positive
// parameters scale, T, M, c, so that an estimate run off towards zero cannot
// look precise; std / scale for offset, quad and drag), it is not at its lower
// bound, and F is numerically regular (condition <= max_condition). Otherwise the parameter most involved
// in the weakest direction (largest component of F's smallest eigenvector; on
// near ties the most expendable one, in the order quad, offset, c, T, drag,
// M_z, M_y, M_x, scale) is fixed at its prior and the fit repeated. A fixed
// parameter is reported "not identifiable" with its prior value and no std.
//
// Fit gate: when the fitted model explains the training part worse than
// min_r2 (R^2 of the specific force; of the angular acceleration for the
// inertia), the affected parameters are withdrawn (not identifiable, prior).
//
// Validation: the last `validation_fraction` of the log (by time) is held out;
// its RMS residual and R^2 = 1 - SS_res / SS_tot are reported for the specific
// force (all used components) and the angular acceleration (window means).
//
// Limits: the rotor clamps (min/max thrust) are not modelled, so saturated
// stretches bias the fit; one mapping for all four rotors; diagonal inertia;
// an actuator given only as wrench commands is turned into rotor commands with
// the known geometry (mixer clamps unknown).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "servobench/common/result.h"
#include "servobench/common/rotor_geometry.h"
#include "servobench/estimation/flight_intervals.h"
#include "servobench/estimation/flight_log.h"

namespace servobench::estimation {

// The known rotor geometry: servobench/common/rotor_geometry.h, the one
// definition physics/ and the scenario reader use as well (kX, kPlus:
// symmetric frames of arm_length_m; kList: four rotors anywhere, e.g. an
// asymmetric Iris-type frame or what a PX4 log's CA_ROTOR* parameters give).
// RotorPositions, RotorSpinSigns and Allocation come from there too.
using RotorLayout = servobench::RotorLayout;
using RotorGeometry = servobench::RotorGeometry;
using servobench::Allocation;
using servobench::RotorPositions;
using servobench::RotorSpinSigns;

// Which actuator signal drives the rotor model.
enum class ActuatorSignal {
  kAuto,         // rotor<i>_cmd_n if present, else motor<i>_u, else the wrench commands
  kRotorCommand, // rotor<i>_cmd_n (N): thrust = scale cmd + offset
  kMotorThrottle,// motor<i>_u (normalised): thrust = offset + scale (u - u0) + quad (u - u0)^2 (N)
  kWrenchCommand // thrust_cmd_n + tau_*_cmd_nm, turned into rotor commands with Allocation()^-1
};

enum class ParameterId : int {
  kThrustScale = 0,   // N per N (rotor command) or N per unit throttle
  kThrustOffset,      // N per rotor
  kThrustQuad,        // N per unit throttle^2 (throttle logs only)
  kTimeConstant,      // s
  kLinearDrag,        // N s / m
  kInertiaX,          // kg m^2
  kInertiaY,
  kInertiaZ,
  kYawMomentPerThrust // m
};
inline constexpr int kNumParameters = 9;
[[nodiscard]] std::string_view ToString(ParameterId id);  // "thrust_scale", "inertia_x_kgm2", ...

struct IdentificationOptions {
  double mass_kg = 0.0;  // required, known (weighed)
  RotorGeometry geometry;
  ActuatorSignal actuator = ActuatorSignal::kAuto;

  // Priors: the start of the fit and the value kept when not identifiable.
  double prior_thrust_scale = 1.0;  // rotor commands; throttle logs start from m g / (4 mean u)
  double prior_thrust_offset_n = 0.0;  // rotor commands; throttle logs start from m g / 4 at u0
  double prior_time_constant_s = 0.02;
  double prior_linear_drag_ns_per_m = 0.0;
  Eigen::Vector3d prior_inertia_kgm2{0.04, 0.04, 0.1};  // the paper's Sec. IV-B guess

  // Which parameters may be estimated at all (the test decides the rest).
  bool estimate_time_constant = true;
  bool estimate_linear_drag = true;         // needs the velocity columns
  bool estimate_yaw_moment = true;

  // Which parts of the log are fitted: the airborne ones (flight_intervals.h).
  // The rotor lag runs through the whole log; residual rows and rotational
  // windows come only from the intervals (a window never spans two), the
  // burn-in counts from the log's start, and validation is the last
  // validation_fraction of the intervals' total time.
  IntervalOptions interval;

  int window_rows = 5;               // rotational window n (rows)
  double burn_in_s = 0.3;
  double validation_fraction = 0.2;  // last part of the log held out, in [0, 0.5]
  double huber_sigmas = 3.0;         // Huber threshold in units of the channel sigma
  double max_relative_std = 0.05;    // identifiability: std <= 5% of the parameter's scale
  double max_condition = 1e10;       // of the normalised information matrix
  int max_iterations = 50;           // per Ceres solve
  // Fit gate: below this training R^2 of the specific force (of the angular
  // acceleration) every parameter (the inertia and c) is withdrawn as not
  // identifiable: a model that explains the log worse than its mean yields
  // precise but meaningless numbers (e.g. a log with ground contact). Not
  // higher by default: an unexcited (hover) log has R^2 near 0 with a sound model.
  double min_r2 = 0.0;

  [[nodiscard]] Status Validate() const;
};

struct IdentifiedParameter {
  ParameterId id = ParameterId::kThrustScale;
  double value = 0.0;
  double std = 0.0;          // 0 when not identifiable or not estimated
  double relative_std = 0.0; // what the identifiability test compared (see above)
  double prior = 0.0;
  double scale = 1.0;        // what "relative" means in the identifiability test
  bool estimated = false;    // a candidate for this log (signal present, option on)
  bool identifiable = false; // estimated and passed the test; else value == prior
  std::string note;          // why not identifiable, or what an estimate is conditional on
};

struct FitQuality {
  double start_s = 0.0, end_s = 0.0;   // time span of the segment
  int rows = 0;                        // translational residual rows
  int windows = 0;                     // rotational windows
  double rms_specific_force_mps2 = 0.0;
  double r2_specific_force = 0.0;
  double rms_angular_accel_radps2 = 0.0;
  double r2_angular_accel = 0.0;
};

struct IdentificationResult {
  // kModelMismatch: the fit explains the log worse than options.min_r2 (every
  // parameter withdrawn); kNoExcitation: nothing is identifiable.
  enum class Status { kConverged, kNoConvergence, kInvalidInput, kNoExcitation, kModelMismatch };
  Status status = Status::kInvalidInput;
  std::string message;  // the error for kInvalidInput / kNoExcitation, a summary otherwise
  ActuatorSignal actuator = ActuatorSignal::kRotorCommand;  // the one used
  double throttle_center = 0.0;  // u0 of the throttle mapping (kMotorThrottle), else 0
  std::array<IdentifiedParameter, kNumParameters> parameters{};
  // Residual levels used as weights: f_xyz (m/s^2), w_dot_xyz (rad/s^2).
  Eigen::Matrix<double, 6, 1> channel_sigma = Eigen::Matrix<double, 6, 1>::Zero();
  double covariance_inflation = 1.0;       // the AR(1) factor applied to the covariance
  Eigen::MatrixXd covariance;              // of the identifiable parameters, in `covariance_ids` order
  std::vector<ParameterId> covariance_ids;
  double condition = 0.0;                  // of the final normalised information matrix
  FitQuality training, validation;
  FlightIntervals intervals;               // the parts of the log that were fitted
  int solves = 0, iterations = 0;
  double solve_time_s = 0.0;               // wall time of Identify()

  [[nodiscard]] const IdentifiedParameter& at(ParameterId id) const {
    return parameters[static_cast<std::size_t>(id)];
  }
  [[nodiscard]] bool ok() const { return status == Status::kConverged || status == Status::kNoConvergence; }
};
[[nodiscard]] std::string_view ToString(IdentificationResult::Status status);
[[nodiscard]] std::string_view ToString(ActuatorSignal signal);

// Never throws on bad data: too-short logs, missing signals, non-finite values
// and logs that excite nothing are a status with a message naming the cause.
[[nodiscard]] IdentificationResult Identify(const FlightLog& log, const IdentificationOptions& options);

// --- exposed for tests ------------------------------------------------------
// The rotor lag applied to one command sequence u(k) of `times_s` (size N):
// y(k) = thrust state at t_k for a unit-gain target phi(u) = u, and its exact
// derivative dy/dT, and z(k) = mean of the thrust over [t_k, t_k+1) with dz/dT.
struct LagResponse {
  std::vector<double> y, dy_dT, z, dz_dT;
};
[[nodiscard]] LagResponse LagFilter(const std::vector<double>& times_s, const std::vector<double>& target,
                                    double time_constant_s);

}  // namespace servobench::estimation
