#include "servobench/estimation/identification.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include <Eigen/Dense>
#include <ceres/covariance.h>
#include <ceres/crs_matrix.h>

#include "identification_fit.h"

namespace servobench::estimation {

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

Status IdentificationOptions::Validate() const {
  std::ostringstream os;
  auto fail = [&](std::string_view field, std::string_view reason, double got) {
    os << field << ": " << reason << ", got " << got;
    return Error(os.str());
  };
  if (!(mass_kg > 0.0) || !std::isfinite(mass_kg)) return fail("mass_kg", "must be > 0 (weigh the vehicle)", mass_kg);
  if (Status err = geometry.Validate(); !err) return err;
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

namespace internal {

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

namespace {

// Expendability: on a failed identifiability test the first of these that
// fails is fixed at its prior (header).
constexpr std::array<ParameterId, kP> kExpendable = {
    ParameterId::kThrustQuad,  ParameterId::kThrustOffset, ParameterId::kYawMomentPerThrust,
    ParameterId::kTimeConstant, ParameterId::kLinearDrag,  ParameterId::kInertiaZ,
    ParameterId::kInertiaY,    ParameterId::kInertiaX,     ParameterId::kThrustScale};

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
}  // namespace internal

IdentificationResult Identify(const FlightLog& log, const IdentificationOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  IdentificationResult result;
  using namespace internal;  // the parts of identification_fit.h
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