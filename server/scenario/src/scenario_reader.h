// Internal to scenario/: the parts of the scenario reader, one file per
// concern, and what they share.
//   scenario.cc        the root, world, metrics, targets, missions; the entry points
//   vehicle_spec.cc    a vehicle entry: the truth (body, rotors, camera, noise),
//                      where it starts, `replicate`
//   controller_spec.cc `controller`: type, params, the controllers' options, the belief
//   model_file.cc      `controller.model` inline or from a model file
// Keys, types, defaults and ranges: the schema's tables (schema_tables.cc).
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "servobench/server/scenario/scenario.h"
#include "yaml_reader.h"

namespace servobench::server::reader {

// Vehicles in one scenario after `replicate` expansion (a grid of 100 x 100).
// Checked before anything is expanded, so a few lines of YAML cannot ask for
// millions of vehicles.
constexpr std::size_t kMaxVehicles = 10000;

// Where file references are read from; nullopt: nowhere (ParseScenario).
using FileDir = std::optional<std::filesystem::path>;

// What every vehicle entry is read against.
struct Context {
  physics::WorldParams world;
  std::vector<TargetSpec>* targets = nullptr;
  std::optional<std::vector<MissionSegment>> default_mission;
  FileDir file_dir;
};

// scenario.cc
SegmentGoal ParseGoal(const YAML::Node& node, const std::string& path);
std::vector<MissionSegment> ParseMission(const YAML::Node& node, const std::string& path);

// vehicle_spec.cc
// `layout` + `arm_length_m`, or `list`, and `yaw_moment_per_thrust_m` of a
// rotors map (the truth's or the believed model's).
void ParseRotorGeometry(const yaml::MapReader& m, physics::RotorGeometryParams& geometry);
void ParseIntrinsics(const yaml::MapReader& m, physics::CameraIntrinsics& in);
void ParseMount(const YAML::Node& node, const std::string& path, Eigen::Matrix3d& R_BC, Eigen::Vector3d& p_BC);
// One `vehicles[i]` entry; appends one vehicle, or its `replicate` grid.
void ParseVehicle(const YAML::Node& node, const std::string& path, std::size_t index, Context& ctx,
                  std::vector<VehicleSpec>& out);

// controller_spec.cc
// `vehicles[i].controller` of the vehicle entry `m`, read after its truth.
void ParseController(const yaml::MapReader& m, const std::string& path, const Context& ctx, VehicleSpec& v);
// A YAML node as a controllers::Params tree (scalars keep their text).
controllers::Params ToParams(const YAML::Node& node, const std::string& path);

// model_file.cc
// A model file's tree, checked to be a map.
YAML::Node LoadModelFile(const std::filesystem::path& file, const std::string& path);
// `controller.model`: an inline map, or a file name read from file_dir.
void ParseBelieved(const YAML::Node& node, const std::string& path, const FileDir& file_dir, BelievedModel& model);

}  // namespace servobench::server::reader
