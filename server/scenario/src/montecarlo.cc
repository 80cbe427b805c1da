// Monte Carlo sections and trial expansion (server/montecarlo.h). Works on
// the YAML tree: a trial is the base document with scalars replaced, so every
// field the loader knows keeps its own parsing and range checks.
#include "servobench/server/scenario/montecarlo.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "servobench/server/scenario/inverse_normal.h"
#include "servobench/server/scenario/saltelli_design.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/scenario/text_file.h"
#include "yaml_limits.h"
#include "yaml_load.h"
#include "yaml_reader.h"
#include "yaml_tree.h"

namespace servobench::server {
namespace {

using namespace yaml;  // the one YAML field reader (yaml_reader.h)

// ------------------------------------------------------------ YAML tree

// Map keys of `over` replace those of `base` recursively; anything else
// replaces whole.
void Merge(YAML::Node base, const YAML::Node& over) {
  if (!over.IsMap()) return;
  for (const auto& kv : over) {
    const std::string key = kv.first.Scalar();
    const std::optional<YAML::Node> existing = Find(base, key);
    if (existing && existing->IsMap() && kv.second.IsMap()) {
      Merge(*existing, kv.second);
    } else if (existing) {
      YAML::Node target = *existing;
      target = DeepCopy(kv.second);
    } else {
      base[key] = DeepCopy(kv.second);
    }
  }
}

// ------------------------------------------------------------ paths

// "vehicles[*].initial.position_m[1]" -> key vehicles, index *, key initial, ...
struct Step {
  bool is_index = false;
  std::string key;       // !is_index
  bool wildcard = false; // is_index
  std::size_t index = 0; // is_index && !wildcard
};

std::vector<Step> ParsePath(const std::string& text, const std::string& where) {
  auto bad = [&](const std::string& why) -> void {
    Fail(where, "malformed path '" + text + "': " + why +
                    " (expected keys separated by '.', list indices as [2] or [*], e.g. vehicles[0].body.mass_kg)");
  };
  std::vector<Step> steps;
  std::size_t i = 0;
  if (text.empty()) bad("empty");
  while (i < text.size()) {
    std::size_t j = i;
    while (j < text.size() && text[j] != '.' && text[j] != '[') ++j;
    if (j == i) bad("empty key at character " + std::to_string(i + 1));
    steps.push_back(Step{false, text.substr(i, j - i), false, 0});
    i = j;
    while (i < text.size() && text[i] == '[') {
      const std::size_t close = text.find(']', i);
      if (close == std::string::npos) bad("missing ']'");
      const std::string inside = text.substr(i + 1, close - i - 1);
      Step s;
      s.is_index = true;
      if (inside == "*") {
        s.wildcard = true;
      } else {
        const auto [ptr, ec] = std::from_chars(inside.data(), inside.data() + inside.size(), s.index);
        if (inside.empty() || ec != std::errc() || ptr != inside.data() + inside.size())
          bad("index '" + inside + "' is neither a number nor *");
      }
      steps.push_back(s);
      i = close + 1;
    }
    if (i < text.size()) {
      if (text[i] != '.') bad("unexpected '" + std::string(1, text[i]) + "'");
      ++i;
      if (i == text.size()) bad("ends with '.'");
    }
  }
  return steps;
}

struct Resolved {
  std::string path;  // concrete
  YAML::Node node;   // a number scalar
};

// Every concrete field a path names, in list order. Throws ParseError
// "<where>: ..." naming the first part of the path that does not exist.
void Resolve(const YAML::Node& node, const std::vector<Step>& steps, std::size_t k, const std::string& so_far,
             const std::string& full, const std::string& where, std::vector<Resolved>& out) {
  const auto shown = [](const std::string& p) { return p.empty() ? std::string("the scenario") : p; };
  if (k == steps.size()) {
    if (node.IsSequence())
      Fail(where, "'" + so_far + "' is a list; name one element (" + so_far + "[0]) or every element (" + so_far +
                      "[*])");
    if (!AsNumber(node)) Fail(where, "'" + so_far + "' is not a number, got " + Describe(node));
    out.push_back(Resolved{so_far, node});
    return;
  }
  const Step& s = steps[k];
  if (!s.is_index) {
    if (!node.IsMap()) Fail(where, "'" + full + "' not in the scenario: " + shown(so_far) + " is not a map");
    const std::optional<YAML::Node> child = Find(node, s.key);
    if (!child) {
      Fail(where, "'" + full + "' not in the scenario: " + shown(so_far) + " has no key '" + s.key +
                      "' (a randomized field must be written with its nominal value)");
    }
    Resolve(*child, steps, k + 1, Child(so_far, s.key), full, where, out);
    return;
  }
  if (!node.IsSequence()) Fail(where, "'" + full + "' not in the scenario: " + so_far + " is not a list");
  if (s.wildcard) {
    if (node.size() == 0) Fail(where, "'" + full + "' not in the scenario: " + so_far + " is empty");
    for (std::size_t i = 0; i < node.size(); ++i)
      Resolve(node[i], steps, k + 1, Index(so_far, i), full, where, out);
    return;
  }
  if (s.index >= node.size()) {
    Fail(where, "'" + full + "' not in the scenario: " + so_far + " has " + std::to_string(node.size()) +
                    (node.size() == 1 ? " element" : " elements") + ", no index " + std::to_string(s.index));
  }
  Resolve(node[s.index], steps, k + 1, Index(so_far, s.index), full, where, out);
}

std::vector<Resolved> ResolveAll(const YAML::Node& root, const std::string& path, const std::string& where) {
  std::vector<Resolved> out;
  Resolve(root, ParsePath(path, where), 0, "", path, where, out);
  return out;
}

// ------------------------------------------------------------ sections

bool ValidName(const std::string& name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' ||
           c == '-';
  });
}

ParameterSpec ParseParameter(const YAML::Node& node, const std::string& path, const YAML::Node& scenario) {
  const MapReader m(node, path, schema::McParameter());
  if (!node.IsMap()) Fail(path, "expected a map, got " + Describe(node));
  ParameterSpec p;
  if (!m.Has("path")) Fail(m.Path("path"), "missing required field");
  p.path = ReadString(m.Get("path"), m.Path("path"));
  if (!m.Has("distribution")) Fail(m.Path("distribution"), "missing required field");
  const std::string dist = ReadString(m.Get("distribution"), m.Path("distribution"));
  if (dist == "uniform") {
    p.distribution = Distribution::kUniform;
  } else if (dist == "normal") {
    p.distribution = Distribution::kNormal;
  } else if (dist == "lognormal") {
    p.distribution = Distribution::kLogNormal;
  } else {
    Fail(m.Path("distribution"), "unknown value '" + dist + "'; accepted: uniform, normal, lognormal");
  }
  // Each distribution takes its own parameters; a key of another one is a mistake.
  const std::vector<std::pair<std::string, std::vector<Distribution>>> owners = {
      {"low", {Distribution::kUniform}},
      {"high", {Distribution::kUniform}},
      {"mean", {Distribution::kNormal}},
      {"mu", {Distribution::kLogNormal}},
      {"sigma", {Distribution::kNormal, Distribution::kLogNormal}}};
  for (const auto& [key, allowed] : owners) {
    if (m.Has(key) && std::find(allowed.begin(), allowed.end(), p.distribution) == allowed.end())
      Fail(m.Path(key), "not a parameter of distribution " + dist);
  }
  auto require = [&](std::string_view key) {
    if (!m.Has(key)) Fail(m.Path(key), "missing required field (distribution " + dist + ")");
    return ReadNumber(m.Get(key), m.Path(key));
  };
  switch (p.distribution) {
    case Distribution::kUniform:
      p.a = require("low");
      p.b = require("high");
      if (p.a > p.b)
        Fail(m.Path("high"), "must be >= low = " + NumberText(p.a) + ", got " + NumberText(p.b));
      break;
    case Distribution::kNormal:
      if (m.Has("mean")) p.a = ReadNumber(m.Get("mean"), m.Path("mean"));
      p.b = require("sigma");
      break;
    case Distribution::kLogNormal:
      if (m.Has("mu")) p.a = ReadNumber(m.Get("mu"), m.Path("mu"));
      p.b = require("sigma");
      break;
  }
  if (p.distribution != Distribution::kUniform && p.b < 0.0)
    Fail(m.Path("sigma"), "must be >= 0, got " + NumberText(p.b));
  if (m.Has("relative")) {
    p.relative = ReadBool(m.Get("relative"), m.Path("relative"));
    if (p.distribution == Distribution::kLogNormal && !p.relative)
      Fail(m.Path("relative"), "lognormal is always relative (value = nominal exp(N(mu, sigma))); drop this key");
  }
  if (p.distribution == Distribution::kLogNormal) p.relative = true;
  if (m.Has("min")) p.min = ReadNumber(m.Get("min"), m.Path("min"));
  if (m.Has("max")) p.max = ReadNumber(m.Get("max"), m.Path("max"));
  if (p.min && p.max && *p.min > *p.max)
    Fail(m.Path("max"), "must be >= min = " + NumberText(*p.min) + ", got " + NumberText(*p.max));
  if (m.Has("step")) {
    p.step = ReadNumber(m.Get("step"), m.Path("step"));
    if (!(*p.step > 0.0)) Fail(m.Path("step"), "must be > 0, got " + NumberText(*p.step));
  }
  (void)ResolveAll(scenario, p.path, m.Path("path"));
  return p;
}

VariantSpec ParseVariant(const YAML::Node& node, const std::string& path, std::size_t vehicle_entries) {
  const MapReader m(node, path, schema::Variant());
  if (!node.IsMap()) Fail(path, "expected a map, got " + Describe(node));
  VariantSpec v;
  if (!m.Has("name")) Fail(m.Path("name"), "missing required field");
  v.name = ReadString(m.Get("name"), m.Path("name"));
  if (!ValidName(v.name))
    Fail(m.Path("name"), "must be non-empty and use only letters, digits, '_', '.', '-', got '" + v.name + "'");
  if (m.Has("description")) v.description = ReadString(m.Get("description"), m.Path("description"));
  if (m.Has("vehicles")) {
    const YAML::Node list = m.Get("vehicles");
    if (!list.IsSequence() || list.size() == 0)
      Fail(m.Path("vehicles"), "expected a non-empty list of vehicle indices, got " + Describe(list));
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string p = Index(m.Path("vehicles"), i);
      const std::int64_t index = ReadInteger(list[i], p);
      if (index < 0 || static_cast<std::size_t>(index) >= vehicle_entries)
        Fail(p, "must be in [0, " + std::to_string(vehicle_entries - 1) + "] (an index into vehicles), got " +
                    std::to_string(index));
      if (std::find(v.vehicles.begin(), v.vehicles.end(), static_cast<int>(index)) != v.vehicles.end())
        Fail(p, "duplicate vehicle index " + std::to_string(index));
      v.vehicles.push_back(static_cast<int>(index));
    }
  }
  if (m.Has("controller")) {
    const YAML::Node c = m.Get("controller");
    if (!c.IsMap()) Fail(m.Path("controller"), "expected a map (merged into vehicles[i].controller), got " + Describe(c));
    YAML::Emitter out;
    out << YAML::Flow << DeepCopy(c);
    v.controller_yaml = out.c_str();
  }
  return v;
}

// The Saltelli design's keys: base_samples N (default 64) instead of
// trials, which it derives as N (k + 2).
void ApplySaltelliDesign(const MapReader& m, MonteCarloSpec& spec) {
  const std::int64_t k = static_cast<std::int64_t>(spec.sampled_paths.size());
  if (m.Has("trials")) {
    Fail(m.Path("trials"), "not used with design sobol_saltelli, which runs base_samples (k + 2) trials for k sampled "
                           "fields; set base_samples instead");
  }
  if (k == 0) Fail(m.Path("design"), "sobol_saltelli needs at least one parameter");
  if (k > kSobolMaxDimensions / 2) {
    Fail(m.Path("parameters"), "sobol_saltelli handles at most " + std::to_string(kSobolMaxDimensions / 2) +
                                   " sampled fields ('*' expanded), got " + std::to_string(k));
  }
  std::int64_t n = 64;
  if (m.Has("base_samples")) n = ReadInteger(m.Get("base_samples"), m.Path("base_samples"));
  const std::int64_t max_n = 100'000'000 / (k + 2);
  if (n < 2 || n > max_n) {
    Fail(m.Path("base_samples"), "must be in [2, " + std::to_string(max_n) + "] (base_samples (k + 2) <= 1e8 trials, k = " +
                                     std::to_string(k) + "), got " + std::to_string(n));
  }
  spec.base_samples = static_cast<int>(n);
  spec.trials = static_cast<int>(n * (k + 2));
}

MonteCarloSpec ParseSections(const YAML::Node& root, const YAML::Node& base) {
  MonteCarloSpec spec;
  if (const auto seed = Find(root, "seed")) spec.base_seed = ReadUnsigned(*seed, "seed");
  if (const auto metrics = Find(root, "metrics"))
    if (const auto px = Find(*metrics, "converged_px"))
      if (const auto value = AsNumber(*px)) spec.success_px = *value;

  if (const auto section = Find(root, "montecarlo")) {
    const MapReader m(*section, "montecarlo", schema::MonteCarlo());
    m.EnumValue("design", spec.design, {{"random", McDesign::kRandom}, {"sobol_saltelli", McDesign::kSobolSaltelli}});
    if (m.Has("base_samples") && spec.design != McDesign::kSobolSaltelli)
      Fail(m.Path("base_samples"), "only with design: sobol_saltelli");
    if (m.Has("trials")) {
      const std::int64_t trials = ReadInteger(m.Get("trials"), m.Path("trials"));
      if (trials < 1 || trials > 100'000'000)
        Fail(m.Path("trials"), "must be in [1, 100000000], got " + std::to_string(trials));
      spec.trials = static_cast<int>(trials);
    }
    if (m.Has("base_seed")) spec.base_seed = ReadUnsigned(m.Get("base_seed"), m.Path("base_seed"));
    if (m.Has("success_px")) {
      spec.success_px = ReadNumber(m.Get("success_px"), m.Path("success_px"));
      if (!(spec.success_px > 0.0)) Fail(m.Path("success_px"), "must be > 0, got " + NumberText(spec.success_px));
    }
    if (m.Has("parameters")) {
      const YAML::Node list = m.Get("parameters");
      if (!list.IsSequence()) Fail(m.Path("parameters"), "expected a list of parameters, got " + Describe(list));
      for (std::size_t i = 0; i < list.size(); ++i)
        spec.parameters.push_back(ParseParameter(list[i], Index(m.Path("parameters"), i), base));
    }
    for (const ParameterSpec& p : spec.parameters)
      for (const Resolved& r : ResolveAll(base, p.path, p.path)) spec.sampled_paths.push_back(r.path);
    if (spec.design == McDesign::kSobolSaltelli) ApplySaltelliDesign(m, spec);
  }
  if (const auto section = Find(root, "variants")) {
    if (!section->IsSequence() || section->size() == 0)
      Fail("variants", "expected a non-empty list of variants, got " + Describe(*section));
    // Each variant's trial 0 is expanded and loaded here (and each trial of
    // each variant runs later): a bound keeps one submit from costing minutes.
    constexpr std::size_t kMaxVariants = 100;
    if (section->size() > kMaxVariants)
      Fail("variants", "at most " + std::to_string(kMaxVariants) + " variants, got " + std::to_string(section->size()));
    const std::optional<YAML::Node> vehicles = Find(base, "vehicles");
    const std::size_t entries = vehicles && vehicles->IsSequence() ? vehicles->size() : 0;
    if (entries == 0) Fail("vehicles", "missing required field (variants override vehicles[i].controller)");
    std::set<std::string> names;
    for (std::size_t i = 0; i < section->size(); ++i) {
      const std::string p = Index("variants", i);
      VariantSpec v = ParseVariant((*section)[i], p, entries);
      if (!names.insert(v.name).second) Fail(p + ".name", "duplicate variant name '" + v.name + "'");
      spec.variants.push_back(std::move(v));
    }
  }
  return spec;
}

// Writes every sampled value at its concrete path.
void WriteSamples(const YAML::Node& root, const std::vector<SampledValue>& sampled) {
  for (const SampledValue& s : sampled) {
    std::vector<Resolved> at = ResolveAll(root, s.path, "sample");
    YAML::Node node = at.front().node;
    node = NumberText(s.value);
  }
}

}  // namespace

int MonteCarloSpec::VariantCount() const { return variants.empty() ? 1 : static_cast<int>(variants.size()); }

std::string MonteCarloSpec::VariantName(int variant) const {
  if (variant < 0 || variant >= VariantCount())
    throw std::invalid_argument("variant " + std::to_string(variant) + " out of range");
  return variants.empty() ? std::string("baseline") : variants[static_cast<std::size_t>(variant)].name;
}

double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

double StandardNormal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]: log is finite
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

const char* DesignName(McDesign design) {
  return design == McDesign::kSobolSaltelli ? "sobol_saltelli" : "random";
}

namespace {

// The value from the standardized draw s (uniform: in [0, 1); normal and
// lognormal: a standard normal deviate), clamped and rounded.
double ValueOfDraw(const ParameterSpec& p, double nominal, double s) {
  double value = nominal;
  switch (p.distribution) {
    case Distribution::kUniform: {
      const double d = p.a + (p.b - p.a) * s;
      value = p.relative ? nominal * (1.0 + d) : nominal + d;
      break;
    }
    case Distribution::kNormal: {
      const double d = p.a + p.b * s;
      value = p.relative ? nominal * (1.0 + d) : nominal + d;
      break;
    }
    case Distribution::kLogNormal: value = nominal * std::exp(p.a + p.b * s); break;
  }
  if (p.min) value = std::max(value, *p.min);
  if (p.max) value = std::min(value, *p.max);
  if (p.step) value = std::round(value / *p.step) * *p.step;
  return value;
}

}  // namespace

double DrawParameter(const ParameterSpec& p, double nominal, std::mt19937_64& rng) {
  return ValueOfDraw(p, nominal, p.distribution == Distribution::kUniform ? Uniform01(rng) : StandardNormal(rng));
}

double ParameterAtQuantile(const ParameterSpec& p, double nominal, double u) {
  return ValueOfDraw(p, nominal, p.distribution == Distribution::kUniform ? u : InverseStandardNormal(u));
}

std::string DescribeDesign(const MonteCarloSpec& spec, int trials) {
  const long long variants = spec.VariantCount();
  const std::string tail = " trials x " + std::to_string(variants) + (variants == 1 ? " variant" : " variants") +
                           " = " + std::to_string(static_cast<long long>(trials) * variants) + " runs";
  if (spec.design == McDesign::kRandom) return "design random: " + std::to_string(trials) + tail;
  const long long k = static_cast<long long>(spec.sampled_paths.size());
  const long long per = k + 2;
  std::string text = "design sobol_saltelli: " + std::to_string(trials / per) + " base samples x (k + 2) = " +
                     std::to_string(trials / per) + " x " + std::to_string(per) + " (k = " + std::to_string(k) +
                     " sampled fields): " + std::to_string(trials) + tail;
  if (trials % per != 0)
    text += "; the last " + std::to_string(trials % per) + " trials complete no base sample and do not enter the indices";
  return text;
}

namespace {

// The sampled fields of one trial, in draw order, on the base nominals.
Result<std::vector<SampledValue>> DrawFields(const MonteCarloSpec& spec, const YAML::Node& root, int trial) {
  std::vector<SampledValue> sampled;
  if (spec.design == McDesign::kRandom) {
    std::mt19937_64 rng(spec.base_seed + static_cast<std::uint64_t>(trial));
    for (const ParameterSpec& p : spec.parameters) {
      for (const Resolved& r : ResolveAll(root, p.path, p.path)) {
        const double nominal = *AsNumber(r.node);
        sampled.push_back(SampledValue{r.path, nominal, DrawParameter(p, nominal, rng)});
      }
    }
    return sampled;
  }
  std::vector<std::pair<const ParameterSpec*, Resolved>> fields;
  for (const ParameterSpec& p : spec.parameters)
    for (Resolved& r : ResolveAll(root, p.path, p.path)) fields.emplace_back(&p, std::move(r));
  Result<SaltelliDesign> design = SaltelliDesign::Create(static_cast<int>(fields.size()), spec.base_seed);
  if (!design) return design.error();
  const std::vector<double> u = design->UnitPoint(trial);
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const double nominal = *AsNumber(fields[i].second.node);
    sampled.push_back(SampledValue{fields[i].second.path, nominal, ParameterAtQuantile(*fields[i].first, nominal, u[i])});
  }
  return sampled;
}

// k: the number of sampled fields.
std::uint64_t TrialSeed(const MonteCarloSpec& spec, int trial, std::size_t k) {
  if (spec.design == McDesign::kRandom) return spec.base_seed + static_cast<std::uint64_t>(trial);
  return SaltelliSeed(spec.base_seed, trial, static_cast<int>(k));
}

}  // namespace

Result<TrialScenario> ExpandTrial(const MonteCarloSpec& spec, const std::string& base_yaml, int trial, int variant) {
  if (trial < 0) return Error("trial must be >= 0, got " + std::to_string(trial));
  if (variant < 0 || variant >= spec.VariantCount())
    return Error("variant must be in [0, " + std::to_string(spec.VariantCount() - 1) + "], got " +
                 std::to_string(variant));
  try {
    YAML::Node root = DeepCopy(YAML::Load(base_yaml));
    if (!root.IsMap()) return Error("base scenario is not a YAML map");
    TrialScenario out;
    // Draws in a fixed order, on the base (variant-independent) nominals.
    Result<std::vector<SampledValue>> sampled = DrawFields(spec, root, trial);
    if (!sampled) return sampled.error();
    out.sampled = std::move(sampled).value();
    out.seed = TrialSeed(spec, trial, out.sampled.size());

    if (!spec.variants.empty()) {
      const VariantSpec& v = spec.variants[static_cast<std::size_t>(variant)];
      if (!v.controller_yaml.empty()) {
        const YAML::Node over = YAML::Load(v.controller_yaml);
        YAML::Node vehicles = root["vehicles"];
        for (std::size_t i = 0; i < vehicles.size(); ++i) {
          if (!v.vehicles.empty() &&
              std::find(v.vehicles.begin(), v.vehicles.end(), static_cast<int>(i)) == v.vehicles.end())
            continue;
          YAML::Node vehicle = vehicles[i];
          if (!vehicle.IsMap()) continue;  // ParseScenario reports it
          const std::optional<YAML::Node> controller = Find(vehicle, "controller");
          if (controller && controller->IsMap()) {
            Merge(*controller, over);
          } else {
            vehicle["controller"] = DeepCopy(over);
          }
        }
      }
    }
    WriteSamples(root, out.sampled);
    root["seed"] = std::to_string(out.seed);
    YAML::Node metrics = root["metrics"];
    if (!metrics.IsMap()) {
      root["metrics"] = YAML::Node(YAML::NodeType::Map);
      metrics = root["metrics"];
    }
    metrics["converged_px"] = NumberText(spec.success_px);
    out.yaml = Emit(root);
    return out;
  } catch (const ParseError& e) {
    return Error(std::string("base scenario does not fit the Monte Carlo spec: ") + e.what());
  } catch (const YAML::Exception& e) {
    return Error(std::string("base scenario: YAML error: ") + e.what());
  }
}

namespace {

// default_name: the file stem, written as `name:` when the scenario has none,
// so that trials keep the name LoadScenarioFile would have given.
MonteCarloLoad ParseImpl(const std::string& yaml_text, const std::optional<std::filesystem::path>& file_dir,
                         const std::string& default_name) {
  MonteCarloLoad load;
  const Result<YAML::Node> loaded = LoadYaml(yaml_text);
  if (!loaded) {
    load.error = loaded.error().message;
    return load;
  }
  const YAML::Node root = *loaded;
  if (!YamlWithinNodeLimit(root)) {  // before Emit() writes every alias out
    load.error = YamlNodeLimitError();
    return load;
  }
  if (!root.IsMap()) {
    load.error = "a scenario must be a YAML map, got " + Describe(root);
    return load;
  }
  try {
    load.has_montecarlo = Find(root, "montecarlo").has_value() || Find(root, "variants").has_value();
    YAML::Node base = WithoutKeys(root, {"montecarlo", "variants"});
    const bool add_name = !default_name.empty() && !Find(root, "name");
    if (add_name) base["name"] = default_name;
    // Without the sections the text stays as written (comments and all).
    load.base_yaml = load.has_montecarlo || add_name ? Emit(base) : yaml_text;
    MonteCarloSpec spec = ParseSections(root, base);
    for (int v = 0; v < spec.VariantCount(); ++v) {
      const Result<TrialScenario> t = ExpandTrial(spec, load.base_yaml, 0, v);
      if (!t) Fail("", t.error().message);
      const ScenarioLoad s = ParseScenario(t->yaml, file_dir);
      if (!s.scenario) {
        const std::string who = spec.variants.empty()
                                    ? std::string("trial 0")
                                    : Index("variants", static_cast<std::size_t>(v)) + " '" + spec.VariantName(v) +
                                          "', trial 0";
        Fail("", who + ": " + s.error);
      }
    }
    load.spec = std::move(spec);
  } catch (const ParseError& e) {
    load.error = e.what();
  } catch (const YAML::Exception& e) {
    load.error = std::string("YAML error: ") + e.what();
  }
  if (!load.error.empty()) load.base_yaml.clear();
  return load;
}

// Parses with file access (so that an error inside a model file names the
// file), then again with the files' content inlined: the trials are expanded
// and parsed later, perhaps by a server, where no file may be read.
MonteCarloLoad ParseWithFiles(const std::string& yaml_text, const std::optional<std::filesystem::path>& file_dir,
                              const std::string& default_name) {
  MonteCarloLoad load = ParseImpl(yaml_text, file_dir, default_name);
  if (!load.spec || !file_dir) return load;
  const InlinedScenario inlined = InlineFileReferences(yaml_text, *file_dir);
  if (!inlined.yaml) {
    MonteCarloLoad failed;
    failed.error = inlined.error;
    return failed;
  }
  if (inlined.files == 0) return load;
  return ParseImpl(*inlined.yaml, std::nullopt, default_name);
}

}  // namespace

MonteCarloLoad ParseMonteCarlo(const std::string& yaml_text, const std::optional<std::filesystem::path>& file_dir) {
  return ParseWithFiles(yaml_text, file_dir, "");
}

MonteCarloLoad LoadMonteCarloFile(const std::filesystem::path& path) {
  const Result<std::string> text = ReadTextFile(path);
  if (!text) {
    MonteCarloLoad load;
    load.error = path.string() + ": cannot read file: " + text.error().message;
    return load;
  }
  MonteCarloLoad load = ParseWithFiles(*text, path.parent_path(), path.stem().string());
  if (!load.spec) load.error = path.string() + ": " + load.error;
  return load;
}

}  // namespace servobench::server
