// The identification multisine: its channels must be uncorrelated (so
// identification can tell the axes apart), have the RMS asked for, a low
// crest factor (Schroeder phases), and vanish outside its window.
#include "servobench/controllers/excitation.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>
#include "result_value.h"

namespace servobench::controllers {
namespace {

ExcitationOptions Options() {
  ExcitationOptions o;
  o.torque_rms_nm = {0.02, 0.03, 0.01};
  o.thrust_rms_n = 1.0;
  o.min_frequency_hz = 0.2;
  o.max_frequency_hz = 8.0;
  o.components = 6;
  o.start_s = 5.0;
  o.end_s = 65.0;
  o.ramp_s = 1.0;
  return o;
}

TEST(ExcitationTest, ChannelsHaveTheirRmsDistinctLinesAndAreUncorrelated) {
  const auto m = testing::ValueOrFail(Multisine::Create(Options(), 0.01));
  ASSERT_TRUE(m);
  // Disjoint frequency sets, inside the band.
  for (int c = 0; c < 4; ++c) {
    for (int k = 0; k < 6; ++k) {
      EXPECT_GE(m->frequency_hz(c, k), 0.2 - 1e-12);
      EXPECT_LE(m->frequency_hz(c, k), 8.0 + 1e-12);
      for (int c2 = 0; c2 < c; ++c2)
        for (int k2 = 0; k2 < 6; ++k2) EXPECT_GT(std::abs(m->frequency_hz(c, k) - m->frequency_hz(c2, k2)), 0.1);
    }
  }
  // Over the flat part of the window (sampled at 1 kHz): RMS as asked,
  // normalised cross-correlation small, crest factor of a Schroeder multisine.
  Eigen::Vector4d sum_sq = Eigen::Vector4d::Zero(), peak = Eigen::Vector4d::Zero();
  Eigen::Matrix4d cross = Eigen::Matrix4d::Zero();
  int n = 0;
  for (double t = 6.0; t < 64.0; t += 0.001, ++n) {
    const Eigen::Vector4d u = m->Evaluate(t);
    sum_sq += u.cwiseAbs2();
    peak = peak.cwiseMax(u.cwiseAbs());
    cross += u * u.transpose();
  }
  const Eigen::Vector4d rms = (sum_sq / n).cwiseSqrt();
  const Eigen::Vector4d want(0.02, 0.03, 0.01, 1.0);
  for (int c = 0; c < 4; ++c) {
    EXPECT_NEAR(rms[c] / want[c], 1.0, 0.02) << c;
    EXPECT_LT(peak[c] / rms[c], 2.2) << c;  // 6 random-phase sines reach ~3.5 x RMS (all in phase)
    for (int c2 = 0; c2 < c; ++c2) {
      EXPECT_LT(std::abs(cross(c, c2)) / std::sqrt(cross(c, c) * cross(c2, c2)), 0.02) << c << " " << c2;
    }
  }
}

TEST(ExcitationTest, WindowIsZeroOutsideAndRampsSmoothly) {
  const auto m = testing::ValueOrFail(Multisine::Create(Options(), 0.01));
  ASSERT_TRUE(m);
  EXPECT_EQ(m->Evaluate(4.99), Eigen::Vector4d::Zero());
  EXPECT_EQ(m->Evaluate(65.01), Eigen::Vector4d::Zero());
  EXPECT_DOUBLE_EQ(m->Window(5.0), 0.0);
  EXPECT_NEAR(m->Window(5.5), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(m->Window(6.0), 1.0);
  EXPECT_NEAR(m->Window(64.5), 0.5, 1e-12);
  // Schroeder phases: phi_k = -pi k (k - 1) / K.
  EXPECT_DOUBLE_EQ(m->phase_rad(0), 0.0);
  EXPECT_NEAR(m->phase_rad(2), -std::numbers::pi * 3 * 2 / 6.0, 1e-12);
  // A component is a plain sine: one line alone evaluates to a sin(w (t - t0) + phi).
  ExcitationOptions one = Options();
  one.components = 1;
  one.torque_rms_nm.setZero();
  one.thrust_rms_n = 1.0;
  const auto s = testing::ValueOrFail(Multisine::Create(one, 0.01));
  ASSERT_TRUE(s);
  const double f = s->frequency_hz(3, 0);
  EXPECT_NEAR(s->Evaluate(10.013)[3], std::sqrt(2.0) * std::sin(2 * std::numbers::pi * f * 5.013), 1e-12);
}

TEST(ExcitationTest, InvalidOptionsNameTheField) {
  ExcitationOptions o = Options();
  o.components = 0;
  EXPECT_EQ(o.Validate(0.01).error().message, "excitation.components: must be in [1, 64], got 0");
  o = Options();
  o.max_frequency_hz = 30;
  EXPECT_EQ(o.Validate(0.01).error().message,
            "excitation.max_frequency_hz: must be in (min_frequency_hz = 0.2, 25] (a quarter of the control rate), "
            "got 30");
  o = Options();
  o.thrust_rms_n = -1;
  EXPECT_EQ(o.Validate(0.01).error().message, "excitation.thrust_rms_n: must be in [0, 20], got -1");
  o = Options();
  o.end_s = 4;
  EXPECT_EQ(o.Validate(0.01).error().message, "excitation.end_s: must be > start_s, got 4");
  const auto refused = Multisine::Create(o, 0.01);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message, "excitation.end_s: must be > start_s, got 4");
}

}  // namespace
}  // namespace servobench::controllers
