// The model of identification.h's (6a) and (6c) as Ceres residuals over the
// rows and windows of a log, the lag cache they read, and the Ceres problem
// and solves built from them.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <memory>

#include <ceres/ceres.h>

#include "identification_fit.h"

namespace servobench::estimation::internal {
namespace {

double Phi(int b, double u, double center) {
  const double x = u - center;
  return b == 0 ? x : (b == 1 ? 1.0 : x * x);
}

}  // namespace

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

namespace {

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

}  // namespace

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

namespace {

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

}  // namespace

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

}  // namespace servobench::estimation::internal
