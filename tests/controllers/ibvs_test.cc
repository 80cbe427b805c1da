#include "result_value.h"
#include "servobench/controllers/ibvs.h"

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "allocation_counter.h"

using servobench::testing::IsOk;
using servobench::testing::ErrorText;


namespace servobench::controllers {
namespace {

// IbvsLaw::Create for options the test holds valid (a failure throws, which
// fails the test with the message).
IbvsLaw MakeLaw(const IbvsOptions& options) {
  Result<std::unique_ptr<IbvsLaw>> law = IbvsLaw::Create(options);
  if (!law) throw std::runtime_error(law.error().message);
  return **law;
}

using Matrix26 = Eigen::Matrix<double, 2, 6>;
using MatrixX6 = Eigen::Matrix<double, Eigen::Dynamic, 6>;

Eigen::Matrix3d Skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d S;
  S << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return S;
}

// --- An ideal 6-DoF camera, independent of the code under test. -----------

struct CameraPose {
  Eigen::Matrix3d R_WC = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_WC = Eigen::Vector3d::Zero();
};

Eigen::Vector3d InCamera(const CameraPose& pose, const Eigen::Vector3d& p_W) {
  return pose.R_WC.transpose() * (p_W - pose.p_WC);
}

// Exact SE(3) exponential of the camera-frame twist held over dt:
// T_WC <- T_WC exp(dt [omega, v]^).
void Integrate(CameraPose* pose, const Twist& v_c, double dt) {
  const Eigen::Vector3d phi = v_c.tail<3>() * dt;
  const double theta = phi.norm();
  const Eigen::Matrix3d P = Skew(phi);
  double a, b;  // (1 - cos t) / t^2, (t - sin t) / t^3
  if (theta < 1e-6) {
    a = 0.5 - theta * theta / 24.0;
    b = 1.0 / 6.0 - theta * theta / 120.0;
  } else {
    a = (1.0 - std::cos(theta)) / (theta * theta);
    b = (theta - std::sin(theta)) / (theta * theta * theta);
  }
  const Eigen::Matrix3d V = Eigen::Matrix3d::Identity() + a * P + b * P * P;
  const Eigen::Matrix3d R_inc =
      theta > 0.0 ? Eigen::AngleAxisd(theta, phi / theta).toRotationMatrix() : Eigen::Matrix3d::Identity();
  pose->p_WC += pose->R_WC * (V * v_c.head<3>() * dt);
  pose->R_WC = pose->R_WC * R_inc;
}

// A 0.3 m square 1.3 m in front of the goal camera (the paper's setting);
// the goal camera frame is the world frame.
std::vector<Eigen::Vector3d> TargetPoints() {
  return {{-0.15, -0.15, 1.3}, {0.15, -0.15, 1.3}, {0.15, 0.15, 1.3}, {-0.15, 0.15, 1.3}};
}

std::vector<FeatureMeasurement> Observe(const CameraPose& pose, const std::vector<Eigen::Vector3d>& points) {
  std::vector<FeatureMeasurement> out;
  for (const auto& p_W : points) {
    const Eigen::Vector3d P = InCamera(pose, p_W);
    out.push_back({P.head<2>() / P.z(), P.z(), true});
  }
  return out;
}

std::vector<FeatureGoal> GoalsFrom(const CameraPose& pose, const std::vector<Eigen::Vector3d>& points) {
  std::vector<FeatureGoal> out;
  for (const auto& m : Observe(pose, points)) out.push_back({m.s, m.depth_m});
  return out;
}

double ErrorNorm(const std::vector<FeatureMeasurement>& m, const std::vector<FeatureGoal>& g) {
  double sq = 0.0;
  for (std::size_t i = 0; i < m.size(); ++i) sq += (m[i].s - g[i].s).squaredNorm();
  return std::sqrt(sq);
}

CameraPose OffsetPose(const Eigen::Vector3d& translation_m, const Eigen::Vector3d& rotation_vector_rad) {
  CameraPose pose;
  pose.p_WC = translation_m;
  const double angle = rotation_vector_rad.norm();
  if (angle > 0.0) pose.R_WC = Eigen::AngleAxisd(angle, rotation_vector_rad / angle).toRotationMatrix();
  return pose;
}

// Runs the closed loop of an ideal camera under the law; returns ||s~||_2 per step.
std::vector<double> RunKinematic(const IbvsOptions& options, CameraPose pose, double dt, int steps,
                                 CameraPose* final_pose = nullptr) {
  const auto points = TargetPoints();
  const auto goal = GoalsFrom(CameraPose{}, points);
  IbvsLaw law = MakeLaw(options);
  std::vector<double> norms;
  for (int k = 0; k <= steps; ++k) {
    const auto measured = Observe(pose, points);
    norms.push_back(ErrorNorm(measured, goal));
    if (k == steps) break;
    const IbvsResult& r = law.Compute(measured, goal);
    EXPECT_TRUE(r.ok) << r.message;
    if (!r.ok) break;
    Integrate(&pose, r.v_c, dt);
  }
  if (final_pose) *final_pose = pose;
  return norms;
}

// Stacked L_s from InteractionMatrix, for reference solutions.
MatrixX6 Stack(const std::vector<FeatureMeasurement>& m, const std::vector<FeatureGoal>& g, DepthMode mode) {
  MatrixX6 L(2 * m.size(), 6);
  for (std::size_t i = 0; i < m.size(); ++i) {
    const Matrix26 Lc = InteractionMatrix(m[i].s.x(), m[i].s.y(), m[i].depth_m);
    const Matrix26 Ld = InteractionMatrix(g[i].s.x(), g[i].s.y(), g[i].depth_m);
    L.middleRows<2>(2 * i) = mode == DepthMode::kCurrent ? Lc : mode == DepthMode::kDesired ? Ld : Matrix26(0.5 * (Lc + Ld));
  }
  return L;
}

Eigen::VectorXd StackError(const std::vector<FeatureMeasurement>& m, const std::vector<FeatureGoal>& g) {
  Eigen::VectorXd e(2 * m.size());
  for (std::size_t i = 0; i < m.size(); ++i) e.segment<2>(2 * i) = m[i].s - g[i].s;
  return e;
}

Twist SolveWith(LeastSquares6& ls, const MatrixX6& L, const Eigen::VectorXd& e, int* rank) {
  ls.Reset();
  for (Eigen::Index i = 0; i < L.rows(); ++i) ls.AddRow(L.row(i), e[i]);
  Twist x;
  *rank = ls.Solve(kIbvsRankTolerance, &x);
  return x;
}

// --- Interaction matrix -----------------------------------------------------

// Eq. (3) is the derivative of the projection under camera motion; every
// velocity the law commands rests on it. Reference: central differences of
// s(P(t)) with dP/dt = -v - omega x P (a static point seen by a moving camera).
TEST(Ibvs, InteractionMatrixMatchesFiniteDifferences) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d P(0.8 * u(rng), 0.6 * u(rng), 1.5 + u(rng));
    Twist v_c;
    for (int i = 0; i < 6; ++i) v_c[i] = u(rng);
    const auto project = [&](double t) {
      // The exact solution of the linear ODE is not needed: the straight line
      // P + t dP has the same tangent at t = 0.
      const Eigen::Vector3d dP = -v_c.head<3>() - v_c.tail<3>().cross(P);
      const Eigen::Vector3d Pt = P + t * dP;
      return Eigen::Vector2d(Pt.x() / Pt.z(), Pt.y() / Pt.z());
    };
    const double h = 1e-6;
    const Eigen::Vector2d s_dot_fd = (project(h) - project(-h)) / (2.0 * h);
    const Eigen::Vector2d s_dot = InteractionMatrix(P.x() / P.z(), P.y() / P.z(), P.z()) * v_c;
    EXPECT_LT((s_dot - s_dot_fd).norm(), 1e-8) << "trial " << trial;
  }
}

// --- Pseudo-inverse ---------------------------------------------------------

// The Givens/SVD solve must be the Moore-Penrose one: compare with Eigen's
// JacobiSVD of the whole matrix and, when well conditioned, with the normal
// equations.
TEST(Ibvs, LeastSquaresMatchesJacobiSvdAndNormalEquations) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  LeastSquares6 ls;
  for (int rows : {6, 8, 12, 40}) {
    MatrixX6 L(rows, 6);
    Eigen::VectorXd e(rows);
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < 6; ++j) L(i, j) = n(rng);
      e[i] = n(rng);
    }
    int rank = 0;
    const Twist x = SolveWith(ls, L, e, &rank);
    EXPECT_EQ(rank, 6);
    const Twist x_svd = Eigen::JacobiSVD<Eigen::MatrixXd>(L, Eigen::ComputeThinU | Eigen::ComputeThinV).solve(e);
    const Twist x_normal = (L.transpose() * L).ldlt().solve(L.transpose() * e);
    EXPECT_LT((x - x_svd).norm(), 1e-12 * (1.0 + x_svd.norm())) << rows;
    EXPECT_LT((x - x_normal).norm(), 1e-10 * (1.0 + x_svd.norm())) << rows;
  }
}

// Rank deficiency must give the minimum-norm least-squares solution (the
// part of x in the null space of L is zero), not a blow-up.
TEST(Ibvs, LeastSquaresHandlesRankDeficiency) {
  std::mt19937 rng(13);
  std::normal_distribution<double> n(0.0, 1.0);
  LeastSquares6 ls;
  for (int true_rank : {1, 2, 4, 5}) {
    Eigen::MatrixXd A(10, true_rank), B(true_rank, 6);
    for (int i = 0; i < A.size(); ++i) A.data()[i] = n(rng);
    for (int i = 0; i < B.size(); ++i) B.data()[i] = n(rng);
    const MatrixX6 L = A * B;
    Eigen::VectorXd e(10);
    for (int i = 0; i < 10; ++i) e[i] = n(rng);
    int rank = 0;
    const Twist x = SolveWith(ls, L, e, &rank);
    EXPECT_EQ(rank, true_rank);
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(L, Eigen::ComputeFullU | Eigen::ComputeFullV);
    svd.setThreshold(1e-9);
    const Twist x_ref = svd.solve(e);
    EXPECT_LT((x - x_ref).norm(), 1e-9 * (1.0 + x_ref.norm())) << true_rank;
    // Moore-Penrose: normal equations hold and x is orthogonal to null(L).
    EXPECT_LT((L.transpose() * (L * x - e)).norm(), 1e-9) << true_rank;
    const Eigen::MatrixXd null_space = svd.matrixV().rightCols(6 - true_rank);
    EXPECT_LT((null_space.transpose() * x).norm(), 1e-9) << true_rank;
  }
  int rank = -1;
  Twist x;
  ls.Reset();
  EXPECT_EQ(ls.Solve(kIbvsRankTolerance, &x), 0);
  EXPECT_TRUE(x.isZero());
  (void)rank;
}

// Near the rank threshold the cheap conditioning bound fails and the SVD
// decides: singular values just above kIbvsRankTolerance * sigma_max are
// kept (rank 6, exact solution), just below are dropped (rank 5).
TEST(Ibvs, LeastSquaresRankFollowsTheThreshold) {
  std::mt19937 rng(17);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd G(8, 8), H(6, 6);
  for (int i = 0; i < G.size(); ++i) G.data()[i] = n(rng);
  for (int i = 0; i < H.size(); ++i) H.data()[i] = n(rng);
  const Eigen::MatrixXd U = Eigen::HouseholderQR<Eigen::MatrixXd>(G).householderQ() * Eigen::MatrixXd::Identity(8, 6);
  const Eigen::MatrixXd V = Eigen::HouseholderQR<Eigen::MatrixXd>(H).householderQ();
  Eigen::VectorXd e(8);
  for (int i = 0; i < 8; ++i) e[i] = n(rng);
  LeastSquares6 ls;
  for (double sigma_min : {1e-3, 2e-6, 5e-7}) {
    Eigen::VectorXd sigma = Eigen::VectorXd::Ones(6);
    sigma[5] = sigma_min;
    const MatrixX6 L = U * sigma.asDiagonal() * V.transpose();
    int rank = 0;
    const Twist x = SolveWith(ls, L, e, &rank);
    EXPECT_EQ(rank, sigma_min > kIbvsRankTolerance ? 6 : 5) << sigma_min;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(L, Eigen::ComputeThinU | Eigen::ComputeThinV);
    svd.setThreshold(kIbvsRankTolerance);
    const Twist x_ref = svd.solve(e);
    EXPECT_LT((x - x_ref).norm(), 1e-8 * x_ref.norm()) << sigma_min;
  }
}

// --- The law ------------------------------------------------------------------

// Compute() is (4) with the stacked (3) of the chosen depth mode: compare
// with an explicit stack and Eigen's SVD.
TEST(Ibvs, ComputeMatchesExplicitLawInEveryDepthMode) {
  const auto points = TargetPoints();
  const auto goal = GoalsFrom(OffsetPose({0.05, -0.02, -0.1}, {0.02, -0.03, 0.1}), points);
  const auto measured = Observe(OffsetPose({-0.1, 0.08, 0.2}, {-0.05, 0.04, -0.2}), points);
  for (DepthMode mode : {DepthMode::kCurrent, DepthMode::kDesired, DepthMode::kMean}) {
    IbvsOptions o;
    o.depth = mode;
    o.gain = 0.7;
    IbvsLaw law = MakeLaw(o);
    const IbvsResult& r = law.Compute(measured, goal);
    ASSERT_TRUE(r.ok) << r.message;
    const MatrixX6 L = Stack(measured, goal, mode);
    const Eigen::VectorXd e = StackError(measured, goal);
    const Twist v_ref = -0.7 * Eigen::JacobiSVD<Eigen::MatrixXd>(L, Eigen::ComputeThinU | Eigen::ComputeThinV).solve(e);
    EXPECT_LT((r.v_c - v_ref).norm(), 1e-12 * v_ref.norm()) << ToString(mode);
    EXPECT_EQ(r.num_features, 4);
    EXPECT_EQ(r.rank, 6);
    EXPECT_DOUBLE_EQ(r.gain, 0.7);
    EXPECT_NEAR(r.error_norm, e.norm(), 1e-15);
  }
}

// Dropped, non-finite and depth-less points must not enter L or s~; the
// result must equal the law on the remaining points.
TEST(Ibvs, SkipsUnusablePoints) {
  const auto points = TargetPoints();
  auto goal = GoalsFrom(OffsetPose({0.0, 0.0, -0.1}, {0.0, 0.0, 0.0}), points);
  auto measured = Observe(OffsetPose({0.1, 0.05, 0.1}, {0.0, 0.05, 0.1}), points);
  IbvsLaw law = MakeLaw(IbvsOptions{});
  const Twist v_clean = law.Compute(measured, goal).v_c;

  auto m = measured;
  auto g = goal;
  m.push_back({{0.1, 0.1}, 1.0, false});                      // not delivered
  g.push_back({{0.0, 0.0}, 1.0});
  m.push_back({{std::nan(""), 0.1}, 1.0, true});              // non-finite
  g.push_back({{0.0, 0.0}, 1.0});
  m.push_back({{0.2, 0.1}, 0.0, true});                       // no depth
  g.push_back({{0.0, 0.0}, 1.0});
  m.push_back({{0.2, 0.1}, std::numeric_limits<double>::infinity(), true});
  g.push_back({{0.0, 0.0}, 1.0});
  m.insert(m.begin() + 1, FeatureMeasurement{{0.3, 0.3}, -1.0, true});  // negative depth, in the middle
  g.insert(g.begin() + 1, FeatureGoal{{0.0, 0.0}, 1.0});
  const IbvsResult& r = law.Compute(m, g);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.num_features, 4);
  EXPECT_LT((r.v_c - v_clean).norm(), 1e-14);

  // One more lost: below min_features, no command.
  m[0].valid = false;
  const IbvsResult& lost = law.Compute(m, g);
  EXPECT_FALSE(lost.ok);
  EXPECT_EQ(lost.num_features, 3);
  EXPECT_TRUE(lost.v_c.isZero());
  EXPECT_NE(lost.message.find("min_features"), std::string_view::npos);
}

// In kDesired the law uses only Z*: a sensor without depth still servoes;
// in kCurrent and kMean it needs depth, and the goal depth only in kMean.
TEST(Ibvs, DepthRequirementsFollowTheMode) {
  const auto points = TargetPoints();
  const auto goal = GoalsFrom(CameraPose{}, points);
  auto measured = Observe(OffsetPose({0.1, 0.0, 0.1}, {0.0, 0.0, 0.1}), points);
  for (auto& m : measured) m.depth_m = 0.0;
  IbvsOptions o;
  o.depth = DepthMode::kDesired;
  EXPECT_TRUE(MakeLaw(o).Compute(measured, goal).ok);
  o.depth = DepthMode::kCurrent;
  EXPECT_FALSE(MakeLaw(o).Compute(measured, goal).ok);
  o.depth = DepthMode::kMean;
  EXPECT_FALSE(MakeLaw(o).Compute(measured, goal).ok);

  measured = Observe(OffsetPose({0.1, 0.0, 0.1}, {0.0, 0.0, 0.1}), points);
  auto goal_no_depth = goal;
  for (auto& g : goal_no_depth) g.depth_m = 0.0;
  o.depth = DepthMode::kCurrent;
  EXPECT_TRUE(MakeLaw(o).Compute(measured, goal_no_depth).ok);
  o.depth = DepthMode::kMean;
  EXPECT_FALSE(MakeLaw(o).Compute(measured, goal_no_depth).ok);
}

// Four points seen at one image location give rank 2: the law must say so
// instead of commanding a huge or arbitrary twist.
TEST(Ibvs, DegenerateConfigurationIsNotOk) {
  std::vector<FeatureMeasurement> m(4, FeatureMeasurement{{0.1, -0.05}, 1.2, true});
  std::vector<FeatureGoal> g(4, FeatureGoal{{0.0, 0.0}, 1.0});
  IbvsLaw law = MakeLaw(IbvsOptions{});
  const IbvsResult& r = law.Compute(m, g);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.rank, 2);
  EXPECT_EQ(r.num_features, 4);
  EXPECT_TRUE(r.v_c.isZero());
  EXPECT_NE(r.message.find("rank"), std::string_view::npos);
}

TEST(Ibvs, RejectsMismatchedOrTooManyPoints) {
  IbvsOptions o;
  o.max_features = 5;
  IbvsLaw law = MakeLaw(o);
  std::vector<FeatureMeasurement> m(6);
  std::vector<FeatureGoal> g(6);
  // A precondition of the per-tick Compute(): asserted in debug builds, not thrown.
#ifndef NDEBUG
  EXPECT_DEATH(law.Compute(m, g), "more points than options.max_features");
  EXPECT_DEATH(law.Compute(std::span(m).first(4), std::span(g).first(3)), "measured and goal differ in size");
#endif
  EXPECT_NO_THROW(law.Compute(std::span(m).first(5), std::span(g).first(5)));
}

// The adaptive gain must be ViSP's: eta_0 at zero error, eta_inf far away,
// slope -eta_slope_0 at zero; and Compute() must use it at ||s~||_inf.
TEST(Ibvs, AdaptiveGainMatchesVispFormula) {
  IbvsOptions o;
  o.adaptive_gain = true;
  o.gain_at_zero = 2.0;
  o.gain_at_infinity = 0.4;
  o.gain_slope_at_zero = 30.0;
  IbvsLaw law = MakeLaw(o);
  EXPECT_DOUBLE_EQ(law.GainFor(0.0), 2.0);
  EXPECT_NEAR(law.GainFor(1e3), 0.4, 1e-12);
  const double h = 1e-7;
  EXPECT_NEAR((law.GainFor(h) - law.GainFor(0.0)) / h, -30.0, 1e-4);
  EXPECT_NEAR(law.GainFor(0.05), 1.6 * std::exp(-30.0 * 0.05 / 1.6) + 0.4, 1e-15);

  const auto points = TargetPoints();
  const auto goal = GoalsFrom(CameraPose{}, points);
  const auto measured = Observe(OffsetPose({0.1, -0.05, 0.2}, {0.0, 0.0, 0.2}), points);
  double e_inf = 0.0;
  for (std::size_t i = 0; i < goal.size(); ++i) e_inf = std::max(e_inf, (measured[i].s - goal[i].s).cwiseAbs().maxCoeff());
  const IbvsResult& r = law.Compute(measured, goal);
  ASSERT_TRUE(r.ok);
  EXPECT_DOUBLE_EQ(r.gain, law.GainFor(e_inf));
  IbvsOptions constant;
  constant.gain = 1.0;
  const Twist unit = MakeLaw(constant).Compute(measured, goal).v_c;
  EXPECT_LT((r.v_c - r.gain * unit).norm(), 1e-14);
}

// 100 vehicles at 100 Hz: Compute() must not touch the heap, in any mode,
// with dropouts, up to max_features points.
TEST(Ibvs, ComputeDoesNotAllocate) {
  const auto points = TargetPoints();
  const auto goal4 = GoalsFrom(CameraPose{}, points);
  const auto meas4 = Observe(OffsetPose({0.1, -0.05, 0.2}, {0.0, 0.0, 0.2}), points);
  std::vector<FeatureMeasurement> meas16;
  std::vector<FeatureGoal> goal16;
  for (int i = 0; i < 4; ++i) {
    meas16.insert(meas16.end(), meas4.begin(), meas4.end());
    goal16.insert(goal16.end(), goal4.begin(), goal4.end());
  }
  meas16[3].valid = false;
  for (DepthMode mode : {DepthMode::kCurrent, DepthMode::kDesired, DepthMode::kMean}) {
    IbvsOptions o;
    o.depth = mode;
    o.adaptive_gain = mode == DepthMode::kMean;
    IbvsLaw law = MakeLaw(o);
    const long before = servobench::testing::HeapAllocations();
    bool all_ok = law.Compute(meas4, goal4).ok;
    all_ok = law.Compute(meas16, goal16).ok && all_ok;
    all_ok = !law.Compute(std::span(meas4).first(2), std::span(goal4).first(2)).ok && all_ok;
    EXPECT_EQ(servobench::testing::HeapAllocations() - before, 0) << ToString(mode);
    EXPECT_TRUE(all_ok);
  }
}

// --- Closed loop of an ideal camera (the kinematic check) -------------

// With kDesired, L is constant, so s~_{k+1} = (I - eta dt L L*^+) s~_k + O(|s~|^2)
// and ||s~_k|| = (1 - eta dt)^k ||s~_0|| (1 + O(delta)) for an initial pose
// error of size delta; the exact SE(3) step adds only O(|v|^2 dt^2) terms,
// which are also O(delta) relative. So the relative deviation must be small
// and proportional to delta: halving delta halves it.
TEST(Ibvs, KinematicCameraDecaysAsOneMinusEtaDtToTheK) {
  IbvsOptions o;
  o.depth = DepthMode::kDesired;
  o.gain = 0.5;
  const double dt = 0.01;
  const int steps = 600;  // 6 s: the error falls to (0.995)^600 = 5%
  const auto deviation = [&](double delta) {
    const auto norms = RunKinematic(o, OffsetPose(delta * Eigen::Vector3d(1.0, -0.5, 0.8),
                                                  delta * Eigen::Vector3d(0.3, -0.2, 0.5)),
                                    dt, steps);
    double worst = 0.0;
    for (int k = 0; k <= steps; ++k) {
      const double predicted = std::pow(1.0 - o.gain * dt, k) * norms[0];
      worst = std::max(worst, std::abs(norms[k] / predicted - 1.0));
    }
    return worst;
  };
  const double d1 = deviation(2e-3);
  const double d2 = deviation(1e-3);
  // Bound: the relative change of L over the motion, about |pose error| / Z
  // plus the rotation; measured 1.1 delta, allowed 3 delta.
  EXPECT_LT(d1, 3.0 * 2e-3);
  EXPECT_GT(d1 / d2, 1.7);
  EXPECT_LT(d1 / d2, 2.3);
}

// For a larger error (10 cm, about 11 degrees) the decay is no longer exactly
// geometric, but it stays monotonic and reaches the goal.
TEST(Ibvs, KinematicCameraConvergesMonotonicallyFromLargerError) {
  IbvsOptions o;
  o.depth = DepthMode::kDesired;
  CameraPose final_pose;
  const auto norms = RunKinematic(o, OffsetPose({0.1, -0.05, 0.08}, {0.1, -0.08, 0.15}), 0.01, 3000, &final_pose);
  for (std::size_t k = 1; k < norms.size(); ++k) ASSERT_LT(norms[k], norms[k - 1]) << "step " << k;
  EXPECT_LT(norms.back(), 1e-5 * norms.front());
  EXPECT_LT(final_pose.p_WC.norm(), 1e-5);
}

// From a pure-translation offset all three depth modes must bring the camera
// back to the goal pose (0.3 m back, 0.2 m sideways: a paper-sized move).
TEST(Ibvs, KinematicCameraConvergesInEveryDepthMode) {
  for (DepthMode mode : {DepthMode::kCurrent, DepthMode::kDesired, DepthMode::kMean}) {
    IbvsOptions o;
    o.depth = mode;
    CameraPose final_pose;
    const auto norms = RunKinematic(o, OffsetPose({0.2, -0.1, -0.3}, Eigen::Vector3d::Zero()), 0.01, 3000, &final_pose);
    EXPECT_LT(norms.back(), 1e-5 * norms.front()) << ToString(mode);
    EXPECT_LT(final_pose.p_WC.norm(), 1e-5) << ToString(mode);
    const Eigen::AngleAxisd rotation(final_pose.R_WC);
    EXPECT_LT(std::abs(rotation.angle()), 1e-5) << ToString(mode);
  }
}

// --- Options ------------------------------------------------------------------

TEST(Ibvs, DefaultOptionsAreValid) { EXPECT_TRUE(IsOk(IbvsOptions{}.Validate())); }

// A bad option must be named, with its value, in the one message format.
TEST(Ibvs, ValidationNamesTheField) {
  const auto message = [](auto mutate) {
    IbvsOptions o;
    mutate(o);
    return ErrorText(o.Validate(), "valid");
  };
  EXPECT_EQ(message([](IbvsOptions& o) { o.gain = -1.0; }), "ibvs.gain: must be > 0 and finite, got -1");
  EXPECT_EQ(message([](IbvsOptions& o) { o.gain = std::nan(""); }), "ibvs.gain: must be > 0 and finite, got nan");
  EXPECT_EQ(message([](IbvsOptions& o) { o.gain_at_zero = 0.0; }), "ibvs.gain_at_zero: must be > 0 and finite, got 0");
  EXPECT_EQ(message([](IbvsOptions& o) { o.gain_at_infinity = -0.1; }),
            "ibvs.gain_at_infinity: must be > 0 and finite, got -0.1");
  EXPECT_EQ(message([](IbvsOptions& o) { o.gain_at_infinity = 1.5; }),
            "ibvs.gain_at_infinity: must be < gain_at_zero (1), got 1.5");
  EXPECT_EQ(message([](IbvsOptions& o) { o.gain_slope_at_zero = 0.0; }),
            "ibvs.gain_slope_at_zero: must be > 0 and finite, got 0");
  EXPECT_EQ(message([](IbvsOptions& o) { o.min_features = 2; }),
            "ibvs.min_features: must be >= 3 (6 DoF need at least 3 points), got 2");
  EXPECT_EQ(message([](IbvsOptions& o) { o.max_features = 3; }),
            "ibvs.max_features: must be in [min_features, 1024] (min_features 4), got 3");
  IbvsOptions bad;
  bad.gain = 0.0;
  const Result<std::unique_ptr<IbvsLaw>> refused = IbvsLaw::Create(bad);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message, ErrorText(bad.Validate(), "valid"));
  EXPECT_TRUE(IbvsLaw::Create(IbvsOptions{}));
}

TEST(Ibvs, DepthModeNamesRoundTrip) {
  for (DepthMode mode : {DepthMode::kCurrent, DepthMode::kDesired, DepthMode::kMean})
    EXPECT_EQ(ParseDepthMode(ToString(mode)), mode);
  EXPECT_EQ(ParseDepthMode("Current"), std::nullopt);
  EXPECT_EQ(ParseDepthMode("average"), std::nullopt);
}

}  // namespace
}  // namespace servobench::controllers
