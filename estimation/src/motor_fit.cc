#include "servobench/estimation/motor_fit.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <vector>

#include <Eigen/Dense>
#include <ceres/ceres.h>

namespace servobench::estimation {
namespace {

constexpr int kM = kNumMotorParameters;
constexpr double kGravity = 9.81;
constexpr double kMinTimeConstant = 1e-4;
int Idx(MotorParameterId id) { return static_cast<int>(id); }


// What the residual reads: per rotor commands, the fitted rows and their
// measurement minus the drag term of the main fit.
struct MotorData {
  MotorLag lag = MotorLag::kSpeed;
  double mass_kg = 0.0, u0 = 0.0;
  std::vector<double> t;
  std::array<std::vector<double>, 4> u;
  std::vector<int> rows;          // fitted row indices
  std::vector<double> f_z;        // measured f_z + (c_d / m) (R^T v)_z at those rows
  double inv_sigma = 1.0;
};

// All fitted rows of the z specific force as one residual block.
struct LagResidual {
  const MotorData* d;
  template <typename J>
  bool operator()(J const* const* p, J* r) const {
    const int n = static_cast<int>(d->t.size());
    const J& T_up = p[Idx(MotorParameterId::kTimeConstantUp)][0];
    const J& T_down = p[Idx(MotorParameterId::kTimeConstantDown)][0];
    const J& scale = p[Idx(MotorParameterId::kScale)][0];
    const J& offset = p[Idx(MotorParameterId::kOffset)][0];
    const J& quad = p[Idx(MotorParameterId::kQuad)][0];
    std::vector<J> target(static_cast<std::size_t>(n)), f(static_cast<std::size_t>(n)), sum(static_cast<std::size_t>(n), J(0.0));
    for (int i = 0; i < 4; ++i) {
      for (int k = 0; k < n; ++k) {
        const double x = d->u[i][static_cast<std::size_t>(k)] - d->u0;
        const J g = offset + scale * x + quad * (x * x);
        target[static_cast<std::size_t>(k)] = g > J(0.0) ? g : J(0.0);
      }
      MotorLagResponse(d->lag, d->t.data(), target.data(), n, T_up, T_down, f.data());
      for (int k = 0; k < n; ++k) sum[static_cast<std::size_t>(k)] += f[static_cast<std::size_t>(k)];
    }
    const J inv_m(1.0 / d->mass_kg);
    for (std::size_t j = 0; j < d->rows.size(); ++j)
      r[j] = (d->f_z[j] - sum[static_cast<std::size_t>(d->rows[j])] * inv_m) * d->inv_sigma;
    return true;
  }
};

struct MotorState {
  std::array<double, kM> value{}, prior{}, scale{};
  std::array<bool, kM> free{};
  std::array<bool, kM> positive{};
};

std::unique_ptr<ceres::Problem> Solve(const MotorData& d, MotorState& s, int max_iterations, bool& converged) {
  auto* cost = new ceres::DynamicAutoDiffCostFunction<LagResidual, kM>(new LagResidual{&d});
  for (int j = 0; j < kM; ++j) cost->AddParameterBlock(1);
  cost->SetNumResiduals(static_cast<int>(d.rows.size()));
  ceres::Problem::Options po;
  auto problem = std::make_unique<ceres::Problem>(po);
  std::vector<double*> blocks;
  for (int j = 0; j < kM; ++j) blocks.push_back(&s.value[static_cast<std::size_t>(j)]);
  problem->AddResidualBlock(cost, nullptr, blocks);
  for (int j = 0; j < kM; ++j) {
    if (!s.free[static_cast<std::size_t>(j)]) problem->SetParameterBlockConstant(blocks[static_cast<std::size_t>(j)]);
    else if (s.positive[static_cast<std::size_t>(j)]) problem->SetParameterLowerBound(blocks[static_cast<std::size_t>(j)], 0, kMinTimeConstant);
  }
  ceres::Solver::Options so;
  so.max_num_iterations = max_iterations;
  so.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem.get(), &summary);
  converged = summary.termination_type == ceres::CONVERGENCE;
  return problem;
}

// Unweighted residuals of the current point.
std::vector<double> Residuals(const MotorData& d, const MotorState& s) {
  std::vector<double> r(d.rows.size());
  std::array<const double*, kM> p{};
  for (int j = 0; j < kM; ++j) p[static_cast<std::size_t>(j)] = &s.value[static_cast<std::size_t>(j)];
  LagResidual{&d}(p.data(), r.data());
  for (double& x : r) x /= d.inv_sigma;
  return r;
}

double Mad(std::vector<double> x) {
  for (double& v : x) v = std::abs(v);
  std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(x.size() / 2), x.end());
  return 1.4826 * x[x.size() / 2];
}

double Ar1(const std::vector<double>& r) {
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    den += r[i] * r[i];
    if (i > 0) num += r[i] * r[i - 1];
  }
  const double rho = std::clamp(den > 0.0 ? num / den : 0.0, 0.0, 0.99);
  return (1.0 + rho) / (1.0 - rho);
}

// The motor commands of each row (as Identify() chose them) and the fitted rows.
Status Load(const FlightLog& log, const IdentificationOptions& options, const IdentificationResult& base, MotorData& d) {
  const auto& samples = log.samples;
  const Eigen::Matrix4d A_inv = Allocation(options.geometry).inverse();
  const double drag = base.at(ParameterId::kLinearDrag).value;
  double u_sum = 0.0;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const FlightLogSample& x = samples[k];
    Eigen::Vector4d u;
    if (base.actuator == ActuatorSignal::kRotorCommand) u = x.rotor_cmd_n;
    else if (base.actuator == ActuatorSignal::kMotorThrottle) u = x.motor_u;
    else u = A_inv * Eigen::Vector4d(x.tau_cmd_nm.x(), x.tau_cmd_nm.y(), x.tau_cmd_nm.z(), x.thrust_cmd_n);
    if (!u.allFinite()) return Error("flight log: row " + std::to_string(k) + ": actuator command not finite");
    d.t.push_back(x.t_s);
    for (int i = 0; i < 4; ++i) d.u[static_cast<std::size_t>(i)].push_back(u[i]);
    const bool fitted = x.t_s >= samples.front().t_s + options.burn_in_s &&
                        std::any_of(base.intervals.intervals.begin(), base.intervals.intervals.end(),
                                    [&](const TimeInterval& i) { return i.Contains(x.t_s); });
    if (!fitted) continue;
    double drag_z = 0.0;
    if (drag != 0.0 && log.columns.velocity && x.v_W_mps.allFinite())
      drag_z = (x.q_WB.toRotationMatrix().transpose() * x.v_W_mps).z() * drag / options.mass_kg;
    d.rows.push_back(static_cast<int>(k));
    d.f_z.push_back(x.specific_force_B_mps2.z() + drag_z);
    u_sum += u.sum() / 4.0;
  }
  if (d.rows.size() < 50) return Error("motor fit: fewer than 50 fitted rows");
  d.u0 = u_sum / static_cast<double>(d.rows.size());
  return {};
}

}  // namespace

std::string_view ToString(MotorParameterId id) {
  switch (id) {
    case MotorParameterId::kTimeConstantUp: return "time_constant_up_s";
    case MotorParameterId::kTimeConstantDown: return "time_constant_down_s";
    case MotorParameterId::kScale: return "thrust_scale";
    case MotorParameterId::kOffset: return "thrust_offset_n";
    case MotorParameterId::kQuad: return "thrust_quad_n";
  }
  return "?";
}

Status MotorFitOptions::Validate() const {
  std::ostringstream os;
  if (!(prior_time_constant_up_s > 0.0) || !std::isfinite(prior_time_constant_up_s))
    os << "prior_time_constant_up_s: must be > 0, got " << prior_time_constant_up_s;
  else if (!(prior_time_constant_down_s > 0.0) || !std::isfinite(prior_time_constant_down_s))
    os << "prior_time_constant_down_s: must be > 0, got " << prior_time_constant_down_s;
  else if (!(max_relative_std > 0.0) || !std::isfinite(max_relative_std))
    os << "max_relative_std: must be > 0, got " << max_relative_std;
  else if (max_iterations < 1)
    os << "max_iterations: must be >= 1, got " << max_iterations;
  if (os.str().empty()) return {};
  return Error(os.str());
}

namespace {

// The identifiability test at the current point (header): the information
// matrix of the free parameters, each column normalised by what "relative"
// means for it; its inverse (times the AR(1) factor) gives the relative std.
// Returns the parameter to fix, if any, with the reason.
struct Verdict {
  std::array<double, kM> std_dev{}, rel{};
  std::optional<int> fix;
  std::string reason;
};

Verdict Test(ceres::Problem& problem, const MotorState& s, double inflation, double max_relative_std) {
  Verdict v;
  std::vector<int> free_ids;
  std::vector<double*> blocks;
  for (int j = 0; j < kM; ++j) {
    if (!s.free[static_cast<std::size_t>(j)]) continue;
    free_ids.push_back(j);
    blocks.push_back(const_cast<double*>(&s.value[static_cast<std::size_t>(j)]));
  }
  if (free_ids.empty()) return v;
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  ceres::CRSMatrix crs;
  problem.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  const int nf = static_cast<int>(free_ids.size());
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, nf);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int i = crs.rows[static_cast<std::size_t>(r)]; i < crs.rows[static_cast<std::size_t>(r) + 1]; ++i)
      J(r, crs.cols[static_cast<std::size_t>(i)]) = crs.values[static_cast<std::size_t>(i)];
  Eigen::VectorXd norm(nf);
  for (int c = 0; c < nf; ++c) {
    const auto j = static_cast<std::size_t>(free_ids[static_cast<std::size_t>(c)]);
    norm[c] = s.positive[j] || free_ids[static_cast<std::size_t>(c)] == Idx(MotorParameterId::kScale)
                  ? std::max(std::abs(s.value[j]), 1e-12)
                  : s.scale[j];
  }
  const Eigen::MatrixXd F = (J * norm.asDiagonal()).transpose() * (J * norm.asDiagonal());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(F);
  const Eigen::VectorXd weakest = eig.eigenvectors().col(0).cwiseAbs();
  const double lo = eig.eigenvalues()[0], hi = eig.eigenvalues()[nf - 1];
  if (!(lo > 0.0) || hi / lo > 1e10) {
    int c = 0;
    weakest.maxCoeff(&c);
    v.fix = free_ids[static_cast<std::size_t>(c)];
    v.reason = "not separable from the other parameters in this log (information matrix singular); kept at the prior";
    return v;
  }
  const Eigen::MatrixXd cov = F.inverse() * inflation;
  double worst = -1.0;
  for (int c = 0; c < nf; ++c) {
    const auto j = static_cast<std::size_t>(free_ids[static_cast<std::size_t>(c)]);
    v.rel[j] = std::sqrt(std::max(cov(c, c), 0.0));
    v.std_dev[j] = v.rel[j] * norm[c];
    const bool at_bound = s.positive[j] && s.value[j] <= kMinTimeConstant * 1.001;
    if ((v.rel[j] > max_relative_std || at_bound) && weakest[c] > worst) {
      worst = weakest[c];
      v.fix = static_cast<int>(j);
      std::ostringstream os;
      if (at_bound) os << "at its lower bound; kept at the prior";
      else os << "relative std " << v.rel[j] << " > " << max_relative_std << "; kept at the prior";
      v.reason = os.str();
    }
  }
  return v;
}

void Priors(const IdentificationOptions& options, const IdentificationResult& base, const MotorFitOptions& motor,
            const MotorData& d, MotorState& s) {
  const double scale = base.at(ParameterId::kThrustScale).value, offset = base.at(ParameterId::kThrustOffset).value;
  const double quad = base.at(ParameterId::kThrustQuad).value;
  // Re-centre the main fit's mapping at this fit's u0 (the main fit's centre is 0 for rotor commands).
  const double delta = d.u0 - base.throttle_center;
  const double hover = options.mass_kg * kGravity / 4.0;
  s.prior[Idx(MotorParameterId::kTimeConstantUp)] = motor.prior_time_constant_up_s;
  s.prior[Idx(MotorParameterId::kTimeConstantDown)] = motor.prior_time_constant_down_s;
  s.prior[Idx(MotorParameterId::kScale)] = scale + 2.0 * quad * delta;
  s.prior[Idx(MotorParameterId::kOffset)] = offset + scale * delta + quad * delta * delta;
  s.prior[Idx(MotorParameterId::kQuad)] = quad;
  s.scale = {0.0, 0.0, 0.0, hover, d.u0 > 0.0 ? hover / (d.u0 * d.u0) : hover};
  s.positive = {true, true, false, false, false};
  s.value = s.prior;
  s.free.fill(true);
}

}  // namespace

MotorFitResult FitMotor(const FlightLog& log, const IdentificationOptions& options, const IdentificationResult& base,
                        const MotorFitOptions& motor) {
  MotorFitResult result;
  result.lag = motor.lag;
  if (Status err = motor.Validate(); !err) {
    result.message = "motor fit: " + err.error().message;
    return result;
  }
  if (!base.ok()) {
    result.message = "motor fit: the main identification did not succeed: " + base.message;
    return result;
  }
  MotorData d;
  d.lag = motor.lag;
  d.mass_kg = options.mass_kg;
  if (Status loaded = Load(log, options, base, d); !loaded) {
    result.message = loaded.error().message;
    return result;
  }
  MotorState s;
  Priors(options, base, motor, d, s);
  bool converged = false;
  Solve(d, s, motor.max_iterations, converged);  // unweighted: the residual level
  ++result.solves;
  d.inv_sigma = 1.0 / std::max(Mad(Residuals(d, s)), 1e-9);
  std::array<double, kM> std_dev{}, rel{};
  std::array<std::string, kM> notes;
  for (int pass = 0; pass <= kM; ++pass) {
    auto problem = Solve(d, s, motor.max_iterations, converged);
    ++result.solves;
    result.covariance_inflation = Ar1(Residuals(d, s));
    const Verdict v = Test(*problem, s, result.covariance_inflation, motor.max_relative_std);
    std_dev = v.std_dev;
    rel = v.rel;
    if (!v.fix) break;
    const auto j = static_cast<std::size_t>(*v.fix);
    notes[j] = v.reason;
    s.free[j] = false;
    s.value[j] = s.prior[j];
  }
  const std::vector<double> res = Residuals(d, s);
  double mean = 0.0, ss_res = 0.0, ss_tot = 0.0;
  for (double f : d.f_z) mean += f / static_cast<double>(d.f_z.size());
  for (std::size_t j = 0; j < res.size(); ++j) {
    ss_res += res[j] * res[j];
    ss_tot += (d.f_z[j] - mean) * (d.f_z[j] - mean);
  }
  for (int j = 0; j < kM; ++j) {
    const auto jj = static_cast<std::size_t>(j);
    IdentifiedParameter& p = result.parameters[jj];
    p.value = s.value[jj];
    p.prior = s.prior[jj];
    p.scale = s.scale[jj];
    p.estimated = true;
    p.identifiable = s.free[jj];
    p.std = s.free[jj] ? std_dev[jj] : 0.0;
    p.relative_std = s.free[jj] ? rel[jj] : 0.0;
    p.note = notes[jj];
  }
  result.command_center = d.u0;
  result.hover_thrust_n = s.value[Idx(MotorParameterId::kOffset)];
  result.sigma_mps2 = 1.0 / d.inv_sigma;
  result.r2_specific_force_z = ss_tot > 0.0 ? 1.0 - ss_res / ss_tot : 0.0;
  result.rows = static_cast<int>(d.rows.size());
  result.status = converged ? MotorFitResult::Status::kConverged : MotorFitResult::Status::kNoConvergence;
  std::ostringstream os;
  os << "motor fit (" << (motor.lag == MotorLag::kSpeed ? "speed" : "thrust") << " lag) over " << result.rows
     << " rows: R^2 of f_z " << result.r2_specific_force_z;
  result.message = os.str();
  return result;
}

}  // namespace servobench::estimation
