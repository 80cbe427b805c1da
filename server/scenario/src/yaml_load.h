// Internal to server/src: YAML::Load with the loaders' error messages.
//
// The scenario loader, the Monte Carlo loader and the model-file reader all
// turn yaml-cpp's exceptions into the same one-line message; yaml-cpp's own
// texts say "bad file" for its depth guard and nothing of a tab in the
// indentation.
#pragma once

#include <string>

#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/yaml.h>

#include "servobench/common/result.h"

namespace servobench::server {

// yaml-cpp's message for a tab in the indentation ("end of sequence not
// found", "illegal map value", ...) does not mention the tab.
inline std::string TabHint(const std::string& text) {
  std::size_t line = 1;
  for (std::size_t i = 0; i < text.size(); ++line) {
    std::size_t j = i;
    while (j < text.size() && (text[j] == ' ' || text[j] == '\t')) ++j;
    if (text.find('\t', i) < j) return " (line " + std::to_string(line) + " is indented with a tab; YAML allows only spaces)";
    const std::size_t nl = text.find('\n', i);
    if (nl == std::string::npos) break;
    i = nl + 1;
  }
  return {};
}

// The document's root, or the Error "YAML syntax error at line L, column C:
// what" ("YAML syntax error in 'FILE' at ..." when `file` is given). Bound
// the tree with YamlWithinNodeLimit before walking it.
inline Result<YAML::Node> LoadYaml(const std::string& text, const std::string& file = "") {
  const std::string where = file.empty() ? std::string(" at line ") : " in '" + file + "' at line ";
  try {
    return YAML::Load(text);
  } catch (const YAML::DeepRecursion& e) {
    return Error("YAML syntax error" + where + std::to_string(e.mark.line + 1) + ", column " +
                 std::to_string(e.mark.column + 1) + ": lists/maps nested deeper than " + std::to_string(e.depth()) +
                 " levels (the YAML reader's limit)");
  } catch (const YAML::ParserException& e) {
    return Error("YAML syntax error" + where + std::to_string(e.mark.line + 1) + ", column " +
                 std::to_string(e.mark.column + 1) + ": " + e.msg + TabHint(text));
  } catch (const YAML::Exception& e) {
    return Error(std::string("YAML error: ") + e.what());
  }
}

}  // namespace servobench::server
