// The field tables of the scenario root, targets, mission, Monte Carlo and
// suite files (schema.h), and the list of all blocks. A vehicle's blocks
// are in schema_vehicle_tables.cc, a controller's in
// schema_controller_tables.cc. Keys are listed in the order the unknown-key
// error lists them; `range` is text for what a struct's Validate() checks,
// `bounds` and `values` are checked by the reader itself.
#include "schema_blocks.h"

namespace servobench::server::schema {

// ------------------------------------------------------------- scenario

const Block& ScenarioRoot() {
  static const Block b{"scenario", {
      {.key = "name", .type = "string", .default_text = "file stem (`scenario` when parsed from text)",
       .meaning = "name in reports"},
      {.key = "description", .type = "string", .default_text = "\"\"", .meaning = "free text"},
      {.key = "seed", .type = "integer", .default_text = "1", .range = "[0, 2^64 - 1]",
       .meaning = "base seed of all noise; `servobench run --seed` overrides"},
      {.key = "threads", .type = "integer", .default_text = "0",
       .meaning = "worker threads for perception + control; 0 = automatic (one per 16 vehicles, at most the number "
                  "of cores). Results do not depend on it",
       .bounds = Bounds::Closed(0, 1024)},
      {.key = "world", .type = "map", .default_text = "see `world`", .meaning = "rates, gravity, ground"},
      {.key = "metrics", .type = "map", .default_text = "see `metrics`", .meaning = "how segments are scored"},
      {.key = "targets", .type = "list", .default_text = "**required**", .range = ">= 1",
       .meaning = "visual targets"},
      {.key = "mission", .type = "list", .default_text = "none", .range = ">= 1 segment",
       .meaning = "default mission of vehicles without their own"},
      {.key = "vehicles", .type = "list", .default_text = "**required**", .range = ">= 1, at most 10000 after "
       "`replicate`", .meaning = "the vehicles"},
  }};
  return b;
}

const Block& World() {
  static const Block b{"world", {
      {.key = "physics_rate_hz", .type = "number", .unit = "Hz", .default_text = "1000",
       .range = "a whole multiple of `control_rate_hz`", .meaning = "physics steps per second",
       .bounds = Bounds::Closed(1.0, 1e6)},
      {.key = "control_rate_hz", .type = "number", .unit = "Hz", .default_text = "100 (the paper's h = 0.01 s)",
       .meaning = "control ticks per second", .bounds = Bounds::Closed(0.1, 1e4)},
      {.key = "gravity_mps2", .type = "number", .unit = "m/s²", .default_text = "9.81", .range = ">= 0",
       .meaning = "magnitude, pointing -z"},
      {.key = "ground", .type = "bool", .default_text = "true",
       .meaning = "a ground plane; touching it crashes a vehicle"},
      {.key = "ground_height_m", .type = "number", .unit = "m", .default_text = "0", .range = "finite",
       .meaning = "height of the ground plane"},
  }};
  return b;
}

const Block& Metrics() {
  static const Block b{"metrics", {
      {.key = "settle_tolerance_px", .type = "number", .unit = "px", .default_text = "2",
       .meaning = "`settle_time_s`: first time after which `feature_rms_px` stays below this to the segment end",
       .bounds = Bounds::Positive()},
      {.key = "steady_state_window_s", .type = "number", .unit = "s", .default_text = "1",
       .meaning = "`steady_state_px` = mean `feature_rms_px` over the last this-many seconds of a segment",
       .bounds = Bounds::Positive()},
      {.key = "converged_px", .type = "number", .unit = "px", .default_text = "2",
       .meaning = "a segment is `converged` when settled and `steady_state_px` is below this",
       .bounds = Bounds::Positive()},
  }};
  return b;
}

const Block& TargetEntry() {
  static const Block b{"targets[i]", {
      {.key = "name", .type = "string", .default_text = "`target<i>`", .range = "unique",
       .meaning = "referenced by `vehicles[].target`"},
      {.key = "type", .type = "enum", .default_text = "`square`", .meaning = "how the points are given",
       .values = {"square", "points"}},
      {.key = "side_m", .type = "number", .unit = "m", .default_text = "**required** for `square`",
       .meaning = "side of the square marker (4 corners)", .bounds = Bounds::Positive()},
      {.key = "points_m", .type = "list of [x, y, z]", .unit = "m", .default_text = "**required** for `points`",
       .range = ">= 4, coplanar, not collinear",
       .meaning = "points in the target frame T; use z = 0 (the plane whose normal is +z_T)"},
      {.key = "position_m", .type = "[3]", .unit = "m", .default_text = "**required**",
       .meaning = "target centre (origin of T) in the world"},
      {.key = "normal_yaw_deg", .type = "number", .unit = "deg", .default_text = "180",
       .meaning = "world yaw of the target normal (+z_T), horizontal; 180 faces -x",
       .bounds = Bounds::Closed(-360.0, 360.0)},
  }};
  return b;
}

const Block& MissionSegment() {
  static const Block b{"mission[i]", {
      {.key = "name", .type = "string", .default_text = "`segment<i>`", .meaning = "name in the metrics"},
      {.key = "duration_s", .type = "number", .unit = "s", .default_text = "**required**",
       .meaning = "how long the goal is held", .bounds = Bounds::Positive()},
      {.key = "goal", .type = "map", .default_text = "all defaults",
       .meaning = "the goal pose (convention above), see `mission[i].goal`"},
  }};
  return b;
}

const Block& Goal() {
  static const Block b{"mission[i].goal", {
      {.key = "distance_m", .type = "number", .unit = "m", .default_text = "1.3", .meaning = "along the target normal",
       .bounds = Bounds::Positive()},
      {.key = "left_m", .type = "number", .unit = "m", .default_text = "0", .meaning = "along the viewer's left (+y_B)"},
      {.key = "up_m", .type = "number", .unit = "m", .default_text = "0", .meaning = "along world z"},
      {.key = "yaw_deg", .type = "number", .unit = "deg", .default_text = "0",
       .meaning = "added to the facing yaw, counter-clockwise seen from above",
       .bounds = Bounds::Closed(-180.0, 180.0)},
  }};
  return b;
}

// ----------------------------------------------------------- Monte Carlo

const Block& MonteCarlo() {
  static const Block b{"montecarlo", {
      {.key = "design", .type = "enum", .default_text = "`random`",
       .meaning = "independent draws, or the Saltelli design for Sobol' indices",
       .values = {"random", "sobol_saltelli"}},
      {.key = "base_samples", .type = "integer", .default_text = "64", .range = "[2, 1e8 / (k + 2)]",
       .meaning = "`sobol_saltelli` only: N base samples, N (k + 2) trials for k sampled fields (`*` expanded); a "
                  "power of two keeps the Sobol' points balanced"},
      {.key = "trials", .type = "integer", .default_text = "100", .range = "[1, 1e8]",
       .meaning = "number of trials (`random` only: `sobol_saltelli` derives it from `base_samples`)"},
      {.key = "base_seed", .type = "integer", .default_text = "the top-level `seed` (else 1)",
       .range = "[0, 2^64 - 1]",
       .meaning = "`random`: trial i uses seed `base_seed + i`; `sobol_saltelli`: the noise seed of a trial of base "
                  "sample s is `base_seed + 2 s` (+ 1 in matrix B), and `base_seed` also scrambles the Sobol' points"},
      {.key = "success_px", .type = "number", .default_text = "`metrics.converged_px` (else 2)", .range = "> 0",
       .meaning = "a trial succeeds when every segment of every vehicle is `converged`; written into every trial as "
                  "`metrics.converged_px`"},
      {.key = "parameters", .type = "list", .default_text = "none",
       .meaning = "randomized fields, see `montecarlo.parameters[i]`"},
  }};
  return b;
}

const Block& McParameter() {
  static const Block b{"montecarlo.parameters[i]", {
      {.key = "path", .type = "string", .default_text = "**required**",
       .meaning = "the field, spelled as the loader's errors spell it: `vehicles[0].body.mass_kg`, "
                  "`vehicles[0].initial.position_m[1]`, `vehicles[*].rotors.thrust_scale`. `[*]` = every element of "
                  "the list, each drawn independently (`vehicles[*].body.inertia_kgm2[*]`: every axis of every "
                  "vehicle). Quote it inside a flow map (`{path: \"vehicles[0].body.mass_kg\", ...}`): `[` is a flow "
                  "indicator"},
      {.key = "distribution", .type = "enum", .default_text = "**required**", .range = "`uniform`, `normal`, `lognormal`",
       .meaning = "how d is drawn"},
      {.key = "relative", .type = "bool", .default_text = "false (`lognormal`: always true)",
       .meaning = "`uniform`, `normal`: false = value = nominal + d (d in the field's unit), true = value = nominal · "
                  "(1 + d) (d a fraction)"},
      {.key = "low", .type = "number", .default_text = "**required** for `uniform`", .range = "<= `high`",
       .meaning = "d ~ U[low, high]"},
      {.key = "high", .type = "number", .default_text = "**required** for `uniform`", .range = ">= `low`",
       .meaning = "d ~ U[low, high]"},
      {.key = "mean", .type = "number", .default_text = "0", .meaning = "`normal`: d ~ N(mean, sigma²)"},
      {.key = "sigma", .type = "number", .default_text = "**required** for `normal`, `lognormal`", .range = ">= 0",
       .meaning = "`normal`: d ~ N(mean, sigma²); `lognormal`: value = nominal · exp(N(mu, sigma²))"},
      {.key = "mu", .type = "number", .default_text = "0",
       .meaning = "`lognormal`: always multiplicative, median nominal · e^mu"},
      {.key = "min", .type = "number", .default_text = "none", .range = "<= `max`", .meaning = "clamp after drawing"},
      {.key = "max", .type = "number", .default_text = "none", .range = ">= `min`", .meaning = "clamp after drawing"},
      {.key = "step", .type = "number", .default_text = "none", .range = "> 0",
       .meaning = "then round to a multiple of `step`: integer fields (`step: 1`), `camera.latency_ms` (a whole number "
                  "of control periods, `step: 10` at 100 Hz)"},
  }};
  return b;
}

const Block& Variant() {
  static const Block b{"variants[i]", {
      {.key = "name", .type = "string", .default_text = "**required**", .range = "unique, `[A-Za-z0-9_.-]+`",
       .meaning = "name in reports"},
      {.key = "description", .type = "string", .default_text = "\"\"", .meaning = "free text"},
      {.key = "vehicles", .type = "list of indices", .default_text = "every vehicle",
       .range = "indices into `vehicles`, no duplicates", .meaning = "the `vehicles` entries it applies to"},
      {.key = "controller", .type = "map", .default_text = "the scenario as written",
       .meaning = "merged into `vehicles[j].controller`: map keys replaced recursively, anything else (scalars, "
                  "lists) replaced whole"},
  }};
  return b;
}

const std::vector<const Block*>& SchemaBlocks() {
  static const std::vector<const Block*> blocks = {
      &ScenarioRoot(), &World(),        &Metrics(),     &TargetEntry(),   &MissionSegment(), &Goal(),
      &VehicleEntry(), &Initial(),      &Body(),        &Rotors(),        &RotorListEntry(), &Camera(),         &Mount(),
      &Render(),       &RenderMarker(), &RenderBackground(), &RenderDetector(),
      &EstimateNoise(), &Controller(),  &Ibvs(),        &AdaptiveGain(),  &Reference(),      &Mpc(),
      &Pid(),          &OffsetFree(),   &Excitation(),  &Model(),         &ModelRotors(),    &ModelLagCompensation(), &ModelCamera(),
      &Replicate(),    &MonteCarlo(),   &McParameter(), &Variant()};
  return blocks;
}

// ----------------------------------------------------------------- suite

const Block& Suite() {
  static const Block b{"suite", {
      {.key = "name", .type = "string", .default_text = "file stem", .meaning = "name in the table"},
      {.key = "description", .type = "string", .default_text = "\"\"", .meaning = "free text"},
      {.key = "controllers", .type = "list", .default_text = "**required**", .range = ">= 1, unique labels",
       .meaning = "each a string `TYPE[:PARAMS]` or a map, see `suite.controllers[i]`"},
      {.key = "scenarios", .type = "list", .default_text = "**required**", .range = ">= 1",
       .meaning = "each a file name (relative to the suite file) or a map, see `suite.scenarios[i]`"},
  }};
  return b;
}

const Block& SuiteController() {
  static const Block b{"suite.controllers[i]", {
      {.key = "type", .type = "string", .default_text = "**required**",
       .meaning = "a controller type of the registry (`servobench controllers`)"},
      {.key = "params", .type = "map", .default_text = "none", .meaning = "the type's params; label `TYPE:{params}`"},
  }};
  return b;
}

const Block& SuiteScenario() {
  static const Block b{"suite.scenarios[i]", {
      {.key = "file", .type = "string", .default_text = "**required**", .meaning = "the scenario file"},
      {.key = "name", .type = "string", .default_text = "the scenario's `name`", .meaning = "the row label"},
      {.key = "trials", .type = "integer", .default_text = "the scenario's `montecarlo.trials`",
       .range = "[1, 10000000]", .meaning = "only for a Monte Carlo scenario: its number of trials"},
  }};
  return b;
}

const std::vector<const Block*>& SuiteBlocks() {
  static const std::vector<const Block*> blocks = {&Suite(), &SuiteController(), &SuiteScenario()};
  return blocks;
}

}  // namespace servobench::server::schema
