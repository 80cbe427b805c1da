// The law of the example controller type ibvs_pd (examples/plugin_ibvs_pd/
// ibvs_pd_law.h) against independent references: the IBVS twist against the
// repository's IbvsLaw (Givens least squares, controllers/ibvs.h) with a
// constant gain and the current depth, the rotation against Eigen's, and
// each later step against its textbook meaning (signs, limits, wrapping).
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "ibvs_pd_law.h"
#include "servobench/controllers/ibvs.h"

namespace {

namespace ctl = servobench::controllers;

constexpr double kPi = 3.141592653589793;

// A square target seen from `distance` with random offsets: n points, their
// measured (x, y, Z) and goal (x*, y*).
std::vector<ibvs_pd::Point> RandomPoints(std::mt19937& rng, int n) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<ibvs_pd::Point> points(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    ibvs_pd::Point& p = points[static_cast<std::size_t>(i)];
    const double angle = 2.0 * kPi * i / n + 0.2 * u(rng);
    p.x_goal = 0.12 * std::cos(angle);
    p.y_goal = 0.12 * std::sin(angle);
    p.x = p.x_goal + 0.05 * u(rng);
    p.y = p.y_goal + 0.05 * u(rng);
    p.depth_m = 1.5 + 0.3 * u(rng);
    p.valid = true;
  }
  return points;
}

// v_c of IbvsLaw for the same points (constant gain, current depth).
ctl::Twist ReferenceTwist(const std::vector<ibvs_pd::Point>& points, double gain, bool* ok) {
  ctl::IbvsOptions options;
  options.gain = gain;
  options.depth = ctl::DepthMode::kCurrent;
  options.min_features = 4;
  options.max_features = 64;
  servobench::Result<std::unique_ptr<ctl::IbvsLaw>> created = ctl::IbvsLaw::Create(options);
  if (!created) throw std::runtime_error(created.error().message);
  ctl::IbvsLaw& law = **created;
  std::vector<ctl::FeatureMeasurement> measured;
  std::vector<ctl::FeatureGoal> goal;
  for (const ibvs_pd::Point& p : points) {
    measured.push_back({Eigen::Vector2d(p.x, p.y), p.depth_m, p.valid});
    goal.push_back({Eigen::Vector2d(p.x_goal, p.y_goal), 1.0});
  }
  const ctl::IbvsResult& r = law.Compute(measured, goal);
  *ok = r.ok;
  return r.v_c;
}

TEST(IbvsPdLaw, TwistEqualsTheRepositorysIbvsLaw) {
  std::mt19937 rng(7);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 4 + trial % 9;
    const std::vector<ibvs_pd::Point> points = RandomPoints(rng, n);
    double v_c[6] = {};
    ASSERT_TRUE(ibvs_pd::SolveIbvs(points.data(), n, 0.5, v_c));
    bool ok = false;
    const ctl::Twist reference = ReferenceTwist(points, 0.5, &ok);
    ASSERT_TRUE(ok);
    for (int j = 0; j < 6; ++j) {
      const double error = std::abs(v_c[j] - reference[j]) / std::max(1.0, reference.cwiseAbs().maxCoeff());
      worst = std::max(worst, error);
      EXPECT_NEAR(v_c[j], reference[j], 1e-12 * std::max(1.0, reference.cwiseAbs().maxCoeff()))
          << "trial " << trial << " component " << j;
    }
  }
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", worst);
  RecordProperty("worst_relative_error", text);
}

TEST(IbvsPdLaw, SkipsInvalidPointsAsIbvsLawDoes) {
  std::mt19937 rng(11);
  std::vector<ibvs_pd::Point> points = RandomPoints(rng, 7);
  points[1].valid = false;
  points[3].depth_m = -1.0;
  points[5].x = std::nan("");
  double v_c[6] = {};
  ASSERT_TRUE(ibvs_pd::SolveIbvs(points.data(), 7, 0.8, v_c));
  std::vector<ibvs_pd::Point> used = {points[0], points[2], points[4], points[6]};
  bool ok = false;
  const ctl::Twist reference = ReferenceTwist(used, 0.8, &ok);
  ASSERT_TRUE(ok);
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(v_c[j], reference[j], 1e-12) << j;
  ibvs_pd::Output out;
  ibvs_pd::Step(ibvs_pd::Gains{}, ibvs_pd::Vehicle{}, points.data(), 7, ibvs_pd::State{}, out);
  EXPECT_EQ(out.num_used, 4);
  EXPECT_TRUE(out.servoing);
}

// A vehicle at rest, level, at its goal yaw.
ibvs_pd::Output StepAtRest(const std::vector<ibvs_pd::Point>& points, const ibvs_pd::Gains& gains = {}) {
  ibvs_pd::Output out;
  ibvs_pd::Step(gains, ibvs_pd::Vehicle{}, points.data(), static_cast<int>(points.size()), ibvs_pd::State{}, out);
  return out;
}

TEST(IbvsPdLaw, TooFewPointsOrASingularConfigurationHovers) {
  std::mt19937 rng(3);
  std::vector<ibvs_pd::Point> three = RandomPoints(rng, 3);
  const ibvs_pd::Output few = StepAtRest(three);
  EXPECT_EQ(few.num_used, 3);
  EXPECT_FALSE(few.servoing);
  // Four copies of one point: L^T L has rank 2.
  std::vector<ibvs_pd::Point> same(4, three[0]);
  const ibvs_pd::Output singular = StepAtRest(same);
  EXPECT_EQ(singular.num_used, 4);
  EXPECT_FALSE(singular.servoing);
  double v_c[6] = {9, 9, 9, 9, 9, 9};
  EXPECT_FALSE(ibvs_pd::SolveIbvs(same.data(), 4, 0.5, v_c));
  for (const ibvs_pd::Output& out : {few, singular}) {
    for (double v : out.v_c) EXPECT_EQ(v, 0.0);
    for (double v : out.v_ref_W_mps) EXPECT_EQ(v, 0.0);
    // Hover: m g, no torque (1.5 kg, 9.81 m/s^2).
    EXPECT_EQ(out.wrench[3], 1.5 * 9.81);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(out.wrench[i], 0.0) << i;
  }
}

TEST(IbvsPdLaw, AtTheGoalTheTwistIsZero) {
  std::mt19937 rng(5);
  std::vector<ibvs_pd::Point> points = RandomPoints(rng, 4);
  for (ibvs_pd::Point& p : points) {
    p.x = p.x_goal;
    p.y = p.y_goal;
  }
  const ibvs_pd::Output out = StepAtRest(points);
  EXPECT_TRUE(out.servoing);
  for (double v : out.v_c) EXPECT_EQ(v, 0.0);
  EXPECT_EQ(out.wrench[3], 1.5 * 9.81);
}

TEST(IbvsPdLaw, RotationFromQuaternionIsEigens) {
  std::mt19937 rng(13);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
    const double wxyz[4] = {q.w(), q.x(), q.y(), q.z()};
    double R[3][3];
    ibvs_pd::RotationFromQuaternion(wxyz, R);
    const Eigen::Matrix3d reference = q.toRotationMatrix();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) EXPECT_NEAR(R[i][j], reference(i, j), 1e-15) << i << j;
  }
}

// The velocity reference is the camera's linear velocity in W, clipped.
TEST(IbvsPdLaw, VelocityReferenceIsTheCameraVelocityInTheWorldClipped) {
  std::mt19937 rng(17);
  std::vector<ibvs_pd::Point> points = RandomPoints(rng, 5);
  ibvs_pd::Vehicle vehicle;
  const Eigen::Matrix3d R_BC = (Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();  // forward-looking
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) vehicle.R_BC[i][j] = R_BC(i, j);
  ibvs_pd::State state;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()));
  state.q_WB[0] = q.w();
  state.q_WB[1] = q.x();
  state.q_WB[2] = q.y();
  state.q_WB[3] = q.z();
  ibvs_pd::Gains gains;
  gains.max_speed_mps = 100.0;
  ibvs_pd::Output out;
  ibvs_pd::Step(gains, vehicle, points.data(), 5, state, out);
  ASSERT_TRUE(out.servoing);
  const Eigen::Vector3d expected = q.toRotationMatrix() * R_BC * Eigen::Vector3d(out.v_c[0], out.v_c[1], out.v_c[2]);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(out.v_ref_W_mps[i], expected[i], 1e-14) << i;

  gains.max_speed_mps = 0.25 * expected.norm();
  ibvs_pd::Step(gains, vehicle, points.data(), 5, state, out);
  const Eigen::Vector3d clipped(out.v_ref_W_mps[0], out.v_ref_W_mps[1], out.v_ref_W_mps[2]);
  EXPECT_NEAR(clipped.norm(), gains.max_speed_mps, 1e-15);
  EXPECT_NEAR(clipped.normalized().dot(expected.normalized()), 1.0, 1e-15);
}

// No features (hover in place) and a velocity error: the P loop's force.
ibvs_pd::Output StepWithVelocity(double vx, double vy, double vz, double yaw = 0.0) {
  ibvs_pd::State state;
  state.v_W_mps[0] = vx;
  state.v_W_mps[1] = vy;
  state.v_W_mps[2] = vz;
  state.q_WB[0] = std::cos(yaw / 2);
  state.q_WB[3] = std::sin(yaw / 2);
  state.rpy_rad[2] = yaw;
  state.goal_yaw_rad = yaw;
  ibvs_pd::Output out;
  ibvs_pd::Step(ibvs_pd::Gains{}, ibvs_pd::Vehicle{}, nullptr, 0, state, out);
  return out;
}

TEST(IbvsPdLaw, AttitudeReferenceTiltsTowardsTheWantedAcceleration) {
  const ibvs_pd::Gains gains;
  const ibvs_pd::Vehicle vehicle;
  // Moving -x (wants +x): pitch forward, i.e. positive pitch*, hence tau_y > 0 from level.
  const ibvs_pd::Output back = StepWithVelocity(-0.1, 0.0, 0.0);
  const double pitch_ref = std::atan2(gains.kv * 0.1, 9.81);
  EXPECT_DOUBLE_EQ(back.wrench[1], vehicle.inertia_kgm2[1] * gains.kp_att[1] * pitch_ref);
  EXPECT_EQ(back.wrench[0], 0.0);
  // Moving -y (wants +y): negative roll* (R_WB e_z = [0, -sin roll, cos roll]), tau_x < 0.
  const ibvs_pd::Output right = StepWithVelocity(0.0, -0.1, 0.0);
  EXPECT_LT(right.wrench[0], 0.0);
  EXPECT_DOUBLE_EQ(right.wrench[0], -vehicle.inertia_kgm2[0] * gains.kp_att[0] *
                                        std::atan2(gains.kv * 0.1, std::sqrt(9.81 * 9.81)));
  // Facing +y (yaw 90 degrees), moving -y is moving backwards: the same pitch forward as above.
  const ibvs_pd::Output turned = StepWithVelocity(0.0, -0.1, 0.0, kPi / 2);
  EXPECT_NEAR(turned.wrench[1], back.wrench[1], 1e-15);
  EXPECT_NEAR(turned.wrench[0], 0.0, 1e-15);
  // Large demands stop at the tilt limit.
  const ibvs_pd::Output fast = StepWithVelocity(-50.0, 0.0, 0.0);
  EXPECT_DOUBLE_EQ(fast.wrench[1], vehicle.inertia_kgm2[1] * gains.kp_att[1] * gains.max_tilt_rad);
}

TEST(IbvsPdLaw, ThrustIsClampedToZeroAndTwiceTheWeight) {
  const double weight = 1.5 * 9.81;
  EXPECT_EQ(StepWithVelocity(0.0, 0.0, -100.0).wrench[3], 2.0 * 1.5 * 9.81);  // falling fast: full thrust
  EXPECT_EQ(StepWithVelocity(0.0, 0.0, 100.0).wrench[3], 0.0);                // climbing fast: none
  EXPECT_DOUBLE_EQ(StepWithVelocity(0.0, 0.0, -0.5).wrench[3], 1.5 * (9.81 + 2.0 * 0.5));
  EXPECT_GT(StepWithVelocity(0.0, 0.0, -0.5).wrench[3], weight);
}

TEST(IbvsPdLaw, YawErrorTakesTheShortWayRound) {
  ibvs_pd::State state;
  state.rpy_rad[2] = -3.1;
  state.q_WB[0] = std::cos(-3.1 / 2);
  state.q_WB[3] = std::sin(-3.1 / 2);
  state.goal_yaw_rad = 3.1;  // 0.083 rad clockwise, not 6.2 counter-clockwise
  ibvs_pd::Output out;
  const ibvs_pd::Gains gains;
  ibvs_pd::Step(gains, ibvs_pd::Vehicle{}, nullptr, 0, state, out);
  const double e = 3.1 - (-3.1) - 2.0 * kPi;
  EXPECT_NEAR(out.wrench[2], 0.098 * gains.kp_att[2] * e, 1e-14);
  EXPECT_LT(out.wrench[2], 0.0);
}

TEST(IbvsPdLaw, RatesAreDamped) {
  ibvs_pd::State state;
  state.omega_B_radps[0] = 0.5;
  state.omega_B_radps[1] = -0.25;
  state.omega_B_radps[2] = 1.0;
  ibvs_pd::Output out;
  const ibvs_pd::Gains gains;
  const ibvs_pd::Vehicle vehicle;
  ibvs_pd::Step(gains, vehicle, nullptr, 0, state, out);
  EXPECT_EQ(out.wrench[0], vehicle.inertia_kgm2[0] * (0.0 - gains.kd_att[0] * 0.5));
  EXPECT_EQ(out.wrench[1], vehicle.inertia_kgm2[1] * (0.0 - gains.kd_att[1] * -0.25));
  EXPECT_EQ(out.wrench[2], vehicle.inertia_kgm2[2] * (0.0 - gains.kd_att[2] * 1.0));
}

// Bit-for-bit golden values: a reimplementation (a remote client, Python)
// that follows ibvs_pd_law.h's operation order reproduces these exactly.
TEST(IbvsPdLaw, GoldenCommand) {
  ibvs_pd::Point points[4] = {
      {-0.09, -0.1, 1.7, -0.115, -0.115, true},
      {0.14, -0.08, 1.75, 0.115, -0.115, true},
      {0.12, 0.13, 1.8, 0.115, 0.115, true},
      {-0.11, 0.12, 1.72, -0.115, 0.115, true},
  };
  ibvs_pd::Vehicle vehicle;
  const double R_BC[3][3] = {{0, 0, 1}, {-1, 0, 0}, {0, -1, 0}};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) vehicle.R_BC[i][j] = R_BC[i][j];
  ibvs_pd::State state;
  state.v_W_mps[0] = 0.05;
  state.v_W_mps[1] = -0.02;
  state.v_W_mps[2] = 0.01;
  state.q_WB[0] = 0.9987502603949663;
  state.q_WB[1] = 0.0;
  state.q_WB[2] = 0.04997916927067833;
  state.q_WB[3] = 0.0;
  state.rpy_rad[1] = 0.1;
  state.omega_B_radps[1] = 0.2;
  state.goal_yaw_rad = 0.05;
  ibvs_pd::Output out;
  ibvs_pd::Step(ibvs_pd::Gains{}, vehicle, points, 4, state, out);
  ASSERT_TRUE(out.servoing);
  // The value each component must have, printed with 17 significant digits (exact for a double).
  const double golden[4] = {-0.073181814683432309, -0.66175226697535694, 0.078400000000000011, 13.958568020185677};
  for (int i = 0; i < 4; ++i) EXPECT_EQ(out.wrench[i], golden[i]) << i;
}

}  // namespace
