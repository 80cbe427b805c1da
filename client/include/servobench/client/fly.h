// `servobench fly`: a scenario's remote vehicles (controller type remote),
// flown on a servobench-server by controllers that run here, in lockstep
// over the protocol (server/PROTOCOL.md, "Remote controllers").
//
// FlyRemote submits the scenario, answers every controller_start with a new
// controller per remote vehicle (Reset with the setup the server sent) and
// every observe with one command line (Step of each vehicle's controller),
// and returns the job's result metrics. The server waits for each command,
// so the flight does not depend on how fast this side is; the numbers cross
// the wire exactly (lockstep.h), so a built-in law flown remotely gives the
// metrics of the same law in-process, except what only the controller's own
// diagnostics feed (docs/service.md, "Remote controllers").
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "servobench/common/result.h"
#include "servobench/controllers/controller.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::client {

struct RemoteOptions {
  std::string server;                 // HOST:PORT
  std::string token;                  // the server's token, if it has one
  std::optional<std::uint64_t> seed;  // overrides the scenario's
  bool montecarlo = false;            // kind montecarlo: every trial in turn, a controller_start each
  std::optional<int> trials;          // with montecarlo: overrides the scenario's
  // Progress events of the job: (done, total, unit "ticks" or "trials").
  std::function<void(std::int64_t, std::int64_t, std::string_view)> progress;
  // Polled while waiting; when it turns true the job is cancelled.
  const std::atomic<bool>* interrupt = nullptr;
};

// What a controller is made for: one remote vehicle of one episode.
struct FlyVehicle {
  int index = 0;                       // in the scenario's vehicles
  std::string_view name;
  controllers::CommandLevel level = controllers::CommandLevel::kWrench;  // the scenario's controller.command
  const controllers::ControllerSetup* setup = nullptr;                  // as controller_start sent it
  const server::VehicleSpec* spec = nullptr;  // the vehicle in the episode's scenario (a Monte Carlo trial's own)
  std::int64_t trial = 0;
  std::optional<int> variant;          // Monte Carlo jobs
};
using ControllerFactory =
    std::function<Result<std::unique_ptr<controllers::Controller>>(const FlyVehicle& vehicle)>;

// Controllers of a registered type (built-in or a plugin's): created with
// `params` (checked by the type's validate here) and the vehicle's
// controller options of the scenario (IBVS, MPC, limits: what an in-process
// run of that type would be created with). An Error names the type or the
// params field.
Result<ControllerFactory> RegistryControllerFactory(const std::string& type_name, const controllers::Params& params);

// The scenario's remote vehicles must exist and command at the type's
// level; an Error naming the vehicle otherwise (checked before flying).
Status CheckRemoteVehicles(const server::Scenario& scenario, const std::string& type_name);

// Submits `scenario_text` (self-contained: no file references) and flies
// it. Returns the result's metrics JSON text (the job finished; vehicles
// that failed are part of the result). An Error when the server refused the
// scenario, the job did not finish (failed, cancelled), a controller could
// not be made or reset (the connection is closed then, and the server ends
// the job's remote vehicles with controller_disconnected), or the
// connection broke.
Result<std::string> FlyRemote(const RemoteOptions& server, const std::string& scenario_text,
                              const ControllerFactory& make_controller);

struct FlyCommandOptions {
  std::filesystem::path scenario;
  RemoteOptions remote;
  std::string controller;      // registry type name
  std::string params_yaml;     // --params: a YAML map (empty: none)
  std::filesystem::path json;  // metrics JSON
  bool quiet = false;
};
// Exit codes as `servobench submit`: 0 the job finished, 1 it did not (or
// an output could not be written), 2 bad input, 3 connection problems,
// 130 Ctrl-C (the job was cancelled).
int FlyCommand(const FlyCommandOptions& options);

}  // namespace servobench::client
