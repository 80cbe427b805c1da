// The MPC's roll/pitch torque bounds for a listed rotor geometry
// (RollPitchTorquePerThrust, servobench/common/rotor_geometry.h) against the
// exact per-rotor limits: the rotors must be able to produce every input the
// MPC may choose (else the mixer silently cuts the torque the prediction
// relied on), the box should not be smaller than its rule says, and on the
// X frame the rule must reduce to the paper's a_l / 4.
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "result_value.h"
#include "servobench/common/rotor_geometry.h"
#include "servobench/controllers/discretization.h"
#include "servobench/controllers/mpc_qp.h"
#include "servobench/controllers/quadrotor_model.h"

using servobench::testing::IsOk;
using servobench::testing::ErrorText;

namespace servobench {
namespace {

// Four rotors near the X frame's diagonals: random angles (+-20 deg), arms
// (0.1..0.35 m), heights, and a centre-of-mass offset of up to 3 cm; PX4's spins.
RotorGeometry RandomGeometry(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> angle(-0.35, 0.35), arm(0.1, 0.35), z(-0.03, 0.03), offset(-0.03, 0.03);
  const double base_deg[4] = {-45.0, 135.0, 45.0, -135.0};  // front-right, rear-left, front-left, rear-right
  RotorGeometry g;
  g.layout = RotorLayout::kList;
  g.yaw_moment_per_thrust_m = std::uniform_real_distribution<double>(0.01, 0.08)(rng);
  const Eigen::Vector3d com(offset(rng), offset(rng), 0.0);
  for (std::size_t i = 0; i < 4; ++i) {
    const double a = base_deg[i] * M_PI / 180.0 + angle(rng), r = arm(rng);
    g.positions_m[i] = Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z(rng)) - com;
  }
  g.spin = {-1.0, -1.0, 1.0, 1.0};
  return g;
}

RotorGeometry XAsList(double arm_m) {
  RotorGeometry x;
  x.arm_length_m = arm_m;
  RotorGeometry g = x;
  g.layout = RotorLayout::kList;
  g.positions_m = RotorPositions(x);
  g.spin = RotorSpinSigns(x);
  return g;
}

// Rotor thrusts for wrench w (exact inverse of the allocation).
Eigen::Vector4d Thrusts(const RotorGeometry& g, const Eigen::Vector4d& w) {
  return Allocation(g).partialPivLu().solve(w);
}

// Per-rotor values only make sense with an explicit list: on the symmetric
// frames every rotor has the common values, and the x/+ code paths (the
// paper's a_l / 4, the 1/4 hover shares) would silently ignore them.
TEST(TorqueBoundsTest, PerRotorValuesOnASymmetricFrameAreRejected) {
  RotorGeometry x;
  EXPECT_TRUE(IsOk(x.Validate()));
  x.rotor_max_thrust_n[2] = 6.0;
  EXPECT_EQ(ErrorText(x.Validate(), "(valid)"),
            "geometry.list[2].max_thrust_n: a per-rotor value needs an explicit rotor list; the x layout is "
            "symmetric (set the common value instead)");
  RotorGeometry plus;
  plus.layout = RotorLayout::kPlus;
  plus.rotor_yaw_moment_per_thrust_m[0] = 0.02;
  EXPECT_EQ(ErrorText(plus.Validate("rotors."), "(valid)"),
            "rotors.list[0].yaw_moment_per_thrust_m: a per-rotor value needs an explicit rotor list; the + layout "
            "is symmetric (set the common value instead)");
  // The same values on the X frame written as a list are fine.
  RotorGeometry listed = XAsList(0.25);
  listed.rotor_max_thrust_n[2] = 6.0;
  listed.rotor_yaw_moment_per_thrust_m[0] = 0.02;
  EXPECT_TRUE(IsOk(listed.Validate()));
}

TEST(TorqueBoundsTest, XFrameWrittenAsAListGivesThePapersArmLengthOverFour) {
  // The rule's yaw reserve was chosen so; a mismatch would change how an X
  // frame given by a PX4 log flies compared with `layout: x`.
  for (const double arm : {0.1, 0.25, 0.4}) {
    const Eigen::Vector2d k = RollPitchTorquePerThrust(XAsList(arm));
    EXPECT_NEAR(k[0], arm / 4.0, 1e-15);
    EXPECT_NEAR(k[1], arm / 4.0, 1e-15);
  }
}

TEST(TorqueBoundsTest, HoverSharesGiveThrustWithoutTorque) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const RotorGeometry g = RandomGeometry(rng);
    if (!g.Validate().ok()) continue;
    const Eigen::Vector4d h = HoverShares(g);
    const Eigen::Vector4d w = Allocation(g) * (10.0 * h);
    EXPECT_NEAR(w.head<3>().norm(), 0.0, 1e-12);
    EXPECT_NEAR(w[3], 10.0, 1e-12);
  }
}

// The box |tau_x| <= k_x nu, |tau_y| <= k_y nu with |tau_z| within the
// reserve keeps every rotor at or above zero thrust (sound), and at a corner
// with tau_z = 0 some rotor sits exactly at its reserve (the box is as large
// as the rule allows). Rotor thrusts are affine in the wrench, so the
// corners of the box decide for all of it.
TEST(TorqueBoundsTest, BoxIsInsideTheExactRotorLimitsForRandomGeometries) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> thrust(2.0, 40.0);
  int checked = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const RotorGeometry g = RandomGeometry(rng);
    if (!g.Validate().ok()) continue;
    ++checked;
    const Eigen::Vector2d k = RollPitchTorquePerThrust(g);
    ASSERT_TRUE(k.allFinite() && k.minCoeff() > 0.0) << trial;
    const Eigen::Vector4d h = HoverShares(g);
    const Eigen::Matrix4d inverse = Allocation(g).inverse();
    const double nu = thrust(rng);
    // The yaw torque the reserve holds: min_i (1 - share) h_i nu / |r_zi|.
    double yaw_room = INFINITY;
    for (int i = 0; i < 4; ++i) yaw_room = std::min(yaw_room, (1.0 - kRollPitchShare) * h[i] * nu / std::abs(inverse(i, 2)));
    double tightest = INFINITY;  // min over corners and rotors of f_i - (1 - share) h_i nu at tau_z = 0
    for (const double sx : {-1.0, 1.0}) {
      for (const double sy : {-1.0, 1.0}) {
        for (const double sz : {-1.0, 0.0, 1.0}) {
          const Eigen::Vector4d w(sx * k[0] * nu, sy * k[1] * nu, sz * yaw_room, nu);
          const Eigen::Vector4d f = Thrusts(g, w);
          EXPECT_GE(f.minCoeff(), -1e-12 * nu) << "trial " << trial << " corner " << sx << sy << sz;
          if (sz == 0.0) tightest = std::min(tightest, (f - (1.0 - kRollPitchShare) * nu * h).minCoeff());
        }
      }
    }
    EXPECT_NEAR(tightest, 0.0, 1e-12 * nu) << trial;
    // Never beyond an axis's exact pure capacity (largest tau / nu with the other torques 0).
    for (int axis = 0; axis < 2; ++axis) {
      double capacity = INFINITY;
      for (int i = 0; i < 4; ++i)
        if (inverse(i, axis) != 0.0) capacity = std::min(capacity, h[i] / std::abs(inverse(i, axis)));
      EXPECT_LT(k[axis], capacity) << trial;
    }
  }
  EXPECT_GT(checked, 400);
}

// RandomGeometry with each rotor's own c_i (0.5..1.5 of the common c) and
// upper limit (6..12 N), as PX4's CA_ROTOR{i}_KM and unequal motors give.
RotorGeometry RandomUnequalGeometry(std::mt19937_64& rng) {
  RotorGeometry g = RandomGeometry(rng);
  std::uniform_real_distribution<double> ratio(0.5, 1.5), limit(6.0, 12.0);
  for (std::size_t i = 0; i < 4; ++i) {
    g.rotor_yaw_moment_per_thrust_m[i] = ratio(rng) * g.yaw_moment_per_thrust_m;
    g.rotor_max_thrust_n[i] = limit(rng);
  }
  return g;
}

// How (8) is derived from per-rotor limits, checked against the exact set
// {w : 0 <= A^-1 w <= f_max,i}: nu_max = MaxTorqueFreeThrust is the largest
// torque-free thrust (one rotor exactly at its own limit there); the box
// k nu (k from the allocation with the c_i) stays above every rotor's lower
// limit at any thrust, and inside every rotor's own upper limit up to
// nu_max / (1 + kRollPitchShare); between that and nu_max the box can ask a
// rotor for more than it has (the form of (8) is a cone in nu_z) and the
// mixer's priorities scale roll/pitch; at nu_max itself it does.
TEST(TorqueBoundsTest, PerRotorLimitsGiveTheThrustBoundAndABoxInsideTheExactSet) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double common_max_n = 9.0;
  int checked = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const RotorGeometry g = RandomUnequalGeometry(rng);
    if (!g.Validate().ok()) continue;
    ++checked;
    const Eigen::Vector4d f_max = RotorMaxThrusts(g, common_max_n);
    const double nu_max = MaxTorqueFreeThrust(g, common_max_n);
    const Eigen::Vector4d at_top = Thrusts(g, Eigen::Vector4d(0, 0, 0, nu_max));
    EXPECT_LE((at_top - f_max).maxCoeff(), 1e-12 * nu_max) << trial;
    EXPECT_NEAR((at_top - f_max).maxCoeff(), 0.0, 1e-12 * nu_max) << trial;
    const Eigen::Vector2d k = RollPitchTorquePerThrust(g);
    const double nu_full = nu_max / (1.0 + kRollPitchShare);
    bool top_corner_exceeds = false;
    for (const double sx : {-1.0, 1.0}) {
      for (const double sy : {-1.0, 1.0}) {
        const double nu = unit(rng) * nu_full;
        const Eigen::Vector4d f = Thrusts(g, Eigen::Vector4d(sx * k[0] * nu, sy * k[1] * nu, 0.0, nu));
        EXPECT_GE(f.minCoeff(), -1e-12 * nu_max) << trial;
        EXPECT_LE((f - f_max).maxCoeff(), 1e-12 * nu_max) << trial << " nu " << nu;
        const Eigen::Vector4d top =
            Thrusts(g, Eigen::Vector4d(sx * k[0] * nu_max, sy * k[1] * nu_max, 0.0, nu_max));
        EXPECT_GE(top.minCoeff(), -1e-12 * nu_max) << trial;
        top_corner_exceeds |= (top - f_max).maxCoeff() > 1e-9;
      }
    }
    EXPECT_TRUE(top_corner_exceeds) << trial;
  }
  EXPECT_GT(checked, 400);
}

TEST(TorqueBoundsTest, CommonValuesGiveBitIdenticalAllocationAndBounds) {
  // Keys absent must reproduce the model from before the per-rotor keys,
  // bit for bit (every shipped scenario's metrics depend on it); giving every
  // rotor the common value explicitly must too.
  std::mt19937_64 rng(29);
  for (int trial = 0; trial < 100; ++trial) {
    const RotorGeometry g = RandomGeometry(rng);
    if (!g.Validate().ok()) continue;
    RotorGeometry explicit_common = g;
    for (std::size_t i = 0; i < 4; ++i) {
      explicit_common.rotor_yaw_moment_per_thrust_m[i] = g.yaw_moment_per_thrust_m;
      explicit_common.rotor_max_thrust_n[i] = 9.0;
    }
    const auto sigma = RotorSpinSigns(g);
    const auto weights = RotorYawWeights(explicit_common);
    for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(weights[i], sigma[i]);
    EXPECT_EQ(Allocation(g), Allocation(explicit_common));
    EXPECT_EQ(RollPitchTorquePerThrust(g), RollPitchTorquePerThrust(explicit_common));
    EXPECT_EQ(MaxTorqueFreeThrust(explicit_common, 9.0), 9.0 / HoverShares(g).maxCoeff());
  }
}

// The MPC with these coefficients: a large attitude error drives the torque
// rows active, and every planned input is a wrench the rotors can produce.
TEST(TorqueBoundsTest, MpcPlansOnlyWrenchesTheRotorsCanProduce) {
  RotorGeometry iris;
  iris.layout = RotorLayout::kList;
  iris.positions_m = {Eigen::Vector3d(0.13, -0.22, 0), Eigen::Vector3d(-0.13, 0.20, 0), Eigen::Vector3d(0.13, 0.22, 0),
                      Eigen::Vector3d(-0.13, -0.20, 0)};
  iris.yaw_moment_per_thrust_m = 0.05;
  ASSERT_TRUE(IsOk(iris.Validate()));
  controllers::QuadrotorParams params;
  params.inertia_kgm2 = Eigen::Vector3d(0.029, 0.029, 0.055);
  const auto lin = controllers::LinearizeAtHover(params);
  const controllers::DiscreteLinearModel model = controllers::DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  controllers::MpcOptions options;
  const Eigen::Vector2d k = RollPitchTorquePerThrust(iris);
  options.torque_per_thrust_m = std::array<double, 2>{k.x(), k.y()};
  options.yaw_torque_limit_nm = 0.05;
  const auto qp = testing::ValueOrFail(controllers::MpcQp::Create(model, params, options));
  controllers::MpcWorkspace ws(*qp);
  controllers::State x0 = controllers::State::Zero();
  x0[3] = 0.3, x0[4] = -0.3, x0[5] = 0.1;  // roll, pitch, yaw errors (rad)
  const controllers::State hover = controllers::State::Zero();
  const controllers::MpcSolution& sol = qp->Solve(x0, {&hover, 1}, ws);
  ASSERT_EQ(sol.status, controllers::MpcSolution::Status::kSolved);
  bool torque_row_active = false;
  for (const auto& a : sol.active)
    torque_row_active |= a.kind >= controllers::ConstraintKind::kRollTorqueUpper &&
                         a.kind <= controllers::ConstraintKind::kPitchTorqueLower;
  EXPECT_TRUE(torque_row_active);
  const double mg = params.HoverThrustN();
  for (const controllers::Input& du : sol.du) {
    const Eigen::Vector4d f = Thrusts(iris, Eigen::Vector4d(du[0], du[1], du[2], mg + du[3]));
    EXPECT_GE(f.minCoeff(), -1e-9) << du.transpose();
  }
}

// The same with unequal propellers (c_i) and motors (limits): the MPC's rows
// from the per-rotor values (k from the allocation with the c_i, nu_max from
// MaxTorqueFreeThrust as the scenario reader sets them) plan only wrenches
// within every rotor's own limits.
TEST(TorqueBoundsTest, MpcWithPerRotorValuesPlansWithinEachRotorsOwnLimits) {
  RotorGeometry iris;
  iris.layout = RotorLayout::kList;
  iris.positions_m = {Eigen::Vector3d(0.13, -0.22, 0), Eigen::Vector3d(-0.13, 0.20, 0), Eigen::Vector3d(0.13, 0.22, 0),
                      Eigen::Vector3d(-0.13, -0.20, 0)};
  iris.yaw_moment_per_thrust_m = 0.05;
  iris.rotor_yaw_moment_per_thrust_m = {0.06, 0.05, 0.045, 0.055};
  iris.rotor_max_thrust_n = {8.5, 9.0, 9.5, 8.0};
  ASSERT_TRUE(IsOk(iris.Validate()));
  controllers::QuadrotorParams params;
  params.inertia_kgm2 = Eigen::Vector3d(0.029, 0.029, 0.055);
  const auto lin = controllers::LinearizeAtHover(params);
  const controllers::DiscreteLinearModel model = controllers::DiscretizeZoh(lin.A_c, lin.B_c, 0.01);
  controllers::MpcOptions options;
  const Eigen::Vector2d k = RollPitchTorquePerThrust(iris);
  options.torque_per_thrust_m = std::array<double, 2>{k.x(), k.y()};
  options.yaw_torque_limit_nm = 0.05;
  const double mg = params.HoverThrustN();
  options.max_thrust_to_weight = std::min(options.max_thrust_to_weight, MaxTorqueFreeThrust(iris, 9.0) / mg);
  const auto qp = testing::ValueOrFail(controllers::MpcQp::Create(model, params, options));
  controllers::MpcWorkspace ws(*qp);
  controllers::State x0 = controllers::State::Zero();
  x0[3] = 0.3, x0[4] = -0.3, x0[5] = 0.1;
  const controllers::State hover = controllers::State::Zero();
  const controllers::MpcSolution& sol = qp->Solve(x0, {&hover, 1}, ws);
  ASSERT_EQ(sol.status, controllers::MpcSolution::Status::kSolved);
  const Eigen::Vector4d f_max = RotorMaxThrusts(iris, 9.0);
  const double nu_full = MaxTorqueFreeThrust(iris, 9.0) / (1.0 + kRollPitchShare);
  for (const controllers::Input& du : sol.du) {
    ASSERT_LE(mg + du[3], nu_full);  // where the box is inside the upper limits (test above)
    const Eigen::Vector4d f = Thrusts(iris, Eigen::Vector4d(du[0], du[1], du[2], mg + du[3]));
    EXPECT_GE(f.minCoeff(), -1e-9) << du.transpose();
    EXPECT_LE((f - f_max).maxCoeff(), 1e-9) << du.transpose();
  }
}

}  // namespace
}  // namespace servobench
