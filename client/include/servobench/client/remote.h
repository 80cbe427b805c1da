// The client side of the service (server/PROTOCOL.md): `servobench submit`,
// `status`, `cancel`, `result` and `results` against a servobench-server.
//
// A connection is blocking Boost.Asio with a poll() before each read, so a
// read can be interrupted (Ctrl-C cancels the remote job) and times out
// instead of hanging when the server goes away.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "servobench/common/result.h"

namespace servobench::client {

struct ServerAddress {
  std::string host;
  std::uint16_t port = 7878;
};
// "HOST:PORT" or "HOST" (port 7878); an Error naming --server otherwise.
Result<ServerAddress> ParseServerAddress(const std::string& text);

class RemoteConnection {
 public:
  // Connects and says hello (with the token, if any).
  static Result<std::unique_ptr<RemoteConnection>> Open(const ServerAddress& address, const std::string& token);
  ~RemoteConnection();
  RemoteConnection(const RemoteConnection&) = delete;
  RemoteConnection& operator=(const RemoteConnection&) = delete;

  // Error codes of Read (and Call).
  enum class ReadError { kFailed = 0, kInterrupted = 1 };

  Status Send(const nlohmann::json& request);
  // One line as it is (it must end in '\n'): the lockstep's prebuilt commands.
  Status SendLine(std::string_view line);
  // The next message from the server; an Error on EOF, a broken line, or no
  // data for timeout_s. `interrupt` (if set) is polled about every 100 ms;
  // when it returns true, Read returns Error("interrupted", ReadError::kInterrupted).
  Result<nlohmann::json> Read(double timeout_s = 3600.0, const std::function<bool()>& interrupt = {});
  // The same, in two steps: the next non-empty line as it came (into a
  // buffer the caller reuses), and a line parsed as Read parses it.
  Status ReadLine(std::string& line, double timeout_s = 3600.0, const std::function<bool()>& interrupt = {});
  static Result<nlohmann::json> ParseLine(std::string_view line);
  // Send + read until the reply with this id (skipping events of other requests).
  Result<nlohmann::json> Call(const nlohmann::json& request, double timeout_s = 60.0);

 private:
  RemoteConnection();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The scenario file as it is sent to a server: checked here first (where an
// error inside a model file can name the file; `montecarlo`: as a Monte
// Carlo scenario), then with its model files inlined, because the server
// opens no file a client names. Errors start with the file name.
Result<std::string> ScenarioTextForServer(const std::filesystem::path& scenario, bool montecarlo);

// A finished job's metrics as `submit` prints them: the table (or, for a
// Monte Carlo summary, one line per variant) unless quiet, and the JSON
// file when json_path is set; false when the file could not be written.
bool PrintJobMetrics(const nlohmann::json& metrics, bool quiet, const std::filesystem::path& json_path);

struct SubmitCommandOptions {
  std::filesystem::path scenario;
  std::string server;          // HOST:PORT; empty: run in-process (the embedded default)
  std::string token;           // from --token-file
  std::filesystem::path json;  // metrics JSON
  bool detach = false;
  std::optional<std::uint64_t> seed;
  bool montecarlo = false;     // kind montecarlo: the scenario's trials and variants
  std::optional<int> trials;   // with montecarlo: overrides the scenario's
  bool quiet = false;
  // --plugin: loaded here before the scenario is checked (plugins.h); a
  // server has its own (--plugin-dir), this process sends only the scenario.
  std::vector<std::filesystem::path> plugins;
};
// Exit codes: 0 done (the job finished; failed vehicles are results), 1 the
// job failed / was cancelled or an output could not be written, 2 bad input
// (the server's error message is printed), 3 connection problems, 130 Ctrl-C
// (the remote job was cancelled).
int SubmitCommand(const SubmitCommandOptions& options);

// Several jobs on one connection (`servobench suite --server`): each
// submitted (at most `window` waiting at a time: the server caps a
// connection's queued and running jobs) and followed to its result.
struct RemoteJobRequest {
  std::string scenario_yaml;  // self-contained: checked and with its files inlined by the caller
  bool montecarlo = false;    // kind montecarlo (the scenario's montecarlo: trials)
  std::optional<int> trials;  // with montecarlo: overrides the scenario's
};
struct RemoteJobOutcome {
  std::string job_id;         // empty when the server refused the submit
  std::string state;          // finished, failed, cancelled, interrupted; "refused"; "not_submitted" (Ctrl-C first)
  std::string error;          // the job's error, or the server's "message (code)" for a refused submit
  nlohmann::json metrics;     // finished: the run metrics or the Monte Carlo summary JSON
};
struct RemoteJobsCallbacks {
  std::function<void(std::size_t, const std::string&)> accepted;                // (request index, job id)
  std::function<void(std::size_t, std::int64_t, std::int64_t)> progress;        // (index, done, total)
  std::function<void(std::size_t, const RemoteJobOutcome&)> ended;
};
struct RemoteJobsResult {
  std::vector<RemoteJobOutcome> jobs;  // one per request, in request order
  bool interrupted = false;            // Ctrl-C: the jobs still running were cancelled
};
// Connects (HOST:PORT, the token), submits and follows. Ctrl-C cancels the
// jobs not ended yet and submits no more. An Error on a connection problem
// (its message names --server; code: ReadError of the connection when it
// broke while reading).
Result<RemoteJobsResult> RunRemoteJobs(const std::string& server, const std::string& token,
                                       const std::vector<RemoteJobRequest>& requests,
                                       const RemoteJobsCallbacks& callbacks = {}, std::size_t window = 8);

struct JobCommandOptions {
  std::string server;
  std::string token;
  std::string job_id;
  std::filesystem::path json;  // result: metrics JSON
};
int StatusCommand(const JobCommandOptions& options);
int CancelCommand(const JobCommandOptions& options);
int ResultCommand(const JobCommandOptions& options);

struct ResultsCommandOptions {
  std::string server;
  std::string token;
  std::string action;                 // list | show | compare | resubmit
  std::vector<std::string> job_ids;   // show, resubmit: 1; compare: 2
  int limit = 50;
  // resubmit: as for submit (print the id and return; no table; the metrics JSON).
  bool detach = false;
  bool quiet = false;
  std::filesystem::path json;
};
// `resubmit` asks the server for a new job with the stored job's scenario
// text, kind and options (seed, trials): the protocol's `resubmit` request.
// It is then followed and printed as `submit` does, with its exit codes.
int ResultsCommand(const ResultsCommandOptions& options);

}  // namespace servobench::client
