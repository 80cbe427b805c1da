// Rotor geometry of a four-rotor vehicle: where the rotors are, which way
// they spin, and what that means for the wrench they can produce. The one
// definition shared by physics/ (forces on the body, the mixer), the
// scenario reader (the MPC's and the PID's torque bounds) and estimation/
// (the identification's lever arms). It lives in servobench::common because
// that is the only library all three may link: controllers/ and estimation/
// must not depend on physics/.
//
// Body frame FLU (x forward, y left, z up). Rotor i sits at p_i and pushes
// along +z_B with thrust f_i >= 0, so its torque is p_i x [0 0 f_i] =
// [p_iy f_i, -p_ix f_i, 0] (p_iz does not matter); its drag adds the yaw
// reaction sigma_i c_i f_i (c_i = rotor i's yaw moment per unit thrust, PX4's
// CA_ROTOR{i}_KM; sigma_i = +1 for a rotor turning clockwise seen from above,
// whose reaction turns the body counter-clockwise, -1 for counter-clockwise).
// Stacking gives the allocation
//   w = [tau_x, tau_y, tau_z, nu_z] = A f,   A = [p_y^T; -p_x^T; (sigma c)^T; 1^T].
// c_i is the common yaw_moment_per_thrust_m unless a listed rotor gives its
// own; likewise each listed rotor may give its own thrust limit max_thrust_n
// (else the actuator's common one, rotor.h / mixer.h).
//
// Layouts. kX and kPlus are the symmetric frames of arm length a_l, rotor
// order and spin as PX4's:
//   X: 0 front-right (CCW), 1 rear-left (CCW), 2 front-left (CW), 3 rear-right (CW), on the diagonals;
//   +: 0 right (CCW), 1 left (CCW), 2 front (CW), 3 rear (CW), on the axes.
// kList gives the four positions and spins explicitly (an Iris-type frame,
// or what a PX4 log's CA_ROTOR* parameters say), in the order of the rotor
// commands. Six and eight rotors are not supported: the mixer, the rotor
// state and the flight-log columns are four-wide throughout.
//
// Derived quantities:
// - HoverShares h = A^-1 e_4: the thrust split that gives thrust without
//   torque (1/4 each on the symmetric frames; uneven when the centre of mass
//   is off the rotors' centre).
// - RollPitchTorquePerThrust (k_x, k_y): the coefficients of the input
//   constraints |tau_x| <= k_x nu_z, |tau_y| <= k_y nu_z that generalise the
//   paper's |tau_xy| <= nu_z a_l / 4 (Eq. (8)) to any geometry; see there.
// The functions that factor or invert A are defined in common/src/
// rotor_geometry.cc, so that a unit including this header does not compile
// Eigen's LU and SVD (they run at construction, not per tick).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "servobench/common/result.h"

namespace servobench {

inline constexpr int kRotorCount = 4;

enum class RotorLayout { kX, kPlus, kList };

struct RotorGeometry {
  RotorLayout layout = RotorLayout::kX;
  double arm_length_m = 0.25;                       // a_l, centre to rotor axis (kX, kPlus)
  std::array<Eigen::Vector3d, kRotorCount> positions_m{};  // kList: p_i, body frame
  std::array<double, kRotorCount> spin{-1.0, -1.0, 1.0, 1.0};  // kList: sigma_i (kX, kPlus: as above)
  double yaw_moment_per_thrust_m = 0.016;           // c: |tau_z| per N of thrust (N m / N)
  // kList, per rotor (nullopt: the common value): c_i, and the rotor's
  // thrust limit (N) in place of the actuator's common max_thrust_n.
  std::array<std::optional<double>, kRotorCount> rotor_yaw_moment_per_thrust_m{};
  std::array<std::optional<double>, kRotorCount> rotor_max_thrust_n{};

  // ok when valid, else the Error "<prefix>field: reason": a_l > 0 (symmetric
  // frames), c > 0, each c_i and per-rotor limit finite and > 0 (the limit
  // against the actuator's minimum and the hover load: VehicleParams,
  // MixerParams); for a list: finite positions, spins +-1, no two rotors
  // within 1 cm, roll and pitch torque independent of thrust, yaw
  // independent of them, and hover possible with every rotor pushing; per-
  // rotor values only with a list (the x and + frames are symmetric).
  [[nodiscard]] Status Validate(std::string_view prefix = "geometry.") const;
};

// Rotor positions p_i (body frame, m) in rotor order.
[[nodiscard]] inline std::array<Eigen::Vector3d, kRotorCount> RotorPositions(const RotorGeometry& geometry) {
  const double a = geometry.arm_length_m;
  if (geometry.layout == RotorLayout::kList) return geometry.positions_m;
  if (geometry.layout == RotorLayout::kX) {
    const double d = a / std::sqrt(2.0);
    return {Eigen::Vector3d(d, -d, 0), Eigen::Vector3d(-d, d, 0), Eigen::Vector3d(d, d, 0),
            Eigen::Vector3d(-d, -d, 0)};
  }
  return {Eigen::Vector3d(0, -a, 0), Eigen::Vector3d(0, a, 0), Eigen::Vector3d(a, 0, 0), Eigen::Vector3d(-a, 0, 0)};
}

// Spin signs sigma_i: the yaw reaction torque of rotor i is sigma_i c f_i.
[[nodiscard]] inline std::array<double, kRotorCount> RotorSpinSigns(const RotorGeometry& geometry) {
  if (geometry.layout == RotorLayout::kList) return geometry.spin;
  return {-1.0, -1.0, 1.0, 1.0};
}

// c_i of each rotor: its own value, else the common c.
[[nodiscard]] inline std::array<double, kRotorCount> RotorYawMomentsPerThrust(const RotorGeometry& geometry) {
  std::array<double, kRotorCount> c{};
  for (std::size_t i = 0; i < c.size(); ++i)
    c[i] = geometry.rotor_yaw_moment_per_thrust_m[i].value_or(geometry.yaw_moment_per_thrust_m);
  return c;
}

// sigma_i c_i / c: the yaw torque is c sum_i (sigma_i c_i / c) f_i. Exactly
// sigma_i when rotor i has no c_i of its own (c / c == 1), so that the
// physics' and the identification's yaw arithmetic with common c stays the
// single product c sum_i sigma_i f_i it was; the identification fits c with
// these ratios fixed.
[[nodiscard]] inline std::array<double, kRotorCount> RotorYawWeights(const RotorGeometry& geometry) {
  auto w = RotorSpinSigns(geometry);
  const auto c = RotorYawMomentsPerThrust(geometry);
  for (std::size_t i = 0; i < w.size(); ++i) w[i] *= c[i] / geometry.yaw_moment_per_thrust_m;
  return w;
}

// Each rotor's upper thrust limit (N): its own, else `common_max_thrust_n`.
[[nodiscard]] inline Eigen::Vector4d RotorMaxThrusts(const RotorGeometry& geometry, double common_max_thrust_n) {
  Eigen::Vector4d f_max;
  for (int i = 0; i < kRotorCount; ++i)
    f_max[i] = geometry.rotor_max_thrust_n[static_cast<std::size_t>(i)].value_or(common_max_thrust_n);
  return f_max;
}

// A with w = A f.
[[nodiscard]] Eigen::Matrix4d Allocation(const RotorGeometry& geometry);

// h = A^-1 e_4 (sums to 1). Exactly 1/4 on the symmetric frames (by
// symmetry; written out so that the mixer's arithmetic there is nu_z / 4).
[[nodiscard]] Eigen::Vector4d HoverShares(const RotorGeometry& geometry);

// The largest thrust with no torque that keeps every rotor within its upper
// limit: min_i f_max,i / h_i (f_max / max_i h_i with a common limit, exactly:
// division rounds monotonically; 4 f_max on the x/+ frames). The MPC's and
// the PID's nu_max (the upper thrust bound of (8)) is at most this.
[[nodiscard]] double MaxTorqueFreeThrust(const RotorGeometry& geometry, double common_max_thrust_n);

// The share of each rotor's hover thrust the roll/pitch box may use; the rest
// (1 - 1/sqrt(2), 29%) is left for yaw torque. 1/sqrt(2) is the share the
// paper's a_l / 4 uses on the X frame, so the rule below gives exactly
// a_l / 4 there (tests/common checks it with the X frame written as a list).
inline constexpr double kRollPitchShare = 0.70710678118654752440;

// (k_x, k_y) of |tau_x| <= k_x nu_z, |tau_y| <= k_y nu_z (the paper's (8)
// generalised). The rotor thrusts are f = h nu_z + r_x tau_x + r_y tau_y +
// r_z tau_z ([r_x r_y r_z h] = A^-1). The box is an inner approximation of
// the exact set {w : A^-1 w >= 0}: per axis the pure capacity
// K_x = min_i h_i / |r_xi| (the largest tau_x / nu_z before a rotor reaches
// zero), then both scaled by the largest lambda with
//   |r_xi| lambda K_x + |r_yi| lambda K_y <= kRollPitchShare h_i   for every i,
// so any (tau_x, tau_y) in the box leaves every rotor at least
// (1 - kRollPitchShare) h_i nu_z for yaw. Like (8) it is a cone in nu_z:
// it ignores the rotors' upper limit (the mixer's priorities handle that)
// and assumes a lower limit of 0. Symmetric frames: use a_l / 4 (the paper's
// formula) rather than this, so their numbers stay the paper's.
// Precondition: geometry.Validate() is ok.
[[nodiscard]] Eigen::Vector2d RollPitchTorquePerThrust(const RotorGeometry& geometry);

}  // namespace servobench
