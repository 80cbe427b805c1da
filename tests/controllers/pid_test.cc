#include "result_value.h"
#include "servobench/controllers/pid.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

using servobench::testing::IsOk;
using servobench::testing::ErrorText;

namespace servobench::controllers {
namespace {

constexpr double kPeriodS = 0.01;  // 100 Hz, as in the paper
constexpr double kSubstepS = 0.001;  // the simulator's 1 kHz physics

// CascadedPid::Create for a setup the test holds valid (a failure throws,
// which fails the test with the message).
CascadedPid MakePid(const CascadedPidOptions& o, const QuadrotorParams& p, double h) {
  Result<std::unique_ptr<CascadedPid>> pid = CascadedPid::Create(o, p, h);
  if (!pid) throw std::runtime_error(pid.error().message);
  return **pid;
}

std::string ToText(double value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

struct Trace {
  std::vector<State> x;            // x[k] at t = k h (one more than u)
  std::vector<Eigen::Vector4d> u;  // wrench applied on [k h, (k + 1) h)
  std::vector<Eigen::Vector3d> integral;
};

State Rk4(const QuadrotorParams& plant, const State& x, const Input& u, double dt) {
  const State k1 = NonlinearDynamics(plant, x, u);
  const State k2 = NonlinearDynamics(plant, x + 0.5 * dt * k1, u);
  const State k3 = NonlinearDynamics(plant, x + 0.5 * dt * k2, u);
  const State k4 = NonlinearDynamics(plant, x + dt * k3, u);
  return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

// Closed loop as the episode runner flies it: the wrench is held for one
// control period while Eq. (6) is integrated with RK4 at 1 ms. The true
// thrust is thrust_scale times the commanded one (a wrong thrust mapping).
Trace Simulate(CascadedPid& pid, const QuadrotorParams& plant, State x, const Eigen::Vector3d& v_ref, double duration_s,
               double thrust_scale = 1.0) {
  State x_ref = State::Zero();
  x_ref.head<3>() = v_ref;
  Trace trace;
  const int ticks = static_cast<int>(std::lround(duration_s / kPeriodS));
  for (int k = 0; k < ticks; ++k) {
    trace.x.push_back(x);
    const Eigen::Vector4d u = pid.Update(x, x_ref);
    trace.u.push_back(u);
    trace.integral.push_back(pid.velocity_integral());
    Input applied = u;
    applied[3] *= thrust_scale;
    for (int s = 0; s < 10; ++s) x = Rk4(plant, x, applied, kSubstepS);
  }
  trace.x.push_back(x);
  return trace;
}

struct StepFigures {
  double rise_s;     // 10% -> 90%
  double settle_s;   // first time after which |v - v*| <= band * |v*| to the end
  double overshoot;  // max (v - v*) / v* beyond the target, >= 0
};

StepFigures Figures(const Trace& trace, int axis, double step, double band) {
  StepFigures f{-1.0, 0.0, 0.0};
  double t10 = -1.0, t90 = -1.0;
  for (size_t k = 0; k < trace.x.size(); ++k) {
    const double t = static_cast<double>(k) * kPeriodS;
    const double v = trace.x[k][axis] / step;  // normalized: 0 -> 1
    if (t10 < 0.0 && v >= 0.1) t10 = t;
    if (t90 < 0.0 && v >= 0.9) t90 = t;
    if (std::abs(v - 1.0) > band) f.settle_s = t + kPeriodS;
    f.overshoot = std::max(f.overshoot, v - 1.0);
  }
  f.rise_s = (t10 >= 0.0 && t90 >= 0.0) ? t90 - t10 : -1.0;
  return f;
}

double MaxTilt(const Trace& trace) {
  double tilt = 0.0;
  for (const State& x : trace.x) tilt = std::max({tilt, std::abs(x[3]), std::abs(x[4])});
  return tilt;
}

// Every command respects the MPC's bounds (8): thrust box, |tau_xy| <=
// nu_z a_l / 4, yaw torque box; the velocity integral respects its clamp.
void ExpectCommandsInBounds(const Trace& trace, const CascadedPidOptions& o, const QuadrotorParams& p) {
  const double nu_max = o.max_thrust_to_weight * p.HoverThrustN();
  for (size_t k = 0; k < trace.u.size(); ++k) {
    const Eigen::Vector4d& u = trace.u[k];
    ASSERT_TRUE(u.allFinite()) << "tick " << k;
    EXPECT_GE(u[3], o.min_thrust_n) << "tick " << k;
    EXPECT_LE(u[3], nu_max) << "tick " << k;
    const double tau_xy_max = u[3] * o.arm_length_m / 4.0;
    EXPECT_LE(std::abs(u[0]), tau_xy_max + 1e-12) << "tick " << k;
    EXPECT_LE(std::abs(u[1]), tau_xy_max + 1e-12) << "tick " << k;
    EXPECT_LE(std::abs(u[2]), o.yaw_torque_limit_nm + 1e-12) << "tick " << k;
    EXPECT_LE(trace.integral[k].cwiseAbs().maxCoeff(), o.velocity_integral_limit_mps2 + 1e-12) << "tick " << k;
  }
}

Eigen::Vector3d Axis(int i, double value) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  v[i] = value;
  return v;
}

// The baseline must not drift by itself: with a zero reference at hover the
// first command is exactly the hover wrench and nothing moves afterwards.
TEST(CascadedPid, HoverIsAnEquilibrium) {
  const QuadrotorParams p;
  CascadedPid pid = MakePid(CascadedPidOptions{}, p, kPeriodS);
  const Trace trace = Simulate(pid, p, State::Zero(), Eigen::Vector3d::Zero(), 5.0);
  EXPECT_NEAR(trace.u.front()[3], p.HoverThrustN(), 1e-12);
  EXPECT_LT(trace.u.front().head<3>().norm(), 1e-15);
  for (const State& x : trace.x) EXPECT_LT(x.cwiseAbs().maxCoeff(), 1e-9);
  for (const Eigen::Vector4d& u : trace.u) EXPECT_NEAR(u[3], p.HoverThrustN(), 1e-9);
}

// Frames are easy to get wrong by a sign: on this model R_WB e_z = [sp cr,
// -sr, cp cr], so +x velocity needs positive pitch (tau_y > 0 first) and +y
// needs negative roll (tau_x < 0 first).
TEST(CascadedPid, TiltsTheWayTheModelAccelerates) {
  const QuadrotorParams p;
  State x_ref = State::Zero();
  x_ref[0] = 0.25;
  CascadedPid pid_x = MakePid(CascadedPidOptions{}, p, kPeriodS);
  const Eigen::Vector4d ux = pid_x.Update(State::Zero(), x_ref);
  EXPECT_GT(ux[1], 0.0);
  EXPECT_NEAR(ux[0], 0.0, 1e-15);
  x_ref[0] = 0.0;
  x_ref[1] = 0.25;
  CascadedPid pid_y = MakePid(CascadedPidOptions{}, p, kPeriodS);
  const Eigen::Vector4d uy = pid_y.Update(State::Zero(), x_ref);
  EXPECT_LT(uy[0], 0.0);
  EXPECT_NEAR(uy[1], 0.0, 1e-15);
}

// The requirement for a fair baseline: a 0.25 m/s step tracked well
// under 1 s, without oscillation, on each axis, without disturbing the others.
TEST(CascadedPid, SmallVelocityStepSettlesFastWithoutOvershoot) {
  const QuadrotorParams p;
  const CascadedPidOptions o;
  const double step = 0.25;
  for (int axis = 0; axis < 3; ++axis) {
    SCOPED_TRACE("axis " + std::to_string(axis));
    CascadedPid pid = MakePid(o, p, kPeriodS);
    const Trace trace = Simulate(pid, p, State::Zero(), Axis(axis, step), 4.0);
    const StepFigures f = Figures(trace, axis, step, 0.02);
    EXPECT_GT(f.rise_s, 0.2);  // it is a real vehicle: no instantaneous response
    EXPECT_LT(f.rise_s, 0.45);
    EXPECT_LT(f.settle_s, 0.8);  // measured 0.61 (x, y), 0.57 (z)
    EXPECT_LT(f.overshoot, 0.01);
    EXPECT_LT(Figures(trace, axis, step, 0.01).settle_s, 1.0);
    // after 2 s: within 0.5% of the reference
    EXPECT_NEAR(trace.x[200][axis], step, 0.005 * step);
    for (int other = 0; other < 3; ++other) {
      if (other == axis) continue;
      for (const State& x : trace.x) EXPECT_LT(std::abs(x[other]), 1e-3 * step) << "coupling into axis " << other;
    }
    ExpectCommandsInBounds(trace, o, p);
  }
}

// The baseline enforces the limits by saturation: large steps drive the tilt
// to the box (and the thrust to its bounds) but no command ever leaves (8),
// and the attitude overshoots the tilt box by at most ~1 degree.
TEST(CascadedPid, LargeStepsSaturateButRespectEveryBound) {
  const QuadrotorParams p;
  const CascadedPidOptions o;
  const double nu_max = o.max_thrust_to_weight * p.HoverThrustN();
  struct Case {
    Eigen::Vector3d v_ref;
    bool tilt_saturates;
  };
  const Case cases[] = {{{2.0, 0.0, 0.0}, true},   {{0.0, -2.0, 0.0}, true}, {{1.5, 1.5, 0.0}, true},
                        {{1.5, -1.5, 0.5}, true},  {{0.0, 0.0, 10.0}, false}, {{0.0, 0.0, -2.0}, false}};
  for (const Case& c : cases) {
    SCOPED_TRACE("v_ref = " + std::to_string(c.v_ref[0]) + ", " + std::to_string(c.v_ref[1]) + ", " +
                 std::to_string(c.v_ref[2]));
    CascadedPid pid = MakePid(o, p, kPeriodS);
    const Trace trace = Simulate(pid, p, State::Zero(), c.v_ref, 4.0);
    ExpectCommandsInBounds(trace, o, p);
    const double tilt = MaxTilt(trace);
    EXPECT_LE(tilt, o.tilt_limit_rad + 0.02);
    if (c.tilt_saturates) {
      EXPECT_GT(tilt, o.tilt_limit_rad - 0.005);
    }
    EXPECT_LT((trace.x.back().head<3>() - c.v_ref).norm(), 0.01);
  }
  // The vertical cases reach the thrust bounds.
  CascadedPid up = MakePid(o, p, kPeriodS), down = MakePid(o, p, kPeriodS);
  const Trace t_up = Simulate(up, p, State::Zero(), {0.0, 0.0, 10.0}, 1.0);
  const Trace t_down = Simulate(down, p, State::Zero(), {0.0, 0.0, -2.0}, 1.0);
  EXPECT_EQ(t_up.u.front()[3], nu_max);
  EXPECT_EQ(t_down.u.front()[3], o.min_thrust_n);
}

// Anti-windup: the tilt box is active for ~0.4 s of a 2 m/s step. Without it
// the integrator collects that whole lag and overshoots afterwards (measured
// with the freeze and model restart removed: 11% overshoot, 3.1 s to settle,
// integral 1.0 m/s^2; textbook PI 22%). With it the step settles inside 2%
// within a second with at most 1% overshoot and the integral stays small.
TEST(CascadedPid, AntiWindupKeepsSaturatedStepFromOvershooting) {
  const QuadrotorParams p;
  const CascadedPidOptions o;
  const double step = 2.0;
  CascadedPid pid = MakePid(o, p, kPeriodS);
  const Trace trace = Simulate(pid, p, State::Zero(), Axis(0, step), 4.0);
  int saturated_ticks = 0;
  for (const State& x : trace.x) saturated_ticks += std::abs(x[4]) > o.tilt_limit_rad - 0.01 ? 1 : 0;
  EXPECT_GE(saturated_ticks, 20) << "the test must actually saturate the tilt";
  const StepFigures f = Figures(trace, 0, step, 0.02);
  EXPECT_LT(f.overshoot, 0.01);  // measured 0.0%
  EXPECT_LT(f.settle_s, 1.1);    // measured 0.90 s
  double max_integral = 0.0;
  for (const Eigen::Vector3d& i : trace.integral) max_integral = std::max(max_integral, std::abs(i[0]));
  EXPECT_LT(max_integral, 0.2);  // m/s^2; limit 2

  // The textbook PI keeps the same anti-windup: its saturated step overshoots
  // less than its unsaturated one does (below), far from a wound-up integrator.
  CascadedPidOptions textbook = o;
  textbook.integral_on_model_error = false;
  CascadedPid classic = MakePid(textbook, p, kPeriodS);
  const Trace t_classic = Simulate(classic, p, State::Zero(), Axis(0, step), 4.0);
  EXPECT_LT(Figures(t_classic, 0, step, 0.02).overshoot, 0.08);  // measured 4.3%
}

// Why the default integrates v_m - v (header): the textbook PI on v* - v must
// overshoot a step on an integrating plant; with the same gains it does by
// > 10% and settles late, while both remove a thrust error equally.
TEST(CascadedPid, ModelErrorIntegralAvoidsTheTextbookOvershoot) {
  const QuadrotorParams p;
  CascadedPidOptions textbook;
  textbook.integral_on_model_error = false;
  CascadedPid classic = MakePid(textbook, p, kPeriodS), ours = MakePid(CascadedPidOptions{}, p, kPeriodS);
  const Trace t_classic = Simulate(classic, p, State::Zero(), Axis(0, 0.25), 5.0);
  const Trace t_ours = Simulate(ours, p, State::Zero(), Axis(0, 0.25), 5.0);
  const StepFigures f_classic = Figures(t_classic, 0, 0.25, 0.02);
  const StepFigures f_ours = Figures(t_ours, 0, 0.25, 0.02);
  EXPECT_GT(f_classic.overshoot, 0.10);  // measured 15%
  EXPECT_GT(f_classic.settle_s, 2.0);    // measured 3.1 s
  EXPECT_LT(f_ours.overshoot, 0.01);
  EXPECT_LT(f_ours.settle_s, 0.8);
}

// The paper's Sec. IV-B error: a thrust mapping 3% weaker than believed. A
// P-only velocity loop keeps a vertical offset of 0.03 g / (0.97 Kp_z); the
// integral removes it, in both integral modes, without a large transient.
TEST(CascadedPid, IntegralRemovesThrustScaleError) {
  const QuadrotorParams p;
  const double scale = 0.97;
  CascadedPidOptions p_only;
  p_only.velocity_ki.setZero();
  CascadedPid pid_p = MakePid(p_only, p, kPeriodS);
  const Trace t_p = Simulate(pid_p, p, State::Zero(), Eigen::Vector3d::Zero(), 6.0, scale);
  const double expected_offset = -(1.0 - scale) * p.gravity_mps2 / (scale * p_only.velocity_kp[2]);  // -0.0506 m/s
  EXPECT_NEAR(t_p.x.back()[2], expected_offset, 0.02 * std::abs(expected_offset));

  for (bool model_error : {true, false}) {
    SCOPED_TRACE(model_error ? "integral on v_m - v" : "integral on v* - v");
    CascadedPidOptions o;
    o.integral_on_model_error = model_error;
    CascadedPid pid = MakePid(o, p, kPeriodS);
    const Trace t = Simulate(pid, p, State::Zero(), Eigen::Vector3d::Zero(), 6.0, scale);
    double worst = 0.0;
    for (const State& x : t.x) worst = std::max(worst, std::abs(x[2]));
    EXPECT_LT(worst, 0.8 * std::abs(expected_offset));  // measured 0.038 m/s
    for (size_t k = 300; k < t.x.size(); ++k) EXPECT_LT(std::abs(t.x[k][2]), 1e-3) << "t = " << k * kPeriodS;
    // The integral converged to the missing specific force, (1 / scale - 1) g.
    EXPECT_NEAR(t.integral.back()[2], (1.0 / scale - 1.0) * p.gravity_mps2, 1e-3);
    ExpectCommandsInBounds(t, o, p);
  }
}

// A vehicle whose inertia is 10-15% off the belief (the paper_real kind of
// error; mass errors act like the thrust error above) still tracks a step
// fast and stably: the inner loops have margin.
TEST(CascadedPid, ToleratesInertiaAndMassMismatch) {
  const QuadrotorParams believed;
  QuadrotorParams truth = believed;
  truth.inertia_kgm2 = believed.inertia_kgm2.cwiseProduct(Eigen::Vector3d(1.15, 0.85, 1.10));
  for (int axis = 0; axis < 3; ++axis) {
    SCOPED_TRACE("axis " + std::to_string(axis));
    CascadedPid pid = MakePid(CascadedPidOptions{}, believed, kPeriodS);
    const Trace trace = Simulate(pid, truth, State::Zero(), Axis(axis, 0.25), 5.0);
    const StepFigures f = Figures(trace, axis, 0.25, 0.02);
    EXPECT_LT(f.settle_s, 1.0);
    EXPECT_LT(f.overshoot, 0.03);
    EXPECT_NEAR(trace.x.back()[axis], 0.25, 1e-3);
  }
}

// Attitude and heading are regulated from an arbitrary tilted, spinning start;
// the yaw state is relative to the held heading, so yaw -> 0.
TEST(CascadedPid, RecoversFromTiltedSpinningStart) {
  const QuadrotorParams p;
  const CascadedPidOptions o;
  State x0 = State::Zero();
  x0.head<3>() << 0.3, -0.2, 0.1;
  x0.segment<3>(3) << 0.25, -0.2, 0.4;
  x0.segment<3>(6) << 1.0, -0.5, 0.8;
  CascadedPid pid = MakePid(o, p, kPeriodS);
  const Trace trace = Simulate(pid, p, x0, Eigen::Vector3d::Zero(), 6.0);
  ExpectCommandsInBounds(trace, o, p);
  const State& x_end = trace.x.back();
  EXPECT_LT(x_end.head<3>().cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT(x_end.segment<3>(3).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT(x_end.segment<3>(6).cwiseAbs().maxCoeff(), 1e-3);
}

// A yaw estimate that wrapped (2 pi - 0.1 is -0.1) must turn the short way.
TEST(CascadedPid, YawErrorIsWrapped) {
  const QuadrotorParams p;
  State a = State::Zero(), b = State::Zero();
  a[5] = -0.1;
  b[5] = 2.0 * std::numbers::pi - 0.1;
  CascadedPid pid_a = MakePid(CascadedPidOptions{}, p, kPeriodS), pid_b = MakePid(CascadedPidOptions{}, p, kPeriodS);
  const Eigen::Vector4d ua = pid_a.Update(a, State::Zero());
  const Eigen::Vector4d ub = pid_b.Update(b, State::Zero());
  EXPECT_GT(ua[2], 0.0);
  EXPECT_NEAR(ub[2], ua[2], 1e-9);
}

// Reset() must give back a controller indistinguishable from a new one
// (integrators, reference model, derivative memory), e.g. between segments.
TEST(CascadedPid, ResetRestoresFreshBehaviour) {
  const QuadrotorParams p;
  CascadedPidOptions o;
  o.rate_ki = {2.0, 2.0, 1.0};
  o.rate_kd = {0.05, 0.05, 0.0};
  CascadedPid used = MakePid(o, p, kPeriodS);
  const Trace history = Simulate(used, p, State::Zero(), {0.5, -0.3, 0.2}, 2.0, 0.97);
  ASSERT_GT(used.velocity_integral().norm(), 0.1);
  used.Reset();
  EXPECT_EQ(used.velocity_integral(), Eigen::Vector3d::Zero());
  CascadedPid fresh = MakePid(o, p, kPeriodS);
  const State x = history.x.back();
  State x_ref = State::Zero();
  x_ref.head<3>() << -0.2, 0.1, 0.0;
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector4d u_used = used.Update(x, x_ref);
    const Eigen::Vector4d u_fresh = fresh.Update(x, x_ref);
    ASSERT_EQ(u_used, u_fresh) << "tick " << k;
  }
}

// Bad options must be rejected with the field named, in the one format of
// controllers/ ("pid.field: reason, got value"), before anything flies.
TEST(CascadedPid, ValidateNamesTheBadField) {
  EXPECT_TRUE(IsOk(CascadedPidOptions{}.Validate()));
  auto message = [](auto mutate) {
    CascadedPidOptions o;
    mutate(o);
    return ErrorText(o.Validate(), "valid");
  };
  EXPECT_EQ(message([](auto& o) { o.velocity_kp[0] = 0.0; }), "pid.velocity_kp[0]: must be > 0 and finite, got 0");
  EXPECT_EQ(message([](auto& o) { o.velocity_ki[1] = -1.0; }), "pid.velocity_ki[1]: must be >= 0 and finite, got -1");
  EXPECT_EQ(message([](auto& o) { o.attitude_kp[2] = -3.0; }), "pid.attitude_kp[2]: must be > 0 and finite, got -3");
  EXPECT_EQ(message([](auto& o) { o.rate_kp[1] = std::nan(""); }), "pid.rate_kp[1]: must be > 0 and finite, got nan");
  EXPECT_EQ(message([](auto& o) { o.rate_kd[0] = -0.5; }), "pid.rate_kd[0]: must be >= 0 and finite, got -0.5");
  EXPECT_EQ(message([](auto& o) { o.model_lag_s[2] = -0.01; }),
            "pid.model_lag_s[2]: must be >= 0 and finite, got -0.01");
  EXPECT_EQ(message([](auto& o) { o.velocity_integral_limit_mps2 = -1.0; }),
            "pid.velocity_integral_limit_mps2: must be >= 0 and finite, got -1");
  EXPECT_EQ(message([](auto& o) { o.max_rate_radps = 0.0; }), "pid.max_rate_radps: must be > 0 and finite, got 0");
  EXPECT_EQ(message([](auto& o) { o.tilt_limit_rad = 2.0; }), "pid.tilt_limit_rad: must be in (0, 1.5), got 2");
  EXPECT_EQ(message([](auto& o) { o.min_thrust_n = -1.0; }), "pid.min_thrust_n: must be >= 0 and finite, got -1");
  EXPECT_EQ(message([](auto& o) { o.max_thrust_to_weight = 0.9; }),
            "pid.max_thrust_to_weight: must be > 1 (the vehicle must be able to hover), got 0.9");
  EXPECT_EQ(message([](auto& o) { o.arm_length_m = 0.0; }), "pid.arm_length_m: must be > 0 and finite, got 0");
  EXPECT_EQ(message([](auto& o) { o.yaw_torque_limit_nm = -0.2; }),
            "pid.yaw_torque_limit_nm: must be > 0 and finite, got -0.2");
}

// Validate(believed, h) and Create refuse what Validate() cannot see alone:
// the period, the believed model, an unstable discrete rate loop, a minimum
// thrust above hover. The scenario reader runs the same Validate, so a
// scenario with such gains fails at load, not when the vehicle is built.
TEST(CascadedPid, CreateRejectsInconsistentSetup) {
  // Create's message; for a valid believed model, Validate(believed, h) must say the same.
  auto error = [](const CascadedPidOptions& o, const QuadrotorParams& p, double h) -> std::string {
    const Result<std::unique_ptr<CascadedPid>> pid = CascadedPid::Create(o, p, h);
    const std::string text = pid ? std::string("accepted") : pid.error().message;
    if (p.Validate()) {
      EXPECT_EQ(ErrorText(o.Validate(p, h), "accepted"), text);
    }
    return text;
  };
  const QuadrotorParams p;
  EXPECT_EQ(error(CascadedPidOptions{}, p, kPeriodS), "accepted");
  EXPECT_EQ(error(CascadedPidOptions{}, p, 0.0), "pid.control_period_s: must be > 0 and finite, got 0");
  QuadrotorParams bad = p;
  bad.mass_kg = -1.0;
  EXPECT_EQ(error(CascadedPidOptions{}, bad, kPeriodS), "mass_kg: must be > 0 and finite, got -1");
  CascadedPidOptions fast;
  fast.rate_kp[0] = 100.0;
  EXPECT_EQ(error(fast, p, kPeriodS),
            "pid.rate_kp[0]: must be < 1 / control_period_s = 100 (the discrete rate loop is unstable otherwise), "
            "got 100");
  fast.rate_kp[0] = 99.0;  // just inside: pole 1 - 0.99 = 0.01
  EXPECT_EQ(error(fast, p, kPeriodS), "accepted");
  CascadedPidOptions heavy;
  heavy.min_thrust_n = p.HoverThrustN();  // the bound itself is refused
  EXPECT_EQ(error(heavy, p, kPeriodS), "pid.min_thrust_n: must be below the believed hover thrust m g = " +
                                           ToText(p.HoverThrustN()) + ", got " + ToText(p.HoverThrustN()));
  heavy.min_thrust_n = 0.99 * p.HoverThrustN();
  EXPECT_EQ(error(heavy, p, kPeriodS), "accepted");
  CascadedPidOptions bad_gain;
  bad_gain.velocity_ki[2] = -1.0;
  EXPECT_EQ(error(bad_gain, p, kPeriodS), "pid.velocity_ki[2]: must be >= 0 and finite, got -1");
}

}  // namespace
}  // namespace servobench::controllers
