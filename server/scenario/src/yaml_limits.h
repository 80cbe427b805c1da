// Internal to server/src: a bound on what a YAML document expands to.
//
// yaml-cpp keeps an alias as a second reference to its anchor's node, so a
// few hundred bytes of nested aliases ("billion laughs": l1: [*l0, *l0, ...],
// l2: [*l1, *l1, ...]) make a tree of 10^8 nodes for any reader that walks
// it, and Emit() writes every one of them out. The scenario and Monte Carlo
// loaders check this bound right after YAML::Load, before walking anything.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace servobench::server {

// Shipped scenarios hold a few hundred nodes; an explicit list of 5000
// vehicles stays below the bound. The Monte Carlo expansion costs about
// 30 us per node (copy, emit, parse again: measured 3 s in Release for
// 112000 nodes, found by fuzz_scenario), so the bound also bounds the time a
// server's check thread spends on one submit.
inline constexpr std::size_t kMaxYamlNodes = 100'000;

// Whether the tree, counting an alias as a full copy of its anchor, has at
// most `limit` nodes. Iterative and stops at the limit: O(limit) time and
// memory for any input.
inline bool YamlWithinNodeLimit(const YAML::Node& root, std::size_t limit = kMaxYamlNodes) {
  std::vector<YAML::Node> stack{root};
  std::size_t count = 0;
  while (!stack.empty()) {
    const YAML::Node node = stack.back();
    stack.pop_back();
    if (++count > limit) return false;
    if (node.IsSequence()) {
      for (const auto& child : node) stack.push_back(child);
    } else if (node.IsMap()) {
      for (const auto& kv : node) {
        stack.push_back(kv.first);
        stack.push_back(kv.second);
      }
    }
    if (stack.size() > limit) return false;
  }
  return true;
}

inline std::string YamlNodeLimitError(std::size_t limit = kMaxYamlNodes) {
  return "the YAML expands to more than " + std::to_string(limit) +
         " nodes (an alias *name counts as a full copy of its anchor); write the content out or use replicate";
}

}  // namespace servobench::server
