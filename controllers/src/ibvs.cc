#include "servobench/controllers/ibvs.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <sstream>

#include <Eigen/SVD>

#include "field_error.h"

namespace servobench::controllers {

namespace {

std::string FieldError(std::string_view field, std::string_view reason, double value) {
  return internal::FieldError("ibvs." + std::string(field), reason, value);
}

bool PositiveFinite(double v) { return v > 0.0 && std::isfinite(v); }

std::string Format(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

constexpr int kMaxFeaturesLimit = 1024;

}  // namespace

std::string_view ToString(DepthMode mode) {
  switch (mode) {
    case DepthMode::kCurrent: return "current";
    case DepthMode::kDesired: return "desired";
    case DepthMode::kMean: return "mean";
  }
  return "unknown";
}

std::optional<DepthMode> ParseDepthMode(std::string_view name) {
  if (name == "current") return DepthMode::kCurrent;
  if (name == "desired") return DepthMode::kDesired;
  if (name == "mean") return DepthMode::kMean;
  return std::nullopt;
}

Status IbvsOptions::Validate() const {
  if (!PositiveFinite(gain)) return Error(FieldError("gain", "must be > 0 and finite", gain));
  if (!PositiveFinite(gain_at_zero)) return Error(FieldError("gain_at_zero", "must be > 0 and finite", gain_at_zero));
  if (!PositiveFinite(gain_at_infinity))
    return Error(FieldError("gain_at_infinity", "must be > 0 and finite", gain_at_infinity));
  if (!(gain_at_infinity < gain_at_zero))
    return Error(FieldError("gain_at_infinity", "must be < gain_at_zero (" + Format(gain_at_zero) + ")",
                      gain_at_infinity));
  if (!PositiveFinite(gain_slope_at_zero))
    return Error(FieldError("gain_slope_at_zero", "must be > 0 and finite", gain_slope_at_zero));
  if (depth != DepthMode::kCurrent && depth != DepthMode::kDesired && depth != DepthMode::kMean)
    return Error(FieldError("depth", "must be current, desired or mean", static_cast<int>(depth)));
  if (min_features < 3)
    return Error(FieldError("min_features", "must be >= 3 (6 DoF need at least 3 points)", min_features));
  if (max_features < min_features || max_features > kMaxFeaturesLimit)
    return Error(FieldError("max_features",
                      "must be in [min_features, " + std::to_string(kMaxFeaturesLimit) + "] (min_features " +
                          std::to_string(min_features) + ")",
                      max_features));
  return {};
}

Eigen::Matrix<double, 2, 6> InteractionMatrix(double x, double y, double depth_m) {
  const double inv_z = 1.0 / depth_m;
  Eigen::Matrix<double, 2, 6> L;
  L << -inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y,  //
      0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x;
  return L;
}

// ---------------------------------------------------------------------------
// LeastSquares6

void LeastSquares6::Reset() {
  R_.setZero();
  z_.setZero();
}

void LeastSquares6::AddRow(const Eigen::Matrix<double, 1, 6>& a_in, double b) {
  // Rotate the new row into R one column at a time (a Givens rotation in the
  // plane of R's row j and the new row zeroes a_j). The residual left in b is
  // the part of e orthogonal to range(L) and is not needed.
  Eigen::Matrix<double, 1, 6> a = a_in;
  for (int j = 0; j < 6; ++j) {
    if (a[j] == 0.0) continue;
    // sqrt instead of std::hypot (5x slower in glibc): entries are O(1 / min_depth) at most, far from overflow.
    const double r = std::sqrt(R_(j, j) * R_(j, j) + a[j] * a[j]);
    const double c = R_(j, j) / r;
    const double s = a[j] / r;
    R_(j, j) = r;
    a[j] = 0.0;
    for (int l = j + 1; l < 6; ++l) {
      const double t = R_(j, l);
      R_(j, l) = c * t + s * a[l];
      a[l] = c * a[l] - s * t;
    }
    const double t = z_[j];
    z_[j] = c * t + s * b;
    b = c * b - s * t;
  }
}

int LeastSquares6::Solve(double relative_tolerance, Twist* x) const {
  // L = Q [R; 0] with Q orthogonal, hence L^+ = [R^+ 0] Q^T and
  // L^+ e = R^+ z.
  //
  // Fast path (the normal case, about 10x cheaper than the SVD): sigma_max <=
  // ||R||_F and sigma_min >= 1 / ||R^-1||_F, so when ||R||_F ||R^-1||_F <
  // 1 / relative_tolerance every singular value is above the cutoff, the rank
  // is 6, and R^+ = R^-1 (backward-stable triangular solve).
  using Matrix6 = Eigen::Matrix<double, 6, 6>;
  if ((R_.diagonal().array() != 0.0).all()) {
    const Matrix6 R_inv = R_.triangularView<Eigen::Upper>().solve(Matrix6::Identity());
    const double condition_bound = R_.norm() * R_inv.norm();
    if (std::isfinite(condition_bound) && condition_bound * relative_tolerance < 1.0) {
      *x = R_inv.triangularView<Eigen::Upper>() * z_;
      return 6;
    }
  }
  // Possibly rank-deficient: a fixed-size JacobiSVD (on the stack) reveals the rank.
  const Eigen::JacobiSVD<Eigen::Matrix<double, 6, 6>> svd(R_, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& sigma = svd.singularValues();  // sorted, descending
  x->setZero();
  if (!(sigma[0] > 0.0)) return 0;
  const double cutoff = relative_tolerance * sigma[0];
  int rank = 0;
  Twist ut_z = svd.matrixU().transpose() * z_;
  for (int i = 0; i < 6; ++i) {
    if (sigma[i] > cutoff) {
      ut_z[i] /= sigma[i];
      ++rank;
    } else {
      ut_z[i] = 0.0;
    }
  }
  *x = svd.matrixV() * ut_z;
  return rank;
}

// ---------------------------------------------------------------------------
// IbvsLaw

Result<std::unique_ptr<IbvsLaw>> IbvsLaw::Create(const IbvsOptions& options) {
  if (Status e = options.Validate(); !e) return e.error();
  return std::unique_ptr<IbvsLaw>(new IbvsLaw(options));
}

double IbvsLaw::GainFor(double error_inf) const {
  if (!options_.adaptive_gain) return options_.gain;
  // ViSP vpAdaptiveGain: lambda(x) = a exp(-b x) + c with a = eta_0 - eta_inf,
  // b = eta_slope_0 / a, c = eta_inf.
  const double a = options_.gain_at_zero - options_.gain_at_infinity;
  return a * std::exp(-options_.gain_slope_at_zero * error_inf / a) + options_.gain_at_infinity;
}

const IbvsResult& IbvsLaw::Compute(std::span<const FeatureMeasurement> measured, std::span<const FeatureGoal> goal) {
  // Preconditions (the caller's, checked in debug builds): per-tick code does
  // not throw. VisualServoController::SetGoal() bounds the goal and Update()
  // passes equal sizes.
  assert(measured.size() == goal.size() && "IbvsLaw::Compute: measured and goal differ in size");
  assert(measured.size() <= static_cast<std::size_t>(options_.max_features) &&
         "IbvsLaw::Compute: more points than options.max_features");

  const DepthMode mode = options_.depth;
  const bool need_measured_depth = mode != DepthMode::kDesired;
  const bool need_goal_depth = mode != DepthMode::kCurrent;

  IbvsResult& r = result_;
  r = IbvsResult{};
  least_squares_.Reset();

  // Pass 1: usable points and the error norms (the inf-norm sets the adaptive gain).
  double error_sq = 0.0;
  double error_inf = 0.0;
  int usable = 0;
  for (std::size_t i = 0; i < measured.size(); ++i) {
    const FeatureMeasurement& m = measured[i];
    const FeatureGoal& g = goal[i];
    if (!m.valid || !m.s.allFinite() || !g.s.allFinite()) continue;
    if (need_measured_depth && !PositiveFinite(m.depth_m)) continue;
    if (need_goal_depth && !PositiveFinite(g.depth_m)) continue;
    ++usable;
    const Eigen::Vector2d e = m.s - g.s;
    error_sq += e.squaredNorm();
    error_inf = std::max(error_inf, e.cwiseAbs().maxCoeff());

    Eigen::Matrix<double, 2, 6> L;
    if (mode == DepthMode::kCurrent) {
      L = InteractionMatrix(m.s.x(), m.s.y(), m.depth_m);
    } else if (mode == DepthMode::kDesired) {
      L = InteractionMatrix(g.s.x(), g.s.y(), g.depth_m);
    } else {
      L = 0.5 * (InteractionMatrix(m.s.x(), m.s.y(), m.depth_m) + InteractionMatrix(g.s.x(), g.s.y(), g.depth_m));
    }
    least_squares_.AddRow(L.row(0), e.x());
    least_squares_.AddRow(L.row(1), e.y());
  }
  r.num_features = usable;
  r.error_norm = std::sqrt(error_sq);
  r.gain = GainFor(error_inf);

  if (usable < options_.min_features) {
    r.message = "fewer usable features than ibvs.min_features";
    return r;
  }
  Twist x;
  r.rank = least_squares_.Solve(kIbvsRankTolerance, &x);
  if (r.rank < 6) {
    r.message = "interaction matrix is rank-deficient (degenerate feature configuration)";
    return r;
  }
  r.v_c = -r.gain * x;
  r.ok = true;
  return r;
}

}  // namespace servobench::controllers
