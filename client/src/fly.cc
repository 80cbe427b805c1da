#include "servobench/client/fly.h"

#include <unistd.h>

#include <cstdio>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "console.h"
#include "remote_internal.h"
#include "servobench/client/remote.h"
#include "servobench/server/lockstep/lockstep.h"
#include "servobench/server/scenario/montecarlo.h"

namespace servobench::client {
namespace {

using nlohmann::json;
namespace ctl = servobench::controllers;
namespace lockstep = servobench::server::lockstep;

// Error codes of FlyRemote: the exit codes of `servobench fly`.
enum class FlyFailure { kNotFinished = 1, kBadInput = 2, kConnection = 3, kInterrupted = 130 };

std::string VehicleLabel(int index, std::string_view name) {
  return "vehicles[" + std::to_string(index) + "] (" + std::string(name) + ")";
}

// The scenario as the server sees it, to make each episode's controllers
// from: the run's scenario, or the Monte Carlo spec whose trials expand to it.
class LocalScenario {
 public:
  static Result<LocalScenario> Parse(const std::string& text, bool montecarlo) {
    LocalScenario out;
    if (montecarlo) {
      server::MonteCarloLoad load = server::ParseMonteCarlo(text);
      if (!load.spec) return Error("scenario: " + load.error, FlyFailure::kBadInput);
      out.montecarlo_ = std::move(load.spec);
      out.base_yaml_ = std::move(load.base_yaml);
    } else {
      server::ScenarioLoad load = server::ParseScenario(text);
      if (!load.scenario) return Error("scenario: " + load.error, FlyFailure::kBadInput);
      out.scenario_ = std::move(load.scenario);
    }
    return out;
  }
  // The scenario of an episode: a run's, or trial (trial, variant)'s.
  Result<const server::Scenario*> ForEpisode(std::int64_t trial, std::optional<int> variant) {
    if (!montecarlo_) return &*scenario_;
    const Result<server::TrialScenario> expanded =
        server::ExpandTrial(*montecarlo_, base_yaml_, static_cast<int>(trial), variant.value_or(0));
    if (!expanded) {
      return Error("controller_start: trial " + std::to_string(trial) + ": " + expanded.error().message,
                   FlyFailure::kNotFinished);
    }
    server::ScenarioLoad load = server::ParseScenario(expanded->yaml);
    if (!load.scenario) return Error("trial " + std::to_string(trial) + ": " + load.error, FlyFailure::kNotFinished);
    scenario_ = std::move(load.scenario);
    return &*scenario_;
  }

 private:
  std::optional<server::Scenario> scenario_;
  std::optional<server::MonteCarloSpec> montecarlo_;
  std::string base_yaml_;
};

// The controllers of the current episode, by scenario index.
struct Episode {
  lockstep::ControllerStart start;
  std::vector<std::unique_ptr<ctl::Controller>> controllers;   // by scenario index (null: not remote)
  std::vector<ctl::CommandLevel> levels;                      // by scenario index
  std::vector<std::string> names;                              // by scenario index
};

Status StartEpisode(const json& message, LocalScenario& local, const ControllerFactory& make_controller,
                    Episode& episode, lockstep::ObserveReader& reader) {
  Result<lockstep::ControllerStart> start = lockstep::ReadControllerStart(message);
  if (!start) return Error("the server sent a bad controller_start: " + start.error().message, FlyFailure::kConnection);
  episode.start = std::move(start).value();
  Result<const server::Scenario*> scenario = local.ForEpisode(episode.start.trial, episode.start.variant);
  if (!scenario) return scenario.error();
  const std::vector<server::VehicleSpec>& specs = (*scenario)->vehicles;
  episode.controllers.clear();
  episode.controllers.resize(specs.size());
  episode.levels.assign(specs.size(), ctl::CommandLevel::kWrench);
  episode.names.assign(specs.size(), std::string());
  for (const auto& v : episode.start.vehicles) {
    if (v.index < 0 || static_cast<std::size_t>(v.index) >= specs.size()) {
      return Error("controller_start names vehicle " + std::to_string(v.index) + ", the scenario has " +
                       std::to_string(specs.size()),
                   FlyFailure::kConnection);
    }
    const FlyVehicle vehicle{v.index, v.name, v.level, &v.setup, &specs[static_cast<std::size_t>(v.index)],
                             episode.start.trial, episode.start.variant};
    Result<std::unique_ptr<ctl::Controller>> controller = make_controller(vehicle);
    if (!controller) {
      return Error(VehicleLabel(v.index, v.name) + ": cannot create the controller: " + controller.error().message,
                   FlyFailure::kNotFinished);
    }
    if (!*controller) return Error(VehicleLabel(v.index, v.name) + ": the factory made no controller", FlyFailure::kNotFinished);
    if (Status reset = (*controller)->Reset(v.setup); !reset) {
      return Error(VehicleLabel(v.index, v.name) + ": Reset: " + reset.error().message, FlyFailure::kNotFinished);
    }
    episode.controllers[static_cast<std::size_t>(v.index)] = std::move(controller).value();
    episode.levels[static_cast<std::size_t>(v.index)] = v.level;
    episode.names[static_cast<std::size_t>(v.index)] = v.name;
  }
  reader.SetLevels(episode.start);
  return {};
}

// One observe (decoded into `reader`): every vehicle's Step, one command line back.
Status AnswerObserve(Episode& episode, lockstep::ObserveReader& reader, std::vector<ctl::Command>& commands,
                     std::string& line, RemoteConnection& connection) {
  commands.resize(reader.size());
  for (std::size_t i = 0; i < reader.size(); ++i) {
    const int index = reader.index(i);
    if (index < 0 || static_cast<std::size_t>(index) >= episode.controllers.size() ||
        !episode.controllers[static_cast<std::size_t>(index)]) {
      return Error("observe names vehicle " + std::to_string(index) + ", which controller_start did not",
                   FlyFailure::kConnection);
    }
    const std::size_t k = static_cast<std::size_t>(index);
    const ctl::Command& command = episode.controllers[k]->Step(reader.observation(i));
    if (command.level != episode.levels[k]) {
      return Error(VehicleLabel(index, episode.names[k]) + ": the controller commanded " +
                       std::string(ctl::ToString(command.level)) + ", the scenario's controller.command is " +
                       std::string(ctl::ToString(episode.levels[k])),
                   FlyFailure::kNotFinished);
    }
    commands[i] = command;
  }
  line.clear();
  lockstep::AppendCommand(line, json(reader.tick()), episode.start.job_id, reader.trial(), reader.tick(), commands);
  if (Status sent = connection.SendLine(line); !sent) return Error(sent.error().message, FlyFailure::kConnection);
  return {};
}

json SubmitRequest(const RemoteOptions& options, const std::string& scenario_text) {
  json opts = {{"controller", "submitter"}};
  if (options.seed) opts["seed"] = *options.seed;
  if (options.montecarlo && options.trials) opts["trials"] = *options.trials;
  return {{"type", "submit"},
          {"id", "submit"},
          {"kind", options.montecarlo ? "montecarlo" : "run"},
          {"scenario", scenario_text},
          {"options", opts}};
}

std::string ReplyError(const json& reply) {
  return reply.value("message", std::string("?")) + " (" + reply.value("code", std::string("?")) + ")";
}

}  // namespace

Result<ControllerFactory> RegistryControllerFactory(const std::string& type_name, const ctl::Params& params) {
  const ctl::ControllerType* type = ctl::ControllerRegistry::Global().Find(type_name);
  if (type == nullptr) {
    std::string names;
    for (const std::string& n : ctl::ControllerRegistry::Global().Names()) names += (names.empty() ? "" : ", ") + n;
    return Error("--controller: unknown controller type '" + type_name + "'; registered: " + names);
  }
  if (type->validate) {
    if (Status ok = type->validate(params); !ok) return Error("--params: " + ok.error().message);
  } else if (!params.is_null()) {
    return Error("--params: controller type " + type_name + " takes no params");
  }
  return ControllerFactory([type = *type, params](const FlyVehicle& v) -> Result<std::unique_ptr<ctl::Controller>> {
    if (v.spec == nullptr) return Error("no scenario vehicle to take the controller options from");
    return type.create({params, v.spec->controller.options});
  });
}

Status CheckRemoteVehicles(const server::Scenario& scenario, const std::string& type_name) {
  const ctl::ControllerType* type = ctl::ControllerRegistry::Global().Find(type_name);
  if (type == nullptr) return Error("--controller: unknown controller type '" + type_name + "'");
  int remote = 0;
  for (std::size_t i = 0; i < scenario.vehicles.size(); ++i) {
    const server::ControllerSpec& c = scenario.vehicles[i].controller;
    if (c.type != ctl::kRemoteControllerType) continue;
    ++remote;
    const ctl::CommandLevel level = c.remote_command.value_or(ctl::CommandLevel::kWrench);
    if (level != type->level) {
      return Error("vehicles[" + std::to_string(i) + "].controller.command: " + std::string(ctl::ToString(level)) +
                   ", but controller type " + type_name + " commands " + std::string(ctl::ToString(type->level)) +
                   " (set command: " + std::string(ctl::ToString(type->level)) +
                   " in the scenario, or choose a type that commands " + std::string(ctl::ToString(level)) + ")");
    }
  }
  if (remote == 0) {
    return Error("no vehicle has controller type remote, so there is nothing for --controller to fly (give a vehicle "
                 "`controller: {type: remote, command: " +
                 std::string(ctl::ToString(type->level)) + "}`, or fly it in-process with `servobench run`)");
  }
  return {};
}

Result<std::string> FlyRemote(const RemoteOptions& options, const std::string& scenario_text,
                              const ControllerFactory& make_controller) {
  Result<LocalScenario> local = LocalScenario::Parse(scenario_text, options.montecarlo);
  if (!local) return local.error();
  const Result<ServerAddress> address = ParseServerAddress(options.server);
  if (!address) return Error(address.error().message, FlyFailure::kBadInput);
  Result<std::unique_ptr<RemoteConnection>> opened = RemoteConnection::Open(*address, options.token);
  if (!opened) return Error("--server " + options.server + ": " + opened.error().message, FlyFailure::kConnection);
  RemoteConnection& connection = **opened;
  if (Status sent = connection.Send(SubmitRequest(options, scenario_text)); !sent) {
    return Error("--server " + options.server + ": " + sent.error().message, FlyFailure::kConnection);
  }
  Episode episode;
  lockstep::ObserveReader reader;
  std::vector<ctl::Command> commands;
  std::string line;
  std::string job_id;
  bool cancel_sent = false;
  const auto interrupted = [&options, &cancel_sent] {
    return !cancel_sent && options.interrupt != nullptr && options.interrupt->load();
  };
  std::string raw;
  for (;;) {
    Status got = connection.ReadLine(raw, 24 * 3600.0, interrupted);
    // The fast path: an observe exactly as servobench-server writes it (no JSON tree).
    if (got && raw.starts_with("{\"type\":\"observe\",") && reader.ReadLine(raw)) {
      if (Status answered = AnswerObserve(episode, reader, commands, line, connection); !answered) {
        return answered.error();  // the connection closes: the server ends the job (controller_disconnected)
      }
      continue;
    }
    Result<json> message = got ? RemoteConnection::ParseLine(raw) : Result<json>(got.error());
    if (!message) {
      if (message.error().code_as<RemoteConnection::ReadError>() == RemoteConnection::ReadError::kInterrupted) {
        cancel_sent = true;
        if (!job_id.empty()) {
          static_cast<void>(connection.Send({{"type", "cancel"}, {"id", "cancel"}, {"job_id", job_id}}));
          continue;
        }
        return Error("interrupted", FlyFailure::kInterrupted);
      }
      return Error("--server " + options.server + ": " + message.error().message +
                       (job_id.empty() ? std::string() : " (job " + job_id + ")"),
                   FlyFailure::kConnection);
    }
    const std::string type = message->value("type", "");
    if (type == "observe") {
      if (Status read = reader.Read(*message); !read) {
        return Error("the server sent a bad observe: " + read.error().message, FlyFailure::kConnection);
      }
      if (Status answered = AnswerObserve(episode, reader, commands, line, connection); !answered) {
        return answered.error();  // the connection closes: the server ends the job (controller_disconnected)
      }
    } else if (type == "controller_start") {
      if (Status started = StartEpisode(*message, *local, make_controller, episode, reader); !started) {
        return started.error();
      }
    } else if (type == "accepted") {
      job_id = message->value("job_id", "");
    } else if (type == "progress") {
      if (options.progress) {
        options.progress(message->value("done", std::int64_t{0}), message->value("total", std::int64_t{0}),
                         message->value("unit", std::string()));
      }
    } else if (type == "result" && message->value("id", json()) == json("submit")) {
      const std::string state = message->value("state", "");
      if (state == "finished") return (*message)["metrics"].dump();
      const std::string why = message->value("error", std::string());
      return Error("job " + job_id + " " + state + (why.empty() ? "" : ": " + why),
                   cancel_sent ? FlyFailure::kInterrupted : FlyFailure::kNotFinished);
    } else if (type == "error") {
      if (message->value("id", json()) == json("submit")) return Error(ReplyError(*message), FlyFailure::kBadInput);
      // A command the server refused: the job ends with controller_error
      // (that message) and its result event follows.
    }
  }
}

namespace {

// The local controller of --controller with its --params.
Result<ControllerFactory> FactoryFromOptions(const FlyCommandOptions& options) {
  ctl::Params params;
  if (!options.params_yaml.empty()) {
    Result<ctl::Params> parsed = server::ParseControllerParams(options.params_yaml, "--params");
    if (!parsed) return parsed.error();
    params = std::move(parsed).value();
  }
  return RegistryControllerFactory(options.controller, params);
}

// The scenario as written (a Monte Carlo scenario: its base), for the level check.
Result<server::Scenario> ScenarioAsWritten(const FlyCommandOptions& options, const std::string& text) {
  std::optional<server::Scenario> scenario = internal::SubmittedScenario(text, options.remote.montecarlo);
  if (!scenario) return Error(options.scenario.string() + ": the scenario does not load after inlining its files");
  if (Status ok = CheckRemoteVehicles(*scenario, options.controller); !ok) {
    return Error(options.scenario.string() + ": " + ok.error().message);
  }
  return std::move(*scenario);
}


}  // namespace

int FlyCommand(const FlyCommandOptions& options) {
  const Result<std::string> text = ScenarioTextForServer(options.scenario, options.remote.montecarlo);
  if (!text) {
    std::fprintf(stderr, "error: %s\n", text.error().message.c_str());
    return 2;
  }
  Result<ControllerFactory> factory = FactoryFromOptions(options);
  if (!factory) {
    std::fprintf(stderr, "error: %s\n", factory.error().message.c_str());
    return 2;
  }
  if (const Result<server::Scenario> scenario = ScenarioAsWritten(options, *text); !scenario) {
    std::fprintf(stderr, "error: %s\n", scenario.error().message.c_str());
    return 2;
  }

  RemoteOptions remote = options.remote;
  ProgressLine progress(isatty(STDERR_FILENO), "flying ");
  if (!remote.progress && !options.quiet) {
    remote.progress = [&progress](std::int64_t done, std::int64_t total, std::string_view) { progress.Update(done, total); };
  }
  const Result<std::string> metrics = [&] {
    const SigintFlag sigint;  // Ctrl-C cancels the job instead of ending the client
    remote.interrupt = &SigintFlag::flag();
    return FlyRemote(remote, *text, *factory);
  }();
  if (!options.quiet) progress.Finish();
  if (!metrics) {
    std::fprintf(stderr, "error: %s\n", metrics.error().message.c_str());
    const int code = metrics.error().code;
    return code == 0 ? 1 : code;
  }
  return PrintJobMetrics(json::parse(*metrics), options.quiet, options.json) ? 0 : 1;
}

}  // namespace servobench::client
