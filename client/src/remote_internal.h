// What the client's service commands share (remote_connection.cc,
// remote_submit.cc, remote_jobs.cc, results_command.cc and fly.cc): connecting
// with the errors printed, asking one question, the submit request, following
// a job, and printing a stored result.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "servobench/client/remote.h"
#include "servobench/server/scenario/scenario.h"

namespace servobench::client::internal {

// Parses the address and connects; nullptr after printing why.
std::unique_ptr<RemoteConnection> Connect(const std::string& server, const std::string& token);

// Prints a server error reply; returns the exit code for it.
int PrintError(const nlohmann::json& reply);

// A request's reply, or the exit status of the command that asked: 3 when
// no reply came, PrintError's for an error reply (either printed here).
struct Answer {
  std::optional<nlohmann::json> reply;
  int exit_status = 0;
};
Answer Ask(RemoteConnection& c, const nlohmann::json& request);

// The submit request of a scenario text (kind, detach, seed, trials).
nlohmann::json SubmitRequest(const SubmitCommandOptions& options, const std::string& scenario_yaml);

// Sends a submit (or a resubmit) and, once accepted, prints the job id and
// follows the job to its result unless detached. The exit code.
int SubmitAndFollow(RemoteConnection& c, const SubmitCommandOptions& options, const nlohmann::json& request);

// The scenario a submitted text describes (a Monte Carlo scenario: its
// base); nullopt when it does not load (the server then explains).
std::optional<server::Scenario> SubmittedScenario(const std::string& yaml, bool montecarlo);

// A stored result is a run's metrics or a Monte Carlo summary (per_variant).
bool IsMonteCarloSummary(const nlohmann::json& metrics);
// The Monte Carlo summary: one line per variant (the full summary is the JSON).
void PrintMonteCarloSummary(const nlohmann::json& metrics);
// A stored result as people read it: the run's table or the summary lines.
void PrintStoredResult(const nlohmann::json& metrics);

}  // namespace servobench::client::internal
