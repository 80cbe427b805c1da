// Reader of a vehicle's `camera.render` section (physics/marker_camera.h):
// the printed marker, the sensor's exposure and noise, the detector's
// parameters. Self-contained beside scenario.cc, which calls it from the
// camera reader; the schema is in scenarios/README.md ("Rendered camera").
// Internal to scenario/.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <yaml-cpp/yaml.h>

#include "servobench/physics/marker_camera.h"
#include "servobench/physics/target.h"

namespace servobench::server {

// Reads `node` at `path` ("vehicles[0].camera.render") into `out`, checks it
// against the vehicle's target (a square whose four points are the marker's
// outer corners) and validates it. A `background.image` is read from
// file_dir (nullopt: a file name is an error). Throws yaml::ParseError naming the field.
void ParseRender(const YAML::Node& node, const std::string& path, const physics::Target& target,
                 const std::optional<std::filesystem::path>& file_dir, physics::RenderParams& out);

}  // namespace servobench::server
