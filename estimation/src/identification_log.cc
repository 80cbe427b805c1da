// The rows and windows Identify() fits, taken from a flight log: the actuator
// signal, the airborne segments split into training and validation, and the
// priors and candidate parameters.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "identification_fit.h"

namespace servobench::estimation::internal {
namespace {

// The actuator signal to fit: the requested one, or under kAuto the first the log holds.
Result<ActuatorSignal> ChooseActuator(const FlightLog& log, ActuatorSignal requested) {
  ActuatorSignal actuator = requested;
  if (actuator == ActuatorSignal::kAuto) {
    actuator = log.columns.rotor_cmd  ? ActuatorSignal::kRotorCommand
               : log.columns.motor_u  ? ActuatorSignal::kMotorThrottle
               : log.columns.wrench_cmd ? ActuatorSignal::kWrenchCommand
                                        : ActuatorSignal::kAuto;
    if (actuator == ActuatorSignal::kAuto)
      return Error(
          "flight log has no actuator signal: need rotor0_cmd_n..rotor3_cmd_n, motor0_u..motor3_u, or thrust_cmd_n + "
          "tau_x_cmd_nm, tau_y_cmd_nm, tau_z_cmd_nm");
  }
  const bool have = actuator == ActuatorSignal::kRotorCommand    ? log.columns.rotor_cmd
                    : actuator == ActuatorSignal::kMotorThrottle ? log.columns.motor_u
                                                                 : log.columns.wrench_cmd;
  if (!have) return Error("flight log: the requested actuator signal " + std::string(ToString(actuator)) + " is not in the log");
  return actuator;
}

double Duration(const FlightLog& log) {
  const auto& s = log.samples;
  return s.size() >= 2 ? s.back().t_s - s.front().t_s : 0.0;
}

Status CheckLength(const FlightLog& log, const IdentificationOptions& options) {
  const std::size_t n = log.samples.size();
  const double duration = Duration(log);
  const double min_duration = options.burn_in_s + 2.0;
  if (n < 50 || duration < min_duration) {
    std::ostringstream os;
    os << "flight log too short: " << n << " rows over " << duration << " s; need >= 50 rows and >= "
       << min_duration << " s (burn-in " << options.burn_in_s << " s + 2 s)";
    return Error(os.str());
  }
  return {};
}

// Fills d's times and rotor commands (the wrench through the inverse
// allocation); per row the sum of its commands, or an error naming the first bad row.
Result<std::vector<double>> LoadCommands(const FlightLog& log, ActuatorSignal actuator, const IdentificationOptions& options,
                            Data& d) {
  const auto& s = log.samples;
  const std::size_t n = s.size();
  d.mass_kg = options.mass_kg;
  d.p_B = RotorPositions(options.geometry);
  d.sigma = RotorYawWeights(options.geometry);  // per-rotor c_i: their ratios fixed, c fitted
  d.quadratic = actuator == ActuatorSignal::kMotorThrottle;
  d.use_drag = options.estimate_linear_drag && log.columns.velocity;
  d.t.resize(n);
  for (auto& u : d.u) u.resize(n);
  const Eigen::Matrix4d A_inv = Allocation(options.geometry).inverse();
  std::vector<double> row_sum(n);
  for (std::size_t k = 0; k < n; ++k) {
    const FlightLogSample& x = s[k];
    d.t[k] = x.t_s;
    if (k > 0 && !(x.t_s > s[k - 1].t_s)) return Error("flight log: row " + std::to_string(k) + ": t_s not increasing");
    Eigen::Vector4d u;
    if (actuator == ActuatorSignal::kRotorCommand) u = x.rotor_cmd_n;
    else if (actuator == ActuatorSignal::kMotorThrottle) u = x.motor_u;
    else u = A_inv * Eigen::Vector4d(x.tau_cmd_nm.x(), x.tau_cmd_nm.y(), x.tau_cmd_nm.z(), x.thrust_cmd_n);
    if (!u.allFinite() || !x.omega_B_radps.allFinite() || !x.specific_force_B_mps2.allFinite())
      return Error("flight log: row " + std::to_string(k) + " (t_s = " + Num(x.t_s) +
                   "): non-finite actuator, body rate or specific force");
    for (int i = 0; i < 4; ++i) d.u[i][k] = u[i];
    row_sum[k] = u.sum();
  }
  return row_sum;
}

bool InAny(const std::vector<TimeInterval>& intervals, double t) {
  return std::any_of(intervals.begin(), intervals.end(), [t](const TimeInterval& i) { return i.Contains(t); });
}

// The mean rotor command over the rows of the intervals (for the throttle prior).
double MeanCommand(const FlightLog& log, const std::vector<double>& row_sum, const std::vector<TimeInterval>& intervals) {
  double sum = 0.0;
  std::size_t rows = 0;
  for (std::size_t k = 0; k < row_sum.size(); ++k) {
    if (!InAny(intervals, log.samples[k].t_s)) continue;
    sum += row_sum[k];
    ++rows;
  }
  return rows > 0 ? sum / (4.0 * static_cast<double>(rows)) : 0.0;
}

// Segment bounds by time: burn-in before t_fit, validation from t_split.
struct Segments {
  double t_fit = 0.0, t_split = 0.0;
};

// t_split: where (1 - validation_fraction) of the intervals' total time has passed.
Segments SegmentsOf(const FlightLog& log, const IdentificationOptions& options, const std::vector<TimeInterval>& intervals) {
  const double t0 = log.samples.front().t_s;
  double total = 0.0;
  for (const TimeInterval& i : intervals) total += i.end_s - i.start_s;
  double remaining = (1.0 - options.validation_fraction) * total;
  double t_split = intervals.back().end_s;
  for (const TimeInterval& i : intervals) {
    if (remaining <= i.end_s - i.start_s) {
      t_split = i.start_s + remaining;
      break;
    }
    remaining -= i.end_s - i.start_s;
  }
  return {t0 + options.burn_in_s, t_split};
}

// The translational rows after the burn-in, split into training and validation.
void CollectRows(const FlightLog& log, const Segments& seg, Data& d) {
  const auto& s = log.samples;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (s[k].t_s < seg.t_fit || !InAny(d.intervals, s[k].t_s)) continue;
    Data::Row row;
    row.k = static_cast<int>(k);
    row.f_meas = s[k].specific_force_B_mps2;
    if (d.use_drag && s[k].v_W_mps.allFinite()) row.drag_regressor = s[k].q_WB.normalized().inverse() * s[k].v_W_mps;
    (s[k].t_s < seg.t_split ? d.rows_train : d.rows_valid).push_back(row);
  }
}

// The window [a, b]: its mean angular acceleration and mean gyroscopic products.
Data::Window MakeWindow(const FlightLog& log, std::size_t a, std::size_t b) {
  const auto& s = log.samples;
  Data::Window w;
  w.a = static_cast<int>(a);
  w.b = static_cast<int>(b);
  const double span = s[b].t_s - s[a].t_s;
  w.w_dot = (s[b].omega_B_radps - s[a].omega_B_radps) / span;
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (std::size_t k = a; k < b; ++k) {
    auto prod = [](const Eigen::Vector3d& o) { return Eigen::Vector3d(o.y() * o.z(), o.z() * o.x(), o.x() * o.y()); };
    g += 0.5 * (prod(s[k].omega_B_radps) + prod(s[k + 1].omega_B_radps)) * (s[k + 1].t_s - s[k].t_s);
  }
  w.gyro = g / span;
  return w;
}

// The rotational windows of `window_rows` rows after the burn-in, each inside
// one interval; a window across the split is used for neither segment.
void CollectWindows(const FlightLog& log, const Segments& seg, int window_rows, Data& d) {
  const auto& s = log.samples;
  const std::size_t n = s.size();
  const auto nwin = static_cast<std::size_t>(window_rows);
  std::size_t first = 0;
  for (const TimeInterval& interval : d.intervals) {
    while (first < n && (s[first].t_s < seg.t_fit || s[first].t_s < interval.start_s)) ++first;
    for (std::size_t a = first; a + nwin < n && s[a + nwin].t_s <= interval.end_s; a += nwin + 1) {
      const Data::Window w = MakeWindow(log, a, a + nwin);
      if (s[a + nwin].t_s <= seg.t_split) d.win_train.push_back(w);
      else if (s[a].t_s >= seg.t_split) d.win_valid.push_back(w);
    }
  }
}

// Rows and windows of both segments; an error when training has too few.
Status CollectSegments(const FlightLog& log, const IdentificationOptions& options, Data& d) {
  const Segments seg = SegmentsOf(log, options, d.intervals);
  CollectRows(log, seg, d);
  CollectWindows(log, seg, options.window_rows, d);
  if (d.rows_train.size() < 20 || d.win_train.size() < 10) {
    return Error("flight log too short after the burn-in: " + std::to_string(d.rows_train.size()) +
                 " training rows and " + std::to_string(d.win_train.size()) +
                 " rotational windows, need >= 20 and >= 10");
  }
  for (auto* set : {&d.win_train, &d.win_valid}) {
    for (auto& w : *set) {
      w.index = static_cast<int>(d.all_windows.size());
      d.all_windows.push_back(w);
    }
  }
  return {};
}

// Priors and scales. Throttle: thrust = offset + scale (u - u0) + quad (u - u0)^2,
// starting from the hover thrust at the mean throttle and a line through the origin.
Status SetPriors(Fit& fit, double mean_u) {
  const IdentificationOptions& options = fit.options;
  const Data& d = fit.d;
  auto& prior = fit.prior;
  auto& scale = fit.scale;
  const double hover_per_rotor = options.mass_kg * kGravity / 4.0;
  if (d.quadratic) {
    if (!(mean_u > 0.0)) return Error("flight log: motor<i>_u: mean throttle must be > 0, got " + Num(mean_u));
    fit.d.u_center = mean_u;
    fit.result.throttle_center = mean_u;
  }
  prior[Idx(ParameterId::kThrustScale)] = d.quadratic ? hover_per_rotor / mean_u : options.prior_thrust_scale;
  prior[Idx(ParameterId::kThrustOffset)] = d.quadratic ? hover_per_rotor : options.prior_thrust_offset_n;
  prior[Idx(ParameterId::kThrustQuad)] = 0.0;
  prior[Idx(ParameterId::kTimeConstant)] = std::max(options.prior_time_constant_s, kMinTimeConstant);
  prior[Idx(ParameterId::kLinearDrag)] = options.prior_linear_drag_ns_per_m;
  for (int i = 0; i < 3; ++i) prior[Idx(ParameterId::kInertiaX) + i] = options.prior_inertia_kgm2[i];
  prior[Idx(ParameterId::kYawMomentPerThrust)] = options.geometry.yaw_moment_per_thrust_m;
  scale = prior;
  scale[Idx(ParameterId::kThrustScale)] = std::abs(prior[Idx(ParameterId::kThrustScale)]);
  scale[Idx(ParameterId::kThrustOffset)] = hover_per_rotor;
  scale[Idx(ParameterId::kThrustQuad)] = d.quadratic && mean_u > 0 ? hover_per_rotor / (mean_u * mean_u) : hover_per_rotor;
  scale[Idx(ParameterId::kTimeConstant)] = std::max(prior[Idx(ParameterId::kTimeConstant)], 0.01);
  scale[Idx(ParameterId::kLinearDrag)] = 0.1 * options.mass_kg;
  return {};
}

// Which parameters are candidates (with a note for those that are not), the
// bounds of the positive ones; the values start at the priors, every candidate free.
void SetCandidates(Fit& fit) {
  const IdentificationOptions& options = fit.options;
  auto& candidate = fit.candidate;
  auto& notes = fit.notes;
  candidate.fill(true);
  candidate[Idx(ParameterId::kThrustQuad)] = fit.d.quadratic;
  candidate[Idx(ParameterId::kTimeConstant)] = options.estimate_time_constant;
  candidate[Idx(ParameterId::kLinearDrag)] = fit.d.use_drag;
  candidate[Idx(ParameterId::kYawMomentPerThrust)] = options.estimate_yaw_moment;
  if (!candidate[Idx(ParameterId::kTimeConstant)]) notes[Idx(ParameterId::kTimeConstant)] = "not estimated (option)";
  if (!candidate[Idx(ParameterId::kLinearDrag)])
    notes[Idx(ParameterId::kLinearDrag)] =
        options.estimate_linear_drag ? "not estimated: no velocity columns in the log" : "not estimated (option)";
  if (!candidate[Idx(ParameterId::kYawMomentPerThrust)])
    notes[Idx(ParameterId::kYawMomentPerThrust)] = "not estimated (option): geometry value";
  if (!candidate[Idx(ParameterId::kThrustQuad)]) notes[Idx(ParameterId::kThrustQuad)] = "not estimated: linear mapping";

  for (ParameterId id : {ParameterId::kThrustScale, ParameterId::kTimeConstant, ParameterId::kInertiaX,
                         ParameterId::kInertiaY, ParameterId::kInertiaZ, ParameterId::kYawMomentPerThrust}) {
    fit.positive[Idx(id)] = true;
    fit.lower[Idx(id)] = id == ParameterId::kTimeConstant ? kMinTimeConstant : 1e-3 * fit.scale[Idx(id)];
  }
  fit.value = fit.prior;
  fit.free = candidate;
}

// Everything before the first solve; an error for Identify's kInvalidInput.

}  // namespace

Status Prepare(const FlightLog& log, Fit& fit) {
  const IdentificationOptions& options = fit.options;
  if (Status err = options.Validate(); !err) return Error("options." + err.error().message);
  const Result<ActuatorSignal> actuator = ChooseActuator(log, options.actuator);
  if (!actuator) return actuator.error();
  fit.result.actuator = *actuator;
  if (Status length = CheckLength(log, options); !length) return length;
  const Result<std::vector<double>> row_sum = LoadCommands(log, *actuator, options, fit.d);
  if (!row_sum) return row_sum.error();
  Result<FlightIntervals> intervals = SelectFlightIntervals(log, *row_sum, options.interval);
  if (!intervals) return intervals.error();
  fit.result.intervals = *intervals;
  fit.d.intervals = intervals->intervals;
  if (Status segments = CollectSegments(log, options, fit.d); !segments) return segments;
  const double mean_u = MeanCommand(log, *row_sum, fit.d.intervals);
  if (Status priors = SetPriors(fit, mean_u); !priors) return priors;
  SetCandidates(fit);
  return {};
}

}  // namespace servobench::estimation::internal
