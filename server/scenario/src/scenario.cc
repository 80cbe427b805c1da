// Scenario loading: strict YAML (yaml-cpp) -> Scenario. Schema, units,
// defaults and ranges: scenarios/README.md.
//
// How errors are made: every reader knows the YAML path of the node it reads
// ("vehicles[1].body.mass_kg") and throws ParseError with "path: reason";
// ParseScenario turns that into ScenarioLoad::error. Range checks of the
// physics and controller structs are not repeated here: their Validate()
// runs on the parsed struct and its message ("mass_kg: must be > 0, got -1")
// is re-prefixed with the YAML path, field names translated where the YAML
// spells a field differently (rate_hz vs frame_rate_hz, *_deg vs *_rad).
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/scenario/text_file.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "servobench/physics/attitude.h"
#include "render_reader.h"
#include "yaml_limits.h"
#include "yaml_load.h"
#include "yaml_reader.h"

namespace servobench::server {
namespace {

using namespace yaml;  // the one YAML field reader (yaml_reader.h)

// Vehicles in one scenario after `replicate` expansion (a grid of 100 x 100).
// Checked before anything is expanded, so a few lines of YAML cannot ask for
// millions of vehicles.
constexpr std::size_t kMaxVehicles = 10000;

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

// ---------------------------------------------------------------- pieces

Eigen::Vector3d TargetNormalW(const physics::Target& target) {
  return target.q_WT.normalized() * Eigen::Vector3d::UnitZ();
}

SegmentGoal ParseGoal(const YAML::Node& node, const std::string& path) {
  const MapReader m(node, path, {"distance_m", "left_m", "up_m", "yaw_deg"});
  SegmentGoal goal;
  if (m.Number("distance_m", goal.distance_m)) RequirePositive(m.Path("distance_m"), goal.distance_m);
  m.Number("left_m", goal.left_m);
  m.Number("up_m", goal.up_m);
  if (m.Number("yaw_deg", goal.yaw_deg)) RequireInRange(m.Path("yaw_deg"), goal.yaw_deg, -180.0, 180.0);
  return goal;
}

std::vector<MissionSegment> ParseMission(const YAML::Node& node, const std::string& path) {
  if (!node.IsSequence()) Fail(path, "expected a list of segments, got " + Describe(node));
  if (node.size() == 0) Fail(path, "must have at least 1 segment, got 0");
  std::vector<MissionSegment> mission;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const std::string p = Index(path, i);
    const MapReader m(node[i], p, {"name", "duration_s", "goal"});
    MissionSegment segment;
    segment.name = "segment" + std::to_string(i);
    m.String("name", segment.name);
    segment.duration_s = ReadNumber(m.Require("duration_s"), m.Path("duration_s"));
    RequirePositive(m.Path("duration_s"), segment.duration_s);
    if (m.Has("goal")) segment.goal = ParseGoal(m.Get("goal"), m.Path("goal"));
    mission.push_back(std::move(segment));
  }
  return mission;
}

TargetSpec ParseTarget(const YAML::Node& node, const std::string& path, std::size_t index) {
  const MapReader m(node, path, {"name", "type", "side_m", "points_m", "position_m", "normal_yaw_deg"});
  TargetSpec spec;
  spec.name = "target" + std::to_string(index);
  m.String("name", spec.name);
  enum class Type { kSquare, kPoints };
  Type type = Type::kSquare;
  m.EnumValue("type", type, {{"square", Type::kSquare}, {"points", Type::kPoints}});
  const Eigen::Vector3d p_WT = ReadVector<3>(m.Require("position_m"), m.Path("position_m"));
  double normal_yaw_deg = 180.0;
  if (m.Number("normal_yaw_deg", normal_yaw_deg))
    RequireInRange(m.Path("normal_yaw_deg"), normal_yaw_deg, -360.0, 360.0);
  const double yaw = normal_yaw_deg * kDegToRad;
  const Eigen::Vector3d n_W(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Quaterniond q_WT = physics::FacingOrientation(-n_W);
  if (type == Type::kSquare) {
    if (m.Has("points_m")) Fail(m.Path("points_m"), "only for type: points (a square is given by side_m)");
    const double side = ReadNumber(m.Require("side_m"), m.Path("side_m"));
    RequirePositive(m.Path("side_m"), side);
    spec.target = physics::MakeSquareTarget(side, p_WT, q_WT);
  } else {
    if (m.Has("side_m")) Fail(m.Path("side_m"), "only for type: square (points are given by points_m)");
    const YAML::Node points = m.Require("points_m");
    if (!points.IsSequence()) Fail(m.Path("points_m"), "expected a list of [x, y, z] points, got " + Describe(points));
    for (std::size_t i = 0; i < points.size(); ++i)
      spec.target.points_T_m.push_back(ReadVector<3>(points[i], Index(m.Path("points_m"), i)));
    spec.target.p_WT_m = p_WT;
    spec.target.q_WT = q_WT;
  }
  Check(spec.target.Validate(""), "", path, {{"points_T_m", "points_m"}});
  return spec;
}

void ParseBody(const YAML::Node& node, const std::string& path, physics::BodyParams& body) {
  const MapReader m(node, path,
                    {"mass_kg", "inertia_kgm2", "allow_nonphysical_inertia", "linear_drag_ns_per_m",
                     "collision_half_extents_m"});
  m.Number("mass_kg", body.mass_kg);
  m.Vector<3>("inertia_kgm2", body.inertia_kgm2);
  m.Bool("allow_nonphysical_inertia", body.allow_nonphysical_inertia);
  m.Number("linear_drag_ns_per_m", body.linear_drag_ns_per_m);
  m.Vector<3>("collision_half_extents_m", body.collision_half_extents_m);
}

const std::vector<std::pair<std::string, physics::RotorLayout>> kLayouts = {{"x", physics::RotorLayout::kX},
                                                                            {"plus", physics::RotorLayout::kPlus}};

const std::initializer_list<Rename> kAxisRenames = {
    {"inertia_kgm2.x", "inertia_kgm2[0]"},
    {"inertia_kgm2.y", "inertia_kgm2[1]"},
    {"inertia_kgm2.z", "inertia_kgm2[2]"},
    {"collision_half_extents_m.x", "collision_half_extents_m[0]"},
    {"collision_half_extents_m.y", "collision_half_extents_m[1]"},
    {"collision_half_extents_m.z", "collision_half_extents_m[2]"},
};

void ParseRotors(const YAML::Node& node, const std::string& path, physics::RotorGeometryParams& geometry,
                 physics::RotorParams& rotor) {
  const MapReader m(node, path,
                    {"layout", "arm_length_m", "yaw_moment_per_thrust_m", "time_constant_s", "min_thrust_n",
                     "max_thrust_n", "thrust_scale", "thrust_offset_n"});
  m.EnumValue("layout", geometry.layout, kLayouts);
  m.Number("arm_length_m", geometry.arm_length_m);
  m.Number("yaw_moment_per_thrust_m", geometry.yaw_moment_per_thrust_m);
  m.Number("time_constant_s", rotor.time_constant_s);
  m.Number("min_thrust_n", rotor.min_thrust_n);
  m.Number("max_thrust_n", rotor.max_thrust_n);
  m.Number("thrust_scale", rotor.thrust_scale);
  m.Number("thrust_offset_n", rotor.thrust_offset_n);
}

// Mount: R_BC = R(rpy) * ForwardLookingR_BC(), R(rpy) = Rz(yaw) Ry(pitch) Rx(roll)
// about the body axes; positive pitch tilts the optical axis down.
void ParseMount(const YAML::Node& node, const std::string& path, Eigen::Matrix3d& R_BC, Eigen::Vector3d& p_BC) {
  const MapReader m(node, path, {"rpy_deg", "position_m"});
  Eigen::Vector3d rpy_deg = Eigen::Vector3d::Zero();
  if (m.Vector<3>("rpy_deg", rpy_deg)) {
    for (int i = 0; i < 3; ++i) RequireInRange(Index(m.Path("rpy_deg"), i), rpy_deg[i], -180.0, 180.0);
    R_BC = physics::QuaternionFromEulerZyx(rpy_deg * kDegToRad).toRotationMatrix() * physics::ForwardLookingR_BC();
  }
  m.Vector<3>("position_m", p_BC);
}

const std::vector<std::string> kIntrinsicKeys = {"fx_px",     "fy_px",     "cx_px",     "cy_px",
                                                 "width_px",  "height_px", "distortion"};

void ParseIntrinsics(const MapReader& m, physics::CameraIntrinsics& in) {
  m.Number("fx_px", in.fx_px);
  m.Number("fy_px", in.fy_px);
  m.Number("cx_px", in.cx_px);
  m.Number("cy_px", in.cy_px);
  m.Integer("width_px", in.width_px);
  m.Integer("height_px", in.height_px);
  if (m.Has("distortion")) {
    const Eigen::Matrix<double, 5, 1> d = ReadVector<5>(m.Get("distortion"), m.Path("distortion"));
    for (int i = 0; i < 5; ++i) in.distortion[static_cast<std::size_t>(i)] = d[i];
  }
}

// `render` (render_reader.h) switches the camera to the rendered marker mode.
void ParseCamera(const YAML::Node& node, const std::string& path, double control_period_s,
                 const physics::Target& target, physics::CameraParams& camera,
                 std::optional<physics::RenderParams>& render) {
  std::vector<std::string> keys = kIntrinsicKeys;
  keys.insert(keys.end(), {"mount", "rate_hz", "latency_ms", "pixel_noise_px", "disparity_noise_px", "baseline_m",
                           "dropout_probability", "min_depth_m", "render"});
  const MapReader m(node, path, keys);
  ParseIntrinsics(m, camera.intrinsics);
  if (m.Has("mount")) ParseMount(m.Get("mount"), m.Path("mount"), camera.R_BC, camera.p_BC_m);
  m.Number("rate_hz", camera.frame_rate_hz);
  double latency_ms = 0.0;
  if (m.Number("latency_ms", latency_ms)) {
    RequireNonNegative(m.Path("latency_ms"), latency_ms);
    const double ticks = latency_ms / (control_period_s * 1000.0);
    const double rounded = std::round(ticks);
    if (std::abs(ticks - rounded) > 1e-6) {
      Fail(m.Path("latency_ms"), "must be a whole number of control periods (" + Str(control_period_s * 1000.0) +
                                     " ms), got " + Str(latency_ms));
    }
    camera.latency_ticks = static_cast<int>(rounded);
  }
  m.Number("pixel_noise_px", camera.pixel_noise_px);
  m.Number("disparity_noise_px", camera.disparity_noise_px);
  m.Number("baseline_m", camera.baseline_m);
  m.Number("dropout_probability", camera.dropout_probability);
  m.Number("min_depth_m", camera.min_depth_m);
  if (m.Has("render")) {
    if (camera.pixel_noise_px != 0.0)
      Fail(m.Path("pixel_noise_px"), "must be 0 with a rendered camera (the image carries its own sensor noise), got " +
                                         Str(camera.pixel_noise_px));
    render.emplace();
    ParseRender(m.Get("render"), m.Path("render"), target, *render);
  }
}

void ParseEstimateNoise(const YAML::Node& node, const std::string& path, physics::EstimateNoiseParams& noise) {
  const MapReader m(node, path, {"velocity_mps", "attitude_deg", "body_rates_dps", "specific_force_mps2"});
  m.Number("velocity_mps", noise.velocity_sigma_mps);
  m.Degrees("attitude_deg", noise.attitude_sigma_rad);
  m.Degrees("body_rates_dps", noise.body_rate_sigma_radps);
  m.Number("specific_force_mps2", noise.specific_force_sigma_mps2);
}

// `model:` inline map or the contents of a model file.
void ParseBelievedMap(const YAML::Node& node, const std::string& path, BelievedModel& model) {
  const MapReader m(node, path, {"description", "mass_kg", "inertia_kgm2", "rotors", "camera", "identification"});
  m.String("description", model.description);
  m.Number("mass_kg", model.mass_kg);
  m.Vector<3>("inertia_kgm2", model.inertia_kgm2);
  if (m.Has("rotors")) {
    const MapReader r(m.Get("rotors"), m.Path("rotors"),
                      {"layout", "arm_length_m", "yaw_moment_per_thrust_m", "min_thrust_n", "max_thrust_n",
                       "thrust_scale", "thrust_offset_n", "time_constant_s"});
    r.EnumValue("layout", model.mixer.geometry.layout, kLayouts);
    r.Number("arm_length_m", model.mixer.geometry.arm_length_m);
    r.Number("yaw_moment_per_thrust_m", model.mixer.geometry.yaw_moment_per_thrust_m);
    r.Number("min_thrust_n", model.mixer.min_rotor_thrust_n);
    r.Number("max_thrust_n", model.mixer.max_rotor_thrust_n);
    // The believed thrust mapping: ranges checked by MixerParams::Validate.
    r.Number("thrust_scale", model.mixer.thrust_scale);
    r.Number("thrust_offset_n", model.mixer.thrust_offset_n);
    double time_constant_s = 0.0;
    if (r.Number("time_constant_s", time_constant_s)) {
      RequireInRange(r.Path("time_constant_s"), time_constant_s, 0.0, 1.0);
      model.rotor_time_constant_s = time_constant_s;
    }
  }
  // Provenance written by `servobench identify`: must be a map, otherwise ignored.
  if (m.Has("identification") && !m.Get("identification").IsMap())
    Fail(m.Path("identification"), "expected a map (provenance of an identified model), got " +
                                       Describe(m.Get("identification")));
  if (m.Has("camera")) {
    std::vector<std::string> keys = kIntrinsicKeys;
    keys.push_back("mount");
    const MapReader c(m.Get("camera"), m.Path("camera"), keys);
    ParseIntrinsics(c, model.intrinsics);
    if (c.Has("mount")) ParseMount(c.Get("mount"), c.Path("mount"), model.mount.R_BC, model.mount.p_BC_m);
  }
}

// A model file is a small regular file: a device or FIFO (/dev/zero,
// /dev/stdin) would never end, and a huge file is not a model.
constexpr std::uintmax_t kMaxModelFileBytes = 1u << 20;

YAML::Node LoadYamlFile(const std::filesystem::path& file, const std::string& path_for_errors) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    Fail(path_for_errors, std::filesystem::exists(file, ec) ? "'" + file.string() + "' is not a regular file"
                                                            : "cannot read file '" + file.string() + "'");
  }
  if (std::filesystem::file_size(file, ec) > kMaxModelFileBytes)
    Fail(path_for_errors, "model file '" + file.string() + "' is larger than " + std::to_string(kMaxModelFileBytes) +
                              " bytes");
  const std::optional<std::string> text = ReadTextFile(file);
  if (!text) Fail(path_for_errors, "cannot read file '" + file.string() + "'");
  std::string error;
  const std::optional<YAML::Node> root = LoadYaml(*text, file.string(), &error);
  if (!root) Fail(path_for_errors, error);
  if (!YamlWithinNodeLimit(*root)) Fail(path_for_errors, "model file '" + file.string() + "': " + YamlNodeLimitError());
  return *root;
}

// A model file's tree, checked to be a map. The error gives the kind of
// node only, never its text: the file could be any file the reader can open.
YAML::Node LoadModelFile(const std::filesystem::path& file, const std::string& path) {
  const YAML::Node root = LoadYamlFile(file, path);
  if (!root.IsMap()) {
    const std::string kind = root.IsSequence() ? "a list" : root.IsNull() ? "nothing" : "a scalar";
    Fail(path, "model file '" + file.string() + "' must hold a map, got " + kind);
  }
  return root;
}

// Where file references are read from; nullopt: nowhere (ParseScenario).
using FileDir = std::optional<std::filesystem::path>;

void ParseBelieved(const YAML::Node& node, const std::string& path, const FileDir& file_dir, BelievedModel& model) {
  if (node.IsScalar()) {
    if (!file_dir) {
      Fail(path, "expected a map here, got the file name '" + node.Scalar() +
                     "' (a server opens no file a client names; `servobench submit` sends model files inline)");
    }
    const std::filesystem::path file = *file_dir / node.Scalar();
    ParseBelievedMap(LoadModelFile(file, path), path + "(" + node.Scalar() + ")", model);
    model.source = file.lexically_normal().string();
  } else {
    ParseBelievedMap(node, path, model);
    model.source = "scenario";
  }
}

const std::vector<std::pair<std::string, controllers::DepthMode>> kDepthModes = {
    {"current", controllers::DepthMode::kCurrent},
    {"desired", controllers::DepthMode::kDesired},
    {"mean", controllers::DepthMode::kMean}};

void ParseIbvs(const YAML::Node& node, const std::string& path, controllers::IbvsOptions& ibvs) {
  const MapReader m(node, path, {"gain", "adaptive_gain", "depth", "min_features", "max_features"});
  m.Number("gain", ibvs.gain);
  if (m.Has("adaptive_gain")) {
    const MapReader a(m.Get("adaptive_gain"), m.Path("adaptive_gain"), {"at_zero", "at_infinity", "slope_at_zero"});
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
  const MapReader m(node, path, {"lever_arm", "body_rates", "max_speed_mps"});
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
  const MapReader m(node, path,
                    {"horizon", "q_x", "q_u", "tilt_limit_deg", "yaw_limit_deg", "min_thrust_n",
                     "max_thrust_to_weight", "arm_length_m", "yaw_torque_limit_nm", "terminal", "soft_terminal_weight",
                     "max_iterations", "feasibility_tolerance", "warm_start", "fallback"});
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
  const MapReader m(node, path,
                    {"velocity_kp", "velocity_ki", "velocity_integral_limit_mps2", "integral_on_model_error",
                     "model_lag_s", "attitude_kp", "rate_kp", "rate_ki", "rate_kd", "rate_integral_limit_dps2",
                     "gyroscopic_compensation", "max_rate_dps", "tilt_limit_deg", "min_thrust_n", "max_thrust_to_weight",
                     "arm_length_m", "yaw_torque_limit_nm"});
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

// Thrust limits consistent with the believed rotors unless given: the MPC's
// nu_max = max_thrust_to_weight m g never exceeds what 4 believed rotors
// deliver, nu_min = 4 f_min, a_l = the believed arm length.
template <typename Options>
void DefaultLimitsFromBelief(const BelievedModel& model, double gravity_mps2, const LimitOverrides& given,
                             Options& options) {
  const Options defaults;
  const double hover_n = model.mass_kg * gravity_mps2;
  if (!given.arm_length) options.arm_length_m = model.mixer.geometry.arm_length_m;
  if (!given.min_thrust) options.min_thrust_n = physics::kNumRotors * model.mixer.min_rotor_thrust_n;
  if (!given.max_thrust_to_weight && hover_n > 0.0) {
    options.max_thrust_to_weight =
        std::min(defaults.max_thrust_to_weight, physics::kNumRotors * model.mixer.max_rotor_thrust_n / hover_n);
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

struct Context {
  physics::WorldParams world;
  std::vector<TargetSpec>* targets = nullptr;
  std::optional<std::vector<MissionSegment>> default_mission;
  FileDir file_dir;
};

int ResolveTarget(const YAML::Node& node, const std::string& path, const std::vector<TargetSpec>& targets) {
  if (!node.IsScalar()) Fail(path, "expected a target name or index, got " + Describe(node));
  const std::string& text = node.Scalar();
  for (std::size_t i = 0; i < targets.size(); ++i)
    if (targets[i].name == text) return static_cast<int>(i);
  std::int64_t index = -1;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), index);
  if (ec == std::errc() && ptr == text.data() + text.size()) {
    if (index < 0 || index >= static_cast<std::int64_t>(targets.size()))
      Fail(path, "target index must be in [0, " + std::to_string(targets.size() - 1) + "], got " + text);
    return static_cast<int>(index);
  }
  std::vector<std::string> names;
  for (const auto& t : targets) names.push_back(t.name);
  Fail(path, "unknown target '" + text + "'; targets: " + Join(names, 10));
}

struct Replicate {
  Eigen::Vector3i count = Eigen::Vector3i::Ones();
  Eigen::Vector3d spacing_m = Eigen::Vector3d::Zero();
  [[nodiscard]] int Total() const { return count.prod(); }
};

Replicate ParseReplicate(const YAML::Node& node, const std::string& path) {
  const MapReader m(node, path, {"count", "spacing_m"});
  Replicate r;
  const Eigen::Vector3d count = ReadVector<3>(m.Require("count"), m.Path("count"));
  for (int i = 0; i < 3; ++i) {
    const std::string p = Index(m.Path("count"), static_cast<std::size_t>(i));
    if (count[i] != std::round(count[i]) || count[i] < 1 || count[i] > 1000)
      Fail(p, "must be an integer in [1, 1000], got " + Str(count[i]));
    r.count[i] = static_cast<int>(count[i]);
  }
  if (r.Total() > 10000) Fail(m.Path("count"), "at most 10000 vehicles, got " + std::to_string(r.Total()));
  r.spacing_m = ReadVector<3>(m.Require("spacing_m"), m.Path("spacing_m"));
  for (int i = 0; i < 3; ++i) {
    if (r.count[i] > 1 && !(r.spacing_m[i] > 0.0))
      Fail(Index(m.Path("spacing_m"), static_cast<std::size_t>(i)),
           "must be > 0 where count > 1 (vehicles would coincide), got " + Str(r.spacing_m[i]));
  }
  return r;
}

std::string Padded(int k, int total) {
  const std::size_t width = std::to_string(std::max(total - 1, 0)).size();
  std::string s = std::to_string(k);
  return std::string(width > s.size() ? width - s.size() : 0, '0') + s;
}

// Every goal of the mission must show the whole target to the vehicle's true
// camera, kGoalMarginPx inside the image: the goal image is taken there, and
// without every point there is no s* (scenarios/README.md, "Missions"). A
// replicated vehicle has the same geometry relative to its own target, so
// the template is checked once.
constexpr double kGoalMarginPx = 20.0;

void CheckGoalsInView(const VehicleSpec& v, const physics::Target& target, const std::string& mission_path) {
  const physics::CameraModel camera(v.camera);
  const std::vector<Eigen::Vector3d> points = target.PointsW();
  const physics::CameraIntrinsics& in = v.camera.intrinsics;
  std::vector<physics::FeatureObservation> obs;
  for (std::size_t j = 0; j < v.mission.size(); ++j) {
    const GoalPose pose = GoalPoseFor(target, v.mission[j].goal);
    physics::VehicleState state;
    state.p_W_m = pose.p_W_m;
    state.q_WB = pose.q_WB;
    camera.Observe(state, points, obs);
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const Eigen::Vector2d& px = obs[i].pixel_px;
      const bool inside = obs[i].visible() && px.x() >= kGoalMarginPx && px.x() <= in.width_px - kGoalMarginPx &&
                          px.y() >= kGoalMarginPx && px.y() <= in.height_px - kGoalMarginPx;
      if (inside) continue;
      const std::string where = obs[i].visible() ? "at (" + Str(px.x()) + ", " + Str(px.y()) + ") px" : "out of view";
      Fail(Index(mission_path, j) + ".goal",
           "segment '" + v.mission[j].name + "' of vehicle '" + v.name + "': target point " + std::to_string(i) +
               " is " + where + " from this goal; every point must be at least " + Str(kGoalMarginPx) +
               " px inside the " + std::to_string(in.width_px) + " x " + std::to_string(in.height_px) +
               " image (move away from the target first, or move less)");
    }
  }
}

// The vehicle's truth: body, rotors, camera and the estimator's noise.
void ParseTruth(const MapReader& m, const std::string& path, const Context& ctx, VehicleSpec& v) {
  const double g = ctx.world.gravity_mps2;
  if (m.Has("body")) ParseBody(m.Get("body"), m.Path("body"), v.truth.body);
  Check(v.truth.body.Validate(""), "", m.Path("body"), kAxisRenames);
  if (m.Has("rotors")) ParseRotors(m.Get("rotors"), m.Path("rotors"), v.truth.rotor_geometry, v.truth.rotor);
  Check(v.truth.rotor_geometry.Validate(""), "", m.Path("rotors"));
  Check(v.truth.rotor.Validate(""), "", m.Path("rotors"));
  {
    // The true rotors must lift the true body (the mixer is set further down).
    physics::VehicleParams truth_alone = v.truth;
    truth_alone.mixer = physics::MixerParams{};
    truth_alone.mixer.geometry = v.truth.rotor_geometry;
    truth_alone.mixer.min_rotor_thrust_n = v.truth.rotor.min_thrust_n;
    truth_alone.mixer.max_rotor_thrust_n = v.truth.rotor.max_thrust_n;
    Check(truth_alone.Validate(g), "", path, {{"rotor.", "rotors."}});
  }
  v.camera.frame_rate_hz = 1.0 / ctx.world.control_period_s;  // default: one frame per control tick
  if (m.Has("camera")) {
    ParseCamera(m.Get("camera"), m.Path("camera"), ctx.world.control_period_s,
                ctx.targets->at(static_cast<std::size_t>(v.target_index)).target, v.camera, v.render);
  }
  Check(v.camera.ValidateTiming(ctx.world.control_period_s, ""), "", m.Path("camera"),
        {{"intrinsics.", ""},
         {"R_BC", "mount.rpy_deg"},
         {"p_BC_m", "mount.position_m"},
         {"frame_rate_hz", "rate_hz"},
         {"latency_ticks", "latency_ms"}});
  if (m.Has("estimate_noise"))
    ParseEstimateNoise(m.Get("estimate_noise"), m.Path("estimate_noise"), v.estimate_noise);
  Check(v.estimate_noise.Validate(""), "", m.Path("estimate_noise"),
        {{"velocity_sigma_mps", "velocity_mps"},
         {"attitude_sigma_rad", "attitude_deg", " (checked in rad)"},
         {"body_rate_sigma_radps", "body_rates_dps", " (checked in rad/s)"},
         {"specific_force_sigma_mps2", "specific_force_mps2"}});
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

// A YAML node as a controllers::Params tree (scalars keep their text).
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
  Check(o.pid.Validate(), "pid.", cm.Path("pid"), kPidRenames);
  if (cm.Has("offset_free")) {
    if (o.type != controllers::VisualServoType::kIbvsMpcOffsetFree)
      Fail(cm.Path("offset_free"), "only for type ibvs_mpc_offset_free");
    const MapReader of(cm.Get("offset_free"), cm.Path("offset_free"),
                       {"observer_time_constant_s", "max_disturbance_mps2"});
    of.Number("observer_time_constant_s", o.offset_free.observer_time_constant_s);
    of.Number("max_disturbance_mps2", o.offset_free.max_disturbance_mps2);
  }
  Check(o.offset_free.Validate(ctx.world.control_period_s), "offset_free.", cm.Path("offset_free"));
  o.believed.mass_kg = c.model.mass_kg;
  o.believed.inertia_kgm2 = c.model.inertia_kgm2;
  o.believed.gravity_mps2 = ctx.world.gravity_mps2;
  o.mount = c.model.mount;
  o.control_period_s = ctx.world.control_period_s;
}

// controller.excitation: the identification multisine (controllers/excitation.h).
void ParseExcitation(const MapReader& cm, const Context& ctx, ControllerSpec& c) {
  if (cm.Has("excitation")) {
    const MapReader e(cm.Get("excitation"), cm.Path("excitation"),
                      {"torque_rms_nm", "thrust_rms_n", "min_frequency_hz", "max_frequency_hz", "components",
                       "start_s", "end_s", "ramp_s"});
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

// Where a vehicle starts: an explicit position (and attitude), a goal
// relative to its target, or (neither) hovering at the first segment's goal.
struct InitialPlacement {
  std::optional<SegmentGoal> goal;  // place at this goal (GoalPoseFor) once the target is known
  bool explicit_position = false;   // initial.position_m given (replicas are offset with their target)
};

InitialPlacement ParseInitial(const MapReader& m, VehicleSpec& v) {
  InitialPlacement place;
  std::optional<SegmentGoal>& initial_goal = place.goal;
  bool& explicit_position = place.explicit_position;
  const MapReader im(m.Has("initial") ? m.Get("initial") : YAML::Node(YAML::NodeType::Null), m.Path("initial"),
                     {"position_m", "velocity_mps", "rpy_deg", "body_rates_dps", "goal"});
  if (im.Has("goal") && im.Has("position_m"))
    Fail(im.Path("goal"), "give either goal or position_m, not both");
  if (im.Has("goal") && im.Has("rpy_deg"))
    Fail(im.Path("rpy_deg"), "the attitude comes from goal (level, yaw from goal.yaw_deg); drop rpy_deg");
  if (im.Has("goal")) initial_goal = ParseGoal(im.Get("goal"), im.Path("goal"));
  explicit_position = im.Vector<3>("position_m", v.initial.p_W_m);
  if (!explicit_position && !initial_goal) initial_goal = v.mission.front().goal;
  im.Vector<3>("velocity_mps", v.initial.v_W_mps);
  Eigen::Vector3d rpy_deg = Eigen::Vector3d::Zero();
  if (im.Vector<3>("rpy_deg", rpy_deg)) {
    RequireInRange(Index(im.Path("rpy_deg"), 0), rpy_deg[0], -90.0, 90.0);
    RequireInRange(Index(im.Path("rpy_deg"), 1), rpy_deg[1], -90.0, 90.0);
    RequireInRange(Index(im.Path("rpy_deg"), 2), rpy_deg[2], -180.0, 180.0);
  }
  v.initial.q_WB = physics::QuaternionFromEulerZyx(rpy_deg * kDegToRad);
  Eigen::Vector3d rates_dps = Eigen::Vector3d::Zero();
  im.Vector<3>("body_rates_dps", rates_dps);
  v.initial.omega_B_radps = rates_dps * kDegToRad;
  return place;
}

// Puts a vehicle at its initial goal, relative to its own target.
void PlaceAtInitialGoal(const InitialPlacement& place, const std::vector<TargetSpec>& targets, VehicleSpec& spec) {
  if (!place.goal) return;
  const GoalPose pose = GoalPoseFor(targets[static_cast<std::size_t>(spec.target_index)].target, *place.goal);
  spec.initial.p_W_m = pose.p_W_m;
  spec.initial.q_WB = pose.q_WB;
}

// replicate: this entry and its target stand for a grid of (vehicle, own
// target) pairs, instance (i, j, k) offset by (i sx, j sy, k sz) in world.
void ExpandReplicate(const MapReader& m, const VehicleSpec& v, const InitialPlacement& place,
                     std::vector<TargetSpec>& targets, std::vector<VehicleSpec>& out) {
  const Replicate r = ParseReplicate(m.Get("replicate"), m.Path("replicate"));
  if (out.size() + static_cast<std::size_t>(r.Total()) > kMaxVehicles)
    Fail(m.Path("replicate") + ".count", "the scenario would have " + std::to_string(out.size() + r.Total()) +
                                             " vehicles with this entry; at most " + std::to_string(kMaxVehicles) +
                                             " in all");
  const TargetSpec templ = targets[static_cast<std::size_t>(v.target_index)];
  const int total = r.Total();
  int k = 0;
  for (int i = 0; i < r.count[0]; ++i) {
    for (int j = 0; j < r.count[1]; ++j) {
      for (int l = 0; l < r.count[2]; ++l, ++k) {
        const Eigen::Vector3d offset(i * r.spacing_m[0], j * r.spacing_m[1], l * r.spacing_m[2]);
        TargetSpec t = templ;
        t.name = templ.name + "_" + Padded(k, total);
        t.target.p_WT_m += offset;
        targets.push_back(std::move(t));
        VehicleSpec copy = v;
        copy.name = v.name + "_" + Padded(k, total);
        copy.target_index = static_cast<int>(targets.size()) - 1;
        if (place.explicit_position) copy.initial.p_W_m += offset;
        PlaceAtInitialGoal(place, targets, copy);
        out.push_back(std::move(copy));
      }
    }
  }
}

void ParseVehicle(const YAML::Node& node, const std::string& path, std::size_t index, Context& ctx,
                  std::vector<VehicleSpec>& out) {
  const MapReader m(node, path,
                    {"name", "target", "model", "initial", "body", "rotors", "camera", "estimate_noise", "controller",
                     "mission", "replicate"});
  std::vector<TargetSpec>& targets = *ctx.targets;
  VehicleSpec v;
  v.name = "vehicle" + std::to_string(index);
  m.String("name", v.name);
  if (m.Has("target")) {
    v.target_index = ResolveTarget(m.Get("target"), m.Path("target"), targets);
  } else if (targets.size() != 1) {
    Fail(m.Path("target"), "missing required field (the scenario has " + std::to_string(targets.size()) +
                               " targets; name one)");
  }
  m.EnumValue("model", v.kind, {{"quadrotor", VehicleKind::kQuadrotor}, {"kinematic", VehicleKind::kKinematic}});

  ParseTruth(m, path, ctx, v);
  BeliefFromTruth(v);
  const MapReader cm(m.Has("controller") ? m.Get("controller") : YAML::Node(YAML::NodeType::Null),
                     m.Path("controller"),
                     {"type", "params", "command", "inner_loop", "ibvs", "reference", "mpc", "pid", "offset_free",
                      "excitation", "model"});
  ParseControllerType(cm, v.controller);
  ParseBelief(cm, path, ctx, v);
  ParseServoOptions(cm, ctx, v);
  ParseExcitation(cm, ctx, v.controller);

  if (m.Has("mission")) {
    v.mission = ParseMission(m.Get("mission"), m.Path("mission"));
  } else if (ctx.default_mission) {
    v.mission = *ctx.default_mission;
  } else {
    Fail(m.Path("mission"), "missing required field (give a top-level `mission` or one per vehicle)");
  }
  CheckGoalsInView(v, targets[static_cast<std::size_t>(v.target_index)].target,
                   m.Has("mission") ? m.Path("mission") : std::string("mission"));

  const InitialPlacement place = ParseInitial(m, v);
  if (!m.Has("replicate")) {
    PlaceAtInitialGoal(place, targets, v);
    out.push_back(std::move(v));
    return;
  }
  ExpandReplicate(m, v, place, targets, out);
}

Scenario ParseRoot(const YAML::Node& root, const FileDir& file_dir, const std::string& default_name) {
  if (root.IsNull())
    Fail("", "the scenario is empty; it must be a YAML map with at least `targets` and `vehicles` (scenarios/README.md)");
  if (!root.IsMap()) Fail("", "a scenario must be a YAML map, got " + Describe(root));
  const MapReader m(root, "",
                    {"name", "description", "seed", "threads", "world", "metrics", "targets", "mission", "vehicles"});
  Scenario s;
  s.name = default_name;
  m.String("name", s.name);
  m.String("description", s.description);
  if (m.Has("seed")) s.seed = ReadUnsigned(m.Get("seed"), "seed");
  if (m.Integer("threads", s.threads)) RequireInRange("threads", s.threads, 0, 1024);

  {
    const MapReader w(m.Has("world") ? m.Get("world") : YAML::Node(YAML::NodeType::Null), "world",
                      {"physics_rate_hz", "control_rate_hz", "gravity_mps2", "ground", "ground_height_m"});
    double physics_hz = 1000.0, control_hz = 100.0;
    if (w.Number("physics_rate_hz", physics_hz)) RequireInRange(w.Path("physics_rate_hz"), physics_hz, 1.0, 1e6);
    if (w.Number("control_rate_hz", control_hz)) RequireInRange(w.Path("control_rate_hz"), control_hz, 0.1, 1e4);
    const double ratio = physics_hz / control_hz;
    if (ratio < 1.0 - 1e-9 || std::abs(ratio - std::round(ratio)) > 1e-9 * ratio) {
      Fail(w.Path("physics_rate_hz"), "must be a whole multiple (>= 1) of control_rate_hz = " + Str(control_hz) +
                                          ", got " + Str(physics_hz));
    }
    s.world.physics_step_s = 1.0 / physics_hz;
    s.world.control_period_s = 1.0 / control_hz;
    w.Number("gravity_mps2", s.world.gravity_mps2);
    w.Bool("ground", s.world.ground_enabled);
    w.Number("ground_height_m", s.world.ground_height_m);
    Check(s.world.Validate(), "world.", "world");
  }
  {
    const MapReader mm(m.Has("metrics") ? m.Get("metrics") : YAML::Node(YAML::NodeType::Null), "metrics",
                       {"settle_tolerance_px", "steady_state_window_s", "converged_px"});
    if (mm.Number("settle_tolerance_px", s.metrics.settle_tolerance_px))
      RequirePositive(mm.Path("settle_tolerance_px"), s.metrics.settle_tolerance_px);
    if (mm.Number("steady_state_window_s", s.metrics.steady_state_window_s))
      RequirePositive(mm.Path("steady_state_window_s"), s.metrics.steady_state_window_s);
    if (mm.Number("converged_px", s.metrics.converged_px))
      RequirePositive(mm.Path("converged_px"), s.metrics.converged_px);
  }

  const YAML::Node targets = m.Require("targets");
  if (!targets.IsSequence()) Fail("targets", "expected a list of targets, got " + Describe(targets));
  if (targets.size() == 0) Fail("targets", "must have at least 1 target, got 0");
  for (std::size_t i = 0; i < targets.size(); ++i) s.targets.push_back(ParseTarget(targets[i], Index("targets", i), i));
  {
    std::map<std::string, std::size_t> seen;
    for (std::size_t i = 0; i < s.targets.size(); ++i) {
      const auto [it, fresh] = seen.emplace(s.targets[i].name, i);
      if (!fresh) Fail(Index("targets", i) + ".name", "duplicate name '" + s.targets[i].name + "' (also targets[" +
                                                          std::to_string(it->second) + "])");
    }
  }

  Context ctx;
  ctx.world = s.world;
  ctx.targets = &s.targets;
  ctx.file_dir = file_dir;
  if (m.Has("mission")) ctx.default_mission = ParseMission(m.Get("mission"), "mission");

  const YAML::Node vehicles = m.Require("vehicles");
  if (!vehicles.IsSequence()) Fail("vehicles", "expected a list of vehicles, got " + Describe(vehicles));
  if (vehicles.size() == 0) Fail("vehicles", "must have at least 1 vehicle, got 0");
  if (vehicles.size() > kMaxVehicles)
    Fail("vehicles", "at most " + std::to_string(kMaxVehicles) + " vehicles, got " + std::to_string(vehicles.size()));
  std::map<std::string, std::string> vehicle_names;  // name -> path
  for (std::size_t i = 0; i < vehicles.size(); ++i) {
    const std::string path = Index("vehicles", i);
    const std::size_t first = s.vehicles.size();
    ParseVehicle(vehicles[i], path, i, ctx, s.vehicles);
    for (std::size_t k = first; k < s.vehicles.size(); ++k) {
      const auto [it, fresh] = vehicle_names.emplace(s.vehicles[k].name, path);
      if (!fresh) Fail(path + ".name", "duplicate name '" + s.vehicles[k].name + "' (also " + it->second + ")");
    }
  }
  return s;
}

}  // namespace

double Scenario::DurationS() const {
  double longest = 0.0;
  for (const auto& v : vehicles) {
    double sum = 0.0;
    for (const auto& seg : v.mission) sum += seg.duration_s;
    longest = std::max(longest, sum);
  }
  return longest;
}

namespace {

ScenarioLoad ParseImpl(const std::string& yaml_text, const FileDir& file_dir, const std::string& default_name) {
  ScenarioLoad load;
  const std::optional<YAML::Node> root = LoadYaml(yaml_text, "", &load.error);
  if (!root) return load;
  if (!YamlWithinNodeLimit(*root)) {
    load.error = YamlNodeLimitError();
    return load;
  }
  try {
    Scenario s = ParseRoot(*root, file_dir, default_name);
    s.source_text = yaml_text;
    load.scenario = std::move(s);
  } catch (const ParseError& e) {
    load.error = e.what();
  } catch (const YAML::Exception& e) {
    load.error = std::string("YAML error: ") + e.what();
  }
  return load;
}

// The value under `key` of a map node, or nullopt (yaml-cpp's operator[]
// gives an invalid node that throws when asked anything but IsDefined).
std::optional<YAML::Node> Child(const YAML::Node& map, const char* key) {
  if (!map.IsMap()) return std::nullopt;
  const YAML::Node child = map[key];
  if (!child.IsDefined()) return std::nullopt;
  return child;
}

// Replaces `owner.controller.model: FILE` by the file's tree; returns
// whether it did.
bool InlineModel(const YAML::Node& owner, const std::string& path, const std::filesystem::path& base_dir) {
  const std::optional<YAML::Node> controller = Child(owner, "controller");
  if (!controller) return false;
  const std::optional<YAML::Node> model = Child(*controller, "model");
  if (!model || !model->IsScalar()) return false;
  YAML::Node target = *controller;  // a handle on the same map
  target["model"] = LoadModelFile(base_dir / model->Scalar(), path + ".controller.model");
  return true;
}

}  // namespace

ScenarioLoad ParseScenario(const std::string& yaml_text, const std::optional<std::filesystem::path>& file_dir) {
  return ParseImpl(yaml_text, file_dir, "scenario");
}

Result<controllers::Params> ParseControllerParams(const std::string& yaml_text, const std::string& what) {
  std::string error;
  const std::optional<YAML::Node> root = LoadYaml(yaml_text, "", &error);
  if (!root) return Error(what + ": " + error);
  if (!YamlWithinNodeLimit(*root)) return Error(what + ": " + YamlNodeLimitError());
  if (root->IsNull()) return controllers::Params();
  if (!root->IsMap()) return Error(what + ": expected a YAML map (key: value, ...), got " + Describe(*root));
  try {
    return ToParams(*root, what);
  } catch (const ParseError& e) {
    return Error(e.what());
  }
}

InlinedScenario InlineFileReferences(const std::string& yaml_text, const std::filesystem::path& base_dir) {
  InlinedScenario out;
  std::string error;
  const std::optional<YAML::Node> root = LoadYaml(yaml_text, "", &error);
  // Text that is not a scenario is left to the parser to explain.
  if (!root || !YamlWithinNodeLimit(*root) || !root->IsMap()) {
    out.yaml = yaml_text;
    return out;
  }
  try {
    for (const char* section : {"vehicles", "variants"}) {
      const std::optional<YAML::Node> list = Child(*root, section);
      if (!list || !list->IsSequence()) continue;
      for (std::size_t i = 0; i < list->size(); ++i)
        out.files += InlineModel((*list)[i], Index(section, i), base_dir) ? 1 : 0;
    }
  } catch (const ParseError& e) {
    out.error = e.what();
    return out;
  } catch (const YAML::Exception& e) {
    out.error = std::string("YAML error: ") + e.what();
    return out;
  }
  if (out.files == 0) {
    out.yaml = yaml_text;  // as written, comments and all
    return out;
  }
  YAML::Emitter emitter;
  emitter << *root;
  if (!emitter.good()) {
    out.error = "cannot write the scenario with its model files inlined: " + emitter.GetLastError();
    return out;
  }
  out.yaml = emitter.c_str();
  out.yaml->push_back('\n');
  return out;
}

ScenarioLoad LoadScenarioFile(const std::filesystem::path& path) {
  const std::optional<std::string> text = ReadTextFile(path);
  if (!text) {
    ScenarioLoad load;
    load.error = path.string() + ": cannot read file";
    return load;
  }
  ScenarioLoad load = ParseImpl(*text, path.parent_path(), path.stem().string());
  if (load.scenario) {
    load.scenario->source_path = path;
  } else {
    load.error = path.string() + ": " + load.error;
  }
  return load;
}

GoalPose GoalPoseFor(const physics::Target& target, const SegmentGoal& goal) {
  // Horizontal part of the target normal: scenario targets are built with a
  // horizontal normal; a hand-made tilted target is viewed level anyway.
  Eigen::Vector3d n = TargetNormalW(target);
  n.z() = 0.0;
  n = n.norm() > 1e-9 ? n.normalized() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d f = -n;                                // viewer's facing direction
  const Eigen::Vector3d left = Eigen::Vector3d::UnitZ().cross(f);  // viewer's +y_B
  GoalPose pose;
  pose.p_W_m = target.p_WT_m + goal.distance_m * n + goal.left_m * left + goal.up_m * Eigen::Vector3d::UnitZ();
  const double yaw = std::atan2(f.y(), f.x()) + goal.yaw_deg * kDegToRad;
  pose.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  return pose;
}

}  // namespace servobench::server
