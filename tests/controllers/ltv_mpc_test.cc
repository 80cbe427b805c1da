// ibvs_ltv_mpc behind the Controller interface: params validation, the
// field-of-view rows against a brute-force projection of the predicted
// camera poses, and an allocation-free Step.
#include "servobench/controllers/ltv_mpc.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "allocation_counter.h"
#include "servobench/controllers/image_dynamics.h"

namespace servobench::controllers {
namespace {

CameraMount ForwardMount() {
  CameraMount m;
  m.R_BC.col(0) = -Eigen::Vector3d::UnitY();
  m.R_BC.col(1) = -Eigen::Vector3d::UnitZ();
  m.R_BC.col(2) = Eigen::Vector3d::UnitX();
  m.p_BC_m = {0.05, 0.0, -0.02};
  return m;
}

// A 0.3 m square target 1.3 m ahead of the origin at 1.5 m height.
std::vector<Eigen::Vector3d> Target() {
  std::vector<Eigen::Vector3d> p;
  for (double dy : {-0.15, 0.15})
    for (double dz : {-0.15, 0.15}) p.emplace_back(1.3, dy, 1.5 + dz);
  return p;
}

// Camera coordinates of p_W from the body pose (p_B, alpha).
Eigen::Vector3d InCamera(const CameraMount& m, const Eigen::Vector3d& p_B, const Eigen::Vector3d& alpha,
                         const Eigen::Vector3d& p_W) {
  const Eigen::Matrix3d R = RotationWB(alpha);
  return (R * m.R_BC).transpose() * (p_W - (p_B + R * m.p_BC_m));
}

struct Fixture {
  ControllerSetup setup;
  std::vector<FeatureSample> features;
  std::vector<FeatureGoal> goal;
  Observation obs;
  Eigen::Vector3d p_B{0.0, 0.0, 1.5};

  Fixture() {
    setup.mount = ForwardMount();
    setup.num_points = 4;
    // Goal: seen from 0.4 m to the left (the vehicle must move left).
    for (const Eigen::Vector3d& p : Target()) {
      const Eigen::Vector3d c = InCamera(setup.mount, {0.0, 0.4, 1.5}, Eigen::Vector3d::Zero(), p);
      goal.push_back({c.head<2>() / c.z(), c.z()});
    }
    setup.goal = goal;
    features.resize(4);
    obs.desired = goal;
    obs.goal_changed = true;
  }
  void Observe(const Eigen::Vector3d& v_W, const Eigen::Vector3d& rpy, const Eigen::Vector3d& omega) {
    const std::vector<Eigen::Vector3d> target = Target();
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d c = InCamera(setup.mount, p_B, rpy, target[i]);
      features[i].normalized = c.head<2>() / c.z();
      features[i].pixel_px = {700 * features[i].normalized.x() + 640, 700 * features[i].normalized.y() + 360};
      features[i].depth_m = c.z();
      features[i].valid = true;
    }
    obs.features = features;
    obs.v_W_mps = v_W;
    obs.rpy_rad = rpy;
    obs.omega_B_radps = omega;
  }
};

std::unique_ptr<Controller> Make(const Params& params = {}) {
  const ControllerType t = LtvMpcControllerType();
  VisualServoOptions servo;
  Result<std::unique_ptr<Controller>> c = t.create({params, servo});
  EXPECT_TRUE(c.ok());
  return std::move(c).value();
}

Params Map(std::vector<std::pair<std::string, std::string>> kv) {
  std::vector<std::pair<std::string, Params>> entries;
  for (auto& [k, v] : kv) entries.emplace_back(k, Params::Scalar(v));
  return Params::Map(std::move(entries));
}

TEST(LtvMpc, ParamsAreValidatedWithTheFieldAndRange) {
  const ControllerType t = LtvMpcControllerType();
  EXPECT_TRUE(t.validate(Params()).ok());
  auto message = [&](std::vector<std::pair<std::string, std::string>> kv) {
    const Status s = t.validate(Map(std::move(kv)));
    return s.ok() ? std::string("ok") : s.error().message;
  };
  EXPECT_EQ(message({{"horizon", "0"}}), "horizon: must be in [1, 200], got 0");
  EXPECT_NE(message({{"fov_margin_px", "-1"}}).find("fov_margin_px"), std::string::npos);
  EXPECT_NE(message({{"fov_weight", "0"}}).find("fov_weight: must be > 0"), std::string::npos);
  EXPECT_NE(message({{"horizn", "3"}}).find("horizn"), std::string::npos);
  EXPECT_NE(message({{"feature_weight", "0"}, {"decay_weight", "0"}, {"track_weight", "0"}}).find("nothing servos"),
            std::string::npos);
  EXPECT_EQ(message({{"horizon", "15"}, {"fov_margin_px", "30"}}), "ok");
  EXPECT_EQ(message({{"iterations", "0"}}), "iterations: must be in [1, 10], got 0");
  EXPECT_EQ(message({{"iterations", "3"}}), "ok");
  EXPECT_NE(message({{"attitude_weight", "0"}}).find("attitude_weight: must be > 0"), std::string::npos);
  EXPECT_EQ(message({{"attitude_weight", "1e4"}}), "ok");
}

// Further real-time iterations re-linearise about the tick's own last
// solution. On a fixed observation they are a fixed-point iteration of the
// linearisation: the first input changes less and less from one to the next
// (the nonlinearity here is mild), and a tick allocates nothing.
TEST(LtvMpc, MoreIterationsConvergeAndAllocateNothing) {
  Fixture f;
  f.Observe({0.1, 0.2, 0.0}, {0.05, -0.04, 0.0}, {0.3, -0.2, 0.1});
  std::vector<Input> first_input;
  for (int k = 1; k <= 4; ++k) {
    auto c = Make(Map({{"iterations", std::to_string(k)}}));
    ASSERT_TRUE(c->Reset(f.setup).ok());
    const Command cmd = c->Step(f.obs);
    ASSERT_TRUE(c->report().solved);
    first_input.push_back(cmd.value);
  }
  const double d12 = (first_input[1] - first_input[0]).norm(), d23 = (first_input[2] - first_input[1]).norm();
  const double d34 = (first_input[3] - first_input[2]).norm();
  EXPECT_GT(d12, 0.0);  // the second iteration does change the plan
  EXPECT_LT(d23, 0.5 * d12);
  EXPECT_LT(d34, 0.5 * d23 + 1e-12);

  auto c = Make(Map({{"iterations", "3"}}));
  ASSERT_TRUE(c->Reset(f.setup).ok());
  c->Step(f.obs);
  f.obs.goal_changed = false;
  const long before = testing::HeapAllocations();
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(c->Step(f.obs).value.allFinite());
  EXPECT_EQ(testing::HeapAllocations(), before);
}

TEST(LtvMpc, ResetRejectsTooManyPoints) {
  Fixture f;
  f.setup.num_points = kLtvMaxPoints + 1;
  EXPECT_FALSE(Make()->Reset(f.setup).ok());
}

// The QP's FOV row values along the plan equal the pixel margins of the
// target points projected from the predicted camera poses, to the accuracy
// of the Euler prediction (a few hundredths of a px per step at these rates).
// Heavy input weights keep the plan at the nominal roll-out, so that only
// the rows and the prediction are tested here, not the linearisation error
// (image_dynamics_test checks the Jacobians).
TEST(LtvMpc, FieldOfViewRowsMatchBruteForceProjection) {
  Fixture f;
  Params qu = Params::List({Params::Scalar("1e6"), Params::Scalar("1e6"), Params::Scalar("1e6"), Params::Scalar("1e6")});
  auto c = Make(Params::Map({{"q_u", qu}}));
  ASSERT_TRUE(c->Reset(f.setup).ok());
  f.Observe({0.3, 0.6, -0.2}, {0.1, -0.08, 0.0}, {0.5, -0.4, 0.1});
  c->Step(f.obs);
  const auto* ltv = dynamic_cast<const IbvsLtvMpc*>(c.get());
  const LtvQp& qp = *ltv->qp();
  const LtvSolution& sol = qp.solution();
  const double h = 0.01, margin = 20.0;
  // Predicted poses: position from the predicted velocity, orientation from
  // the predicted body rates (the kinematics the image dynamics assume).
  std::vector<Eigen::Vector3d> p(qp.horizon() + 1, f.p_B);
  std::vector<Eigen::Matrix3d> R(qp.horizon() + 1, RotationWB(sol.z[0].segment<3>(3)));
  for (int k = 0; k < qp.horizon(); ++k) {
    p[k + 1] = p[k] + h * sol.z[k].head<3>();
    const Eigen::Vector3d w = sol.z[k].segment<3>(6);
    R[k + 1] = R[k] * Eigen::AngleAxisd(w.norm() * h, w.normalized()).toRotationMatrix();
  }
  const std::vector<Eigen::Vector3d> target = Target();
  int checked = 0;
  for (std::size_t r = 0; r < qp.rows().size(); ++r) {
    const LtvRow& row = qp.rows()[r];
    if (row.tag != static_cast<int>(LtvRowKind::kFieldOfView)) continue;
    const int point = (row.index[0] - kNx) / 2, axis = (row.index[0] - kNx) % 2;
    const Eigen::Matrix3d& Rk = R[row.stage];
    const Eigen::Vector3d cam =
        (Rk * f.setup.mount.R_BC).transpose() * (target[point] - (p[row.stage] + Rk * f.setup.mount.p_BC_m));
    const double px = axis == 0 ? 700 * cam.x() / cam.z() + 640 : 700 * cam.y() / cam.z() + 360;
    const double size = axis == 0 ? 1280 : 720;
    const double brute = row.coef[0] > 0 ? px - margin : size - margin - px;
    EXPECT_NEAR(qp.RowValue(static_cast<int>(r)), brute, 0.03 * row.stage) << "row " << r;
    ++checked;
  }
  EXPECT_EQ(checked, 4 * 4 * qp.horizon());
}

// A feature predicted to leave the image: the FOV rows become active.
TEST(LtvMpc, FieldOfViewConstraintActivatesNearTheBorder) {
  Fixture f;
  auto c = Make({Map({{"fov_margin_px", "150"}})});
  ASSERT_TRUE(c->Reset(f.setup).ok());
  f.p_B = {0.9, 0.0, 1.5};  // 0.4 m from the target: the square spans ~525 px of 720
  f.Observe({0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0});
  const StepReport& report = (c->Step(f.obs), c->report());
  EXPECT_TRUE(report.reports_fov);
  EXPECT_TRUE(report.fov_active);
  EXPECT_TRUE(report.solved);
  // The next ticks start from this one's working set and elastic rows
  // (shifted one stage): still solved, still active, and no allocation.
  f.obs.goal_changed = false;
  const long before = testing::HeapAllocations();
  for (int i = 0; i < 5; ++i) {
    c->Step(f.obs);
    EXPECT_TRUE(c->report().solved);
    EXPECT_TRUE(c->report().fov_active);
  }
  EXPECT_EQ(testing::HeapAllocations(), before);
}

TEST(LtvMpc, StepAllocatesNothing) {
  Fixture f;
  auto c = Make();
  ASSERT_TRUE(c->Reset(f.setup).ok());
  f.Observe({0.1, 0.2, 0.0}, {0.02, -0.01, 0.0}, {0.1, 0.0, 0.0});
  c->Step(f.obs);
  f.obs.goal_changed = false;
  const long before = testing::HeapAllocations();
  for (int i = 0; i < 50; ++i) {
    f.features[i % 4].valid = i % 7 != 0;  // a dropped feature takes the predicted value
    c->Step(f.obs);
    EXPECT_TRUE(c->report().solved);
    EXPECT_TRUE(c->Step(f.obs).value.allFinite());
  }
  EXPECT_EQ(testing::HeapAllocations(), before);
}

}  // namespace
}  // namespace servobench::controllers
