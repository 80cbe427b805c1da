// Monte Carlo scenarios: the `montecarlo:` and `variants:` sections of a
// scenario, and the expansion of one trial of one variant into a concrete
// scenario (YAML text that ParseScenario loads). Schema: scenarios/README.md,
// section "Monte Carlo".
//
// A trial is the base scenario with every randomized field replaced by a draw
// and `seed: base_seed + trial`. Every random number of trial i comes from
// base_seed + i: the parameter draws here (std::mt19937_64 seeded with it,
// parameters in file order, '*' expanded in list order) and the scenario's
// noise (the episode derives its streams from `seed`). So trial i can be
// replayed alone, and the draws do not depend on how trials are scheduled.
//
//   uniform   d ~ U[low, high]           value = nominal + d, or nominal (1 + d) if relative
//   normal    d ~ N(mean, sigma^2)       value = nominal + d, or nominal (1 + d) if relative
//   lognormal                            value = nominal exp(N(mu, sigma^2))  (always multiplicative)
//   then: clamp to [min, max] when given, then round to a multiple of `step` when given
//   (integer fields, or latency_ms which must be a whole number of control periods).
//
// Normal deviates come from our own Box-Muller on 53-bit uniforms, not from
// std::normal_distribution, so a trial's values do not depend on the standard
// library's distribution code: each uniform draw consumes exactly one 64-bit
// output, each normal / lognormal draw exactly two.
//
// design: sobol_saltelli replaces the draws by the Saltelli design of
// saltelli_design.h (a digitally shifted Sobol' sequence; base_samples N,
// N (k + 2) trials for k sampled fields): trial t's fields are the
// quantiles of their distributions at the design's unit values (uniform:
// low + (high - low) u; normal / lognormal through InverseStandardNormal),
// then clamped and rounded as above, and its seed is SaltelliSeed (noise
// shared by the A side of a base sample). The trial number alone still
// fixes everything, so any trial replays alone.
//
// Variants are named controller overrides applied on exactly the same trials
// (paired comparison): the sampled values of trial i are the same for every
// variant. The override is merged into `vehicles[j].controller` (map keys
// replaced recursively, anything else replaced whole) before the sampled
// values are written, so a randomized field keeps its draw in every variant.
//
// Limits: a randomized field must be written in the scenario with its nominal
// value (a default that is not written has no path to randomize); '*' ranges
// over the YAML list as written (a `replicate` entry is one element); only
// trial 0 of each variant is validated at parse time, a draw in another trial
// can still be out of range (use min / max).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::server {

enum class Distribution { kUniform, kNormal, kLogNormal };

// How the trials sample the fields: independent draws (random) or the
// Saltelli design for Sobol' indices (sobol_saltelli).
enum class McDesign { kRandom, kSobolSaltelli };
[[nodiscard]] const char* DesignName(McDesign design);  // "random", "sobol_saltelli"


// One randomized field. `path` is the scenario YAML path as the loader prints
// it: "vehicles[0].body.mass_kg", "vehicles[0].initial.position_m[1]",
// "vehicles[*].rotors.thrust_scale" ('*' = every element, each drawn
// independently, in list order).
struct ParameterSpec {
  std::string path;
  Distribution distribution = Distribution::kUniform;
  bool relative = false;  // uniform / normal: value = nominal (1 + draw); lognormal is always multiplicative
  double a = 0.0;         // uniform: low; normal: mean; lognormal: mu
  double b = 0.0;         // uniform: high; normal: sigma; lognormal: sigma
  std::optional<double> min, max;  // clamp after drawing
  std::optional<double> step;      // round to a multiple of step after clamping
};

struct VariantSpec {
  std::string name;             // unique, [A-Za-z0-9_.-]+
  std::string description;
  std::vector<int> vehicles;    // indices into the YAML `vehicles` list; empty = every vehicle
  std::string controller_yaml;  // the `controller` override as YAML text; empty = the scenario as written
};

struct MonteCarloSpec {
  McDesign design = McDesign::kRandom;
  int base_samples = 0;         // sobol_saltelli: N (trials = N (k + 2)); 0 for random
  int trials = 100;             // >= 1; sobol_saltelli: N (k + 2), not written in the file
  std::uint64_t base_seed = 1;  // trial i uses base_seed + i for every random draw
  // A trial succeeds when every segment of every vehicle is `converged`.
  // Written into every trial as metrics.converged_px (default: the
  // scenario's metrics.converged_px, else 2).
  double success_px = 2.0;
  std::vector<ParameterSpec> parameters;
  std::vector<VariantSpec> variants;  // empty: one variant "baseline" (the scenario as written)
  // The concrete fields ('*' resolved) in draw order, k of them: set by
  // ParseMonteCarlo. The Sobol' design and the sensitivity analysis use it.
  std::vector<std::string> sampled_paths;

  // Number of variants ExpandTrial accepts (>= 1) and their names.
  [[nodiscard]] int VariantCount() const;
  [[nodiscard]] std::string VariantName(int variant) const;
};

struct MonteCarloLoad {
  std::optional<MonteCarloSpec> spec;  // set on success (defaults when the scenario has no such sections)
  std::string error;                   // "path.to.field: reason" otherwise
  std::string base_yaml;               // the scenario with `montecarlo:` and `variants:` removed
  bool has_montecarlo = false;         // the scenario had a `montecarlo:` or `variants:` section
};

// Parses the sections strictly (unknown keys are errors naming the path),
// checks every parameter path against the scenario (it must exist and be a
// number; '*' resolved against the list), and validates every variant by
// expanding its trial 0 and running ParseScenario on it (errors name the
// variant). File references are read relative to file_dir, as in
// ParseScenario (refused without it), and base_yaml and the variants hold
// the files' content: the trials parse without file access.
[[nodiscard]] MonteCarloLoad ParseMonteCarlo(const std::string& yaml_text,
                                             const std::optional<std::filesystem::path>& file_dir = std::nullopt);
// Reads a file and parses it; errors are prefixed with the file path. A
// scenario without `name:` gets the file stem written into base_yaml (as
// LoadScenarioFile names it).
[[nodiscard]] MonteCarloLoad LoadMonteCarloFile(const std::filesystem::path& path);

struct SampledValue {
  std::string path;  // concrete path ('*' resolved), e.g. "vehicles[1].rotors.thrust_scale"
  double nominal;
  double value;
};
struct TrialScenario {
  std::string yaml;    // load with ParseScenario
  std::uint64_t seed;  // base_seed + trial
  std::vector<SampledValue> sampled;  // in draw order
};

// The scenario of one trial of one variant (variant in [0, VariantCount())).
// Deterministic: the same (spec, base_yaml, trial, variant) gives the same
// text; the same trial gives the same `sampled` for every variant. An Error
// for a variant or trial out of range or a base_yaml that does not fit the
// spec (ParseMonteCarlo's output always fits).
[[nodiscard]] Result<TrialScenario> ExpandTrial(const MonteCarloSpec& spec, const std::string& base_yaml, int trial,
                                                int variant);

// What a run of `trials` trials per variant costs, printed before it runs:
//   "design random: 100 trials x 5 variants = 500 runs"
//   "design sobol_saltelli: 64 base samples x (k + 2) = 64 x 16 (k = 14 sampled fields): 1024 trials x 5 variants = 5120 runs"
// and, for a Saltelli design cut short, which trials the indices cannot use.
[[nodiscard]] std::string DescribeDesign(const MonteCarloSpec& spec, int trials);

// The sampler, exposed for tests: the uniform in [0, 1) with 53 random bits,
// a standard normal (Box-Muller, two uniforms), and one parameter's value.
[[nodiscard]] double Uniform01(std::mt19937_64& rng);
[[nodiscard]] double StandardNormal(std::mt19937_64& rng);
[[nodiscard]] double DrawParameter(const ParameterSpec& parameter, double nominal, std::mt19937_64& rng);
// The value at probability u in (0, 1) of the parameter's distribution (the
// Saltelli design's sampler), clamped and rounded like DrawParameter.
[[nodiscard]] double ParameterAtQuantile(const ParameterSpec& parameter, double nominal, double u);

}  // namespace servobench::server
