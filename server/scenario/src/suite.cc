// Suite files (suite.h), read with the scenario loader's field reader.
#include "servobench/server/scenario/suite.h"

#include <yaml-cpp/yaml.h>

#include <set>

#include "servobench/server/scenario/text_file.h"
#include "yaml_limits.h"
#include "yaml_load.h"
#include "yaml_reader.h"
#include "yaml_tree.h"

namespace servobench::server {
namespace {

using namespace yaml;  // yaml_reader.h, yaml_tree.h

constexpr int kMaxTrials = 10'000'000;  // as `servobench mc --trials`

ControllerChoice ReadController(const YAML::Node& node, const std::string& path) {
  std::string text;
  if (node.IsScalar()) {
    text = node.Scalar();
  } else if (node.IsMap()) {
    const MapReader m(node, path, schema::SuiteController());
    m.String("type", text);
    if (!m.Has("type")) Fail(m.Path("type"), "missing required field");
    if (m.Has("params")) {
      YAML::Emitter out;
      out << YAML::Flow << DeepCopy(m.Get("params"));
      text += std::string(":") + out.c_str();
    }
  } else {
    Fail(path, "expected TYPE, \"TYPE:{params}\" or {type: TYPE, params: {...}}, got " + Describe(node));
  }
  Result<ControllerChoice> choice = ParseControllerChoice(text);
  if (!choice) Fail(path, choice.error().message);
  return std::move(choice).value();
}

SuiteScenario ReadScenario(const YAML::Node& node, const std::string& path, const std::filesystem::path& base_dir) {
  SuiteScenario s;
  std::string file;
  if (node.IsScalar()) {
    file = node.Scalar();
  } else if (node.IsMap()) {
    const MapReader m(node, path, schema::SuiteScenario());
    m.String("file", file);
    if (!m.Has("file")) Fail(m.Path("file"), "missing required field");
    m.String("name", s.name);
    int trials = 0;
    if (m.Integer("trials", trials)) {
      if (trials < 1 || trials > kMaxTrials)
        Fail(m.Path("trials"), "must be in [1, " + std::to_string(kMaxTrials) + "], got " + std::to_string(trials));
      s.trials = trials;
    }
  } else {
    Fail(path, "expected a scenario file or {file: FILE, name: NAME, trials: N}, got " + Describe(node));
  }
  if (file.empty()) Fail(node.IsMap() ? Child(path, "file") : path, "expected a file name, got ''");
  const std::filesystem::path p(file);
  s.file = p.is_absolute() ? p : (base_dir / p).lexically_normal();
  return s;
}

}  // namespace

Result<Suite> ParseSuite(const std::string& yaml_text, const std::filesystem::path& base_dir,
                         const std::string& default_name) {
  const Result<YAML::Node> root = LoadYaml(yaml_text);
  if (!root) return root.error();
  if (!YamlWithinNodeLimit(*root)) return Error(YamlNodeLimitError());
  try {
    if (!root->IsMap()) Fail("", "a suite must be a YAML map, got " + Describe(*root));
    const MapReader m(*root, "", schema::Suite());
    Suite suite;
    suite.name = default_name;
    m.String("name", suite.name);
    m.String("description", suite.description);
    const YAML::Node controllers = m.Require("controllers");
    if (!controllers.IsSequence()) Fail("controllers", "expected a list of controllers, got " + Describe(controllers));
    if (controllers.size() == 0) Fail("controllers", "must have at least 1 controller, got 0");
    std::set<std::string> labels;
    for (std::size_t i = 0; i < controllers.size(); ++i) {
      const std::string path = Index("controllers", i);
      ControllerChoice c = ReadController(controllers[i], path);
      if (!labels.insert(c.label).second) Fail(path, "duplicate controller '" + c.label + "'");
      suite.controllers.push_back(std::move(c));
    }
    const YAML::Node scenarios = m.Require("scenarios");
    if (!scenarios.IsSequence()) Fail("scenarios", "expected a list of scenario files, got " + Describe(scenarios));
    if (scenarios.size() == 0) Fail("scenarios", "must have at least 1 scenario, got 0");
    for (std::size_t i = 0; i < scenarios.size(); ++i)
      suite.scenarios.push_back(ReadScenario(scenarios[i], Index("scenarios", i), base_dir));
    return suite;
  } catch (const ParseError& e) {
    return Error(e.what());
  } catch (const YAML::Exception& e) {
    return Error(std::string("YAML error: ") + e.what());
  }
}

Result<Suite> LoadSuiteFile(const std::filesystem::path& path) {
  const Result<std::string> text = ReadTextFile(path);
  if (!text) return Error(path.string() + ": cannot read file: " + text.error().message);
  Result<Suite> suite = ParseSuite(*text, path.parent_path(), path.stem().string());
  if (!suite) return Error(path.string() + ": " + suite.error().message);
  return suite;
}

}  // namespace servobench::server
