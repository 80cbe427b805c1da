// Internal to server/src: editing a YAML tree and writing it back out, for
// the loaders that rewrite a scenario (the Monte Carlo trial expansion, the
// suite's controller override).
#pragma once

#include <optional>
#include <set>
#include <string>
#include <string_view>

#include <yaml-cpp/yaml.h>

namespace servobench::server::yaml {

// A fresh tree: no node shared with the source, so an anchor/alias pair
// (`&body` / `*body`) becomes two independent copies (a Monte Carlo draw or
// an override written into one does not change the other). force_insert
// keeps duplicate keys for ParseScenario to report. Bound the tree with
// YamlWithinNodeLimit first: the copy writes every alias out.
inline YAML::Node DeepCopy(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Scalar: {
      return YAML::Node(node.Scalar());
    }
    case YAML::NodeType::Sequence: {
      YAML::Node out(YAML::NodeType::Sequence);
      for (const auto& child : node) out.push_back(DeepCopy(child));
      out.SetStyle(node.Style());
      return out;
    }
    case YAML::NodeType::Map: {
      YAML::Node out(YAML::NodeType::Map);
      for (const auto& kv : node) out.force_insert(DeepCopy(kv.first), DeepCopy(kv.second));
      out.SetStyle(node.Style());
      return out;
    }
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined: break;
  }
  return YAML::Node(YAML::NodeType::Null);
}

// The value of a map key without creating it (operator[] on a non-const node would).
inline std::optional<YAML::Node> Find(const YAML::Node& map, std::string_view key) {
  if (!map.IsMap()) return std::nullopt;
  for (const auto& kv : map)
    if (kv.first.IsScalar() && kv.first.Scalar() == key) return kv.second;
  return std::nullopt;
}

// A map without the given top-level keys (a deep copy).
inline YAML::Node WithoutKeys(const YAML::Node& root, const std::set<std::string>& drop) {
  YAML::Node out(YAML::NodeType::Map);
  for (const auto& kv : root)
    if (!(kv.first.IsScalar() && drop.contains(kv.first.Scalar())))
      out.force_insert(DeepCopy(kv.first), DeepCopy(kv.second));
  return out;
}

// The document as YAML text (without the source's comments), ending in a newline.
inline std::string Emit(const YAML::Node& root) {
  YAML::Emitter out;
  out << root;
  return std::string(out.c_str()) + "\n";
}

}  // namespace servobench::server::yaml
