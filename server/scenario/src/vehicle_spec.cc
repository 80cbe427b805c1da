// One `vehicles[i]` entry: the truth the world simulates (body, rotors,
// camera, estimate noise), the target it servoes on, where it starts, its
// mission (each goal checked to show the whole target) and `replicate`.
// The controller section is controller_spec.cc. Keys: schema_tables.cc.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "servobench/physics/attitude.h"
#include "schema_blocks.h"
#include "render_reader.h"
#include "scenario_reader.h"
#include "yaml_reader.h"

namespace servobench::server::reader {

using namespace yaml;  // the one YAML field reader (yaml_reader.h)

namespace {

// `list`: exactly four {position_m, spin[, yaw_moment_per_thrust_m,
// max_thrust_n]} maps (the mixer and the rotor state are four-wide;
// rotor_geometry.h).
void ParseRotorList(const YAML::Node& node, const std::string& path, physics::RotorGeometryParams& geometry) {
  if (!node.IsSequence()) Fail(path, "expected a list of 4 rotors, got " + Describe(node));
  if (node.size() != static_cast<std::size_t>(physics::kNumRotors))
    Fail(path, "must list exactly 4 rotors (quadrotors only), got " + std::to_string(node.size()));
  geometry.layout = physics::RotorLayout::kList;
  for (std::size_t j = 0; j < node.size(); ++j) {
    const MapReader r(node[j], Index(path, j), schema::RotorListEntry());
    geometry.positions_m[j] = ReadVector<3>(r.Require("position_m"), r.Path("position_m"));
    (void)r.Require("spin");
    r.EnumValue("spin", geometry.spin[j], {{"cw", 1.0}, {"ccw", -1.0}});
    // A list is whole: a rotor without its own value takes the common one,
    // never one of a list it replaces (the truth's, under controller.model).
    geometry.rotor_yaw_moment_per_thrust_m[j].reset();
    geometry.rotor_max_thrust_n[j].reset();
    double value = 0.0;
    if (r.Number("yaw_moment_per_thrust_m", value)) geometry.rotor_yaw_moment_per_thrust_m[j] = value;
    if (r.Number("max_thrust_n", value)) geometry.rotor_max_thrust_n[j] = value;
  }
}

}  // namespace

void ParseRotorGeometry(const MapReader& m, physics::RotorGeometryParams& geometry) {
  if (m.Has("list")) {
    for (const std::string_view symmetric : {"layout", "arm_length_m"})
      if (m.Has(symmetric))
        Fail(m.Path(symmetric), "not used with `list` (the positions give the lever arms); give one or the other");
    ParseRotorList(m.Get("list"), m.Path("list"), geometry);
  } else {
    m.EnumValue("layout", geometry.layout, {{"x", physics::RotorLayout::kX}, {"plus", physics::RotorLayout::kPlus}});
  }
  m.Number("arm_length_m", geometry.arm_length_m);
  m.Number("yaw_moment_per_thrust_m", geometry.yaw_moment_per_thrust_m);
}

namespace {

void ParseBody(const YAML::Node& node, const std::string& path, physics::BodyParams& body) {
  const MapReader m(node, path, schema::Body());
  m.Number("mass_kg", body.mass_kg);
  m.Vector<3>("inertia_kgm2", body.inertia_kgm2);
  m.Bool("allow_nonphysical_inertia", body.allow_nonphysical_inertia);
  m.Number("linear_drag_ns_per_m", body.linear_drag_ns_per_m);
  m.Vector<3>("collision_half_extents_m", body.collision_half_extents_m);
}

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
  const MapReader m(node, path, schema::Rotors());
  ParseRotorGeometry(m, geometry);
  m.Number("time_constant_s", rotor.time_constant_s);
  m.Number("min_thrust_n", rotor.min_thrust_n);
  m.Number("max_thrust_n", rotor.max_thrust_n);
  m.Number("thrust_scale", rotor.thrust_scale);
  m.Number("thrust_offset_n", rotor.thrust_offset_n);
  double t = 0.0;
  if (m.Number("time_constant_up_s", t)) rotor.time_constant_up_s = t;
  if (m.Number("time_constant_down_s", t)) rotor.time_constant_down_s = t;
  m.EnumValue("lag", rotor.lag, {{"thrust", physics::RotorLag::kThrust}, {"speed", physics::RotorLag::kSpeed}});
  Eigen::Vector3d curve(rotor.thrust_curve[0], rotor.thrust_curve[1], rotor.thrust_curve[2]);
  if (m.Vector<3>("thrust_curve", curve)) rotor.thrust_curve = {curve[0], curve[1], curve[2]};
}

}  // namespace

// Mount: R_BC = R(rpy) * ForwardLookingR_BC(), R(rpy) = Rz(yaw) Ry(pitch) Rx(roll)
// about the body axes; positive pitch tilts the optical axis down.
void ParseMount(const YAML::Node& node, const std::string& path, Eigen::Matrix3d& R_BC, Eigen::Vector3d& p_BC) {
  const MapReader m(node, path, schema::Mount());
  Eigen::Vector3d rpy_deg = Eigen::Vector3d::Zero();
  if (m.Vector<3>("rpy_deg", rpy_deg)) {
    R_BC = physics::QuaternionFromEulerZyx(rpy_deg * kDegToRad).toRotationMatrix() * physics::ForwardLookingR_BC();
  }
  m.Vector<3>("position_m", p_BC);
}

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

namespace {

// `render` (render_reader.h) switches the camera to the rendered marker mode.
void ParseCamera(const YAML::Node& node, const std::string& path, double control_period_s,
                 const physics::Target& target, const FileDir& file_dir, physics::CameraParams& camera,
                 std::optional<physics::RenderParams>& render) {
  const MapReader m(node, path, schema::Camera());
  ParseIntrinsics(m, camera.intrinsics);
  if (m.Has("mount")) ParseMount(m.Get("mount"), m.Path("mount"), camera.R_BC, camera.p_BC_m);
  m.Number("rate_hz", camera.frame_rate_hz);
  double latency_ms = 0.0;
  if (m.Number("latency_ms", latency_ms)) {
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
    ParseRender(m.Get("render"), m.Path("render"), target, file_dir, *render);
  }
}

void ParseEstimateNoise(const YAML::Node& node, const std::string& path, physics::EstimateNoiseParams& noise) {
  const MapReader m(node, path, schema::EstimateNoise());
  m.Number("velocity_mps", noise.velocity_sigma_mps);
  m.Degrees("attitude_deg", noise.attitude_sigma_rad);
  m.Degrees("body_rates_dps", noise.body_rate_sigma_radps);
  m.Number("specific_force_mps2", noise.specific_force_sigma_mps2);
}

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
  const MapReader m(node, path, schema::Replicate());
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
    Check(truth_alone.Validate(g), "", path, {{"rotor.", "rotors."}, {"rotor_geometry.", "rotors."}});
  }
  v.camera.frame_rate_hz = 1.0 / ctx.world.control_period_s;  // default: one frame per control tick
  if (m.Has("camera")) {
    ParseCamera(m.Get("camera"), m.Path("camera"), ctx.world.control_period_s,
                ctx.targets->at(static_cast<std::size_t>(v.target_index)).target, ctx.file_dir, v.camera, v.render);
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
  const MapReader im(m.Find("initial"), m.Path("initial"), schema::Initial());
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

}  // namespace

void ParseVehicle(const YAML::Node& node, const std::string& path, std::size_t index, Context& ctx,
                  std::vector<VehicleSpec>& out) {
  const MapReader m(node, path, schema::VehicleEntry());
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
  ParseController(m, path, ctx, v);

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
}  // namespace servobench::server::reader
