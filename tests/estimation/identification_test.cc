// Identification (estimation/identification.h) against logs simulated by an
// independent plain-Eigen integrator of the same equations (simulated_flight.h),
// with paper_real's sensor noise.
#include "result_value.h"
#include "servobench/estimation/identification.h"

#include "simulated_flight.h"

#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

using servobench::testing::IsOk;
using servobench::testing::ErrorText;

namespace se = servobench::estimation;
using se::ParameterId;

namespace {

using servobench::testing::Flight;
using servobench::testing::kConst;
using servobench::testing::kLin;
using servobench::testing::kQuad;
using servobench::testing::Simulate;
using servobench::testing::Truth;

se::IdentificationOptions OptionsFor(const Truth& truth) {
  se::IdentificationOptions o;
  o.mass_kg = truth.mass_kg;
  o.geometry.layout = truth.plus_layout ? se::RotorLayout::kPlus : se::RotorLayout::kX;
  o.geometry.arm_length_m = truth.arm_m;
  o.geometry.yaw_moment_per_thrust_m = truth.c_m;
  return o;
}

double Rel(double est, double truth) { return std::abs(est / truth - 1.0); }

}  // namespace

// The T-sensitivities feed the Jacobian of every residual (via the cache's
// first-order expansion), so they must be the derivatives of y and z.
TEST(LagFilter, DerivativesMatchCentralDifferences) {
  std::vector<double> t, g;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 5.0), jitter(0.008, 0.012);
  double time = 0.0;
  for (int k = 0; k < 400; ++k) {
    t.push_back(time);
    time += jitter(rng);
    g.push_back(u(rng));
  }
  for (double T : {0.005, 0.03, 0.2}) {
    const auto r = se::LagFilter(t, g, T);
    const double eps = 1e-6 * T;
    const auto rp = se::LagFilter(t, g, T + eps), rm = se::LagFilter(t, g, T - eps);
    for (std::size_t k = 0; k < t.size(); ++k) {
      EXPECT_NEAR(r.dy_dT[k], (rp.y[k] - rm.y[k]) / (2 * eps), 1e-5 * (1 + std::abs(r.dy_dT[k]))) << T << " " << k;
      EXPECT_NEAR(r.dz_dT[k], (rp.z[k] - rm.z[k]) / (2 * eps), 1e-5 * (1 + std::abs(r.dz_dT[k]))) << T << " " << k;
    }
  }
}

// z is the interval mean the rotational residual uses as the torque average:
// compare with a fine numerical integral of the continuous lag.
TEST(LagFilter, IntervalMeanMatchesFineIntegration) {
  const std::vector<double> t = {0.0, 0.01, 0.02, 0.035, 0.05};
  const std::vector<double> g = {1.0, 3.0, -2.0, 0.5, 0.5};
  const double T = 0.02;
  const auto r = se::LagFilter(t, g, T);
  double y = g[0];
  for (std::size_t k = 0; k + 1 < t.size(); ++k) {
    const int m = 100000;
    const double dt = (t[k + 1] - t[k]) / m;
    double sum = 0.0;
    for (int j = 0; j < m; ++j) {
      const double y_mid = g[k] + (y - g[k]) * std::exp(-(j + 0.5) * dt / T);
      sum += y_mid * dt;
    }
    EXPECT_NEAR(r.z[k], sum / (t[k + 1] - t[k]), 1e-9);
    y = g[k] + (y - g[k]) * std::exp(-(t[k + 1] - t[k]) / T);
    EXPECT_NEAR(r.y[k + 1], y, 1e-12);
  }
}

// The headline accuracy: thrust mapping within 0.3%, inertia within
// 5%, for several true vehicles, with the default sensor noise.
TEST(Identification, RecoversThrustMappingAndInertiaForSeveralVehicles) {
  std::vector<Truth> truths(3);
  truths[1].inertia = {0.034, 0.046, 0.080};
  truths[1].mass_kg = 1.5;
  truths[1].scale = 1.04;
  truths[1].offset_n = 0.15;
  truths[1].time_constant_s = 0.02;
  truths[2].inertia = {0.02, 0.025, 0.04};
  truths[2].mass_kg = 1.1;
  truths[2].scale = 0.92;
  truths[2].offset_n = -0.1;
  truths[2].time_constant_s = 0.05;
  truths[2].plus_layout = true;
  truths[2].arm_m = 0.2;
  for (std::size_t i = 0; i < truths.size(); ++i) {
    const Truth& tr = truths[i];
    Flight fl;
    fl.seed = 10 + i;
    fl.duration_s = 40;
    const auto log = Simulate(tr, fl);
    const auto res = se::Identify(log, OptionsFor(tr));
    ASSERT_TRUE(res.ok()) << res.message;
    SCOPED_TRACE("vehicle " + std::to_string(i));
    EXPECT_EQ(res.status, se::IdentificationResult::Status::kConverged);
    const auto& s = res.at(ParameterId::kThrustScale);
    const auto& o = res.at(ParameterId::kThrustOffset);
    EXPECT_TRUE(s.identifiable);
    EXPECT_TRUE(o.identifiable);
    EXPECT_LT(Rel(s.value, tr.scale), 0.003) << s.value;
    // The thrust at hover command, the number the steady state depends on.
    const double hover_cmd = tr.mass_kg * 9.81 / 4;
    EXPECT_LT(Rel(s.value * hover_cmd + o.value, tr.scale * hover_cmd + tr.offset_n), 0.003);
    for (int a = 0; a < 3; ++a) {
      const auto& J = res.at(static_cast<ParameterId>(static_cast<int>(ParameterId::kInertiaX) + a));
      EXPECT_TRUE(J.identifiable) << a;
      EXPECT_LT(Rel(J.value, tr.inertia[a]), 0.05) << a << ": " << J.value;
    }
    const auto& T = res.at(ParameterId::kTimeConstant);
    EXPECT_TRUE(T.identifiable);
    EXPECT_LT(Rel(T.value, tr.time_constant_s), 0.15) << T.value;
    const auto& drag = res.at(ParameterId::kLinearDrag);
    if (drag.identifiable) {
      EXPECT_NEAR(drag.value, tr.drag, 4 * drag.std + 1e-3);
    }
    // Held-out fit: the residual is the noise level, R^2 high.
    EXPECT_GT(res.validation.windows, 10);
    EXPECT_LT(res.validation.rms_specific_force_mps2, 2 * fl.force_sigma);
    EXPECT_GT(res.validation.r2_specific_force, 0.9);
    EXPECT_GT(res.validation.r2_angular_accel, 0.9);
  }
}

// The reported standard deviations mean something: over 50 noisy logs of the
// same vehicle, the truth lies within 3 sigma for the large majority. Short
// (15 s) logs keep this fast; all parameters are checked, not only (6a).
TEST(Identification, StandardDeviationsAreConsistentOver50Logs) {
  const Truth tr;
  const std::array<ParameterId, 5> ids = {ParameterId::kThrustScale, ParameterId::kThrustOffset, ParameterId::kInertiaX,
                                          ParameterId::kInertiaY, ParameterId::kInertiaZ};
  const std::array<double, 5> truth = {tr.scale, tr.offset_n, tr.inertia.x(), tr.inertia.y(), tr.inertia.z()};
  std::array<int, 5> inside{}, identified{};
  const int logs = 50;
  for (int l = 0; l < logs; ++l) {
    Flight fl;
    fl.duration_s = 15;
    fl.seed = 1000 + static_cast<std::uint64_t>(l);
    const auto res = se::Identify(Simulate(tr, fl), OptionsFor(tr));
    ASSERT_TRUE(res.ok()) << res.message;
    for (std::size_t j = 0; j < ids.size(); ++j) {
      const auto& p = res.at(ids[j]);
      if (!p.identifiable) continue;
      ++identified[j];
      ASSERT_GT(p.std, 0.0);
      if (std::abs(p.value - truth[j]) <= 3 * p.std) ++inside[j];
    }
  }
  for (std::size_t j = 0; j < ids.size(); ++j) {
    SCOPED_TRACE(std::string(se::ToString(ids[j])));
    EXPECT_EQ(identified[j], logs);
    EXPECT_GE(inside[j], 45) << inside[j] << " of " << identified[j];  // 3 sigma holds 99.7% when consistent
  }
}

// A pure hover log excites nothing: the inertia is reported not identifiable
// at its prior, and scale vs offset are not separable (offset kept at its
// prior, the scale then only conditional), never a confident wrong number.
TEST(Identification, HoverLogReportsInertiaAndOffsetNotIdentifiable) {
  const Truth tr;
  Flight fl;
  fl.excite = false;
  fl.duration_s = 10;
  const auto res = se::Identify(Simulate(tr, fl), OptionsFor(tr));
  ASSERT_TRUE(res.ok()) << res.message;
  const auto opts = OptionsFor(tr);
  for (int a = 0; a < 3; ++a) {
    const auto& J = res.at(static_cast<ParameterId>(static_cast<int>(ParameterId::kInertiaX) + a));
    EXPECT_FALSE(J.identifiable) << a << ": " << J.value << " +- " << J.std;
    EXPECT_EQ(J.value, opts.prior_inertia_kgm2[a]);
    EXPECT_FALSE(J.note.empty());
  }
  const auto& o = res.at(ParameterId::kThrustOffset);
  const auto& s = res.at(ParameterId::kThrustScale);
  EXPECT_FALSE(o.identifiable && s.identifiable) << "scale and offset separated from a hover log";
  EXPECT_FALSE(o.identifiable);
  EXPECT_EQ(o.value, opts.prior_thrust_offset_n);
  // What hover does determine: the hover thrust, i.e. scale given offset 0 (truth 0).
  EXPECT_TRUE(s.identifiable);
  EXPECT_LT(Rel(s.value, tr.scale), 0.003);
  EXPECT_NE(s.note.find("conditional"), std::string::npos);
  EXPECT_FALSE(res.at(ParameterId::kTimeConstant).identifiable);
}

// A PX4-like throttle log: the quadratic mapping thrust = kq u^2 + ku u + k0.
TEST(Identification, RecoversQuadraticThrottleMapping) {
  const Truth tr;
  Flight fl;
  fl.throttle = true;
  fl.duration_s = 40;
  const auto res = se::Identify(Simulate(tr, fl), OptionsFor(tr));
  ASSERT_TRUE(res.ok()) << res.message;
  EXPECT_EQ(res.actuator, se::ActuatorSignal::kMotorThrottle);
  const double kq = res.at(ParameterId::kThrustQuad).value, ku = res.at(ParameterId::kThrustScale).value,
               k0 = res.at(ParameterId::kThrustOffset).value;
  // Thrust over the flown throttle range within 0.3%.
  for (double u : {0.45, 0.5, 0.55}) {
    const double truth = kQuad * u * u + kLin * u + kConst;
    const double x = u - res.throttle_center;
    EXPECT_LT(Rel(kq * x * x + ku * x + k0, truth), 0.003) << u;
  }
  EXPECT_LT(Rel(res.at(ParameterId::kInertiaX).value, tr.inertia.x()), 0.05);
}

// Logs with only the commanded wrench (thrust_cmd_n + tau_*_cmd_nm): the
// rotor commands are recovered with the known allocation, same accuracy.
TEST(Identification, WrenchOnlyLogUsesTheAllocation) {
  const Truth tr;
  Flight fl;
  fl.duration_s = 30;
  auto log = Simulate(tr, fl);
  log.columns.rotor_cmd = false;
  const auto res = se::Identify(log, OptionsFor(tr));
  ASSERT_TRUE(res.ok()) << res.message;
  EXPECT_EQ(res.actuator, se::ActuatorSignal::kWrenchCommand);
  EXPECT_LT(Rel(res.at(ParameterId::kThrustScale).value, tr.scale), 0.003);
  EXPECT_LT(Rel(res.at(ParameterId::kInertiaX).value, tr.inertia.x()), 0.05);
  EXPECT_LT(Rel(res.at(ParameterId::kInertiaY).value, tr.inertia.y()), 0.05);
}

// A log the model cannot explain (here: the specific force of a vehicle
// standing on the ground, +g plus noise, while the commands vary) must not
// yield precise-looking numbers: everything is withdrawn.
TEST(Identification, LogTheModelDoesNotExplainIsModelMismatch) {
  const Truth tr;
  Flight fl;
  fl.duration_s = 10;
  auto log = Simulate(tr, fl);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 0.05);
  for (auto& s : log.samples) s.specific_force_B_mps2 = Eigen::Vector3d(n(rng), n(rng), 9.81 + n(rng));
  const auto res = se::Identify(log, OptionsFor(tr));
  EXPECT_EQ(res.status, se::IdentificationResult::Status::kModelMismatch) << res.message;
  EXPECT_NE(res.message.find("R^2"), std::string::npos) << res.message;
  for (const auto& p : res.parameters) EXPECT_FALSE(p.identifiable) << se::ToString(p.id);
  EXPECT_TRUE(res.covariance_ids.empty());
}

TEST(Identification, RejectsBadInputWithClearErrors) {
  const Truth tr;
  Flight fl;
  fl.duration_s = 1.0;
  auto res = se::Identify(Simulate(tr, fl), OptionsFor(tr));
  EXPECT_EQ(res.status, se::IdentificationResult::Status::kInvalidInput);
  EXPECT_NE(res.message.find("too short"), std::string::npos) << res.message;

  fl.duration_s = 5.0;
  auto log = Simulate(tr, fl);
  auto opts = OptionsFor(tr);
  opts.mass_kg = 0;
  res = se::Identify(log, opts);
  EXPECT_NE(res.message.find("mass_kg"), std::string::npos) << res.message;

  log.columns.rotor_cmd = false;
  log.columns.wrench_cmd = false;
  res = se::Identify(log, OptionsFor(tr));
  EXPECT_EQ(res.status, se::IdentificationResult::Status::kInvalidInput);
  EXPECT_NE(res.message.find("rotor0_cmd_n"), std::string::npos) << res.message;

  log.columns.rotor_cmd = true;
  log.columns.wrench_cmd = true;
  log.samples[100].specific_force_B_mps2.x() = std::nan("");
  res = se::Identify(log, OptionsFor(tr));
  EXPECT_NE(res.message.find("row 100"), std::string::npos) << res.message;
}

namespace {

// PX4 SITL's Iris as its CA_ROTOR* parameters give it (FRD -> FLU, the rotor
// order of physics/rotor.h): front pair at x = 0.1515, y = -/+0.245, rear pair
// at x = -0.1515, y = +/-0.1875; yaw moment 0.05 m per N, three times ours.
Eigen::Matrix<double, 3, 4> IrisPositions() {
  Eigen::Matrix<double, 3, 4> P;
  P << 0.1515, -0.1515, 0.1515, -0.1515,  //
      -0.245, 0.1875, 0.245, -0.1875,     //
      0, 0, 0, 0;
  return P;
}

se::RotorGeometry ListGeometry(const Eigen::Matrix<double, 3, 4>& P, double c) {
  se::RotorGeometry g;
  g.layout = se::RotorLayout::kList;
  for (int i = 0; i < 4; ++i) g.positions_m[static_cast<std::size_t>(i)] = P.col(i);
  g.yaw_moment_per_thrust_m = c;
  return g;
}

}  // namespace

// An asymmetric frame: with its own geometry the inertia comes out within
// 5% on every axis; with the symmetric default x frame the lever arms are
// wrong and so is the roll/pitch inertia (what identification did before
// rotor lists existed).
TEST(Identification, AsymmetricFrameNeedsItsOwnGeometry) {
  Truth tr;
  tr.mass_kg = 1.5;
  tr.inertia = {0.029, 0.029, 0.055};
  tr.c_m = 0.05;
  tr.positions_m = IrisPositions();
  Flight fl;
  fl.duration_s = 40;
  fl.seed = 31;
  const auto log = Simulate(tr, fl);
  se::IdentificationOptions o;
  o.mass_kg = tr.mass_kg;
  o.geometry = ListGeometry(IrisPositions(), 0.05);
  ASSERT_TRUE(IsOk(o.geometry.Validate()));
  const auto res = se::Identify(log, o);
  ASSERT_TRUE(res.ok()) << res.message;
  for (int a = 0; a < 3; ++a) {
    const auto& J = res.at(static_cast<ParameterId>(static_cast<int>(ParameterId::kInertiaX) + a));
    EXPECT_TRUE(J.identifiable) << a;
    EXPECT_LT(Rel(J.value, tr.inertia[a]), 0.05) << a << ": " << J.value;
  }
  EXPECT_GT(res.validation.r2_angular_accel, 0.9);

  se::IdentificationOptions symmetric;
  symmetric.mass_kg = tr.mass_kg;
  symmetric.geometry.yaw_moment_per_thrust_m = 0.05;
  const auto wrong = se::Identify(log, symmetric);
  const auto& Jx = wrong.at(ParameterId::kInertiaX);
  EXPECT_TRUE(!Jx.identifiable || Rel(Jx.value, tr.inertia.x()) > 0.05) << Jx.value;
}

TEST(Identification, BadRotorListsAreClearErrors) {
  auto message = [](const se::RotorGeometry& g) { return ErrorText(g.Validate(), "(valid)"); };
  se::RotorGeometry coincident = ListGeometry(IrisPositions(), 0.05);
  coincident.positions_m[3] = coincident.positions_m[1];
  EXPECT_EQ(message(coincident), "geometry.list[3].position_m: within 1 cm of rotor 1 (coincident rotors)");
  Eigen::Matrix<double, 3, 4> line;
  line << 0.1, 0.2, -0.1, -0.2, 0, 0, 0, 0, 0, 0, 0, 0;  // all on the x axis: no roll torque
  EXPECT_NE(message(ListGeometry(line, 0.05)).find("cannot produce roll and pitch torque"), std::string::npos);
  se::RotorGeometry same_spin = ListGeometry(IrisPositions(), 0.05);
  same_spin.spin = {1, 1, 1, 1};
  EXPECT_NE(message(same_spin).find("yaw torque is not independent"), std::string::npos) << message(same_spin);
  se::RotorGeometry nan = ListGeometry(IrisPositions(), 0.05);
  nan.positions_m[2].y() = std::nan("");
  EXPECT_EQ(message(nan), "geometry.list[2].position_m: must be finite");
}
