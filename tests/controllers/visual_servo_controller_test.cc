// The per-vehicle controller: IBVS -> x* -> MPC/PID, heading frame,
// fallback on infeasible QPs, feature-loss replay and hover.
#include "servobench/controllers/visual_servo_controller.h"

#include <cmath>
#include <limits>
#include <string>
#include <numbers>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "allocation_counter.h"
#include "result_value.h"

namespace servobench::controllers {
namespace {

// Forward-looking camera: z_C = x_B, x_C = -y_B, y_C = -z_B.
Eigen::Matrix3d ForwardR_BC() {
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return R;
}

// A 0.3 m square facing the camera, `distance` ahead along body x, seen from
// a body displaced by `offset_B` (body frame, level). Returns s and Z.
std::vector<FeatureMeasurement> Observe(double distance, const Eigen::Vector3d& offset_B) {
  const Eigen::Matrix3d R_BC = ForwardR_BC();
  std::vector<FeatureMeasurement> out;
  for (const auto& [dy, dz] : std::vector<std::pair<double, double>>{{0.15, 0.15}, {-0.15, 0.15}, {-0.15, -0.15}, {0.15, -0.15}}) {
    const Eigen::Vector3d p_B = Eigen::Vector3d(distance, dy, dz) - offset_B;
    const Eigen::Vector3d p_C = R_BC.transpose() * p_B;
    FeatureMeasurement m;
    m.s = {p_C.x() / p_C.z(), p_C.y() / p_C.z()};
    m.depth_m = p_C.z();
    m.valid = true;
    out.push_back(m);
  }
  return out;
}

std::vector<FeatureGoal> Goal(double distance) {
  std::vector<FeatureGoal> g;
  for (const auto& m : Observe(distance, Eigen::Vector3d::Zero())) g.push_back({m.s, m.depth_m});
  return g;
}

VisualServoOptions Options() {
  VisualServoOptions o;
  o.mount.R_BC = ForwardR_BC();
  return o;
}

TEST(VisualServoControllerTest, AtTheGoalItHovers) {
  auto c = testing::ValueOrFail(VisualServoController::Create(Options()));
  ASSERT_TRUE(c);
  c->SetGoal(Goal(1.3));
  const ControlOutput& out = c->Update(Observe(1.3, Eigen::Vector3d::Zero()), EstimateInput{});
  EXPECT_EQ(out.mode, ControlMode::kServo);
  EXPECT_TRUE(out.mpc_solved);
  EXPECT_NEAR(out.wrench(3), 1.5 * 9.81, 1e-9);
  EXPECT_NEAR(out.wrench.head<3>().norm(), 0.0, 1e-9);
  EXPECT_NEAR(out.v_c.norm(), 0.0, 1e-12);
}

TEST(VisualServoControllerTest, TargetAheadAndFartherAwayAsksToMoveForward) {
  auto c = testing::ValueOrFail(VisualServoController::Create(Options()));
  ASSERT_TRUE(c);
  c->SetGoal(Goal(1.3));
  // The vehicle is 0.2 m too far back: the target looks smaller than s*.
  const ControlOutput& out = c->Update(Observe(1.5, Eigen::Vector3d::Zero()), EstimateInput{});
  ASSERT_EQ(out.mode, ControlMode::kServo);
  EXPECT_GT(out.x_ref(0), 0.05);                 // forward (heading x)
  EXPECT_NEAR(out.x_ref(1), 0.0, 1e-9);
  EXPECT_NEAR(out.x_ref(2), 0.0, 1e-9);
  EXPECT_GT(out.wrench(1), 0.0);                 // pitch torque to tilt forward (positive pitch accelerates +x)
}

TEST(VisualServoControllerTest, HeadingFrameMakesTheControlYawInvariant) {
  // The same situation rotated by a held yaw of 1 rad must give the same
  // body wrench, and the world-frame reference rotated by that yaw.
  auto a = testing::ValueOrFail(VisualServoController::Create(Options()));
  auto b = testing::ValueOrFail(VisualServoController::Create(Options()));
  ASSERT_TRUE(a && b);
  a->SetGoal(Goal(1.3));
  b->SetGoal(Goal(1.3));
  const double yaw = 1.0;
  b->SetHeading(yaw);
  EstimateInput ea;
  ea.v_W_mps = {0.1, -0.05, 0.02};
  ea.rpy_rad = {0.02, -0.01, 0.0};
  ea.omega_B_radps = {0.1, 0.0, -0.05};
  EstimateInput eb = ea;
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  eb.v_W_mps = Rz * ea.v_W_mps;
  eb.rpy_rad(2) = yaw;
  const auto features = Observe(1.4, Eigen::Vector3d(0, 0.05, 0));
  const ControlOutput oa = a->Update(features, ea);
  const ControlOutput& ob = b->Update(features, eb);
  EXPECT_LT((oa.wrench - ob.wrench).norm(), 1e-9);
  EXPECT_LT((Rz * oa.v_ref_W_mps - ob.v_ref_W_mps).norm(), 1e-12);
}

TEST(VisualServoControllerTest, FeatureLossReplaysThePlanThenHovers) {
  VisualServoOptions o = Options();
  auto c = testing::ValueOrFail(VisualServoController::Create(o));
  ASSERT_TRUE(c);
  c->SetGoal(Goal(1.3));
  EstimateInput e;
  const ControlOutput first = c->Update(Observe(1.6, Eigen::Vector3d(0, 0.1, 0)), e);
  ASSERT_TRUE(first.mpc_solved);
  // The whole plan of that solve, recomputed on the controller's QP with a
  // fresh workspace: x0 = 0 (the estimate above), x* from the first output.
  MpcWorkspace ws(*c->qp());
  const MpcSolution& sol = c->qp()->Solve(State::Zero(), std::span<const State>(&first.x_ref, 1), ws);
  ASSERT_EQ(sol.status, MpcSolution::Status::kSolved);
  EXPECT_LT((sol.du[0] + Input(0, 0, 0, 1.5 * 9.81) - first.wrench).norm(), 1e-9);

  std::vector<FeatureMeasurement> lost = Observe(1.6, Eigen::Vector3d(0, 0.1, 0));
  lost[2].valid = false;  // 3 points left < min_features = 4
  for (int k = 1; k < o.mpc.horizon; ++k) {
    const ControlOutput& out = c->Update(lost, e);
    ASSERT_EQ(out.mode, ControlMode::kLostPlan) << "tick " << k;
    EXPECT_TRUE(out.features_lost);
    EXPECT_LT((sol.du[static_cast<std::size_t>(k)] + Input(0, 0, 0, 1.5 * 9.81) - out.wrench).norm(), 1e-9);
  }
  // Plan used up: hold hover from the estimate (here at rest: the hover wrench).
  const ControlOutput& hover = c->Update(lost, e);
  EXPECT_EQ(hover.mode, ControlMode::kLostHover);
  EXPECT_TRUE(hover.mpc_solved);
  EXPECT_NEAR(hover.wrench(3), 1.5 * 9.81, 1e-9);
  EXPECT_NEAR(hover.wrench.head<3>().norm(), 0.0, 1e-9);
  // Moving while lost: hover-hold brakes (negative pitch torque against +x velocity).
  EstimateInput moving;
  moving.v_W_mps = {0.5, 0, 0};
  const ControlOutput& brake = c->Update(lost, moving);
  EXPECT_EQ(brake.mode, ControlMode::kLostHover);
  EXPECT_LT(brake.wrench(1), 0.0);
  // Features back: servoing resumes.
  const ControlOutput& back = c->Update(Observe(1.6, Eigen::Vector3d(0, 0.1, 0)), e);
  EXPECT_EQ(back.mode, ControlMode::kServo);
  EXPECT_FALSE(back.features_lost);
}

TEST(VisualServoControllerTest, InfeasibleEqualityTerminalFallsBackToTheCostOnlyQp) {
  VisualServoOptions o = Options();
  o.mpc.terminal = TerminalConstraint::kEquality;
  o.fallback = FallbackPolicy::kTerminalCost;
  auto c = testing::ValueOrFail(VisualServoController::Create(o));
  ASSERT_TRUE(c);
  c->SetGoal(Goal(1.3));
  EstimateInput e;
  e.v_W_mps = {0.0, 0.6, 0.0};  // far from reachable within 0.1 s: (29) infeasible
  const ControlOutput& out = c->Update(Observe(1.3, Eigen::Vector3d::Zero()), e);
  EXPECT_TRUE(out.mpc_ran);
  EXPECT_EQ(out.primary_status, MpcSolution::Status::kInfeasible);
  EXPECT_EQ(out.mode, ControlMode::kFallback);
  EXPECT_TRUE(out.fallback);
  EXPECT_TRUE(out.mpc_solved);
  EXPECT_TRUE(out.wrench.allFinite());
  EXPECT_GT(out.wrench(0), 0.0);  // roll torque: positive roll accelerates -y, against +y velocity
}

TEST(VisualServoControllerTest, ShiftedPlanFallbackUsesTheLastPlanThenHovers) {
  VisualServoOptions o = Options();
  o.mpc.terminal = TerminalConstraint::kEquality;
  o.fallback = FallbackPolicy::kShiftedPlan;
  auto c = testing::ValueOrFail(VisualServoController::Create(o));
  ASSERT_TRUE(c);
  c->SetGoal(Goal(1.3));
  // Feasible first (at the goal, at rest), then infeasible.
  const ControlOutput first = c->Update(Observe(1.3, Eigen::Vector3d::Zero()), EstimateInput{});
  ASSERT_TRUE(first.mpc_solved);
  EstimateInput e;
  e.v_W_mps = {0.0, 0.6, 0.0};
  for (int k = 1; k < o.mpc.horizon; ++k) {
    const ControlOutput& out = c->Update(Observe(1.3, Eigen::Vector3d::Zero()), e);
    ASSERT_EQ(out.mode, ControlMode::kFallback);
    EXPECT_FALSE(out.mpc_solved);
    EXPECT_NEAR(out.wrench(3), 1.5 * 9.81, 1e-9);  // the hover plan's inputs
  }
  // Plan used up: hover-hold QP from the estimate (x* = 0, still infeasible
  // with the equality terminal and 0.6 m/s; no cost-only QP configured): hover thrust, finite.
  const ControlOutput& out = c->Update(Observe(1.3, Eigen::Vector3d::Zero()), e);
  EXPECT_EQ(out.mode, ControlMode::kFallback);
  EXPECT_TRUE(out.wrench.allFinite());
}

TEST(VisualServoControllerTest, PidVariantServoesTheSameReference) {
  VisualServoOptions o = Options();
  o.type = VisualServoType::kIbvsPid;
  auto c = testing::ValueOrFail(VisualServoController::Create(o));
  ASSERT_TRUE(c);
  EXPECT_EQ(c->qp(), nullptr);
  c->SetGoal(Goal(1.3));
  const ControlOutput& out = c->Update(Observe(1.5, Eigen::Vector3d::Zero()), EstimateInput{});
  EXPECT_EQ(out.mode, ControlMode::kServo);
  EXPECT_FALSE(out.mpc_ran);
  EXPECT_GT(out.x_ref(0), 0.05);
  EXPECT_TRUE(out.wrench.allFinite());
  EXPECT_GT(out.wrench(1), 0.0);
}

TEST(VisualServoControllerTest, UpdateAllocatesNothingInAnyMode) {
  // The counter itself counts (else the check below could not fail).
  const long probe = servobench::testing::HeapAllocations();
  auto* p = new std::vector<int>(3);
  delete p;
  ASSERT_GE(servobench::testing::HeapAllocations() - probe, 1);

  VisualServoOptions o = Options();
  o.mpc.terminal = TerminalConstraint::kEquality;  // exercises primary, fallback QP and the LQR
  auto c = testing::ValueOrFail(VisualServoController::Create(o));
  ASSERT_TRUE(c);
  c->SetGoal(Goal(1.3));
  const auto seen = Observe(1.6, Eigen::Vector3d(0, 0.1, 0.05));
  auto lost = seen;
  lost[0].valid = false;
  EstimateInput fast;
  fast.v_W_mps = {0.0, 0.8, 0.0};
  fast.omega_B_radps = {3.0, 0.0, 0.0};
  c->Update(seen, EstimateInput{});  // first call
  const long before = servobench::testing::HeapAllocations();
  for (int k = 0; k < 30; ++k) {
    c->Update(seen, EstimateInput{});
    c->Update(seen, fast);
    c->Update(lost, fast);
  }
  EXPECT_EQ(servobench::testing::HeapAllocations() - before, 0);
}

TEST(VisualServoControllerTest, InvalidOptionsNameTheField) {
  VisualServoOptions o = Options();
  o.mpc.horizon = 0;
  auto refused = VisualServoController::Create(o);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("mpc.horizon"), std::string::npos) << refused.error().message;
  EXPECT_EQ(refused.error().code_as<SetupFailure>(), SetupFailure::kInvalidOptions);
  o = Options();
  o.ibvs.gain = -1;
  refused = VisualServoController::Create(o);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("ibvs.gain"), std::string::npos) << refused.error().message;
  o = Options();
  o.believed.mass_kg = 0;
  refused = VisualServoController::Create(o);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("mass_kg"), std::string::npos) << refused.error().message;
  EXPECT_EQ(refused.error().code_as<SetupFailure>(), SetupFailure::kInvalidOptions);
}

// NaN or Inf in what the controller is given (a broken estimator, a sensor
// glitch, a corrupted goal) must never reach the mixer: the tick reports a
// numerical fault naming the input, the wrench is hover thrust, and the next
// good tick servoes again. Every variant, every input, NaN and both infinities.
TEST(VisualServoControllerTest, NonFiniteInputIsANumericalFaultWithAFiniteWrench) {
  const double bad_values[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity()};
  for (const VisualServoType type :
       {VisualServoType::kIbvsMpc, VisualServoType::kIbvsPid, VisualServoType::kIbvsMpcOffsetFree}) {
    VisualServoOptions o = Options();
    o.type = type;
    auto c = testing::ValueOrFail(VisualServoController::Create(o));
    ASSERT_TRUE(c);
    c->SetGoal(Goal(1.3));
    const auto good_features = Observe(1.5, Eigen::Vector3d(0, 0.1, 0));
    const double hover = c->hover_thrust_n();
    for (const double bad : bad_values) {
      struct Case {
        std::string what;
        std::string cause;
        EstimateInput estimate;
        std::vector<FeatureMeasurement> features;
        bool bad_goal = false;
      };
      std::vector<Case> cases;
      for (int i = 0; i < 3; ++i) {
        Case v{"v_W[" + std::to_string(i) + "]", "velocity", {}, good_features};
        v.estimate.v_W_mps[i] = bad;
        cases.push_back(v);
        Case a{"rpy[" + std::to_string(i) + "]", "attitude", {}, good_features};
        a.estimate.rpy_rad[i] = bad;
        cases.push_back(a);
        Case w{"omega[" + std::to_string(i) + "]", "body rates", {}, good_features};
        w.estimate.omega_B_radps[i] = bad;
        cases.push_back(w);
      }
      Case s{"feature s", "features", {}, good_features};
      s.features[2].s.y() = bad;
      cases.push_back(s);
      Case z{"feature Z", "features", {}, good_features};
      z.features[1].depth_m = bad;
      cases.push_back(z);
      Case g{"goal", "goal", {}, good_features};
      g.bad_goal = true;
      cases.push_back(g);
      for (const Case& k : cases) {
        const std::string label = std::string(ToString(type)) + " " + k.what + " = " + std::to_string(bad);
        if (k.bad_goal) {
          auto goal = Goal(1.3);
          goal[3].depth_m = bad;
          c->SetGoal(goal);
        }
        const ControlOutput& out = c->Update(k.features, k.estimate);
        EXPECT_TRUE(out.numerical_error) << label;
        EXPECT_NE(out.numerical_cause.find(k.cause), std::string_view::npos) << label << ": " << out.numerical_cause;
        ASSERT_TRUE(out.wrench.allFinite()) << label;
        EXPECT_EQ(out.wrench, Eigen::Vector4d(0, 0, 0, hover)) << label;
        if (k.bad_goal) c->SetGoal(Goal(1.3));
        // The next good tick is a normal one.
        const ControlOutput& next = c->Update(good_features, EstimateInput{});
        EXPECT_FALSE(next.numerical_error) << label;
        EXPECT_TRUE(next.numerical_cause.empty()) << label;
        EXPECT_EQ(next.mode, ControlMode::kServo) << label;
        EXPECT_TRUE(next.wrench.allFinite()) << label;
        EXPECT_GT(next.v_c.norm(), 0.0) << label;
      }
    }
    // An invalid (lost) point may hold anything: it is not used.
    auto lost = good_features;
    lost[0].valid = false;
    lost[0].s.x() = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(c->Update(lost, EstimateInput{}).numerical_error) << ToString(type);
  }
}

// A believed inertia near singular (1e-9 kg m^2 on one axis, or a 1e6 ratio
// between axes) makes 1/J huge in B_c. Either the controller refuses it with
// an error naming the model, or every tick of a flight-like sequence gives a
// finite wrench (or a numerical fault, which is finite too): never NaN.
TEST(VisualServoControllerTest, NearSingularBelievedInertiaNeverGivesANonFiniteWrench) {
  const Eigen::Vector3d inertias[] = {{1e-9, 0.046, 0.098}, {0.034, 1e-9, 0.098}, {0.034, 0.046, 1e-9},
                                      {1e3, 1e-3, 0.098}, {1e-6, 1e-6, 1e-6}};
  for (const VisualServoType type : {VisualServoType::kIbvsMpc, VisualServoType::kIbvsMpcOffsetFree}) {
    for (const Eigen::Vector3d& J : inertias) {
      VisualServoOptions o = Options();
      o.type = type;
      o.believed.inertia_kgm2 = J;
      auto created = VisualServoController::Create(o);
      const std::string label = std::string(ToString(type)) + " J = " + std::to_string(J[0]) + ", " +
                                std::to_string(J[1]) + ", " + std::to_string(J[2]);
      if (!created) {
        // Valid field by field: a refusal is the Riccati equation's, which the
        // episode reports as numerical_error rather than as bad input.
        const std::string& error = created.error().message;
        EXPECT_EQ(created.error().code_as<SetupFailure>(), SetupFailure::kIllConditioned) << label << ": " << error;
        EXPECT_NE(error.find("mpc: "), std::string::npos) << label << ": " << error;
        continue;
      }
      const auto& c = created.value();
      c->SetGoal(Goal(1.3));
      EstimateInput estimate;
      for (int k = 0; k < 200; ++k) {
        estimate.omega_B_radps = Eigen::Vector3d(0.3 * std::sin(0.1 * k), 0.2 * std::cos(0.07 * k), 0.1);
        estimate.rpy_rad = Eigen::Vector3d(0.1 * std::sin(0.05 * k), -0.1 * std::cos(0.05 * k), 0.0);
        estimate.v_W_mps = Eigen::Vector3d(0.2, -0.1, 0.05);
        const ControlOutput& out = c->Update(Observe(1.3 + 0.002 * k, Eigen::Vector3d(0, 0.001 * k, 0)), estimate);
        ASSERT_TRUE(out.wrench.allFinite()) << label << " tick " << k;
      }
    }
  }
}

}  // namespace
}  // namespace servobench::controllers
