#include "servobench/estimation/identification.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>

#include <Eigen/Dense>
#include <ceres/ceres.h>

#include "servobench/common/result.h"

namespace servobench::estimation {
namespace {

constexpr int kP = kNumParameters;
constexpr double kGravity = 9.81;
constexpr double kMinTimeConstant = 1e-4;

int Idx(ParameterId id) { return static_cast<int>(id); }

// Expendability: on a failed identifiability test the first of these that
// fails is fixed at its prior (header).
constexpr std::array<ParameterId, kP> kExpendable = {
    ParameterId::kThrustQuad,  ParameterId::kThrustOffset, ParameterId::kYawMomentPerThrust,
    ParameterId::kTimeConstant, ParameterId::kLinearDrag,  ParameterId::kInertiaZ,
    ParameterId::kInertiaY,    ParameterId::kInertiaX,     ParameterId::kThrustScale};

// Basis of the rotor target g = sum_b theta_b phi_b(u): b = 0 -> u (scale),
// 1 -> 1 (offset), 2 -> u^2 (quad).
constexpr int kBases = 3;

// Everything the residuals read, precomputed from the log; the T-dependent
// part is refreshed by the evaluation callback.
struct Data {
  double mass_kg = 0.0;
  std::vector<double> t;                      // row times
  std::array<std::vector<double>, 4> u;       // per rotor command
  std::array<Eigen::Vector3d, 4> p_B;         // rotor positions
  std::array<double, 4> sigma{};              // yaw weights sigma_i c_i / c (spin signs when c_i = c)
  bool quadratic = false;
  double u_center = 0.0;                      // throttle logs: the basis is centred here
  bool use_drag = false;
  std::vector<TimeInterval> intervals;        // the fitted parts of the log

  // Translational rows.
  struct Row {
    int k = 0;
    Eigen::Vector3d f_meas = Eigen::Vector3d::Zero();
    Eigen::Vector3d drag_regressor = Eigen::Vector3d::Zero();  // R^T v (0 if unknown)
  };
  std::vector<Row> rows_train, rows_valid;

  // Rotational windows [a, b].
  struct Window {
    int a = 0, b = 0;
    Eigen::Vector3d w_dot = Eigen::Vector3d::Zero();  // (w_b - w_a) / (t_b - t_a)
    Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // window means of w_y w_z, w_z w_x, w_x w_y
    int index = 0;                                    // into the cache
  };
  std::vector<Window> win_train, win_valid;

  // Cache at time constant cache_T.
  double cache_T = -1.0;
  // S[b][k] = sum_i lagged phi_b(u_i)(k) and d/dT.
  std::array<std::vector<double>, kBases> S, dS;
  // G[b][axis][window] = window mean of sum_i a_axis,i z_ib (axis 2: sigma_i instead of c sigma_i).
  std::array<std::array<std::vector<double>, 3>, kBases> G, dG;
  std::vector<Window> all_windows;  // train then valid, `index` refers to it
};

double Phi(int b, double u, double center) {
  const double x = u - center;
  return b == 0 ? x : (b == 1 ? 1.0 : x * x);
}

void RefreshCache(Data& d, double T) {
  if (T == d.cache_T) return;
  d.cache_T = T;
  const std::size_t n = d.t.size();
  const std::size_t nw = d.all_windows.size();
  std::vector<double> target(n);
  for (int b = 0; b < kBases; ++b) {
    d.S[b].assign(n, 0.0);
    d.dS[b].assign(n, 0.0);
    for (int axis = 0; axis < 3; ++axis) {
      d.G[b][axis].assign(nw, 0.0);
      d.dG[b][axis].assign(nw, 0.0);
    }
    if (b == 2 && !d.quadratic) continue;
    for (int i = 0; i < 4; ++i) {
      const std::array<double, 3> a = {d.p_B[i].y(), -d.p_B[i].x(), d.sigma[i]};
      LagResponse r;
      if (b == 1) {  // constant target: the lag keeps it constant
        r.y.assign(n, 1.0);
        r.z.assign(n, 1.0);
        r.dy_dT.assign(n, 0.0);
        r.dz_dT.assign(n, 0.0);
      } else {
        for (std::size_t k = 0; k < n; ++k) target[k] = Phi(b, d.u[i][k], d.u_center);
        r = LagFilter(d.t, target, T);
      }
      for (std::size_t k = 0; k < n; ++k) {
        d.S[b][k] += r.y[k];
        d.dS[b][k] += r.dy_dT[k];
      }
      for (std::size_t w = 0; w < nw; ++w) {
        const auto& win = d.all_windows[w];
        double mz = 0.0, mdz = 0.0;
        for (int k = win.a; k < win.b; ++k) {
          const double dt = d.t[k + 1] - d.t[k];
          mz += r.z[k] * dt;
          mdz += r.dz_dT[k] * dt;
        }
        const double span = d.t[win.b] - d.t[win.a];
        for (int axis = 0; axis < 3; ++axis) {
          d.G[b][axis][w] += a[axis] * mz / span;
          d.dG[b][axis][w] += a[axis] * mdz / span;
        }
      }
    }
  }
}

class Cache : public ceres::EvaluationCallback {
 public:
  Cache(Data* data, const double* T) : data_(data), T_(T) {}
  void PrepareForEvaluation(bool, bool) override { RefreshCache(*data_, *T_); }

 private:
  Data* data_;
  const double* T_;
};

// Linearisation at the cache point: exact value and exact first derivative
// in T (the cache is at the current T when Ceres evaluates).
template <typename J>
J AtT(double value, double derivative, const J& T, double T0) {
  return value + derivative * (T - T0);
}

// (6a): weighted specific-force residual of row `row` (3 components, or 1: z).
template <int kResiduals>
struct TranslationalResidual {
  const Data* d;
  const Data::Row* row;
  Eigen::Vector3d inv_sigma;

  template <typename J>
  bool operator()(const J* scale, const J* offset, const J* quad, const J* T, const J* drag, J* r) const {
    const int k = row->k;
    const J thrust = scale[0] * AtT(d->S[0][k], d->dS[0][k], T[0], d->cache_T) +
                     offset[0] * AtT(d->S[1][k], d->dS[1][k], T[0], d->cache_T) +
                     quad[0] * AtT(d->S[2][k], d->dS[2][k], T[0], d->cache_T);
    const J inv_m = J(1.0 / d->mass_kg);
    const J fz = thrust * inv_m - drag[0] * inv_m * row->drag_regressor.z();
    if constexpr (kResiduals == 1) {
      r[0] = (row->f_meas.z() - fz) * inv_sigma.z();
    } else {
      r[0] = (row->f_meas.x() + drag[0] * inv_m * row->drag_regressor.x()) * inv_sigma.x();
      r[1] = (row->f_meas.y() + drag[0] * inv_m * row->drag_regressor.y()) * inv_sigma.y();
      r[2] = (row->f_meas.z() - fz) * inv_sigma.z();
    }
    return true;
  }
};

// (6c): weighted angular-acceleration residual of one window.
struct RotationalResidual {
  const Data* d;
  const Data::Window* win;
  Eigen::Vector3d inv_sigma;

  template <typename J>
  bool operator()(const J* scale, const J* offset, const J* quad, const J* T, const J* Jx, const J* Jy,
                  const J* Jz, const J* c, J* r) const {
    const int w = win->index;
    J tau[3];
    for (int axis = 0; axis < 3; ++axis) {
      tau[axis] = scale[0] * AtT(d->G[0][axis][w], d->dG[0][axis][w], T[0], d->cache_T) +
                  offset[0] * AtT(d->G[1][axis][w], d->dG[1][axis][w], T[0], d->cache_T) +
                  quad[0] * AtT(d->G[2][axis][w], d->dG[2][axis][w], T[0], d->cache_T);
    }
    tau[2] = tau[2] * c[0];
    const Eigen::Vector3d& g = win->gyro;
    r[0] = (win->w_dot.x() - (tau[0] + (Jy[0] - Jz[0]) * g.x()) / Jx[0]) * inv_sigma.x();
    r[1] = (win->w_dot.y() - (tau[1] + (Jz[0] - Jx[0]) * g.y()) / Jy[0]) * inv_sigma.y();
    r[2] = (win->w_dot.z() - (tau[2] + (Jx[0] - Jy[0]) * g.z()) / Jz[0]) * inv_sigma.z();
    return true;
  }
};

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Residuals in physical units (unit weights) over a set of rows / windows.
struct Residuals {
  std::vector<Eigen::Vector3d> f, f_meas;   // per row
  std::vector<Eigen::Vector3d> w, w_meas;   // per window
};

Residuals Evaluate(const Data& d, const std::vector<Data::Row>& rows, const std::vector<Data::Window>& wins,
                   const std::array<double, kP>& v) {
  Residuals out;
  const Eigen::Vector3d one = Eigen::Vector3d::Ones();
  const double* p = v.data();
  for (const auto& row : rows) {
    TranslationalResidual<3> fn{&d, &row, one};
    Eigen::Vector3d r;
    fn(p + Idx(ParameterId::kThrustScale), p + Idx(ParameterId::kThrustOffset), p + Idx(ParameterId::kThrustQuad),
       p + Idx(ParameterId::kTimeConstant), p + Idx(ParameterId::kLinearDrag), r.data());
    out.f.push_back(r);
    out.f_meas.push_back(row.f_meas);
  }
  for (const auto& win : wins) {
    RotationalResidual fn{&d, &win, one};
    Eigen::Vector3d r;
    fn(p + Idx(ParameterId::kThrustScale), p + Idx(ParameterId::kThrustOffset), p + Idx(ParameterId::kThrustQuad),
       p + Idx(ParameterId::kTimeConstant), p + Idx(ParameterId::kInertiaX), p + Idx(ParameterId::kInertiaY),
       p + Idx(ParameterId::kInertiaZ), p + Idx(ParameterId::kYawMomentPerThrust), r.data());
    out.w.push_back(r);
    out.w_meas.push_back(win.w_dot);
  }
  return out;
}

double MadSigma(std::vector<double> x) {
  if (x.empty()) return 1.0;
  const auto mid = x.begin() + static_cast<std::ptrdiff_t>(x.size() / 2);
  std::nth_element(x.begin(), mid, x.end());
  return 1.4826 * *mid;
}

// (1 + rho) / (1 - rho) of component c's lag-1 autocorrelation, rho clamped to [0, 0.98].
double Ar1Inflation(const std::vector<Eigen::Vector3d>& r, int c) {
  if (r.size() < 3) return 1.0;
  double mean = 0.0;
  for (const auto& x : r) mean += x[c];
  mean /= static_cast<double>(r.size());
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    den += (r[i][c] - mean) * (r[i][c] - mean);
    if (i > 0) num += (r[i][c] - mean) * (r[i - 1][c] - mean);
  }
  const double rho = den > 0.0 ? std::clamp(num / den, 0.0, 0.98) : 0.0;
  return (1.0 + rho) / (1.0 - rho);
}

// RMS and R^2 over the components in `use`.
void Quality(const std::vector<Eigen::Vector3d>& res, const std::vector<Eigen::Vector3d>& meas,
             const std::array<bool, 3>& use, double& rms, double& r2) {
  double ss_res = 0.0, ss_tot = 0.0;
  int count = 0;
  for (int c = 0; c < 3; ++c) {
    if (!use[c] || meas.empty()) continue;
    double mean = 0.0;
    for (const auto& m : meas) mean += m[c];
    mean /= static_cast<double>(meas.size());
    for (std::size_t i = 0; i < meas.size(); ++i) {
      ss_res += res[i][c] * res[i][c];
      ss_tot += (meas[i][c] - mean) * (meas[i][c] - mean);
      ++count;
    }
  }
  rms = count > 0 ? std::sqrt(ss_res / count) : 0.0;
  r2 = ss_tot > 0.0 ? 1.0 - ss_res / ss_tot : 0.0;
}

}  // namespace

// --- names -------------------------------------------------------------------

std::string_view ToString(ParameterId id) {
  switch (id) {
    case ParameterId::kThrustScale: return "thrust_scale";
    case ParameterId::kThrustOffset: return "thrust_offset_n";
    case ParameterId::kThrustQuad: return "thrust_quad_n";
    case ParameterId::kTimeConstant: return "time_constant_s";
    case ParameterId::kLinearDrag: return "linear_drag_ns_per_m";
    case ParameterId::kInertiaX: return "inertia_x_kgm2";
    case ParameterId::kInertiaY: return "inertia_y_kgm2";
    case ParameterId::kInertiaZ: return "inertia_z_kgm2";
    case ParameterId::kYawMomentPerThrust: return "yaw_moment_per_thrust_m";
  }
  return "?";
}

std::string_view ToString(IdentificationResult::Status status) {
  switch (status) {
    case IdentificationResult::Status::kConverged: return "converged";
    case IdentificationResult::Status::kNoConvergence: return "no_convergence";
    case IdentificationResult::Status::kInvalidInput: return "invalid_input";
    case IdentificationResult::Status::kNoExcitation: return "no_excitation";
    case IdentificationResult::Status::kModelMismatch: return "model_mismatch";
  }
  return "?";
}

std::string_view ToString(ActuatorSignal signal) {
  switch (signal) {
    case ActuatorSignal::kAuto: return "auto";
    case ActuatorSignal::kRotorCommand: return "rotor_cmd_n";
    case ActuatorSignal::kMotorThrottle: return "motor_u";
    case ActuatorSignal::kWrenchCommand: return "wrench_cmd";
  }
  return "?";
}

std::optional<std::string> IdentificationOptions::Validate() const {
  std::ostringstream os;
  auto fail = [&](std::string_view field, std::string_view reason, double got) {
    os << field << ": " << reason << ", got " << got;
    return os.str();
  };
  if (!(mass_kg > 0.0) || !std::isfinite(mass_kg)) return fail("mass_kg", "must be > 0 (weigh the vehicle)", mass_kg);
  if (auto err = geometry.Validate()) return err;
  if (!(prior_thrust_scale > 0.0) || !std::isfinite(prior_thrust_scale))
    return fail("prior_thrust_scale", "must be > 0", prior_thrust_scale);
  if (!std::isfinite(prior_thrust_offset_n)) return fail("prior_thrust_offset_n", "must be finite", prior_thrust_offset_n);
  if (!(prior_time_constant_s >= 0.0) || !(prior_time_constant_s <= 1.0))
    return fail("prior_time_constant_s", "must be in [0, 1]", prior_time_constant_s);
  if (!(prior_linear_drag_ns_per_m >= 0.0) || !std::isfinite(prior_linear_drag_ns_per_m))
    return fail("prior_linear_drag_ns_per_m", "must be >= 0", prior_linear_drag_ns_per_m);
  for (int i = 0; i < 3; ++i) {
    if (!(prior_inertia_kgm2[i] > 0.0) || !std::isfinite(prior_inertia_kgm2[i]))
      return fail(i == 0 ? "prior_inertia_kgm2.x" : (i == 1 ? "prior_inertia_kgm2.y" : "prior_inertia_kgm2.z"),
                  "must be > 0", prior_inertia_kgm2[i]);
  }
  if (window_rows < 1 || window_rows > 100) return fail("window_rows", "must be in [1, 100]", window_rows);
  if (!(burn_in_s >= 0.0) || !std::isfinite(burn_in_s)) return fail("burn_in_s", "must be >= 0", burn_in_s);
  if (!(validation_fraction >= 0.0) || !(validation_fraction <= 0.5))
    return fail("validation_fraction", "must be in [0, 0.5]", validation_fraction);
  if (!(huber_sigmas > 0.0)) return fail("huber_sigmas", "must be > 0", huber_sigmas);
  if (!(max_relative_std > 0.0)) return fail("max_relative_std", "must be > 0", max_relative_std);
  if (!(max_condition > 1.0)) return fail("max_condition", "must be > 1", max_condition);
  if (max_iterations < 1) return fail("max_iterations", "must be >= 1", max_iterations);
  if (!(min_r2 <= 1.0)) return fail("min_r2", "must be <= 1", min_r2);
  return interval.Validate();
}

// --- the lag filter ------------------------------------------------------------

LagResponse LagFilter(const std::vector<double>& t, const std::vector<double>& g, double T) {
  const std::size_t n = t.size();
  LagResponse r;
  r.y.resize(n);
  r.dy_dT.resize(n);
  r.z.resize(n);
  r.dz_dT.resize(n);
  if (n == 0) return r;
  r.y[0] = g[0];
  r.dy_dT[0] = 0.0;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double dt = t[k + 1] - t[k];
    double a = 0.0, da = 0.0, m = 0.0, dm = 0.0;  // a = exp(-dt/T); m = T (1 - a) / dt
    if (T > 0.0) {
      a = std::exp(-dt / T);
      da = a * dt / (T * T);
      m = T * (1.0 - a) / dt;
      dm = (1.0 - a) / dt - a / T;
    }
    const double e = r.y[k] - g[k];
    r.y[k + 1] = g[k] + e * a;
    r.dy_dT[k + 1] = r.dy_dT[k] * a + e * da;
    r.z[k] = g[k] + e * m;
    r.dz_dT[k] = r.dy_dT[k] * m + e * dm;
  }
  r.z[n - 1] = r.y[n - 1];
  r.dz_dT[n - 1] = r.dy_dT[n - 1];
  return r;
}

// --- Identify ------------------------------------------------------------------

namespace {

// The state of one identification: the log's data, the parameter vectors and
// the Ceres problem of the latest solve (the cache points into `d` and
// `value`, so a Fit stays where it was made).
struct Fit {
  const IdentificationOptions& options;
  IdentificationResult& result;
  Data d;
  std::array<double, kP> prior{}, scale{};
  std::array<bool, kP> candidate{};
  std::array<std::string, kP> notes;
  std::array<bool, kP> positive{};  // must stay positive, with a lower bound
  std::array<double, kP> lower{};
  std::array<double, kP> value{};
  std::array<bool, kP> free{};
  Eigen::Vector3d inv_sigma_f = Eigen::Vector3d::Ones(), inv_sigma_w = Eigen::Vector3d::Ones();
  std::vector<ceres::ResidualBlockId> blocks;
  std::unique_ptr<ceres::Problem> problem;
  std::unique_ptr<Cache> cache;

  Fit(const IdentificationOptions& o, IdentificationResult& r) : options(o), result(r) {}
  Fit(const Fit&) = delete;
  Fit& operator=(const Fit&) = delete;

  [[nodiscard]] double T() const { return value[Idx(ParameterId::kTimeConstant)]; }
};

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
Status Prepare(const FlightLog& log, Fit& fit) {
  const IdentificationOptions& options = fit.options;
  if (auto err = options.Validate()) return Error("options." + *err);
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

// A new problem over the training residuals with the current weights (Huber
// loss when `robust`); fit.blocks lists its residual blocks.
void BuildProblem(Fit& fit, bool robust) {
  Data& d = fit.d;
  fit.cache = std::make_unique<Cache>(&d, &fit.value[Idx(ParameterId::kTimeConstant)]);
  ceres::Problem::Options po;
  po.evaluation_callback = fit.cache.get();
  fit.problem = std::make_unique<ceres::Problem>(po);
  ceres::Problem& problem = *fit.problem;
  fit.blocks.clear();
  double* v = fit.value.data();
  for (int p = 0; p < kP; ++p) problem.AddParameterBlock(v + p, 1);
  const double huber = fit.options.huber_sigmas;
  auto loss = [&]() -> ceres::LossFunction* { return robust ? new ceres::HuberLoss(huber) : nullptr; };
  for (const auto& row : d.rows_train) {
    ceres::CostFunction* cost;
    if (d.use_drag) {
      cost = new ceres::AutoDiffCostFunction<TranslationalResidual<3>, 3, 1, 1, 1, 1, 1>(
          new TranslationalResidual<3>{&d, &row, fit.inv_sigma_f});
    } else {
      cost = new ceres::AutoDiffCostFunction<TranslationalResidual<1>, 1, 1, 1, 1, 1, 1>(
          new TranslationalResidual<1>{&d, &row, fit.inv_sigma_f});
    }
    fit.blocks.push_back(problem.AddResidualBlock(cost, loss(), v + Idx(ParameterId::kThrustScale),
                                                  v + Idx(ParameterId::kThrustOffset), v + Idx(ParameterId::kThrustQuad),
                                                  v + Idx(ParameterId::kTimeConstant), v + Idx(ParameterId::kLinearDrag)));
  }
  for (const auto& win : d.win_train) {
    auto* cost = new ceres::AutoDiffCostFunction<RotationalResidual, 3, 1, 1, 1, 1, 1, 1, 1, 1>(
        new RotationalResidual{&d, &win, fit.inv_sigma_w});
    fit.blocks.push_back(problem.AddResidualBlock(
        cost, loss(), v + Idx(ParameterId::kThrustScale), v + Idx(ParameterId::kThrustOffset),
        v + Idx(ParameterId::kThrustQuad), v + Idx(ParameterId::kTimeConstant), v + Idx(ParameterId::kInertiaX),
        v + Idx(ParameterId::kInertiaY), v + Idx(ParameterId::kInertiaZ), v + Idx(ParameterId::kYawMomentPerThrust)));
  }
}

// Rebuilds the problem and solves it with the parameters of `free_now` free;
// whether Ceres converged.
bool Solve(Fit& fit, bool robust, const std::array<bool, kP>& free_now) {
  BuildProblem(fit, robust);
  ceres::Problem& problem = *fit.problem;
  double* v = fit.value.data();
  for (int p = 0; p < kP; ++p) {
    if (!free_now[p]) problem.SetParameterBlockConstant(v + p);
  }
  for (int p = 0; p < kP; ++p) {
    if (fit.positive[p]) problem.SetParameterLowerBound(v + p, 0, fit.lower[p]);
  }
  problem.SetParameterUpperBound(v + Idx(ParameterId::kTimeConstant), 0, 1.0);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = fit.options.max_iterations;
  so.num_threads = 1;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  ++fit.result.solves;
  fit.result.iterations += static_cast<int>(summary.iterations.size());
  return summary.termination_type == ceres::CONVERGENCE;
}

// The six channel levels (MAD of the unit-weight training residuals) and,
// when `inflate`, the covariance inflation; then the weights from the levels.
void UpdateChannelSigma(Fit& fit, bool inflate) {
  IdentificationResult& result = fit.result;
  const Residuals res = Evaluate(fit.d, fit.d.rows_train, fit.d.win_train, fit.value);
  for (int c = 0; c < 3; ++c) {
    std::vector<double> af, aw;
    for (const auto& r : res.f) af.push_back(std::abs(r[c]));
    for (const auto& r : res.w) aw.push_back(std::abs(r[c]));
    result.channel_sigma[c] = std::max(MadSigma(af), 1e-6);
    result.channel_sigma[3 + c] = std::max(MadSigma(aw), 1e-6);
    if (inflate) {
      // Residuals dominated by unmodelled dynamics are correlated in time,
      // and (J^T J)^-1 would then be far too confident: the covariance is
      // inflated by the largest AR(1) variance factor over the channels
      // that carry parameters (1 for white noise).
      if (c == 2 || fit.d.use_drag)
        result.covariance_inflation = std::max(result.covariance_inflation, Ar1Inflation(res.f, c));
      result.covariance_inflation = std::max(result.covariance_inflation, Ar1Inflation(res.w, c));
    }
  }
  fit.inv_sigma_f = result.channel_sigma.head<3>().cwiseInverse();
  fit.inv_sigma_w = result.channel_sigma.tail<3>().cwiseInverse();
}

// Stage 1, only for the noise levels of the six channels: (a) unit weights,
// no loss, c, T and quad at their priors; (b) weighted by (a)'s levels,
// robust, T and quad free (a wrong T would otherwise inflate the levels and
// with them every reported std); c stays at its prior (collinear with M_z).
void EstimateNoiseLevels(Fit& fit) {
  for (int pass = 0; pass < 2; ++pass) {
    std::array<bool, kP> stage1 = fit.free;
    stage1[Idx(ParameterId::kYawMomentPerThrust)] = false;
    if (pass == 0) {
      stage1[Idx(ParameterId::kTimeConstant)] = false;
      stage1[Idx(ParameterId::kThrustQuad)] = false;
    }
    Solve(fit, pass == 1, stage1);
    RefreshCache(fit.d, fit.T());
    UpdateChannelSigma(fit, pass == 1);
  }
}

std::vector<int> FreeIds(const std::array<bool, kP>& free) {
  std::vector<int> ids;
  for (int p = 0; p < kP; ++p)
    if (free[p]) ids.push_back(p);
  return ids;
}

// The information matrix J^T J of the (robustified) training residuals in
// the free parameters, normalised by their scales.
Eigen::MatrixXd NormalisedInformation(Fit& fit, const std::vector<int>& free_ids) {
  ceres::Problem::EvaluateOptions eo;
  for (int p : free_ids) eo.parameter_blocks.push_back(fit.value.data() + p);
  eo.residual_blocks = fit.blocks;
  eo.apply_loss_function = true;
  eo.num_threads = 1;
  ceres::CRSMatrix jac;
  fit.problem->Evaluate(eo, nullptr, nullptr, nullptr, &jac);
  const int m = static_cast<int>(free_ids.size());
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(m, m);
  for (int r = 0; r < jac.num_rows; ++r) {
    for (int i = jac.rows[r]; i < jac.rows[r + 1]; ++i) {
      for (int j = jac.rows[r]; j < jac.rows[r + 1]; ++j) {
        F(jac.cols[i], jac.cols[j]) += jac.values[i] * jac.values[j];
      }
    }
  }
  Eigen::VectorXd D(m);
  for (int i = 0; i < m; ++i) D[i] = fit.scale[free_ids[i]];
  return D.asDiagonal() * F * D.asDiagonal();
}

// The identifiability test of the free parameters (in free_ids order);
// sets result.condition. `any`: some parameter failed.
struct TestOutcome {
  std::vector<bool> fails;
  bool any = false;
};

TestOutcome TestIdentifiability(Fit& fit, const std::vector<int>& free_ids, const Eigen::MatrixXd& Fn) {
  IdentificationResult& result = fit.result;
  const int m = static_cast<int>(free_ids.size());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Fn);
  const double lmin = eig.eigenvalues()[0], lmax = eig.eigenvalues()[m - 1];
  result.condition = lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
  TestOutcome out;
  out.fails.assign(m, false);
  if (!(result.condition <= fit.options.max_condition)) {
    const Eigen::VectorXd v = eig.eigenvectors().col(0).cwiseAbs();
    for (int i = 0; i < m; ++i) out.fails[i] = v[i] >= 0.3 * v.maxCoeff();
    out.any = true;
    return out;
  }
  const Eigen::MatrixXd inv = Fn.inverse();
  for (int i = 0; i < m; ++i) {
    // Positive (scale-like) parameters: relative to the estimate itself,
    // so a value run off towards its bound cannot look precise.
    const int p = free_ids[i];
    double rel = std::sqrt(std::max(inv(i, i), 0.0) * result.covariance_inflation);
    if (fit.positive[p]) rel *= fit.scale[p] / std::max(std::abs(fit.value[p]), 1e-12);
    const bool at_bound = fit.positive[p] && fit.value[p] <= fit.lower[p] * (1.0 + 1e-6);
    if (!(rel <= fit.options.max_relative_std) || at_bound) {
      out.fails[i] = true;
      out.any = true;
    }
  }
  return out;
}

// Fixes the first expendable parameter that failed at its prior, with a note.
void FixFirstExpendable(Fit& fit, const std::vector<int>& free_ids, const std::vector<bool>& fails) {
  for (ParameterId id : kExpendable) {
    const int p = Idx(id);
    const auto it = std::find(free_ids.begin(), free_ids.end(), p);
    if (it == free_ids.end() || !fails[static_cast<std::size_t>(it - free_ids.begin())]) continue;
    fit.free[p] = false;
    fit.value[p] = fit.prior[p];
    std::ostringstream os;
    os << "not identifiable from this log (relative std > " << fit.options.max_relative_std
       << " or the information matrix is singular): kept the prior";
    fit.notes[p] = os.str();
    break;
  }
}

// Stage 2: weighted, robust; fix what the data do not identify, refit.
// Whether the last solve converged.
bool FitIdentifiable(Fit& fit) {
  bool converged = false;
  for (int round = 0; round <= kP; ++round) {
    converged = Solve(fit, true, fit.free);
    RefreshCache(fit.d, fit.T());
    const std::vector<int> free_ids = FreeIds(fit.free);
    if (free_ids.empty()) break;
    const TestOutcome test = TestIdentifiability(fit, free_ids, NormalisedInformation(fit, free_ids));
    if (!test.any) break;
    FixFirstExpendable(fit, free_ids, test.fails);
  }
  return converged;
}

// Covariance of the free parameters (ceres::Covariance, on the weighted problem).
void ComputeCovariance(Fit& fit, const std::vector<int>& free_ids) {
  IdentificationResult& result = fit.result;
  if (free_ids.empty()) return;
  RefreshCache(fit.d, fit.T());
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.num_threads = 1;
  co.apply_loss_function = true;
  ceres::Covariance cov(co);
  std::vector<const double*> ptrs;
  for (int p : free_ids) ptrs.push_back(fit.value.data() + p);
  const int m = static_cast<int>(free_ids.size());
  result.covariance = Eigen::MatrixXd::Zero(m, m);
  if (cov.Compute(ptrs, fit.problem.get())) {
    cov.GetCovarianceMatrix(ptrs, result.covariance.data());
    result.covariance *= result.covariance_inflation;
  } else {
    result.covariance.setConstant(std::numeric_limits<double>::quiet_NaN());
  }
  for (int p : free_ids) result.covariance_ids.push_back(static_cast<ParameterId>(p));
}

// Notes an identified parameter as conditional on one that is not.
void NoteConditional(IdentificationResult& result, ParameterId of, ParameterId on, std::string_view why) {
  IdentifiedParameter& a = result.parameters[static_cast<std::size_t>(Idx(of))];
  const IdentifiedParameter& b = result.at(on);
  if (a.identifiable && !b.identifiable && a.note.empty()) {
    a.note = "conditional on " + std::string(ToString(on)) + " = " + Num(b.value) + std::string(why);
  }
}

void ReportParameters(const Fit& fit, const std::vector<int>& free_ids) {
  IdentificationResult& result = fit.result;
  for (int p = 0; p < kP; ++p) {
    IdentifiedParameter& out = result.parameters[static_cast<std::size_t>(p)];
    out.id = static_cast<ParameterId>(p);
    out.prior = fit.prior[p];
    out.scale = fit.scale[p];
    out.estimated = fit.candidate[p];
    out.identifiable = fit.free[p];
    out.value = fit.value[p];
    out.note = fit.notes[p];
    const auto it = std::find(free_ids.begin(), free_ids.end(), p);
    if (it != free_ids.end()) {
      const auto i = it - free_ids.begin();
      out.std = std::sqrt(std::max(result.covariance(i, i), 0.0));
      out.relative_std = out.std / (fit.positive[p] ? std::max(std::abs(out.value), 1e-12) : fit.scale[p]);
    }
  }
  NoteConditional(result, ParameterId::kThrustScale, ParameterId::kThrustOffset, " (scale and offset not separable here)");
  NoteConditional(result, ParameterId::kInertiaZ, ParameterId::kYawMomentPerThrust, " (yaw identifies only c / M_z)");
  for (ParameterId j : {ParameterId::kInertiaX, ParameterId::kInertiaY, ParameterId::kInertiaZ})
    NoteConditional(result, j, ParameterId::kThrustScale, " (the torques identify M / scale)");
}

void AssessSegment(const Fit& fit, const std::vector<Data::Row>& rows, const std::vector<Data::Window>& wins,
                   FitQuality& q) {
  const std::array<bool, 3> use_f = {fit.d.use_drag, fit.d.use_drag, true};
  const std::array<bool, 3> use_w = {true, true, true};
  const Residuals r = Evaluate(fit.d, rows, wins, fit.value);
  q.rows = static_cast<int>(rows.size());
  q.windows = static_cast<int>(wins.size());
  if (!rows.empty()) {
    q.start_s = fit.d.t[rows.front().k];
    q.end_s = fit.d.t[rows.back().k];
  }
  Quality(r.f, r.f_meas, use_f, q.rms_specific_force_mps2, q.r2_specific_force);
  Quality(r.w, r.w_meas, use_w, q.rms_angular_accel_radps2, q.r2_angular_accel);
}

// Fit quality on the training and the validation segment.
void AssessFit(Fit& fit) {
  RefreshCache(fit.d, fit.T());
  AssessSegment(fit, fit.d.rows_train, fit.d.win_train, fit.result.training);
  AssessSegment(fit, fit.d.rows_valid, fit.d.win_valid, fit.result.validation);
}

void Withdraw(IdentificationResult& result, std::initializer_list<ParameterId> ids, const std::string& why) {
  for (ParameterId id : ids) {
    IdentifiedParameter& p = result.parameters[static_cast<std::size_t>(Idx(id))];
    if (!p.identifiable) continue;
    p.identifiable = false;
    p.value = p.prior;
    p.std = p.relative_std = 0.0;
    p.note = why;
  }
}

// Keeps the covariance of what is still identifiable.
void KeepIdentifiedCovariance(IdentificationResult& result) {
  std::vector<ParameterId> ids;
  std::vector<Eigen::Index> keep;
  for (std::size_t i = 0; i < result.covariance_ids.size(); ++i) {
    if (result.at(result.covariance_ids[i]).identifiable) {
      ids.push_back(result.covariance_ids[i]);
      keep.push_back(static_cast<Eigen::Index>(i));
    }
  }
  Eigen::MatrixXd c(keep.size(), keep.size());
  for (std::size_t i = 0; i < keep.size(); ++i)
    for (std::size_t j = 0; j < keep.size(); ++j) c(i, j) = result.covariance(keep[i], keep[j]);
  result.covariance = c;
  result.covariance_ids = ids;
}

// Fit gate: a model that explains less of the log than its mean does
// (ground contact, a wrong mass, unmodelled airframe) gives precise-looking
// but meaningless numbers; those parameters are withdrawn. The reason, when
// the gate closed.
std::optional<std::string> ApplyFitGate(IdentificationResult& result, const IdentificationOptions& options) {
  std::optional<std::string> why;
  if (!(result.training.r2_specific_force >= options.min_r2)) {
    why = "the model does not explain this log's specific force (training R^2 = " +
          Num(result.training.r2_specific_force) + " < " + Num(options.min_r2) +
          "; ground contact, a wrong mass or a wrong actuator signal?): kept the prior";
    Withdraw(result,
             {ParameterId::kThrustScale, ParameterId::kThrustOffset, ParameterId::kThrustQuad,
              ParameterId::kTimeConstant, ParameterId::kLinearDrag, ParameterId::kInertiaX, ParameterId::kInertiaY,
              ParameterId::kInertiaZ, ParameterId::kYawMomentPerThrust},
             *why);
  } else if (!(result.training.r2_angular_accel >= options.min_r2)) {
    why = "the model does not explain this log's angular acceleration (training R^2 = " +
          Num(result.training.r2_angular_accel) + " < " + Num(options.min_r2) +
          "; wrong geometry or rotor order?): kept the prior";
    Withdraw(result,
             {ParameterId::kInertiaX, ParameterId::kInertiaY, ParameterId::kInertiaZ,
              ParameterId::kYawMomentPerThrust},
             *why);
  }
  if (why) KeepIdentifiedCovariance(result);
  return why;
}

void SetStatus(IdentificationResult& result, bool converged, const std::optional<std::string>& mismatch) {
  bool any_identified = false;
  for (const auto& p : result.parameters) any_identified = any_identified || p.identifiable;
  if (!any_identified && mismatch) {
    result.status = IdentificationResult::Status::kModelMismatch;
    result.message = *mismatch;
  } else if (!any_identified) {
    result.status = IdentificationResult::Status::kNoExcitation;
    result.message = "no parameter is identifiable from this log: it does not excite the vehicle (fly climbs, sinks "
                     "and roll/pitch/yaw manoeuvres)";
  } else {
    result.status = converged ? IdentificationResult::Status::kConverged : IdentificationResult::Status::kNoConvergence;
    std::ostringstream os;
    os << result.solves << " solves, " << result.iterations << " iterations, condition " << result.condition;
    result.message = os.str();
  }
}

}  // namespace

IdentificationResult Identify(const FlightLog& log, const IdentificationOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  IdentificationResult result;
  Fit fit(options, result);
  if (Status prepared = Prepare(log, fit); !prepared) {
    result.status = IdentificationResult::Status::kInvalidInput;
    result.message = prepared.error().message;
    return result;
  }
  EstimateNoiseLevels(fit);
  const bool converged = FitIdentifiable(fit);
  const std::vector<int> free_ids = FreeIds(fit.free);
  ComputeCovariance(fit, free_ids);
  ReportParameters(fit, free_ids);
  AssessFit(fit);
  const std::optional<std::string> mismatch = ApplyFitGate(result, options);
  SetStatus(result, converged, mismatch);
  result.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

}  // namespace servobench::estimation
