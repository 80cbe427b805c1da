// `servobench submit`: one scenario sent to a server and followed to its result.
#include "servobench/client/remote.h"

#include <unistd.h>

#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "console.h"
#include "remote_internal.h"
#include "servobench/client/plugins.h"
#include "servobench/client/run_command.h"
#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/scenario/text_file.h"

namespace servobench::client {
namespace {

using nlohmann::json;

Result<std::string> ReadFile(const std::filesystem::path& path) {
  Result<std::string> text = servobench::server::ReadTextFile(path);
  if (!text) return Error("cannot read '" + path.string() + "': " + text.error().message);
  return text;
}

}  // namespace

Result<std::string> ScenarioTextForServer(const std::filesystem::path& scenario, bool montecarlo) {
  const Result<std::string> yaml = ReadFile(scenario);
  if (!yaml) return yaml;
  const std::filesystem::path dir = scenario.parent_path();
  const std::string local_error = montecarlo ? servobench::server::ParseMonteCarlo(*yaml, dir).error
                                             : servobench::server::ParseScenario(*yaml, dir).error;
  if (!local_error.empty()) return Error(scenario.string() + ": " + local_error);
  servobench::server::InlinedScenario inlined = servobench::server::InlineFileReferences(*yaml, dir);
  if (!inlined.yaml) return Error(scenario.string() + ": " + inlined.error);
  return std::move(*inlined.yaml);
}

bool PrintJobMetrics(const json& metrics, bool quiet, const std::filesystem::path& json_path) {
  if (!quiet) internal::PrintStoredResult(metrics);
  return json_path.empty() || WriteJsonFile(json_path, metrics);
}

namespace internal {

json SubmitRequest(const SubmitCommandOptions& options, const std::string& scenario_yaml) {
  json submit = {{"type", "submit"}, {"id", "submit"}, {"kind", options.montecarlo ? "montecarlo" : "run"},
                 {"scenario", scenario_yaml}};
  json opts = {{"detach", options.detach}};
  if (options.seed) opts["seed"] = *options.seed;
  if (options.montecarlo && options.trials) opts["trials"] = *options.trials;
  submit["options"] = opts;
  return submit;
}

std::optional<server::Scenario> SubmittedScenario(const std::string& yaml, bool montecarlo) {
  if (!montecarlo) return server::ParseScenario(yaml).scenario;
  server::MonteCarloLoad mc = server::ParseMonteCarlo(yaml);
  if (!mc.spec) return std::nullopt;
  return server::ParseScenario(mc.base_yaml).scenario;
}

}  // namespace internal

namespace {

// Reads the job's events until its result: progress on stderr, Ctrl-C
// cancels the job (once; the result event then ends the wait). The exit code.
int FollowJob(RemoteConnection& c, const SubmitCommandOptions& options, const std::string& job_id,
              const json& request_id) {
  SigintFlag sigint;
  ProgressLine progress(isatty(STDERR_FILENO));
  bool cancel_sent = false;
  int rc = 0;
  for (;;) {
    Result<json> message = c.Read(24 * 3600.0, [&sigint] { return sigint.raised(); });
    if (!message) {
      const Error& error = message.error();
      if (error.code_as<RemoteConnection::ReadError>() == RemoteConnection::ReadError::kInterrupted && !cancel_sent) {
        progress.Finish();
        std::fprintf(stderr, "interrupted: cancelling job %s\n", job_id.c_str());
        // A failed send shows as the connection's next read error.
        static_cast<void>(c.Send({{"type", "cancel"}, {"id", "cancel"}, {"job_id", job_id}}));
        cancel_sent = true;
        sigint.Clear();
        continue;
      }
      std::fprintf(stderr, "error: --server %s: %s (job %s; `servobench result %s --server %s` may still have it)\n",
                   options.server.c_str(), error.message.c_str(), job_id.c_str(), job_id.c_str(),
                   options.server.c_str());
      rc = 3;
      break;
    }
    const std::string type = message->value("type", "");
    if (type == "progress") {
      progress.Update(message->value("done", std::int64_t{0}), message->value("total", std::int64_t{1}));
    } else if (type == "result") {
      progress.Finish();
      const std::string state = message->value("state", "");
      if (state != "finished") {
        std::fprintf(stderr, "job %s %s%s%s\n", job_id.c_str(), state.c_str(),
                     message->contains("error") ? ": " : "", message->value("error", std::string()).c_str());
        rc = cancel_sent ? 130 : 1;
        break;
      }
      if (!PrintJobMetrics((*message)["metrics"], options.quiet, options.json)) rc = 1;
      break;
    } else if (type == "error") {
      rc = internal::PrintError(*message);
      if (message->value("id", json()) == request_id) break;
    }
  }
  return rc;
}

}  // namespace

int internal::SubmitAndFollow(RemoteConnection& c, const SubmitCommandOptions& options, const json& request) {
  const Result<json> accepted = c.Call(request);
  if (!accepted) {
    std::fprintf(stderr, "error: --server %s: %s\n", options.server.c_str(), accepted.error().message.c_str());
    return 3;
  }
  if (accepted->value("type", "") == "error") return PrintError(*accepted);
  const std::string job_id = accepted->value("job_id", "");
  std::fprintf(stderr, "job %s accepted by %s\n", job_id.c_str(), options.server.c_str());
  if (options.detach) {
    std::printf("%s\n", job_id.c_str());
    return 0;
  }
  return FollowJob(c, options, job_id, request["id"]);
}

namespace {

// A remote vehicle's controller runs in a client that answers the lockstep:
// `submit` does not, so it points to `fly` instead of letting the job time out.
Status NoRemoteVehicles(const std::string& scenario_yaml, bool montecarlo) {
  const std::optional<servobench::server::Scenario> scenario = internal::SubmittedScenario(scenario_yaml, montecarlo);
  if (!scenario) return {};  // the server explains
  for (std::size_t i = 0; i < scenario->vehicles.size(); ++i) {
    if (scenario->vehicles[i].controller.type == servobench::controllers::kRemoteControllerType) {
      return Error("vehicles[" + std::to_string(i) +
                   "].controller.type: remote; its controller runs in a client that answers the server every tick: "
                   "fly it with `servobench fly SCENARIO --server HOST:PORT --controller TYPE`");
    }
  }
  return {};
}

}  // namespace

int SubmitCommand(const SubmitCommandOptions& options) {
  if (const Status loaded = LoadPlugins(options.plugins); !loaded) {
    std::fprintf(stderr, "error: %s\n", loaded.error().message.c_str());
    return 2;
  }
  const Result<std::string> scenario_yaml = ScenarioTextForServer(options.scenario, options.montecarlo);
  if (!scenario_yaml) {
    std::fprintf(stderr, "error: %s\n", scenario_yaml.error().message.c_str());
    return 2;
  }
  if (Status ok = NoRemoteVehicles(*scenario_yaml, options.montecarlo); !ok) {
    std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), ok.error().message.c_str());
    return 2;
  }
  auto c = internal::Connect(options.server, options.token);
  if (!c) return 3;
  return internal::SubmitAndFollow(*c, options, internal::SubmitRequest(options, *scenario_yaml));
}

}  // namespace servobench::client
