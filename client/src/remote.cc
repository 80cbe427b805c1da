#include "servobench/client/remote.h"

#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <optional>
#include <sstream>

#include <boost/asio.hpp>
#include <nlohmann/json.hpp>

#include "servobench/client/plugins.h"
#include "servobench/client/run_command.h"
#include "servobench/server/engine/metrics.h"
#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/protocol/protocol.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/server/scenario/text_file.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/report/tables.h"

namespace servobench::client {
namespace {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
namespace proto = servobench::server::protocol;

std::atomic<bool> g_interrupted{false};
extern "C" void OnSigint(int) { g_interrupted = true; }

// While alive, Ctrl-C sets g_interrupted (cleared at construction) instead
// of ending the client; the previous handler comes back at destruction.
class SigintFlag {
 public:
  SigintFlag() {
    g_interrupted = false;
    struct sigaction sa {};
    sa.sa_handler = OnSigint;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &previous_);
  }
  ~SigintFlag() { sigaction(SIGINT, &previous_, nullptr); }
  SigintFlag(const SigintFlag&) = delete;
  SigintFlag& operator=(const SigintFlag&) = delete;

 private:
  struct sigaction previous_ {};
};

Result<std::string> ReadFile(const std::filesystem::path& path) {
  Result<std::string> text = servobench::server::ReadTextFile(path);
  if (!text) return Error("cannot read '" + path.string() + "': " + text.error().message);
  return text;
}

// Parses the address and connects; nullptr after printing why.
std::unique_ptr<RemoteConnection> Connect(const std::string& server, const std::string& token) {
  const Result<ServerAddress> address = ParseServerAddress(server);
  if (!address) {
    std::fprintf(stderr, "error: %s\n", address.error().message.c_str());
    return nullptr;
  }
  Result<std::unique_ptr<RemoteConnection>> c = RemoteConnection::Open(*address, token);
  if (!c) {
    std::fprintf(stderr, "error: --server %s: %s\n", server.c_str(), c.error().message.c_str());
    return nullptr;
  }
  return std::move(c).value();
}

// Prints a server error reply; returns the exit code for it.
int PrintError(const json& reply) {
  std::fprintf(stderr, "error: %s (%s)\n", reply.value("message", std::string("?")).c_str(),
               reply.value("code", std::string("?")).c_str());
  return 2;
}

// A request's reply, or the exit status of the command that asked: 3 when
// no reply came, PrintError's for an error reply (either printed here).
struct Answer {
  std::optional<json> reply;
  int exit_status = 0;
};

Answer Ask(RemoteConnection& c, const json& request) {
  Result<json> reply = c.Call(request);
  if (!reply) {
    std::fprintf(stderr, "error: %s\n", reply.error().message.c_str());
    return {std::nullopt, 3};
  }
  if (reply->value("type", "") == "error") return {std::nullopt, PrintError(*reply)};
  return {std::move(reply).value(), 0};
}

void ProgressLine(bool tty, std::int64_t done, std::int64_t total, int* last_decile) {
  const double f = total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 0.0;
  if (tty) {
    const int width = 30;
    const int filled = static_cast<int>(f * width);
    std::fprintf(stderr, "\r  [%s%s] %3.0f%%", std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - filled), '.').c_str(), 100.0 * f);
    std::fflush(stderr);
  } else if (static_cast<int>(f * 10) > *last_decile) {
    *last_decile = static_cast<int>(f * 10);
    std::fprintf(stderr, "  progress: %.0f%%\n", 100.0 * f);
  }
}

}  // namespace

Result<ServerAddress> ParseServerAddress(const std::string& text) {
  const auto colon = text.rfind(':');
  ServerAddress address;
  address.host = colon == std::string::npos ? text : text.substr(0, colon);
  if (address.host.empty()) return Error("--server " + text + ": expected HOST:PORT");
  if (colon != std::string::npos) {
    const std::string p = text.substr(colon + 1);
    char* end = nullptr;
    const long v = std::strtol(p.c_str(), &end, 10);
    if (p.empty() || *end != '\0' || v < 1 || v > 65535) {
      return Error("--server " + text + ": port must be in [1, 65535], got '" + p + "'");
    }
    address.port = static_cast<std::uint16_t>(v);
  }
  return address;
}

struct RemoteConnection::Impl {
  asio::io_context io;
  tcp::socket socket{io};
  proto::LineFramer framer;
  std::int64_t next_id = 1;
};

RemoteConnection::RemoteConnection() : impl_(std::make_unique<Impl>()) {}
RemoteConnection::~RemoteConnection() = default;

Result<std::unique_ptr<RemoteConnection>> RemoteConnection::Open(const ServerAddress& address,
                                                                 const std::string& token) {
  std::unique_ptr<RemoteConnection> c(new RemoteConnection());
  boost::system::error_code ec;
  tcp::resolver resolver(c->impl_->io);
  const auto endpoints = resolver.resolve(address.host, std::to_string(address.port), ec);
  if (!ec) asio::connect(c->impl_->socket, endpoints, ec);
  if (ec) return Error("cannot connect: " + ec.message());
  boost::system::error_code nodelay_ec;  // lockstep commands are small lines: no Nagle delay
  c->impl_->socket.set_option(tcp::no_delay(true), nodelay_ec);
  json hello = {{"type", "hello"}, {"id", "hello"}, {"version", proto::kProtocolVersion}, {"client", "servobench-cli"}};
  if (!token.empty()) hello["token"] = token;
  const Result<json> reply = c->Call(hello, 30.0);
  if (!reply) return reply.error();
  if (reply->value("type", "") == "error") {
    return Error(reply->value("message", std::string("hello refused")) + " (" + reply->value("code", std::string("?")) +
                 ")");
  }
  return c;
}

Status RemoteConnection::Send(const json& request) {
  boost::system::error_code ec;
  asio::write(impl_->socket, asio::buffer(proto::Serialize(request)), ec);
  if (ec) return Error("send failed: " + ec.message());
  return {};
}

Status RemoteConnection::SendLine(std::string_view line) {
  boost::system::error_code ec;
  asio::write(impl_->socket, asio::buffer(line.data(), line.size()), ec);
  if (ec) return Error("send failed: " + ec.message());
  return {};
}

Result<json> RemoteConnection::Read(double timeout_s, const std::function<bool()>& interrupt) {
  std::string line;
  if (Status read = ReadLine(line, timeout_s, interrupt); !read) return read.error();
  return ParseLine(line);
}

Result<json> RemoteConnection::ParseLine(std::string_view line) {
  auto parsed = proto::ParseReply(line);
  if (auto* e = std::get_if<proto::RequestError>(&parsed)) {
    return Error("unreadable reply from the server: " + e->message);
  }
  return std::get<json>(std::move(parsed));
}

Status RemoteConnection::ReadLine(std::string& line, double timeout_s, const std::function<bool()>& interrupt) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    const auto next = impl_->framer.Pop(&line);
    if (next == proto::LineFramer::Next::kTooLong) return Error("the server sent a line above the size limit");
    if (next == proto::LineFramer::Next::kLine) {
      if (line.empty()) continue;
      return {};
    }
    if (interrupt && interrupt()) return Error("interrupted", ReadError::kInterrupted);
    if (std::chrono::steady_clock::now() > deadline) {
      return Error("no reply from the server within " + std::to_string(static_cast<int>(timeout_s)) + " s");
    }
    pollfd pfd{impl_->socket.native_handle(), POLLIN, 0};
    const int ready = ::poll(&pfd, 1, 100);
    if (ready <= 0) continue;  // timeout or EINTR (Ctrl-C): check interrupt/deadline again
    char buffer[65536];
    boost::system::error_code ec;
    const std::size_t n = impl_->socket.read_some(asio::buffer(buffer), ec);
    if (ec) return Error(ec == asio::error::eof ? "the server closed the connection" : "read failed: " + ec.message());
    impl_->framer.Append(std::string_view(buffer, n));
  }
}

Result<json> RemoteConnection::Call(const json& request, double timeout_s) {
  if (Status sent = Send(request); !sent) return sent.error();
  for (;;) {
    Result<json> reply = Read(timeout_s);
    if (!reply) return reply;
    if (!reply->contains("id") || (*reply)["id"] == request["id"] || (*reply)["id"].is_null()) return reply;
  }
}

namespace {

// The scenario as it is sent: checked here first, where an error inside a
// model file can name the file; then with the model files' content in it,
// because the server opens no file a client names.
Result<std::string> ScenarioToSubmit(const SubmitCommandOptions& options) {
  return ScenarioTextForServer(options.scenario, options.montecarlo);
}

json SubmitRequest(const SubmitCommandOptions& options, const std::string& scenario_yaml) {
  json submit = {{"type", "submit"}, {"id", "submit"}, {"kind", options.montecarlo ? "montecarlo" : "run"},
                 {"scenario", scenario_yaml}};
  json opts = {{"detach", options.detach}};
  if (options.seed) opts["seed"] = *options.seed;
  if (options.montecarlo && options.trials) opts["trials"] = *options.trials;
  submit["options"] = opts;
  return submit;
}

// A stored result is a run's metrics or a Monte Carlo summary (per_variant).
bool IsMonteCarloSummary(const json& metrics) { return metrics.contains("per_variant"); }

// The Monte Carlo summary: one line per variant (the full summary is the JSON).
void PrintMonteCarloSummary(const json& metrics) {
  for (const auto& v : metrics.value("per_variant", json::array())) {
    const json ci = v.value("success_ci95", json::array());
    std::printf("%-16s success %d / %d (95%% CI %.3f-%.3f)\n", v.value("name", "").c_str(), v.value("successes", 0),
                v.value("trials", 0), ci.size() == 2 && ci[0].is_number() ? ci[0].get<double>() : 0.0,
                ci.size() == 2 && ci[1].is_number() ? ci[1].get<double>() : 0.0);
  }
}

// A stored result as people read it: the run's table or the summary lines.
void PrintStoredResult(const json& metrics) {
  if (IsMonteCarloSummary(metrics)) {
    PrintMonteCarloSummary(metrics);
  } else {
    std::printf("%s", servobench::server::FormatTable(servobench::server::MetricsFromJson(metrics)).c_str());
  }
}

// A finished job's result event: the table (or the Monte Carlo summary
// lines) and the JSON file; false when the file could not be written.
bool PrintFinishedJob(const SubmitCommandOptions& options, const json& metrics) {
  return PrintJobMetrics(metrics, options.quiet, options.json);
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
  if (!quiet) PrintStoredResult(metrics);
  return json_path.empty() || WriteJsonFile(json_path, metrics);
}

namespace {

// Reads the job's events until its result: progress on stderr, Ctrl-C
// cancels the job (once; the result event then ends the wait). The exit code.
int FollowJob(RemoteConnection& c, const SubmitCommandOptions& options, const std::string& job_id,
              const json& request_id) {
  const SigintFlag sigint;
  const bool tty = isatty(STDERR_FILENO);
  int last_decile = 0;
  bool cancel_sent = false;
  int rc = 0;
  for (;;) {
    Result<json> message = c.Read(24 * 3600.0, [] { return g_interrupted.load(); });
    if (!message) {
      const Error& error = message.error();
      if (error.code_as<RemoteConnection::ReadError>() == RemoteConnection::ReadError::kInterrupted && !cancel_sent) {
        if (tty) std::fprintf(stderr, "\r\033[K");
        std::fprintf(stderr, "interrupted: cancelling job %s\n", job_id.c_str());
        // A failed send shows as the connection's next read error.
        static_cast<void>(c.Send({{"type", "cancel"}, {"id", "cancel"}, {"job_id", job_id}}));
        cancel_sent = true;
        g_interrupted = false;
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
      ProgressLine(tty, message->value("done", std::int64_t{0}), message->value("total", std::int64_t{1}), &last_decile);
    } else if (type == "result") {
      if (tty) std::fprintf(stderr, "\r\033[K");
      const std::string state = message->value("state", "");
      if (state != "finished") {
        std::fprintf(stderr, "job %s %s%s%s\n", job_id.c_str(), state.c_str(),
                     message->contains("error") ? ": " : "", message->value("error", std::string()).c_str());
        rc = cancel_sent ? 130 : 1;
        break;
      }
      if (!PrintFinishedJob(options, (*message)["metrics"])) rc = 1;
      break;
    } else if (type == "error") {
      rc = PrintError(*message);
      if (message->value("id", json()) == request_id) break;
    }
  }
  return rc;
}

// Sends a submit (or a resubmit) and, once accepted, prints the job id and
// follows the job to its result unless detached. The exit code.
int SubmitAndFollow(RemoteConnection& c, const SubmitCommandOptions& options, const json& request) {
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

}  // namespace

namespace {

// A remote vehicle's controller runs in a client that answers the lockstep:
// `submit` does not, so it points to `fly` instead of letting the job time out.
Status NoRemoteVehicles(const std::string& scenario_yaml, bool montecarlo) {
  std::optional<servobench::server::Scenario> scenario;
  if (montecarlo) {
    servobench::server::MonteCarloLoad mc = servobench::server::ParseMonteCarlo(scenario_yaml);
    if (mc.spec) scenario = servobench::server::ParseScenario(mc.base_yaml).scenario;
  } else {
    scenario = servobench::server::ParseScenario(scenario_yaml).scenario;
  }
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
  const Result<std::string> scenario_yaml = ScenarioToSubmit(options);
  if (!scenario_yaml) {
    std::fprintf(stderr, "error: %s\n", scenario_yaml.error().message.c_str());
    return 2;
  }
  if (Status ok = NoRemoteVehicles(*scenario_yaml, options.montecarlo); !ok) {
    std::fprintf(stderr, "error: %s: %s\n", options.scenario.string().c_str(), ok.error().message.c_str());
    return 2;
  }
  auto c = Connect(options.server, options.token);
  if (!c) return 3;
  return SubmitAndFollow(*c, options, SubmitRequest(options, *scenario_yaml));
}

namespace {

// The jobs of RunRemoteJobs on one connection: submitted in request order,
// at most `window` waiting at a time. A server whose per-connection cap is
// lower answers queue_full: the window shrinks to what it holds and the
// request is sent again later. Ctrl-C ends the requests not yet submitted
// and cancels those the server accepted; their results still arrive.
class JobWindow {
 public:
  JobWindow(RemoteConnection& c, const std::vector<RemoteJobRequest>& requests, const RemoteJobsCallbacks& callbacks,
            std::size_t window)
      : c_(c), requests_(requests), callbacks_(callbacks), ended_(requests.size(), false),
        window_(std::max<std::size_t>(window, 1)) {
    out_.jobs.resize(requests.size());
    for (std::size_t i = 0; i < requests.size(); ++i) pending_.push_back(i);
  }

  Result<RemoteJobsResult> Run(const std::string& server) {
    const SigintFlag sigint;
    while (done_ < requests_.size()) {
      if (Status sent = SubmitPending(); !sent) return Error("--server " + server + ": " + sent.error().message);
      Result<json> message = c_.Read(24 * 3600.0, [] { return g_interrupted.load(); });
      if (!message) {
        if (message.error().code_as<RemoteConnection::ReadError>() == RemoteConnection::ReadError::kInterrupted &&
            !out_.interrupted) {
          OnInterrupt();
          continue;
        }
        return Error("--server " + server + ": " + message.error().message, message.error().code);
      }
      OnMessage(*message);
    }
    return std::move(out_);
  }

 private:
  static constexpr const char* kIdPrefix = "suite-";

  Status SubmitPending() {
    while (!out_.interrupted && !pending_.empty() && waiting_ < window_) {
      const std::size_t i = pending_.front();
      pending_.pop_front();
      SubmitCommandOptions kind;
      kind.montecarlo = requests_[i].montecarlo;
      kind.trials = requests_[i].trials;
      json submit = SubmitRequest(kind, requests_[i].scenario_yaml);
      submit["id"] = kIdPrefix + std::to_string(i);
      if (Status sent = c_.Send(submit); !sent) return sent;
      ++waiting_;
    }
    return {};
  }

  void OnInterrupt() {
    out_.interrupted = true;
    g_interrupted = false;
    for (const std::size_t i : pending_) End(i, RemoteJobOutcome{"", "not_submitted", "interrupted before it was submitted", json()});
    pending_.clear();
    for (std::size_t i = 0; i < requests_.size(); ++i)
      if (!ended_[i] && !out_.jobs[i].job_id.empty()) Cancel(i);
  }

  void OnMessage(const json& message) {
    const std::optional<std::size_t> i = IndexOf(message.value("id", json()));
    if (!i || ended_[*i]) return;  // a cancel's reply, or something this client did not ask for
    const std::string type = message.value("type", "");
    if (type == "accepted") {
      out_.jobs[*i].job_id = message.value("job_id", "");
      if (callbacks_.accepted) callbacks_.accepted(*i, out_.jobs[*i].job_id);
      if (out_.interrupted) Cancel(*i);
    } else if (type == "progress") {
      if (callbacks_.progress)
        callbacks_.progress(*i, message.value("done", std::int64_t{0}), message.value("total", std::int64_t{1}));
    } else if (type == "result") {
      RemoteJobOutcome outcome;
      outcome.job_id = message.value("job_id", out_.jobs[*i].job_id);
      outcome.state = message.value("state", "");
      outcome.error = message.value("error", std::string());
      if (outcome.state == "finished") outcome.metrics = message["metrics"];
      --waiting_;
      End(*i, std::move(outcome));
    } else if (type == "error" && message.value("code", "") == "queue_full" && waiting_ > 1 && !out_.interrupted) {
      --waiting_;
      window_ = waiting_;
      pending_.push_front(*i);
    } else if (type == "error") {
      --waiting_;
      End(*i, RemoteJobOutcome{"", "refused",
                               message.value("message", std::string("?")) + " (" +
                                   message.value("code", std::string("?")) + ")",
                               json()});
    }
  }

  std::optional<std::size_t> IndexOf(const json& id) const {
    if (!id.is_string()) return std::nullopt;
    const std::string text = id.get<std::string>();
    if (text.rfind(kIdPrefix, 0) != 0) return std::nullopt;
    const std::size_t i = std::strtoull(text.c_str() + std::strlen(kIdPrefix), nullptr, 10);
    return i < requests_.size() ? std::optional<std::size_t>(i) : std::nullopt;
  }

  void End(std::size_t i, RemoteJobOutcome outcome) {
    if (outcome.job_id.empty()) outcome.job_id = out_.jobs[i].job_id;
    out_.jobs[i] = std::move(outcome);
    ended_[i] = true;
    ++done_;
    if (callbacks_.ended) callbacks_.ended(i, out_.jobs[i]);
  }

  void Cancel(std::size_t i) {
    // A failed send shows as the connection's next read error.
    static_cast<void>(c_.Send({{"type", "cancel"}, {"id", "cancel-" + std::to_string(i)}, {"job_id", out_.jobs[i].job_id}}));
  }

  RemoteConnection& c_;
  const std::vector<RemoteJobRequest>& requests_;
  const RemoteJobsCallbacks& callbacks_;
  RemoteJobsResult out_;
  std::vector<bool> ended_;
  std::deque<std::size_t> pending_;
  std::size_t window_;
  std::size_t waiting_ = 0;
  std::size_t done_ = 0;
};

}  // namespace

Result<RemoteJobsResult> RunRemoteJobs(const std::string& server, const std::string& token,
                                       const std::vector<RemoteJobRequest>& requests,
                                       const RemoteJobsCallbacks& callbacks, std::size_t window) {
  const Result<ServerAddress> address = ParseServerAddress(server);
  if (!address) return address.error();
  Result<std::unique_ptr<RemoteConnection>> opened = RemoteConnection::Open(*address, token);
  if (!opened) return Error("--server " + server + ": " + opened.error().message);
  return JobWindow(**opened, requests, callbacks, window).Run(server);
}

int StatusCommand(const JobCommandOptions& options) {
  auto c = Connect(options.server, options.token);
  if (!c) return 3;
  const Answer answer = Ask(*c, {{"type", "status"}, {"id", 1}, {"job_id", options.job_id}});
  if (!answer.reply) return answer.exit_status;
  const std::optional<json>& reply = answer.reply;
  for (const auto& j : reply->value("jobs", json::array())) {
    std::printf("%s  %s", j.value("job_id", "").c_str(), j.value("state", "").c_str());
    if (j.contains("done") && j.contains("total")) {
      std::printf("  %lld / %lld %s", static_cast<long long>(j.value("done", 0LL)),
                  static_cast<long long>(j.value("total", 0LL)), j.value("unit", "").c_str());
    }
    if (!j.value("error", std::string()).empty()) std::printf("  (%s)", j.value("error", std::string()).c_str());
    std::printf("\n");
  }
  return 0;
}

int CancelCommand(const JobCommandOptions& options) {
  auto c = Connect(options.server, options.token);
  if (!c) return 3;
  if (const Answer answer = Ask(*c, {{"type", "cancel"}, {"id", 1}, {"job_id", options.job_id}}); !answer.reply) {
    return answer.exit_status;
  }
  std::printf("cancelled %s\n", options.job_id.c_str());
  return 0;
}

int ResultCommand(const JobCommandOptions& options) {
  auto c = Connect(options.server, options.token);
  if (!c) return 3;
  const Answer answer = Ask(*c, {{"type", "result"}, {"id", 1}, {"job_id", options.job_id}});
  if (!answer.reply) return answer.exit_status;
  const std::optional<json>& reply = answer.reply;
  const std::string state = reply->value("state", "");
  if (state != "finished") {
    std::printf("job %s: %s%s%s\n", options.job_id.c_str(), state.c_str(), reply->contains("error") ? ": " : "",
                reply->value("error", std::string()).c_str());
    return state == "queued" || state == "running" ? 0 : 1;
  }
  PrintStoredResult((*reply)["metrics"]);
  if (!options.json.empty() && !WriteJsonFile(options.json, (*reply)["metrics"])) return 1;
  return 0;
}

namespace {

int ResubmitJob(RemoteConnection& c, const ResultsCommandOptions& options) {
  SubmitCommandOptions follow;
  follow.server = options.server;
  follow.detach = options.detach;
  follow.quiet = options.quiet;
  follow.json = options.json;
  json request = {{"type", "resubmit"}, {"id", "resubmit"}, {"job_id", options.job_ids.at(0)}};
  if (options.detach) request["options"] = {{"detach", true}};
  return SubmitAndFollow(c, follow, request);
}

int ListJobs(RemoteConnection& c, const ResultsCommandOptions& options) {
  const Answer answer = Ask(c, {{"type", "list"}, {"id", 1}, {"limit", options.limit}});
  if (!answer.reply) return answer.exit_status;
  std::printf("%-24s %-12s %-22s %s\n", "job", "state", "scenario", "scenario sha256");
  for (const auto& j : answer.reply->value("jobs", json::array())) {
    std::printf("%-24s %-12s %-22s %.16s\n", j.value("job_id", "").c_str(), j.value("state", "").c_str(),
                j.value("scenario", "").c_str(), j.value("scenario_hash", "").c_str());
  }
  return 0;
}

// The stored metrics of finished jobs, in the order asked; an exit status
// (after printing why) when one cannot be had.
struct FetchedResults {
  std::vector<json> stored;
  int exit_status = 0;
};

FetchedResults FetchFinished(RemoteConnection& c, const std::vector<std::string>& job_ids) {
  FetchedResults out;
  for (const auto& id : job_ids) {
    const Answer answer = Ask(c, {{"type", "result"}, {"id", id}, {"job_id", id}});
    if (!answer.reply) return {{}, answer.exit_status};
    if (answer.reply->value("state", "") != "finished") {
      std::fprintf(stderr, "error: job %s is %s, not finished\n", id.c_str(), answer.reply->value("state", "").c_str());
      return {{}, 1};
    }
    out.stored.push_back((*answer.reply)["metrics"]);
  }
  return out;
}

const servobench::server::VehicleMetrics* FindVehicle(const servobench::server::RunMetrics& run,
                                                      const std::string& name) {
  for (const auto& v : run.vehicles) {
    if (v.name == name) return &v;
  }
  return nullptr;
}

void PrintVehicleComparison(const servobench::server::VehicleMetrics& va,
                            const servobench::server::VehicleMetrics& vb) {
  auto settle = [](const std::optional<double>& t) { return t ? *t : std::nan(""); };
  for (std::size_t s = 0; s < va.segments.size() && s < vb.segments.size(); ++s) {
    const auto& sa = va.segments[s];
    const auto& sb = vb.segments[s];
    std::printf("%-12s %-14s %-14s %-14s %10.2f %10.2f %10.3g %10.3g %10.2f %10.2f\n", va.name.c_str(),
                sa.name.c_str(), sa.status.c_str(), sb.status.c_str(), settle(sa.settle_time_s),
                settle(sb.settle_time_s), sa.steady_state_px, sb.steady_state_px, sa.max_tilt_deg, sb.max_tilt_deg);
  }
  std::printf("%-12s solver p50 %.2f -> %.2f us, p99 %.2f -> %.2f us, fallbacks %lld -> %lld\n", va.name.c_str(),
              va.solver.solve_us.p50, vb.solver.solve_us.p50, va.solver.solve_us.p99, vb.solver.solve_us.p99,
              static_cast<long long>(va.solver.fallbacks), static_cast<long long>(vb.solver.fallbacks));
}

// The same vehicles and segments of two runs side by side, A then B.
void PrintRunComparison(const std::vector<std::string>& job_ids, const servobench::server::RunMetrics& a,
                        const servobench::server::RunMetrics& b) {
  std::printf("compare %s (A, %s) with %s (B, %s)\n", job_ids[0].c_str(), a.scenario.c_str(), job_ids[1].c_str(),
              b.scenario.c_str());
  std::printf("%-12s %-14s %-14s %-14s %10s %10s %10s %10s %10s %10s\n", "vehicle", "segment", "status A", "status B",
              "settle A", "settle B", "steady A", "steady B", "tilt A", "tilt B");
  for (const auto& va : a.vehicles) {
    const servobench::server::VehicleMetrics* vb = FindVehicle(b, va.name);
    if (vb == nullptr) {
      std::printf("%-12s only in A\n", va.name.c_str());
      continue;
    }
    PrintVehicleComparison(va, *vb);
  }
  for (const auto& vb : b.vehicles) {
    if (FindVehicle(a, vb.name) == nullptr) std::printf("%-12s only in B\n", vb.name.c_str());
  }
}

int CompareResults(const ResultsCommandOptions& options, const std::vector<json>& stored) {
  const bool a_is_mc = IsMonteCarloSummary(stored.at(0));
  const bool b_is_mc = IsMonteCarloSummary(stored.at(1));
  if (a_is_mc != b_is_mc) {
    std::fprintf(stderr, "error: cannot compare a Monte Carlo summary with a run\n");
    return 2;
  }
  if (a_is_mc) {
    for (std::size_t i = 0; i < 2; ++i) {
      std::printf("%s (%s):\n", i == 0 ? "A" : "B", options.job_ids[i].c_str());
      PrintMonteCarloSummary(stored[i]);
    }
    return 0;
  }
  PrintRunComparison(options.job_ids, servobench::server::MetricsFromJson(stored[0]),
                     servobench::server::MetricsFromJson(stored[1]));
  return 0;
}

}  // namespace

int ResultsCommand(const ResultsCommandOptions& options) {
  auto c = Connect(options.server, options.token);
  if (!c) return 3;
  if (options.action == "resubmit") return ResubmitJob(*c, options);
  if (options.action == "list") return ListJobs(*c, options);
  const FetchedResults fetched = FetchFinished(*c, options.job_ids);
  if (fetched.stored.empty()) return fetched.exit_status;
  if (options.action == "show") {
    PrintStoredResult(fetched.stored.at(0));
    return 0;
  }
  return CompareResults(options, fetched.stored);
}

}  // namespace servobench::client
