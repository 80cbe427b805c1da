// The controller interface (controller.h): params and their messages, the
// registry, the built-ins behind the interface, and the command tracker's
// checks, clipping and inner loops against hand-computed values.
#include "servobench/controllers/controller.h"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "servobench/controllers/command_tracker.h"
#include "servobench/controllers/visual_servo_controller.h"

namespace servobench::controllers {
namespace {

Params Map(std::vector<std::pair<std::string, Params>> entries) { return Params::Map(std::move(entries)); }
Params S(const char* text) { return Params::Scalar(text); }

std::string FirstError(const Params& params) {
  ParamReader r(params, {"gain", "n", "on", "mode", "axes"});
  double gain = 1.0;
  int n = 0;
  bool on = false;
  std::string mode;
  Eigen::Vector3d axes = Eigen::Vector3d::Zero();
  r.Number("gain", gain);
  r.Positive("gain", gain);
  r.Integer("n", n);
  r.Bool("on", on);
  r.Text("mode", mode, {"fast", "slow"});
  r.Vector<3>("axes", axes);
  return r.ok() ? std::string() : r.status().error().message;
}

TEST(Params, ReaderReadsEveryKindAndKeepsDefaults) {
  const Params p = Map({{"gain", S("0.25")},
                        {"n", S("7")},
                        {"on", S("true")},
                        {"mode", S("slow")},
                        {"axes", Params::List({S("1"), S("-2"), S("3e-1")})}});
  ParamReader r(p, {"gain", "n", "on", "mode", "axes", "absent"});
  double gain = 0, absent = 42;
  int n = 0;
  bool on = false;
  std::string mode;
  Eigen::Vector3d axes = Eigen::Vector3d::Zero();
  EXPECT_TRUE(r.Number("gain", gain));
  EXPECT_TRUE(r.Integer("n", n));
  EXPECT_TRUE(r.Bool("on", on));
  EXPECT_TRUE(r.Text("mode", mode, {"fast", "slow"}));
  EXPECT_TRUE(r.Vector<3>("axes", axes));
  EXPECT_FALSE(r.Number("absent", absent));
  ASSERT_TRUE(r.ok()) << r.status().error().message;
  EXPECT_EQ(gain, 0.25);
  EXPECT_EQ(n, 7);
  EXPECT_TRUE(on);
  EXPECT_EQ(mode, "slow");
  EXPECT_EQ(axes, Eigen::Vector3d(1, -2, 0.3));
  EXPECT_EQ(absent, 42);
  EXPECT_EQ(FirstError(Params()), "");  // no params: all defaults
}

TEST(Params, ErrorsNameTheFieldAndWhatWasGiven) {
  EXPECT_EQ(FirstError(Map({{"gian", S("1")}})), "gian: unknown key; accepted: gain, n, on, mode, axes");
  EXPECT_EQ(FirstError(Map({{"gain", S("-1")}})), "gain: must be > 0, got -1");
  EXPECT_EQ(FirstError(Map({{"gain", S(".inf")}})), "gain: must be finite, got .inf");
  EXPECT_EQ(FirstError(Map({{"gain", S("1e400")}})),
            "gain: must be finite, got 1e400 (beyond the range of a double, about 1.8e308)");
  EXPECT_EQ(FirstError(Map({{"gain", S("1.5kg")}})), "gain: expected a number, got '1.5kg'");
  EXPECT_EQ(FirstError(Map({{"gain", Params::List({})}})), "gain: expected a number, got a list");
  EXPECT_EQ(FirstError(Map({{"n", S("2.5")}})), "n: expected an integer, got '2.5'");
  EXPECT_EQ(FirstError(Map({{"n", S("99999999999")}})), "n: must be an integer in [-2147483648, 2147483647], got 99999999999");
  EXPECT_EQ(FirstError(Map({{"on", S("yes")}})), "on: expected true or false, got 'yes'");
  EXPECT_EQ(FirstError(Map({{"mode", S("medium")}})), "mode: unknown value 'medium'; accepted: fast, slow");
  EXPECT_EQ(FirstError(Map({{"axes", Params::List({S("1")})}})), "axes: expected a list of 3 numbers, got 1 element");
  EXPECT_EQ(FirstError(Map({{"axes", Params::List({S("1"), S("x"), S("2")})}})),
            "axes[1]: expected a number, got 'x'");
  EXPECT_EQ(FirstError(S("3")), "expected a map, got '3'");
  // The first error wins; later fields are not read.
  EXPECT_EQ(FirstError(Map({{"gain", S("0")}, {"n", S("x")}})), "gain: must be > 0, got 0");
}

TEST(Registry, HoldsTheBuiltinsAndRefusesClashes) {
  ControllerRegistry& r = ControllerRegistry::Global();
  for (const char* name : {"ibvs_ltv_mpc", "ibvs_mpc", "ibvs_mpc_offset_free", "ibvs_pid"}) {
    const ControllerType* t = r.Find(name);
    ASSERT_NE(t, nullptr) << name;
    EXPECT_EQ(t->level, CommandLevel::kWrench);
  }
  ControllerType dup = *r.Find("ibvs_pid");
  EXPECT_EQ(r.Register(dup).error().message, "controller type ibvs_pid is already registered");
  dup.name = "remote";
  EXPECT_EQ(r.Register(dup).error().message,
            "controller type name 'remote' is reserved for controllers driven over the protocol");
  dup.name = "My-Type";
  EXPECT_EQ(r.Register(dup).error().message,
            "controller type name 'My-Type': must be 1-64 characters of [a-z0-9_], starting with a letter");
  const Status builtin_params = r.Find("ibvs_mpc")->validate(Map({{"gain", S("1")}}));
  ASSERT_FALSE(builtin_params);
  EXPECT_EQ(builtin_params.error().message,
            "the built-in type ibvs_mpc takes no params; its options are the controller's ibvs, reference, mpc, pid "
            "and offset_free sections");
  EXPECT_TRUE(r.Find("ibvs_mpc")->validate(Params()));
}

TEST(CommandLevel, NamesRoundTrip) {
  for (const CommandLevel l :
       {CommandLevel::kWrench, CommandLevel::kRotorThrusts, CommandLevel::kAttitudeThrust, CommandLevel::kVelocity}) {
    EXPECT_EQ(ParseCommandLevel(ToString(l)), l);
    EXPECT_EQ(CommandFieldNames(l).size(), 4u);
  }
  EXPECT_FALSE(ParseCommandLevel("torque"));
}

// Four points of a 0.3 m square 1.3 m ahead, seen from slightly off the goal.
struct Scene {
  std::vector<FeatureGoal> goal;
  std::vector<FeatureSample> features;
};
Scene MakeScene() {
  Scene s;
  const double h = 0.15, z = 1.3;
  const double xs[4] = {-h, h, h, -h}, ys[4] = {-h, -h, h, h};
  for (int i = 0; i < 4; ++i) {
    s.goal.push_back({Eigen::Vector2d(xs[i] / z, ys[i] / z), z});
    FeatureSample f;
    f.normalized = Eigen::Vector2d((xs[i] + 0.05) / (z + 0.2), (ys[i] - 0.02) / (z + 0.2));
    f.depth_m = z + 0.2;
    f.valid = true;
    s.features.push_back(f);
  }
  return s;
}

VisualServoOptions Servo(VisualServoType type) {
  VisualServoOptions o;
  o.type = type;
  o.mount.R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // camera looking forward
  return o;
}

// The built-ins behind the interface give exactly the wrench of the law called directly.
TEST(BuiltinController, StepIsTheVisualServoLawBitForBit) {
  const Scene scene = MakeScene();
  for (const char* name : {"ibvs_mpc", "ibvs_pid", "ibvs_mpc_offset_free"}) {
    const VisualServoType type = *ParseVisualServoType(name);
    const VisualServoOptions o = Servo(type);
    const ControllerType* t = ControllerRegistry::Global().Find(name);
    ASSERT_NE(t, nullptr);
    const Params none;
    Result<std::unique_ptr<Controller>> c = t->create({none, Servo(VisualServoType::kIbvsMpc)});
    ASSERT_TRUE(c) << c.error().message;
    std::unique_ptr<VisualServoController> law = std::move(VisualServoController::Create(o)).value();
    ControllerSetup setup;
    setup.num_points = 4;
    setup.goal = scene.goal;
    setup.goal_yaw_rad = 0.2;
    ASSERT_TRUE((*c)->Reset(setup));
    law->SetGoal(scene.goal);
    law->SetHeading(0.2);
    std::vector<FeatureMeasurement> measured;
    for (const auto& f : scene.features) measured.push_back({f.normalized, f.depth_m, f.valid});
    Observation obs;
    obs.features = scene.features;
    obs.desired = scene.goal;
    obs.goal_yaw_rad = 0.2;
    for (int k = 0; k < 20; ++k) {
      obs.tick = k;
      obs.goal_changed = k == 0;
      obs.v_W_mps = Eigen::Vector3d(0.01 * k, -0.02, 0.0);
      obs.rpy_rad = Eigen::Vector3d(0.01, -0.005 * k, 0.21);
      obs.omega_B_radps = Eigen::Vector3d(0.0, 0.01, -0.001 * k);
      EstimateInput in{obs.v_W_mps, obs.rpy_rad, obs.omega_B_radps};
      const Command& cmd = (*c)->Step(obs);
      const ControlOutput& ref = law->Update(measured, in);
      EXPECT_EQ(cmd.level, CommandLevel::kWrench);
      EXPECT_EQ(cmd.value, ref.wrench) << name << " tick " << k;
      EXPECT_EQ((*c)->report().num_features, ref.num_features);
      EXPECT_EQ((*c)->report().solve_us > 0.0, ref.solve_us > 0.0);
    }
  }
}

std::unique_ptr<CommandTracker> Tracker(CommandLevel level, VisualServoType inner = VisualServoType::kIbvsMpc) {
  BelievedRotors rotors;
  rotors.min_thrust_n = 0.5;
  rotors.max_thrust_n.setConstant(9.0);
  Result<std::unique_ptr<CommandTracker>> t = CommandTracker::Create(level, Servo(inner), rotors);
  EXPECT_TRUE(t) << t.error().message;
  return std::move(t).value();
}

TEST(CommandTracker, RejectsAnotherLevelAndNonFiniteValuesNamingTheField) {
  auto t = Tracker(CommandLevel::kAttitudeThrust);
  Observation obs;
  Command c{CommandLevel::kWrench, Eigen::Vector4d(0, 0, 0, 14)};
  EXPECT_EQ(t->Track(c, obs).error().message, "command: level wrench, but the controller declared attitude_thrust");
  c.level = CommandLevel::kAttitudeThrust;
  c.value[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(t->Track(c, obs).error().message, "command.thrust_n: must be finite, got nan");
  c.value = Eigen::Vector4d(0, -std::numeric_limits<double>::infinity(), 0, 14);
  EXPECT_EQ(t->Track(c, obs).error().message, "command.pitch_rad: must be finite, got -inf");
  auto v = Tracker(CommandLevel::kVelocity);
  EXPECT_EQ(v->Track({CommandLevel::kVelocity, Eigen::Vector4d(0, 0, std::numeric_limits<double>::infinity(), 0)}, obs)
                .error()
                .message,
            "command.v_z_mps: must be finite, got inf");
}

TEST(CommandTracker, WrenchPassesThroughAndRotorThrustsAreClipped) {
  Observation obs;
  auto w = Tracker(CommandLevel::kWrench);
  const Eigen::Vector4d big(5, -5, 1, 1000);  // the mixer clips a wrench, not the tracker
  const TrackedCommand* tw = w->Track({CommandLevel::kWrench, big}, obs).value();
  EXPECT_EQ(tw->value, big);
  EXPECT_FALSE(tw->to_rotors);
  EXPECT_FALSE(tw->clipped);
  auto r = Tracker(CommandLevel::kRotorThrusts);
  const TrackedCommand* tr = r->Track({CommandLevel::kRotorThrusts, Eigen::Vector4d(0.1, 3, 12, 4)}, obs).value();
  EXPECT_TRUE(tr->to_rotors);
  EXPECT_TRUE(tr->clipped);
  EXPECT_EQ(tr->value, Eigen::Vector4d(0.5, 3, 9, 4));
  EXPECT_EQ(tr->applied.value, tr->value);
  const TrackedCommand* in_range = r->Track({CommandLevel::kRotorThrusts, Eigen::Vector4d(1, 2, 3, 4)}, obs).value();
  EXPECT_FALSE(in_range->clipped);
}

// A frame whose rotors have their own limits (rotors.list[i].max_thrust_n):
// each rotor's command is clipped at its own maximum, not the common one.
TEST(CommandTracker, RotorThrustsAreClippedAtEachRotorsOwnMaximum) {
  BelievedRotors range;
  range.min_thrust_n = 0.5;
  range.max_thrust_n = Eigen::Vector4d(9.0, 6.0, 7.5, 9.0);
  Result<std::unique_ptr<CommandTracker>> t =
      CommandTracker::Create(CommandLevel::kRotorThrusts, Servo(VisualServoType::kIbvsMpc), range);
  ASSERT_TRUE(t) << t.error().message;
  Observation obs;
  const TrackedCommand* out =
      (*t)->Track({CommandLevel::kRotorThrusts, Eigen::Vector4d(8.5, 8.5, 8.5, 8.5)}, obs).value();
  EXPECT_TRUE(out->clipped);
  EXPECT_EQ(out->value, Eigen::Vector4d(8.5, 6.0, 7.5, 8.5));
  const TrackedCommand* within =
      (*t)->Track({CommandLevel::kRotorThrusts, Eigen::Vector4d(8.9, 5.9, 7.4, 0.5)}, obs).value();
  EXPECT_FALSE(within->clipped);
  EXPECT_EQ(within->value, Eigen::Vector4d(8.9, 5.9, 7.4, 0.5));
}

// attitude_thrust at level attitude, zero rates, roll* = 0.05 rad: the
// attitude loop asks omega* = Kp_att * 0.05 = 0.6 rad/s, the rate loop
// tau_x = J_x Kp_w omega* = 0.034 * 25 * 0.6 = 0.51 N m (below the box
// nu a_l / 4 = 14.715 * 0.25 / 4 = 0.92); nothing else moves.
TEST(CommandTracker, AttitudeThrustClosesThePidInnerLoops) {
  auto t = Tracker(CommandLevel::kAttitudeThrust);
  Observation obs;
  const TrackedCommand* out =
      t->Track({CommandLevel::kAttitudeThrust, Eigen::Vector4d(0.05, 0, 0, 14.715)}, obs).value();
  EXPECT_NEAR(out->value[0], 0.034 * 25 * 12 * 0.05, 1e-12);
  EXPECT_NEAR(out->value[1], 0.0, 1e-15);
  EXPECT_NEAR(out->value[2], 0.0, 1e-15);
  EXPECT_EQ(out->value[3], 14.715);
  EXPECT_FALSE(out->clipped);
  // Beyond the tilt box (pi/9) and 4 m g: clipped and counted.
  const TrackedCommand* clipped =
      t->Track({CommandLevel::kAttitudeThrust, Eigen::Vector4d(1.0, 0, 0, 1000)}, obs).value();
  EXPECT_TRUE(clipped->clipped);
  EXPECT_NEAR(clipped->applied.value[0], 0.3490658503988659, 1e-15);
  EXPECT_NEAR(clipped->applied.value[3], 4 * 1.5 * 9.81, 1e-12);
}

// velocity at hover with a zero setpoint: the QP (or PID) holds hover, so
// the thrust is m g and the torques vanish; a speed above the limit is
// scaled down to it; the yaw rate turns the held heading.
TEST(CommandTracker, VelocityIsTrackedByTheInnerLoop) {
  for (const VisualServoType inner : {VisualServoType::kIbvsMpc, VisualServoType::kIbvsPid}) {
    auto t = Tracker(CommandLevel::kVelocity, inner);
    Observation obs;
    const TrackedCommand* out = t->Track({CommandLevel::kVelocity, Eigen::Vector4d::Zero()}, obs).value();
    EXPECT_NEAR(out->value[3], 1.5 * 9.81, 1e-6);
    EXPECT_NEAR(out->value.head<3>().norm(), 0.0, 1e-9);
    const TrackedCommand* fast = t->Track({CommandLevel::kVelocity, Eigen::Vector4d(40, 0, 0, 0)}, obs).value();
    EXPECT_TRUE(fast->clipped);
    EXPECT_NEAR(fast->applied.value[0], 30.0, 1e-12);
    EXPECT_NEAR(fast->inner.v_ref_W_mps[0], 30.0, 1e-12);
    // Forward acceleration: pitch torque positive (nose down accelerates +x).
    EXPECT_GT(fast->value[1], 0.0);
  }
  // A yaw-rate command: after 10 ticks at 1 rad/s the held yaw is 0.1 rad, so
  // at yaw 0 the law turns towards +yaw (positive tau_z).
  auto t = Tracker(CommandLevel::kVelocity);
  Observation obs;
  for (int k = 0; k < 10; ++k) (void)t->Track({CommandLevel::kVelocity, Eigen::Vector4d(0, 0, 0, 1.0)}, obs);
  const TrackedCommand* out = t->Track({CommandLevel::kVelocity, Eigen::Vector4d::Zero()}, obs).value();
  EXPECT_GT(out->value[2], 0.0);
}

}  // namespace
}  // namespace servobench::controllers
