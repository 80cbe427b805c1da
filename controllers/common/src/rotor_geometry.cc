// The rotor geometry's derived quantities that factor or invert the
// allocation A (rotor_geometry.h), and its validation.
#include "servobench/common/rotor_geometry.h"
#include "servobench/common/rotor_split.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace servobench {

Eigen::Matrix4d Allocation(const RotorGeometry& geometry) {
  const auto p = RotorPositions(geometry);
  const auto sigma = RotorSpinSigns(geometry);
  const auto c = RotorYawMomentsPerThrust(geometry);
  Eigen::Matrix4d A;
  for (int i = 0; i < kRotorCount; ++i) {
    const auto k = static_cast<std::size_t>(i);
    A(0, i) = p[k].y();
    A(1, i) = -p[k].x();
    A(2, i) = sigma[k] * c[k];
    A(3, i) = 1.0;
  }
  return A;
}

Eigen::Vector4d HoverShares(const RotorGeometry& geometry) {
  if (geometry.layout != RotorLayout::kList) return Eigen::Vector4d::Constant(0.25);
  return Allocation(geometry).partialPivLu().solve(Eigen::Vector4d::UnitW());
}

double MaxTorqueFreeThrust(const RotorGeometry& geometry, double common_max_thrust_n) {
  const Eigen::Vector4d f_max = RotorMaxThrusts(geometry, common_max_thrust_n);
  const Eigen::Vector4d h = HoverShares(geometry);
  double nu = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kRotorCount; ++i) nu = std::min(nu, f_max[i] / h[i]);
  return nu;
}

Eigen::Vector2d TorqueFreeThrustRange(const Eigen::Vector4d& hover_shares, double min_thrust_n,
                                      const Eigen::Vector4d& max_thrust_n) {
  double nu = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kRotorCount; ++i) nu = std::min(nu, max_thrust_n[i] / hover_shares[i]);
  return {min_thrust_n / hover_shares.minCoeff(), nu};
}

namespace {

// Largest s in [0, 1] with lo <= base + s * dir <= hi componentwise, given
// that base itself lies within the bounds.
double LargestFeasibleScale(const Eigen::Vector4d& base, const Eigen::Vector4d& dir, double lo,
                            const Eigen::Vector4d& hi) {
  double s = 1.0;
  for (int i = 0; i < kRotorCount; ++i) {
    if (dir[i] > 0.0) {
      s = std::min(s, (hi[i] - base[i]) / dir[i]);
    } else if (dir[i] < 0.0) {
      s = std::min(s, (lo - base[i]) / dir[i]);
    }
  }
  return std::max(0.0, s);
}

}  // namespace

RotorSplit SplitWrench(const Eigen::Vector4d& wrench, const Eigen::Matrix4d& inverse_allocation,
                       const Eigen::Vector4d& hover_shares, const Eigen::Vector2d& thrust_range_n, double min_thrust_n,
                       const Eigen::Vector4d& max_thrust_n) {
  RotorSplit r;
  const double lo = min_thrust_n;
  const Eigen::Vector4d& hi = max_thrust_n;
  const double nu_z = std::clamp(wrench[3], thrust_range_n[0], thrust_range_n[1]);
  r.thrust_clamped = nu_z != wrench[3];

  const Eigen::Vector4d base = hover_shares * nu_z;
  const Eigen::Vector4d d_rp = inverse_allocation.col(0) * wrench[0] + inverse_allocation.col(1) * wrench[1];
  r.roll_pitch_scale = LargestFeasibleScale(base, d_rp, lo, hi);
  const Eigen::Vector4d with_rp = base + r.roll_pitch_scale * d_rp;

  const Eigen::Vector4d d_yaw = inverse_allocation.col(2) * wrench[2];
  r.yaw_scale = LargestFeasibleScale(with_rp, d_yaw, lo, hi);
  r.thrusts_n = with_rp + r.yaw_scale * d_yaw;
  // Round-off can leave a rotor 1 ulp outside when a scale is binding.
  r.thrusts_n = r.thrusts_n.cwiseMax(lo).cwiseMin(hi);
  return r;
}

Eigen::Vector2d RollPitchTorquePerThrust(const RotorGeometry& geometry) {
  const Eigen::Matrix4d inverse = Allocation(geometry).inverse();
  const Eigen::Vector4d h = HoverShares(geometry);
  Eigen::Vector2d capacity = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  for (int axis = 0; axis < 2; ++axis) {
    for (int i = 0; i < kRotorCount; ++i) {
      const double r = std::abs(inverse(i, axis));
      if (r > 0.0) capacity[axis] = std::min(capacity[axis], h[i] / r);
    }
  }
  double lambda = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kRotorCount; ++i) {
    const double used = std::abs(inverse(i, 0)) * capacity[0] + std::abs(inverse(i, 1)) * capacity[1];
    if (used > 0.0) lambda = std::min(lambda, kRollPitchShare * h[i] / used);
  }
  return lambda * capacity;
}

Status RotorGeometry::Validate(std::string_view prefix) const {
  std::ostringstream os;
  if (layout != RotorLayout::kList && (!(arm_length_m > 0.0) || !std::isfinite(arm_length_m))) {
    os << prefix << "arm_length_m: must be > 0, got " << arm_length_m;
    return Error(os.str());
  }
  if (!(yaw_moment_per_thrust_m > 0.0) || !std::isfinite(yaw_moment_per_thrust_m)) {
    os << prefix << "yaw_moment_per_thrust_m: must be > 0 (else yaw is uncontrollable), got "
       << yaw_moment_per_thrust_m;
    return Error(os.str());
  }
  for (std::size_t i = 0; i < rotor_yaw_moment_per_thrust_m.size(); ++i) {
    const auto& c = rotor_yaw_moment_per_thrust_m[i];
    if (c && (!(*c > 0.0) || !std::isfinite(*c))) {
      os << prefix << "list[" << i << "].yaw_moment_per_thrust_m: must be > 0 and finite (the magnitude; `spin` "
         << "gives the sign), got " << *c;
      return Error(os.str());
    }
    const auto& f = rotor_max_thrust_n[i];
    if (f && (!(*f > 0.0) || !std::isfinite(*f))) {
      os << prefix << "list[" << i << "].max_thrust_n: must be > 0 and finite, got " << *f;
      return Error(os.str());
    }
  }
  if (layout != RotorLayout::kList) {
    // The x and + frames are symmetric: every rotor has the common values.
    // (The scenario reader cannot produce this; code that fills the struct can.)
    for (std::size_t i = 0; i < rotor_yaw_moment_per_thrust_m.size(); ++i) {
      const char* field = rotor_yaw_moment_per_thrust_m[i] ? "yaw_moment_per_thrust_m"
                          : rotor_max_thrust_n[i]          ? "max_thrust_n"
                                                           : nullptr;
      if (field != nullptr) {
        os << prefix << "list[" << i << "]." << field << ": a per-rotor value needs an explicit rotor list; "
           << "the " << (layout == RotorLayout::kX ? "x" : "+")
           << " layout is symmetric (set the common value instead)";
        return Error(os.str());
      }
    }
    return {};
  }
  for (std::size_t i = 0; i < positions_m.size(); ++i) {
    if (!positions_m[i].allFinite()) {
      os << prefix << "list[" << i << "].position_m: must be finite";
      return Error(os.str());
    }
    if (spin[i] != 1.0 && spin[i] != -1.0) {
      os << prefix << "list[" << i << "].spin: must be cw or ccw";
      return Error(os.str());
    }
    for (std::size_t j = 0; j < i; ++j) {
      if ((positions_m[i] - positions_m[j]).norm() < 0.01) {
        os << prefix << "list[" << i << "].position_m: within 1 cm of rotor " << j << " (coincident rotors)";
        return Error(os.str());
      }
    }
  }
  // Roll, pitch and thrust from the positions, then yaw from the spins.
  Eigen::Matrix<double, 3, 4> rpt;
  for (std::size_t i = 0; i < positions_m.size(); ++i)
    rpt.col(static_cast<Eigen::Index>(i)) << positions_m[i].y(), -positions_m[i].x(), 1.0;
  const double scale = std::max(1.0, rpt.topRows<2>().cwiseAbs().maxCoeff());
  if (Eigen::JacobiSVD<Eigen::Matrix<double, 3, 4>>(rpt).singularValues()(2) < 1e-3 * scale) {
    os << prefix << "list: the rotors cannot produce roll and pitch torque independently of thrust "
       << "(they lie on one line through the frame)";
    return Error(os.str());
  }
  RotorGeometry unit = *this;  // the yaw row scaled to c = 1, the rotors' ratios c_i / c kept
  for (auto& c : unit.rotor_yaw_moment_per_thrust_m)
    if (c) *c /= yaw_moment_per_thrust_m;
  unit.yaw_moment_per_thrust_m = 1.0;
  if (std::abs(Allocation(unit).determinant()) < 1e-6 * scale * scale) {
    os << prefix << "list: spin: the yaw torque is not independent of roll, pitch and thrust "
       << "(e.g. every rotor spins the same way)";
    return Error(os.str());
  }
  const Eigen::Vector4d h = HoverShares(*this);
  for (int i = 0; i < kRotorCount; ++i) {
    if (!(h[i] > 1e-3)) {
      os << prefix << "list[" << i << "]: this rotor would have to pull (thrust share " << h[i]
         << " of the total) for the vehicle to hover without torque: the centre of mass (the body origin) must "
         << "lie inside the rotors, with the spins balanced";
      return Error(os.str());
    }
  }
  return {};
}

}  // namespace servobench
