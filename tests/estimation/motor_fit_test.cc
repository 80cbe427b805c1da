// The motor-model stage of identification (estimation/motor_fit.h): the
// spin-up and spin-down time constants of a Gazebo-style motor, and the
// thrust curve, from the body-z specific force. A real ESC (and Gazebo's
// SITL motor) spins down slower than up; fitting one symmetric lag biases
// the transient model, and a parameter the log cannot pin down must say so.
#include "result_value.h"
#include "servobench/estimation/motor_fit.h"

#include <cmath>
#include <random>
#include <vector>

#include <ceres/jet.h>
#include <gtest/gtest.h>

using servobench::testing::ErrorText;

namespace servobench::estimation {
namespace {

// Truth: Gazebo's Iris motor in the command c (N): thrust f_max (k0 + k1 x + k2 x^2), x = c / f_max.
struct Motor {
  double f_max = 7.07, k0 = 1.0 / 121, k1 = 20.0 / 121, k2 = 100.0 / 121;
  double T_up = 0.0125, T_down = 0.025;
  [[nodiscard]] double Thrust(double c) const {
    const double x = c / f_max;
    return f_max * (k0 + k1 * x + k2 * x * x);
  }
};

// A 100 Hz log of four rotors whose commands step randomly around hover,
// each rotor's thrust stepped at 1 kHz with the speed lag (exactly as
// physics/ does it), and f_z = sum f / m plus white noise.
FlightLog SimulatedLog(const Motor& m, double mass_kg, double noise, bool excite, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> step(0.0, 0.6), meas(0.0, noise);
  FlightLog log;
  log.columns.rotor_cmd = true;
  const double hover_cmd = 4.90;
  std::array<double, 4> w{}, cmd{};
  for (int i = 0; i < 4; ++i) { cmd[i] = hover_cmd; w[i] = std::sqrt(m.Thrust(cmd[i])); }
  const int rows = 4000;
  for (int k = 0; k < rows; ++k) {
    FlightLogSample s;
    s.t_s = 0.01 * k;
    double sum = 0.0;
    for (int i = 0; i < 4; ++i) sum += w[i] * w[i];
    s.specific_force_B_mps2 = Eigen::Vector3d(0, 0, sum / mass_kg + meas(rng));
    if (excite && k % 7 == 0) for (int i = 0; i < 4; ++i) cmd[i] = hover_cmd + step(rng);
    s.rotor_cmd_n = Eigen::Vector4d(cmd[0], cmd[1], cmd[2], cmd[3]);
    log.samples.push_back(s);
    for (int sub = 0; sub < 10; ++sub) {
      for (int i = 0; i < 4; ++i) {
        const double wt = std::sqrt(m.Thrust(cmd[i]));
        const double T = wt > w[i] ? m.T_up : m.T_down;
        w[i] = wt + (w[i] - wt) * std::exp(-0.001 / T);
      }
    }
  }
  return log;
}

// What FitMotor needs from the main fit: intervals (the whole log), the
// actuator, and a start for the mapping (a linear one, 1:1).
IdentificationResult Base(const FlightLog& log) {
  IdentificationResult base;
  base.status = IdentificationResult::Status::kConverged;
  base.actuator = ActuatorSignal::kRotorCommand;
  base.intervals.intervals = {{log.samples.front().t_s, log.samples.back().t_s}};
  base.parameters[static_cast<std::size_t>(ParameterId::kThrustScale)].value = 1.0;
  return base;
}

TEST(MotorFit, RecoversGazeboSpinUpAndSpinDownTimeConstants) {
  const Motor m;
  const FlightLog log = SimulatedLog(m, 1.5, 0.05, /*excite=*/true, 3);
  IdentificationOptions options;
  options.mass_kg = 1.5;
  const MotorFitResult r = FitMotor(log, options, Base(log), MotorFitOptions{});
  ASSERT_TRUE(r.ok()) << r.message;
  const auto& up = r.at(MotorParameterId::kTimeConstantUp);
  const auto& down = r.at(MotorParameterId::kTimeConstantDown);
  EXPECT_TRUE(up.identifiable) << up.note;
  EXPECT_TRUE(down.identifiable) << down.note;
  EXPECT_NEAR(up.value / m.T_up, 1.0, 0.10);
  EXPECT_NEAR(down.value / m.T_down, 1.0, 0.10);
  // The curve: g(u) = offset + scale (u - u0) + quad (u - u0)^2 against the truth at u0 and around it.
  const double u0 = r.command_center;
  for (const double du : {-0.5, 0.0, 0.5}) {
    const double g = r.at(MotorParameterId::kOffset).value + r.at(MotorParameterId::kScale).value * du +
                     r.at(MotorParameterId::kQuad).value * du * du;
    EXPECT_NEAR(g / m.Thrust(u0 + du), 1.0, 0.005) << du;
  }
  EXPECT_GT(r.r2_specific_force_z, 0.9);
}

TEST(MotorFit, HoverLogKeepsTheTimeConstantPriors) {
  // Constant commands excite no lag: both time constants keep their priors and say so.
  const Motor m;
  const FlightLog log = SimulatedLog(m, 1.5, 0.05, /*excite=*/false, 4);
  IdentificationOptions options;
  options.mass_kg = 1.5;
  MotorFitOptions motor;
  motor.prior_time_constant_up_s = 0.03;
  motor.prior_time_constant_down_s = 0.04;
  const MotorFitResult r = FitMotor(log, options, Base(log), motor);
  ASSERT_TRUE(r.ok()) << r.message;
  for (const auto id : {MotorParameterId::kTimeConstantUp, MotorParameterId::kTimeConstantDown}) {
    const auto& p = r.at(id);
    EXPECT_FALSE(p.identifiable) << ToString(id);
    EXPECT_EQ(p.value, p.prior) << ToString(id);
    EXPECT_NE(p.note.find("kept at the prior"), std::string::npos) << p.note;
  }
  // The thrust at the (single) command is still pinned by the specific force.
  EXPECT_NEAR(r.hover_thrust_n / m.Thrust(4.90), 1.0, 0.002);
}

TEST(MotorFit, LagResponseDerivativesMatchFiniteDifferences) {
  // The Jets through the lag (what Ceres differentiates) against central differences in T_up, T_down.
  using Jet = ceres::Jet<double, 2>;
  std::vector<double> t(200);
  std::vector<double> g(200);
  for (std::size_t k = 0; k < t.size(); ++k) {
    t[k] = 0.01 * static_cast<double>(k);
    g[k] = 3.0 + std::sin(0.37 * static_cast<double>(k)) + (k % 9 < 4 ? 0.8 : -0.6);
  }
  for (const MotorLag lag : {MotorLag::kThrust, MotorLag::kSpeed}) {
    std::vector<Jet> gj(g.size()), fj(g.size());
    for (std::size_t k = 0; k < g.size(); ++k) gj[k] = Jet(g[k]);
    const double up = 0.0125, down = 0.025;
    MotorLagResponse(lag, t.data(), gj.data(), 200, Jet(up, 0), Jet(down, 1), fj.data());
    const double h = 1e-7;
    std::vector<double> fp(g.size()), fm(g.size());
    for (int which = 0; which < 2; ++which) {
      const double dup = which == 0 ? h : 0.0, ddown = which == 1 ? h : 0.0;
      MotorLagResponse(lag, t.data(), g.data(), 200, up + dup, down + ddown, fp.data());
      MotorLagResponse(lag, t.data(), g.data(), 200, up - dup, down - ddown, fm.data());
      for (std::size_t k = 0; k < g.size(); ++k) {
        const double fd = (fp[k] - fm[k]) / (2 * h);
        ASSERT_NEAR(fj[k].v[which], fd, 1e-5 * (1.0 + std::abs(fd))) << "lag " << static_cast<int>(lag) << " k " << k;
      }
    }
  }
}

TEST(MotorFit, RejectsBadOptionsNamingTheField) {
  MotorFitOptions o;
  o.prior_time_constant_down_s = -1.0;
  EXPECT_EQ(ErrorText(o.Validate(), ""), "prior_time_constant_down_s: must be > 0, got -1");
}

}  // namespace
}  // namespace servobench::estimation
