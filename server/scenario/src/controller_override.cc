// The suite's controller override (controller_override.h), on the YAML tree.
#include "servobench/server/scenario/controller_override.h"

#include <yaml-cpp/yaml.h>

#include <optional>

#include "yaml_limits.h"
#include "yaml_load.h"
#include "yaml_reader.h"
#include "yaml_tree.h"

namespace servobench::server {
namespace {

using namespace yaml;  // yaml_reader.h, yaml_tree.h

bool IsTypeName(std::string_view name) {
  if (name.empty() || name.front() < 'a' || name.front() > 'z') return false;
  for (const char c : name) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) return false;
  }
  return true;
}

// PARAMS as a YAML map node; the error names the text ("params '...': reason").
Result<YAML::Node> ParamsNode(const std::string& params) {
  const std::string named = "params '" + params + "': ";
  if (params.find_first_not_of(" \t\r\n") == std::string::npos)
    return Error(named + "empty; write TYPE alone or TYPE:{key: value, ...}");
  const Result<YAML::Node> node = LoadYaml(params);
  if (!node) return Error(named + node.error().message);
  if (!YamlWithinNodeLimit(*node)) return Error(named + YamlNodeLimitError());
  if (!node->IsMap()) return Error(named + "expected a YAML map such as {gain: 0.8}, got " + Describe(*node));
  return DeepCopy(*node);
}

bool IsKinematic(const YAML::Node& vehicle) {
  const std::optional<YAML::Node> model = Find(vehicle, "model");
  return model && model->IsScalar() && model->Scalar() == "kinematic";
}

// Sets `key` of a map node in place (keeping its position when present).
void Set(YAML::Node map, const std::string& key, const YAML::Node& value) {
  if (std::optional<YAML::Node> existing = Find(map, key)) {
    YAML::Node target = *existing;
    target = value;
  } else {
    map[key] = value;
  }
}

}  // namespace

Result<ControllerChoice> ParseControllerChoice(std::string_view text) {
  ControllerChoice choice;
  choice.label = std::string(text);
  const std::size_t colon = text.find(':');
  choice.type = std::string(text.substr(0, colon));
  const std::string named = "'" + choice.label + "': ";
  if (!IsTypeName(choice.type))
    return Error(named + "TYPE must be a controller type name ([a-z0-9_], starting with a letter), got '" +
                 choice.type + "'");
  if (colon != std::string_view::npos) {
    choice.params = std::string(text.substr(colon + 1));
    const Result<YAML::Node> params = ParamsNode(choice.params);
    if (!params) return Error(named + params.error().message);
  }
  return choice;
}

Result<std::string> OverrideController(const std::string& yaml_text, const ControllerChoice& controller,
                                       const std::string& default_name) {
  const std::string who = "controller " + (controller.label.empty() ? controller.type : controller.label) + ": ";
  if (!IsTypeName(controller.type))
    return Error(who + "TYPE must be a controller type name ([a-z0-9_], starting with a letter), got '" +
                 controller.type + "'");
  std::optional<YAML::Node> params;
  if (!controller.params.empty()) {
    Result<YAML::Node> node = ParamsNode(controller.params);
    if (!node) return Error(who + node.error().message);
    params = std::move(node).value();
  }
  const Result<YAML::Node> loaded = LoadYaml(yaml_text);
  // Not a scenario at all: the loader's message says why.
  if (!loaded || !YamlWithinNodeLimit(*loaded) || !loaded->IsMap()) return yaml_text;
  try {
    YAML::Node root = WithoutKeys(*loaded, {"variants"});
    if (!default_name.empty() && !Find(root, "name")) root["name"] = default_name;
    const std::optional<YAML::Node> vehicles = Find(root, "vehicles");
    if (vehicles && vehicles->IsSequence()) {
      for (std::size_t i = 0; i < vehicles->size(); ++i) {
        YAML::Node vehicle = (*vehicles)[i];
        if (!vehicle.IsMap() || IsKinematic(vehicle)) continue;  // the loader reports a non-map
        std::optional<YAML::Node> section = Find(vehicle, "controller");
        if (!section || section->IsNull()) {
          YAML::Node fresh(YAML::NodeType::Map);
          Set(vehicle, "controller", fresh);
          section = Find(vehicle, "controller");
        }
        if (!section->IsMap()) continue;  // e.g. a scalar: the loader reports "expected a map"
        YAML::Node c = *section;
        Set(c, "type", YAML::Node(controller.type));
        while (Find(c, "params") && c.remove("params")) {
        }
        if (params) c["params"] = DeepCopy(*params);
      }
    }
    return Emit(root);
  } catch (const YAML::Exception& e) {
    return Error(who + "cannot rewrite the scenario: " + e.what());
  }
}

bool HasMonteCarloSection(const std::string& yaml_text) {
  const Result<YAML::Node> root = LoadYaml(yaml_text);
  return root && root->IsMap() && Find(*root, "montecarlo").has_value();
}

}  // namespace servobench::server
