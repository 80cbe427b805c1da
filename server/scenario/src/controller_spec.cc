// `vehicles[i].controller`: the controller type and its params, the
// built-in controllers' own options (controllers::VisualServoOptions, read
// in place), the identification excitation, and what the controller
// believes (controller.model, read by model_file.cc) with the checks that
// need the belief and the truth together. Keys: schema_tables.cc.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "schema_blocks.h"
#include "scenario_reader.h"
#include "yaml_reader.h"

namespace servobench::server::reader {
namespace {

using namespace yaml;  // the one YAML field reader (yaml_reader.h)

// tilt_limit_deg, checked in the unit the user wrote. The bound is that of
// MpcOptions / CascadedPidOptions::Validate() (0 < tilt < 1.5 rad), which
// still runs after this and would otherwise report radians.
constexpr double kMaxTiltRad = 1.5;
void RequireTiltDeg(const MapReader& m) {
  double deg = 0.0;
  if (!m.Has("tilt_limit_deg") || !m.Number("tilt_limit_deg", deg)) return;
  const double max_deg = kMaxTiltRad / kDegToRad;
  if (!(deg > 0.0 && deg < max_deg))
    Fail(m.Path("tilt_limit_deg"), "must be in (0, " + Str(max_deg) + ") degrees (1.5 rad), got " + Str(deg));
}



const std::vector<std::pair<std::string, controllers::DepthMode>> kDepthModes = {
    {"current", controllers::DepthMode::kCurrent},
    {"desired", controllers::DepthMode::kDesired},
    {"mean", controllers::DepthMode::kMean}};

void ParseIbvs(const YAML::Node& node, const std::string& path, controllers::IbvsOptions& ibvs) {
  const MapReader m(node, path, schema::Ibvs());
  m.Number("gain", ibvs.gain);
  if (m.Has("adaptive_gain")) {
    const MapReader a(m.Get("adaptive_gain"), m.Path("adaptive_gain"), schema::AdaptiveGain());
    ibvs.adaptive_gain = true;
    a.Number("at_zero", ibvs.gain_at_zero);
    a.Number("at_infinity", ibvs.gain_at_infinity);
    a.Number("slope_at_zero", ibvs.gain_slope_at_zero);
  }
  m.EnumValue("depth", ibvs.depth, kDepthModes);
  m.Integer("min_features", ibvs.min_features);
  m.Integer("max_features", ibvs.max_features);
}

void ParseReference(const YAML::Node& node, const std::string& path, controllers::ReferenceOptions& ref) {
  const MapReader m(node, path, schema::Reference());
  m.Bool("lever_arm", ref.lever_arm);
  m.EnumValue("body_rates", ref.body_rates,
              {{"zero", controllers::BodyRateReference::kZero}, {"paper", controllers::BodyRateReference::kPaper}});
  m.Number("max_speed_mps", ref.max_speed_mps);
}

struct LimitOverrides {
  bool arm_length = false, min_thrust = false, max_thrust_to_weight = false;
};

void ParseMpc(const YAML::Node& node, const std::string& path, controllers::MpcOptions& mpc, controllers::FallbackPolicy& fallback,
              LimitOverrides& given) {
  const MapReader m(node, path, schema::Mpc());
  m.Integer("horizon", mpc.horizon);
  m.Vector<controllers::kNx>("q_x", mpc.q_x);
  m.Vector<controllers::kNu>("q_u", mpc.q_u);
  RequireTiltDeg(m);
  m.Degrees("tilt_limit_deg", mpc.tilt_limit_rad);
  m.Degrees("yaw_limit_deg", mpc.yaw_limit_rad);
  given.min_thrust = m.Number("min_thrust_n", mpc.min_thrust_n);
  given.max_thrust_to_weight = m.Number("max_thrust_to_weight", mpc.max_thrust_to_weight);
  given.arm_length = m.Number("arm_length_m", mpc.arm_length_m);
  m.Number("yaw_torque_limit_nm", mpc.yaw_torque_limit_nm);
  m.EnumValue("terminal", mpc.terminal,
              {{"riccati", controllers::TerminalConstraint::kRiccati},
               {"equality", controllers::TerminalConstraint::kEquality},
               {"soft", controllers::TerminalConstraint::kSoft}});
  m.Number("soft_terminal_weight", mpc.soft_terminal_weight);
  m.Integer("max_iterations", mpc.max_iterations);
  m.Number("feasibility_tolerance", mpc.feasibility_tolerance);
  m.Bool("warm_start", mpc.warm_start);
  m.EnumValue("fallback", fallback,
              {{"terminal_cost", controllers::FallbackPolicy::kTerminalCost},
               {"shifted_plan", controllers::FallbackPolicy::kShiftedPlan}});
}

void ParsePid(const YAML::Node& node, const std::string& path, controllers::CascadedPidOptions& pid,
              LimitOverrides& given) {
  const MapReader m(node, path, schema::Pid());
  m.Vector<3>("velocity_kp", pid.velocity_kp);
  m.Vector<3>("velocity_ki", pid.velocity_ki);
  m.Number("velocity_integral_limit_mps2", pid.velocity_integral_limit_mps2);
  m.Bool("integral_on_model_error", pid.integral_on_model_error);
  m.Vector<3>("model_lag_s", pid.model_lag_s);
  m.Vector<3>("attitude_kp", pid.attitude_kp);
  m.Vector<3>("rate_kp", pid.rate_kp);
  m.Vector<3>("rate_ki", pid.rate_ki);
  m.Vector<3>("rate_kd", pid.rate_kd);
  m.Degrees("rate_integral_limit_dps2", pid.rate_integral_limit_radps2);
  m.Bool("gyroscopic_compensation", pid.gyroscopic_compensation);
  m.Degrees("max_rate_dps", pid.max_rate_radps);
  RequireTiltDeg(m);
  m.Degrees("tilt_limit_deg", pid.tilt_limit_rad);
  given.min_thrust = m.Number("min_thrust_n", pid.min_thrust_n);
  given.max_thrust_to_weight = m.Number("max_thrust_to_weight", pid.max_thrust_to_weight);
  given.arm_length = m.Number("arm_length_m", pid.arm_length_m);
  m.Number("yaw_torque_limit_nm", pid.yaw_torque_limit_nm);
}

// Thrust and torque limits consistent with the believed rotors unless given:
// the MPC's nu_max = max_thrust_to_weight m g never exceeds the largest
// torque-free thrust the believed rotors deliver (min_i f_max,i / h_i with
// each rotor's own limit, MaxTorqueFreeThrust; 4 f_max on the x/+ frames:
// h = HoverShares), nu_min = f_min / min_i h_i (4 f_min). Per-rotor c_i
// enter k_x, k_y through the allocation (its inverse's roll/pitch columns
// carry no yaw torque, so they depend on the c_i).
// Roll/pitch torque per thrust: a_l / 4 of the believed arm length on the
// x/+ frames (the paper's (8)); for a listed geometry the per-axis inner box
// of RollPitchTorquePerThrust, and arm_length_m = 4 min(k) for the code
// paths that take one coefficient (still inside the rotors' limits).
template <typename Options>
void DefaultLimitsFromBelief(const BelievedModel& model, double gravity_mps2, const LimitOverrides& given,
                             Options& options) {
  const Options defaults;
  const double hover_n = model.mass_kg * gravity_mps2;
  const physics::RotorGeometryParams& geometry = model.mixer.geometry;
  const Eigen::Vector4d shares = HoverShares(geometry);
  if (!given.arm_length) {
    if (geometry.layout == physics::RotorLayout::kList) {
      const Eigen::Vector2d k = RollPitchTorquePerThrust(geometry);
      options.torque_per_thrust_m = std::array<double, 2>{k.x(), k.y()};
      options.arm_length_m = 4.0 * k.minCoeff();
    } else {
      options.arm_length_m = geometry.arm_length_m;
    }
  }
  if (!given.min_thrust) options.min_thrust_n = model.mixer.min_rotor_thrust_n / shares.minCoeff();
  if (!given.max_thrust_to_weight && hover_n > 0.0) {
    options.max_thrust_to_weight =
        std::min(defaults.max_thrust_to_weight, MaxTorqueFreeThrust(geometry, model.mixer.max_rotor_thrust_n) / hover_n);
  }
}

// Validate() renames for degrees at the YAML boundary.
const std::initializer_list<Rename> kMpcRenames = {
    {"tilt_limit_rad", "tilt_limit_deg", " (checked in rad)"},
    {"yaw_limit_rad", "yaw_limit_deg", " (checked in rad)"},
};
const std::initializer_list<Rename> kPidRenames = {
    {"tilt_limit_rad", "tilt_limit_deg", " (checked in rad)"},
    {"max_rate_radps", "max_rate_dps", " (checked in rad/s)"},
    {"rate_integral_limit_radps2", "rate_integral_limit_dps2", " (checked in rad/s^2)"},
};

// Whether the run builds a CascadedPid from controller.pid (so that its
// checks across fields apply): the ibvs_pid law, the `pid` inner loop, or
// the attitude_thrust command level, whose attitude and rate loops are the
// PID's.
bool FliesPid(const ControllerSpec& c) {
  if (c.options.type == controllers::VisualServoType::kIbvsPid) return true;
  std::optional<controllers::CommandLevel> level = c.remote_command;
  if (c.type != controllers::kRemoteControllerType) {
    const controllers::ControllerType* type = controllers::ControllerRegistry::Global().Find(c.type);
    if (type != nullptr) level = type->level;
  }
  return level == controllers::CommandLevel::kAttitudeThrust;
}

// What the controller believes before controller.model overrides it: the truth.
void BeliefFromTruth(VehicleSpec& v) {
  ControllerSpec& c = v.controller;
  c.model.mass_kg = v.truth.body.mass_kg;
  c.model.inertia_kgm2 = v.truth.body.inertia_kgm2;
  c.model.mixer.geometry = v.truth.rotor_geometry;
  c.model.mixer.min_rotor_thrust_n = v.truth.rotor.min_thrust_n;
  c.model.mixer.max_rotor_thrust_n = v.truth.rotor.max_thrust_n;
  c.model.intrinsics = v.camera.intrinsics;
  c.model.mount.R_BC = v.camera.R_BC;
  c.model.mount.p_BC_m = v.camera.p_BC_m;
  c.model.source = "truth";
}

// controller.model (inline or a model file) and the checks that need the
// belief and the truth together; the world mixes with the believed mixer.
void ParseBelief(const MapReader& cm, const std::string& path, const Context& ctx, VehicleSpec& v) {
  const double g = ctx.world.gravity_mps2;
  ControllerSpec& c = v.controller;
  if (cm.Has("model")) ParseBelieved(cm.Get("model"), cm.Path("model"), ctx.file_dir, c.model);
  const std::string model_path = cm.Path("model");
  {
    controllers::QuadrotorParams believed;
    believed.mass_kg = c.model.mass_kg;
    believed.inertia_kgm2 = c.model.inertia_kgm2;
    believed.gravity_mps2 = g > 0.0 ? g : physics::kStandardGravityMps2;
    Check(believed.Validate(), "", model_path);
  }
  Check(c.model.mixer.Validate(""), "", model_path,
        {{"geometry.", "rotors."},
         {"min_rotor_thrust_n", "rotors.min_thrust_n"},
         {"max_rotor_thrust_n", "rotors.max_thrust_n"},
         {"thrust_scale", "rotors.thrust_scale"},
         {"thrust_offset_n", "rotors.thrust_offset_n"}});
  Check(c.model.intrinsics.Validate(""), "", model_path + ".camera");
  {
    physics::CameraParams believed_camera;
    believed_camera.R_BC = c.model.mount.R_BC;
    believed_camera.p_BC_m = c.model.mount.p_BC_m;
    Check(believed_camera.Validate(""), "", model_path + ".camera",
          {{"R_BC", "mount.rpy_deg"}, {"p_BC_m", "mount.position_m"}});
  }
  if (physics::kNumRotors * c.model.mixer.max_rotor_thrust_n < c.model.mass_kg * g) {
    Fail(model_path + ".rotors.max_thrust_n",
         "the believed rotors cannot hover the believed mass, need >= m g / 4 = " + Str(c.model.mass_kg * g / 4) +
             ", got " + Str(c.model.mixer.max_rotor_thrust_n));
  }
  v.truth.mixer = c.model.mixer;  // the world mixes with what the controller believes
  Check(v.truth.Validate(g), "", path,
        {{"rotor_geometry.", "rotors."}, {"rotor.", "rotors."}, {"mixer.", "controller.model.rotors."}});
}

// controller.type (a registry name or `remote`), its params, and for
// non-built-in types the command level (`remote`) and the inner loop.
void ParseControllerType(const MapReader& cm, ControllerSpec& c) {
  cm.String("type", c.type);
  const std::optional<controllers::VisualServoType> builtin = controllers::ParseVisualServoType(c.type);
  const std::string type_path = cm.Path("type");
  if (builtin) c.options.type = *builtin;
  if (cm.Has("params")) c.params = ToParams(cm.Get("params"), cm.Path("params"));
  if (c.type == controllers::kRemoteControllerType) {
    std::string level;
    cm.String("command", level);
    if (!cm.Has("command"))
      Fail(cm.Path("command"), "missing required field for type remote; accepted: wrench, rotor_thrusts, "
                               "attitude_thrust, velocity");
    c.remote_command = controllers::ParseCommandLevel(level);
    if (!c.remote_command)
      Fail(cm.Path("command"), "unknown value '" + level +
                                   "'; accepted: wrench, rotor_thrusts, attitude_thrust, velocity");
    if (cm.Has("params")) Fail(cm.Path("params"), "type remote takes no params (the client has its own)");
  } else {
    if (cm.Has("command"))
      Fail(cm.Path("command"), "only for type remote (a controller type declares its own command level)");
    const controllers::ControllerType* type = controllers::ControllerRegistry::Global().Find(c.type);
    if (type == nullptr)
      Fail(type_path, "unknown controller type '" + c.type + "'; registered: " +
                          Join(controllers::ControllerRegistry::Global().Names()) +
                          ", remote (a plugin's types need --plugin LIB.so, or --plugin-dir on the server)");
    if (type->validate) {
      const Status ok = type->validate(c.params);
      if (!ok) throw ParseError(Translate(ok.error().message, "", cm.Path("params")));
    } else if (!c.params.is_null()) {
      Fail(cm.Path("params"), "type " + c.type + " takes no params");
    }
  }
  if (cm.Has("inner_loop")) {
    if (builtin) Fail(cm.Path("inner_loop"), "only for plugin and remote controllers (" + c.type + " is its own loop)");
    cm.EnumValue("inner_loop", c.options.type,
                 {{"mpc", controllers::VisualServoType::kIbvsMpc}, {"pid", controllers::VisualServoType::kIbvsPid}});
  }
}

// The controller's own options (controllers::VisualServoOptions), read in
// place; limits not given default from the belief.
void ParseServoOptions(const MapReader& cm, const Context& ctx, VehicleSpec& v) {
  const double g = ctx.world.gravity_mps2;
  const std::vector<TargetSpec>& targets = *ctx.targets;
  ControllerSpec& c = v.controller;
  controllers::VisualServoOptions& o = c.options;
  o.believed.mass_kg = c.model.mass_kg;
  o.believed.inertia_kgm2 = c.model.inertia_kgm2;
  o.believed.gravity_mps2 = ctx.world.gravity_mps2;
  o.mount = c.model.mount;
  o.control_period_s = ctx.world.control_period_s;
  if (cm.Has("ibvs")) ParseIbvs(cm.Get("ibvs"), cm.Path("ibvs"), o.ibvs);
  Check(o.ibvs.Validate(), "ibvs.", cm.Path("ibvs"),
        {{"gain_at_zero", "adaptive_gain.at_zero"},
         {"gain_at_infinity", "adaptive_gain.at_infinity"},
         {"gain_slope_at_zero", "adaptive_gain.slope_at_zero"}});
  {
    const int points = static_cast<int>(targets[static_cast<std::size_t>(v.target_index)].target.points_T_m.size());
    if (o.ibvs.max_features < points)
      Fail(cm.Path("ibvs") + ".max_features", "must be >= the number of target points (" + std::to_string(points) +
                                                  "), got " + std::to_string(o.ibvs.max_features));
    if (o.ibvs.min_features > points)
      Fail(cm.Path("ibvs") + ".min_features", "must be <= the number of target points (" + std::to_string(points) +
                                                  "), got " + std::to_string(o.ibvs.min_features));
  }
  if (cm.Has("reference")) ParseReference(cm.Get("reference"), cm.Path("reference"), o.reference);
  Check(o.reference.Validate(), "reference.", cm.Path("reference"));
  LimitOverrides mpc_given, pid_given;
  if (cm.Has("mpc")) ParseMpc(cm.Get("mpc"), cm.Path("mpc"), o.mpc, o.fallback, mpc_given);
  DefaultLimitsFromBelief(c.model, g, mpc_given, o.mpc);
  Check(o.mpc.Validate(), "mpc.", cm.Path("mpc"), kMpcRenames);
  if (o.mpc.min_thrust_n >= c.model.mass_kg * g)
    Fail(cm.Path("mpc") + ".min_thrust_n",
         "must be below the believed hover thrust m g = " + Str(c.model.mass_kg * g) + ", got " +
             Str(o.mpc.min_thrust_n));
  if (cm.Has("pid")) ParsePid(cm.Get("pid"), cm.Path("pid"), o.pid, pid_given);
  DefaultLimitsFromBelief(c.model, g, pid_given, o.pid);
  // Validate(believed, h) is Validate() plus the checks across fields.
  const bool flies_pid = v.kind == VehicleKind::kQuadrotor && FliesPid(c);
  Check(flies_pid ? o.pid.Validate(o.believed, o.control_period_s) : o.pid.Validate(), "pid.", cm.Path("pid"),
        kPidRenames);
  if (cm.Has("offset_free")) {
    if (o.type != controllers::VisualServoType::kIbvsMpcOffsetFree)
      Fail(cm.Path("offset_free"), "only for type ibvs_mpc_offset_free");
    const MapReader of(cm.Get("offset_free"), cm.Path("offset_free"), schema::OffsetFree());
    of.Number("observer_time_constant_s", o.offset_free.observer_time_constant_s);
    of.Number("max_disturbance_mps2", o.offset_free.max_disturbance_mps2);
  }
  Check(o.offset_free.Validate(ctx.world.control_period_s), "offset_free.", cm.Path("offset_free"));
}

// controller.excitation: the identification multisine (controllers/excitation.h).
void ParseExcitation(const MapReader& cm, const Context& ctx, ControllerSpec& c) {
  if (cm.Has("excitation")) {
    const MapReader e(cm.Get("excitation"), cm.Path("excitation"), schema::Excitation());
    controllers::ExcitationOptions x;
    e.Vector<3>("torque_rms_nm", x.torque_rms_nm);
    e.Number("thrust_rms_n", x.thrust_rms_n);
    e.Number("min_frequency_hz", x.min_frequency_hz);
    e.Number("max_frequency_hz", x.max_frequency_hz);
    e.Integer("components", x.components);
    e.Number("start_s", x.start_s);
    e.Number("end_s", x.end_s);
    e.Number("ramp_s", x.ramp_s);
    Check(x.Validate(ctx.world.control_period_s), "excitation.", cm.Path("excitation"));
    c.excitation = x;
  }
}

}  // namespace

controllers::Params ToParams(const YAML::Node& node, const std::string& path) {
  switch (node.Type()) {
    case YAML::NodeType::Scalar: return controllers::Params::Scalar(node.Scalar());
    case YAML::NodeType::Sequence: {
      std::vector<controllers::Params> items;
      for (std::size_t i = 0; i < node.size(); ++i) items.push_back(ToParams(node[i], Index(path, i)));
      return controllers::Params::List(std::move(items));
    }
    case YAML::NodeType::Map: {
      std::vector<std::pair<std::string, controllers::Params>> entries;
      for (const auto& kv : node) {
        if (!kv.first.IsScalar()) Fail(path, "keys must be strings, got " + Describe(kv.first));
        const std::string key = kv.first.Scalar();
        for (const auto& e : entries) {
          if (e.first == key) Fail(Child(path, key), "duplicate key");
        }
        entries.emplace_back(key, ToParams(kv.second, Child(path, key)));
      }
      return controllers::Params::Map(std::move(entries));
    }
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined: break;
  }
  return {};
}

void ParseController(const MapReader& m, const std::string& path, const Context& ctx, VehicleSpec& v) {
  BeliefFromTruth(v);
  const MapReader cm(m.Find("controller"), m.Path("controller"), schema::Controller());
  ParseControllerType(cm, v.controller);
  ParseBelief(cm, path, ctx, v);
  ParseServoOptions(cm, ctx, v);
  ParseExcitation(cm, ctx, v.controller);
}

}  // namespace servobench::server::reader
