// `servobench suite --server`: several jobs on one connection, each followed
// to its result, with a window on how many wait at a time.
#include "servobench/client/remote.h"

#include <cstring>
#include <deque>
#include <string>

#include <nlohmann/json.hpp>

#include "console.h"
#include "remote_internal.h"

namespace servobench::client {
namespace {

using nlohmann::json;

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
    SigintFlag sigint;
    while (done_ < requests_.size()) {
      if (Status sent = SubmitPending(); !sent) return Error("--server " + server + ": " + sent.error().message);
      Result<json> message = c_.Read(24 * 3600.0, [&sigint] { return sigint.raised(); });
      if (!message) {
        if (message.error().code_as<RemoteConnection::ReadError>() == RemoteConnection::ReadError::kInterrupted &&
            !out_.interrupted) {
          OnInterrupt(sigint);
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
      json submit = internal::SubmitRequest(kind, requests_[i].scenario_yaml);
      submit["id"] = kIdPrefix + std::to_string(i);
      if (Status sent = c_.Send(submit); !sent) return sent;
      ++waiting_;
    }
    return {};
  }

  void OnInterrupt(SigintFlag& sigint) {
    out_.interrupted = true;
    sigint.Clear();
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

}  // namespace servobench::client
