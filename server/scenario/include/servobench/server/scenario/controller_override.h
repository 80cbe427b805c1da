// `servobench suite --controller TYPE[:PARAMS]`: one controller flown on
// every scenario of a suite (docs/suite.md). The override works on the
// scenario's YAML text, so the rewritten text is what runs, in-process or
// on a server (which receives it as any submitted scenario).
//
// OverrideController rewrites, for every quadrotor entry of `vehicles`
// (an entry whose `model` is not `kinematic`; a `replicate` entry is one entry):
//   controller.type   = TYPE
//   controller.params = PARAMS, or removed when the choice has none
// and leaves every other controller key as written (ibvs, reference, mpc,
// pid, offset_free, excitation, model, inner_loop, command: they configure
// servobench's own loops and the belief). A vehicle without `controller`
// gets {type: TYPE, params: PARAMS}. Kinematic vehicles follow the IBVS
// twist exactly: no controller type applies to them, they stay as written.
// A Monte Carlo scenario keeps its `montecarlo:` section and loses its
// `variants:` (the controller is the variable of a suite). Whether TYPE is
// registered and PARAMS fit it is the scenario loader's to say, with its
// usual message ("vehicles[0].controller.type: unknown controller type ...").
#pragma once

#include <string>
#include <string_view>

#include "servobench/common/result.h"

namespace servobench::server {

struct ControllerChoice {
  std::string type;    // a controller type name: [a-z][a-z0-9_]*
  std::string params;  // YAML text of a map (a flow map such as {gain: 0.8}); empty: no params
  std::string label;   // as written, e.g. "ibvs_pd:{gain: 0.8}"; names the controller in tables
};

// "TYPE" or "TYPE:PARAMS", split at the first ':'. Errors name the text:
//   'ibvs pd': TYPE must be a controller type name ([a-z0-9_], starting with a letter), got 'ibvs pd'
//   'ibvs_pd:{gain: 0.8': params '{gain: 0.8': YAML syntax error at line 1, column 1: end of map flow not found
//   'ibvs_pd:[1]': params '[1]': expected a YAML map such as {gain: 0.8}, got a list
//   'ibvs_pd:': params '': empty; write TYPE alone or TYPE:{key: value, ...}
[[nodiscard]] Result<ControllerChoice> ParseControllerChoice(std::string_view text);

// The scenario text with the controller replaced (see above); `default_name`
// (when not empty) is written as `name:` into a scenario that has none, as
// LoadScenarioFile names a file by its stem. Re-emitted without comments.
// Text that does not parse as a YAML map comes back unchanged (the scenario
// loader explains it). Errors name the controller and the bad PARAMS:
//   controller ibvs_pd: params '{gain: 0.8': YAML syntax error at line 1, column 1: end of map flow not found
[[nodiscard]] Result<std::string> OverrideController(const std::string& yaml_text, const ControllerChoice& controller,
                                                     const std::string& default_name = {});

// Whether the text is a YAML map with a top-level `montecarlo:` key (a
// scenario flown as a Monte Carlo; after OverrideController it has no `variants:`).
[[nodiscard]] bool HasMonteCarloSection(const std::string& yaml_text);

}  // namespace servobench::server
