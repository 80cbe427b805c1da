// Scenario loading: strict YAML (yaml-cpp) -> Scenario. This file reads the
// root, world, metrics, targets and missions and holds the entry points;
// scenario_reader.h lists the other parts. Keys, units, defaults and ranges
// are declared once in schema_tables.cc (scenarios/README.md shows them).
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
#include <cmath>
#include <map>
#include <string_view>

#include "servobench/physics/attitude.h"
#include "schema_blocks.h"
#include "scenario_reader.h"
#include "yaml_limits.h"
#include "yaml_load.h"
#include "yaml_reader.h"

namespace servobench::server {
namespace reader {

using namespace yaml;  // the one YAML field reader (yaml_reader.h)

SegmentGoal ParseGoal(const YAML::Node& node, const std::string& path) {
  const MapReader m(node, path, schema::Goal());
  SegmentGoal goal;
  m.Number("distance_m", goal.distance_m);
  m.Number("left_m", goal.left_m);
  m.Number("up_m", goal.up_m);
  m.Number("yaw_deg", goal.yaw_deg);
  return goal;
}

std::vector<MissionSegment> ParseMission(const YAML::Node& node, const std::string& path) {
  if (!node.IsSequence()) Fail(path, "expected a list of segments, got " + Describe(node));
  if (node.size() == 0) Fail(path, "must have at least 1 segment, got 0");
  std::vector<MissionSegment> mission;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const std::string p = Index(path, i);
    const MapReader m(node[i], p, schema::MissionSegment());
    MissionSegment segment;
    segment.name = "segment" + std::to_string(i);
    m.String("name", segment.name);
    segment.duration_s = m.RequiredNumber("duration_s");
    if (m.Has("goal")) segment.goal = ParseGoal(m.Get("goal"), m.Path("goal"));
    mission.push_back(std::move(segment));
  }
  return mission;
}

}  // namespace reader

namespace {

using namespace yaml;
using namespace reader;

Eigen::Vector3d TargetNormalW(const physics::Target& target) {
  return target.q_WT.normalized() * Eigen::Vector3d::UnitZ();
}

TargetSpec ParseTarget(const YAML::Node& node, const std::string& path, std::size_t index) {
  const MapReader m(node, path, schema::TargetEntry());
  TargetSpec spec;
  spec.name = "target" + std::to_string(index);
  m.String("name", spec.name);
  enum class Type { kSquare, kPoints };
  Type type = Type::kSquare;
  m.EnumValue("type", type, {{"square", Type::kSquare}, {"points", Type::kPoints}});
  const Eigen::Vector3d p_WT = ReadVector<3>(m.Require("position_m"), m.Path("position_m"));
  double normal_yaw_deg = 180.0;
  m.Number("normal_yaw_deg", normal_yaw_deg);
  const double yaw = normal_yaw_deg * kDegToRad;
  const Eigen::Vector3d n_W(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Quaterniond q_WT = physics::FacingOrientation(-n_W);
  if (type == Type::kSquare) {
    if (m.Has("points_m")) Fail(m.Path("points_m"), "only for type: points (a square is given by side_m)");
    const double side = m.RequiredNumber("side_m");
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

physics::WorldParams ParseWorld(const MapReader& w) {
  physics::WorldParams world;
  double physics_hz = 1000.0, control_hz = 100.0;
  w.Number("physics_rate_hz", physics_hz);
  w.Number("control_rate_hz", control_hz);
  const double ratio = physics_hz / control_hz;
  if (ratio < 1.0 - 1e-9 || std::abs(ratio - std::round(ratio)) > 1e-9 * ratio) {
    Fail(w.Path("physics_rate_hz"), "must be a whole multiple (>= 1) of control_rate_hz = " + Str(control_hz) +
                                        ", got " + Str(physics_hz));
  }
  world.physics_step_s = 1.0 / physics_hz;
  world.control_period_s = 1.0 / control_hz;
  w.Number("gravity_mps2", world.gravity_mps2);
  w.Bool("ground", world.ground_enabled);
  w.Number("ground_height_m", world.ground_height_m);
  Check(world.Validate(), "world.", "world");
  return world;
}

std::vector<TargetSpec> ParseTargets(const YAML::Node& targets) {
  if (!targets.IsSequence()) Fail("targets", "expected a list of targets, got " + Describe(targets));
  if (targets.size() == 0) Fail("targets", "must have at least 1 target, got 0");
  std::vector<TargetSpec> out;
  std::map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < targets.size(); ++i) out.push_back(ParseTarget(targets[i], Index("targets", i), i));
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto [it, fresh] = seen.emplace(out[i].name, i);
    if (!fresh) Fail(Index("targets", i) + ".name", "duplicate name '" + out[i].name + "' (also targets[" +
                                                        std::to_string(it->second) + "])");
  }
  return out;
}

// vehicles: every entry (and its replicate grid) read against the context.
void ParseVehicles(const YAML::Node& vehicles, Context& ctx, std::vector<VehicleSpec>& out) {
  if (!vehicles.IsSequence()) Fail("vehicles", "expected a list of vehicles, got " + Describe(vehicles));
  if (vehicles.size() == 0) Fail("vehicles", "must have at least 1 vehicle, got 0");
  if (vehicles.size() > kMaxVehicles)
    Fail("vehicles", "at most " + std::to_string(kMaxVehicles) + " vehicles, got " + std::to_string(vehicles.size()));
  std::map<std::string, std::string> vehicle_names;  // name -> path
  for (std::size_t i = 0; i < vehicles.size(); ++i) {
    const std::string path = Index("vehicles", i);
    const std::size_t first = out.size();
    ParseVehicle(vehicles[i], path, i, ctx, out);
    for (std::size_t k = first; k < out.size(); ++k) {
      const auto [it, fresh] = vehicle_names.emplace(out[k].name, path);
      if (!fresh) Fail(path + ".name", "duplicate name '" + out[k].name + "' (also " + it->second + ")");
    }
  }
}

Scenario ParseRoot(const YAML::Node& root, const FileDir& file_dir, const std::string& default_name) {
  if (root.IsNull())
    Fail("", "the scenario is empty; it must be a YAML map with at least `targets` and `vehicles` (scenarios/README.md)");
  if (!root.IsMap()) Fail("", "a scenario must be a YAML map, got " + Describe(root));
  const MapReader m(root, "", schema::ScenarioRoot());
  Scenario s;
  s.name = default_name;
  m.String("name", s.name);
  m.String("description", s.description);
  if (m.Has("seed")) s.seed = ReadUnsigned(m.Get("seed"), "seed");
  m.Integer("threads", s.threads);
  s.world = ParseWorld(MapReader(m.Find("world"), "world", schema::World()));
  {
    const MapReader mm(m.Find("metrics"), "metrics", schema::Metrics());
    mm.Number("settle_tolerance_px", s.metrics.settle_tolerance_px);
    mm.Number("steady_state_window_s", s.metrics.steady_state_window_s);
    mm.Number("converged_px", s.metrics.converged_px);
  }
  s.targets = ParseTargets(m.Require("targets"));

  Context ctx;
  ctx.world = s.world;
  ctx.targets = &s.targets;
  ctx.file_dir = file_dir;
  if (m.Has("mission")) ctx.default_mission = ParseMission(m.Get("mission"), "mission");
  ParseVehicles(m.Require("vehicles"), ctx, s.vehicles);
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
  const Result<YAML::Node> root = LoadYaml(yaml_text);
  if (!root) {
    load.error = root.error().message;
    return load;
  }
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
  const Result<YAML::Node> root = LoadYaml(yaml_text);
  if (!root) return Error(what + ": " + root.error().message);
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
  const Result<YAML::Node> root = LoadYaml(yaml_text);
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
  const Result<std::string> text = ReadTextFile(path);
  if (!text) {
    ScenarioLoad load;
    load.error = path.string() + ": cannot read file: " + text.error().message;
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
