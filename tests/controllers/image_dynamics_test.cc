// The image dynamics of the LTV MPC against finite differences of the
// nonlinear pinhole projection of a static point seen from a moving vehicle.
#include "servobench/controllers/image_dynamics.h"

#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace servobench::controllers {
namespace {

// Forward-looking camera (camera z = body x, camera x = -body y, camera y =
// -body z) with a lever arm.
CameraMount ForwardMount() {
  CameraMount m;
  m.R_BC.col(0) = -Eigen::Vector3d::UnitY();
  m.R_BC.col(1) = -Eigen::Vector3d::UnitZ();
  m.R_BC.col(2) = Eigen::Vector3d::UnitX();
  m.p_BC_m = {0.10, 0.02, -0.05};
  return m;
}

// A vehicle moving with constant v_H and body rate omega_B from (p, alpha).
struct Motion {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  State x = State::Zero();
};

// Normalised image point and depth of p_H at time t of the motion
// (independent of the code under test: pose integration plus projection).
Eigen::Vector3d ProjectAt(const Motion& m, const CameraMount& mount, const Eigen::Vector3d& p_H, double t) {
  const Eigen::Vector3d omega = m.x.segment<3>(6);
  const Eigen::Matrix3d R0 = RotationWB(m.x.segment<3>(3));
  const Eigen::Matrix3d R_HB =
      omega.norm() > 0 ? R0 * Eigen::AngleAxisd(omega.norm() * t, omega.normalized()).toRotationMatrix() : R0;
  const Eigen::Vector3d p_B = m.p + m.x.head<3>() * t;
  const Eigen::Vector3d p_C = (R_HB * mount.R_BC).transpose() * (p_H - (p_B + R_HB * mount.p_BC_m));
  return {p_C.x() / p_C.z(), p_C.y() / p_C.z(), p_C.z()};
}

Motion RandomMotion(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Motion m;
  m.p = {0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)};
  m.x << 0.8 * u(rng), 0.8 * u(rng), 0.5 * u(rng), 0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng), 1.5 * u(rng),
      1.5 * u(rng), 0.8 * u(rng);
  return m;
}

TEST(ImageDynamics, RateMatchesFiniteDifferenceOfProjection) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const CameraMount mount = ForwardMount();
  for (int trial = 0; trial < 200; ++trial) {
    const Motion m = RandomMotion(rng);
    const Eigen::Vector3d target(1.2 + 0.5 * u(rng), 0.4 * u(rng), 0.3 * u(rng));
    const Eigen::Vector3d p0 = ProjectAt(m, mount, target, 0.0);
    const double dt = 1e-6;
    const Eigen::Vector3d fd = (ProjectAt(m, mount, target, dt) - ProjectAt(m, mount, target, -dt)) / (2 * dt);
    const PointRate r = PointFeatureRate(p0.head<2>(), p0.z(), CameraTwist(mount, m.x));
    EXPECT_NEAR((r.s_dot - fd.head<2>()).norm(), 0.0, 1e-6 * (1.0 + fd.norm())) << trial;
    EXPECT_NEAR(r.depth_dot, fd.z(), 1e-6 * (1.0 + fd.norm())) << trial;
  }
}

// f(x, s) = L(s, Z) v_c(x), Z held.
Eigen::Vector2d Rate(const CameraMount& mount, const State& x, const Eigen::Vector2d& s, double Z) {
  return PointFeatureRate(s, Z, CameraTwist(mount, x)).s_dot;
}

TEST(ImageDynamics, JacobiansMatchFiniteDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const CameraMount mount = ForwardMount();
  for (int trial = 0; trial < 200; ++trial) {
    const State x = RandomMotion(rng).x;
    const Eigen::Vector2d s(0.4 * u(rng), 0.3 * u(rng));
    const double Z = 1.0 + 0.5 * u(rng);
    const PointLinearization lin = LinearizePoint(mount, x, s, Z);
    EXPECT_NEAR((lin.rate.s_dot - Rate(mount, x, s, Z)).norm(), 0.0, 1e-14);
    const double e = 1e-6;
    for (int i = 0; i < kNx; ++i) {
      State xp = x, xm = x;
      xp(i) += e, xm(i) -= e;
      const Eigen::Vector2d fd = (Rate(mount, xp, s, Z) - Rate(mount, xm, s, Z)) / (2 * e);
      EXPECT_NEAR((lin.J_x.col(i) - fd).norm(), 0.0, 1e-7) << "x[" << i << "] trial " << trial;
    }
    for (int i = 0; i < 2; ++i) {
      Eigen::Vector2d sp = s, sm = s;
      sp(i) += e, sm(i) -= e;
      const Eigen::Vector2d fd = (Rate(mount, x, sp, Z) - Rate(mount, x, sm, Z)) / (2 * e);
      EXPECT_NEAR((lin.J_s.col(i) - fd).norm(), 0.0, 1e-7) << "s[" << i << "] trial " << trial;
    }
  }
}

// The camera twist itself: the camera centre's velocity and the camera's
// angular velocity seen in C, from finite differences of the pose.
TEST(ImageDynamics, CameraTwistMatchesPoseDerivative) {
  std::mt19937 rng(3);
  const CameraMount mount = ForwardMount();
  for (int trial = 0; trial < 50; ++trial) {
    const Motion m = RandomMotion(rng);
    const Twist v_c = CameraTwist(mount, m.x);
    const double dt = 1e-6;
    // Three points on the camera's axes: their camera coordinates move as -v - omega x p_C.
    for (const Eigen::Vector3d& p_C : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 1), Eigen::Vector3d(0, 1, 1)}) {
      const Eigen::Matrix3d R_HC = RotationWB(m.x.segment<3>(3)) * mount.R_BC;
      const Eigen::Vector3d p_H = m.p + RotationWB(m.x.segment<3>(3)) * mount.p_BC_m + R_HC * p_C;
      auto cam = [&](double t) {
        const Eigen::Vector3d q = ProjectAt(m, mount, p_H, t);
        return Eigen::Vector3d(q.x() * q.z(), q.y() * q.z(), q.z());
      };
      const Eigen::Vector3d fd = (cam(dt) - cam(-dt)) / (2 * dt);
      const Eigen::Vector3d expected = -v_c.head<3>() - v_c.tail<3>().cross(p_C);
      EXPECT_NEAR((fd - expected).norm(), 0.0, 1e-6) << trial;
    }
  }
}

}  // namespace
}  // namespace servobench::controllers
