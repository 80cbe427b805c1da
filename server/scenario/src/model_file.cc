// `controller.model`: what the controller believes, as an inline map or a
// model file (what `servobench identify` writes). A model file is read only
// where the loader was given a directory (a server opens no file a client
// names). Keys: schema_tables.cc.
#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

#include "servobench/server/scenario/text_file.h"
#include "schema_blocks.h"
#include "scenario_reader.h"
#include "yaml_limits.h"
#include "yaml_load.h"
#include "yaml_reader.h"

namespace servobench::server::reader {

using namespace yaml;  // the one YAML field reader (yaml_reader.h)

namespace {

// `model:` inline map or the contents of a model file.
void ParseBelievedMap(const YAML::Node& node, const std::string& path, BelievedModel& model) {
  const MapReader m(node, path, schema::Model());
  m.String("description", model.description);
  m.Number("mass_kg", model.mass_kg);
  m.Vector<3>("inertia_kgm2", model.inertia_kgm2);
  if (m.Has("rotors")) {
    const MapReader r(m.Get("rotors"), m.Path("rotors"), schema::ModelRotors());
    ParseRotorGeometry(r, model.mixer.geometry);
    r.Number("min_thrust_n", model.mixer.min_rotor_thrust_n);
    r.Number("max_thrust_n", model.mixer.max_rotor_thrust_n);
    // The believed thrust mapping: ranges checked by MixerParams::Validate.
    r.Number("thrust_scale", model.mixer.thrust_scale);
    r.Number("thrust_offset_n", model.mixer.thrust_offset_n);
    double time_constant_s = 0.0;
    if (r.Number("time_constant_s", time_constant_s)) model.rotor_time_constant_s = time_constant_s;
    if (r.Has("lag_compensation")) {
      const MapReader l(r.Get("lag_compensation"), r.Path("lag_compensation"), schema::ModelLagCompensation());
      controllers::RotorLagCompensation c;
      l.Number("time_constant_up_s", c.time_constant_up_s);
      l.Number("time_constant_down_s", c.time_constant_down_s);
      l.Number("thrust_quad_n_per_n2", c.thrust_quad_n_per_n2);
      l.Number("command_center_n", c.command_center_n);
      l.Number("averaging_time_s", c.averaging_time_s);
      model.lag_compensation = c;
    }
  }
  // Provenance written by `servobench identify`: must be a map, otherwise ignored.
  if (m.Has("identification") && !m.Get("identification").IsMap())
    Fail(m.Path("identification"), "expected a map (provenance of an identified model), got " +
                                       Describe(m.Get("identification")));
  if (m.Has("camera")) {
    const MapReader c(m.Get("camera"), m.Path("camera"), schema::ModelCamera());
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
                                                            : "cannot read file '" + file.string() +
                                                                  "': No such file or directory");
  }
  if (std::filesystem::file_size(file, ec) > kMaxModelFileBytes)
    Fail(path_for_errors, "model file '" + file.string() + "' is larger than " + std::to_string(kMaxModelFileBytes) +
                              " bytes");
  const Result<std::string> text = ReadTextFile(file);
  if (!text) Fail(path_for_errors, "cannot read file '" + file.string() + "': " + text.error().message);
  const Result<YAML::Node> root = LoadYaml(*text, file.string());
  if (!root) Fail(path_for_errors, root.error().message);
  if (!YamlWithinNodeLimit(*root)) Fail(path_for_errors, "model file '" + file.string() + "': " + YamlNodeLimitError());
  return *root;
}

}  // namespace

// The error gives the kind of node only, never its text: the file could be
// any file the reader can open.
YAML::Node LoadModelFile(const std::filesystem::path& file, const std::string& path) {
  const YAML::Node root = LoadYamlFile(file, path);
  if (!root.IsMap()) {
    const std::string kind = root.IsSequence() ? "a list" : root.IsNull() ? "nothing" : "a scalar";
    Fail(path, "model file '" + file.string() + "' must hold a map, got " + kind);
  }
  return root;
}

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
}  // namespace servobench::server::reader

namespace servobench::server {

controllers::BelievedRotors BelievedRotorsOf(const BelievedModel& model) {
  controllers::BelievedRotors r;
  r.min_thrust_n = model.mixer.min_rotor_thrust_n;
  r.max_thrust_n = RotorMaxThrusts(model.mixer.geometry, model.mixer.max_rotor_thrust_n);
  r.allocation = Allocation(model.mixer.geometry);
  r.thrust_scale = model.mixer.thrust_scale;
  r.thrust_offset_n = model.mixer.thrust_offset_n;
  r.lag_compensation = model.lag_compensation;
  return r;
}

}  // namespace servobench::server
