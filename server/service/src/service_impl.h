// The service's private parts, shared by its translation units:
//   service.cc           start, run, accept, shutdown, the public wrappers
//   service_submit.cc    submit and resubmit: the check thread and the group commit
//   service_requests.cc  status, result, list, cancel and remote controllers
//   service_workers.cc   the worker pool that runs the jobs
//   session.h            one protocol connection
#pragma once

#include "servobench/server/service/service.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it
#include <variant>
#include <vector>

#include <boost/asio.hpp>
#include <nlohmann/json.hpp>

#include "remote_link.h"
#include "servobench/controllers/controller.h"
#include "servobench/server/engine/mc_runner.h"
#include "servobench/server/lockstep/lockstep.h"
#include "servobench/server/report/metrics_json.h"
#include "servobench/server/protocol/protocol.h"
#include "servobench/server/service/result_store.h"

namespace servobench::server {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
namespace proto = protocol;

inline std::int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

class Session;

// A job from acceptance to its stored result.
struct Job {
  std::string id;
  json request_id;
  Scenario scenario;
  proto::SubmitOptions options;
  std::uint64_t session_id = 0;
  std::weak_ptr<Session> session;
  std::atomic<bool> cancel{false};
  std::atomic<bool> shutdown{false};  // cancelled by a server shutdown (stored as interrupted)
  std::atomic<std::int64_t> done_ticks{0};  // run: control ticks; montecarlo: trials
  std::int64_t total_ticks = 0;
  // Taken off its queue by a worker (or started on a remote job's thread):
  // from here a cancel or a shutdown stops it through `cancel`.
  std::atomic<bool> taken{false};
  // Running as the store says: set only once MarkRunning has committed, so
  // `status`, the dashboard and its event stream never report a job running
  // that the store (and hence the next start's attempt count) still has queued.
  std::atomic<bool> running{false};
  // kind montecarlo: the spec and the scenario without its montecarlo/variants sections.
  std::optional<MonteCarloSpec> montecarlo;
  std::string base_yaml;
  // Remote vehicles (controller type remote): the job runs on its own thread
  // with this lockstep to its controller connection (I/O thread fields).
  bool remote = false;
  std::unique_ptr<RemoteLink> link;
  std::uint64_t controller_session_id = 0;   // 0: none yet (options.controller "attach")
  std::weak_ptr<Session> controller;
  json controller_request_id;                // the attach's id
};

class Service::Impl {
 public:
  explicit Impl(const ServiceOptions& options) : options_(options), acceptor_(io_), signals_(io_) {}
  ~Impl() {
    // Started but never run (or Run() left early): do not leave workers behind.
    {
      std::lock_guard<std::mutex> lock(mutex_);
      workers_stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : workers_) {
      if (t.joinable()) t.join();
    }
    StopCheckThread();
    StopStoreThread();
  }

  Status Start();
  void Run();
  void Stop() {
    asio::post(io_, [this] { Shutdown(); });
  }

  // Called on the I/O thread by sessions.
  void OnRequest(const std::shared_ptr<Session>& session, proto::Request request);
  void OnDisconnect(std::uint64_t session_id);
  // A `command` the parser refused: the error is sent; its job's lockstep fails.
  void OnBadCommand(const std::shared_ptr<Session>& s, const proto::RequestError& error);
  // Whether a connection has a job queued or running (it is then not idle).
  bool HasActiveJobs(const std::set<std::string>& jobs);

  std::uint16_t port() const { return port_; }
  int interrupted_on_start() const { return interrupted_on_start_; }
  int resumed_on_start() const { return store_ ? store_->resumed_on_open() : 0; }
  int given_up_on_start() const { return store_ ? store_->given_up_on_open() : 0; }
  const ServiceOptions& options() const { return options_; }
  asio::io_context& io() { return io_; }
  const ResultStore& store() const { return *store_; }
  json ActiveJobs();
  void OnShutdown(std::function<void()> hook) { shutdown_hooks_.push_back(std::move(hook)); }

 private:
  void Accept();
  void Shutdown();
  // Start with options_.resume: the stored queued jobs, checked again and
  // queued in submission order, round-robin between their clients.
  void RequeueStored();
  // Whether a stopping server leaves this job queued in the store for the next start.
  bool Resumable(const Job& job) const { return options_.resume && job.options.detach && !job.remote; }
  void WorkerLoop();
  std::shared_ptr<Job> NextJob();  // blocks; nullptr on shutdown
  void RunJob(const std::shared_ptr<Job>& job);
  // What a run ended as: its metrics, and the state and error to store.
  struct JobOutcome {
    json metrics;
    JobState state = JobState::kFinished;
    std::string error_text;
  };
  JobOutcome Execute(const std::shared_ptr<Job>& job);  // worker thread; progress events go to the I/O thread
  EpisodeOptions EpisodeOptionsFor(const std::shared_ptr<Job>& job);
  McRunResult RunMonteCarloJob(const std::shared_ptr<Job>& job);
  // Stores a job that did not run as ended (cancelled or interrupted, `why`
  // in its error). Best effort: there is nobody to tell when the store
  // fails, and a row left queued is marked interrupted by the next start.
  void FinishUnrun(const std::string& job_id, JobState state, const std::string& why);
  json JobStatus(const std::string& job_id);

  // A submit goes through three threads. The I/O thread applies the cheap
  // check (the connection's queue limit) and hands it to the check thread,
  // which parses and validates the scenario: a scenario can take seconds to
  // check (100000 YAML nodes, 100 Monte Carlo variants, 10000 vehicles) and
  // the I/O thread must keep serving every other connection meanwhile. The
  // check thread posts the job back (OnChecked), the I/O thread hands its row
  // to the store thread, and the job is queued once stored (OnStored). One
  // check thread keeps one connection's submits in order.
  void HandleSubmit(const std::shared_ptr<Session>& s, const json& id, proto::Submit submit);
  void HandleResubmit(const std::shared_ptr<Session>& s, const json& id, const proto::ResubmitRequest& resubmit);
  struct PendingCheck {
    proto::Submit submit;
    std::weak_ptr<Session> session;
    std::uint64_t session_id = 0;
    std::string peer;
    json request_id;
  };
  struct CheckedSubmit {
    std::shared_ptr<Job> job;  // null when the scenario was refused
    JobRecord record;          // job_id still empty
    json error;                // the error reply otherwise
  };
  CheckedSubmit Check(const PendingCheck& item) const;  // check thread; touches no shared state
  void CheckLoop();
  void StopCheckThread();
  void OnChecked(const PendingCheck& item, CheckedSubmit checked);

  // Group commit of accepted jobs: the I/O thread hands new rows to the
  // store thread, which inserts all that are waiting in one transaction (one
  // fsync) and posts them back; only then is a job queued and `accepted`
  // sent, so "accepted means stored" holds while the I/O thread never waits
  // for the disk on a submit.
  struct PendingInsert {
    JobRecord record;
    std::shared_ptr<Job> job;
    std::weak_ptr<Session> session;
    json request_id;
  };
  void StoreLoop();
  void StopStoreThread();
  void OnStored(PendingInsert& item, const Status& stored);
  void HandleCancel(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id);
  // Remote controllers: attach, a command, a command the parser refused.
  void HandleAttach(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id);
  void HandleCommand(const std::shared_ptr<Session>& s, const json& id, proto::CommandRequest command);
  // A remote job's controller connection is known: start its thread.
  void ConnectController(const std::shared_ptr<Job>& job, const std::shared_ptr<Session>& s, const json& event_id);
  void StartRemoteJob(const std::shared_ptr<Job>& job);
  // The job of `command`/`attach` while it is queued or running, or the error reply.
  std::shared_ptr<Job> FindActive(const std::string& job_id, const char* field, const std::shared_ptr<Session>& s,
                                  const json& id);
  void HandleStatus(const std::shared_ptr<Session>& s, const json& id, const proto::StatusRequest& status);
  void HandleResult(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id);
  void HandleList(const std::shared_ptr<Session>& s, const json& id, int limit);

  ServiceOptions options_;
  asio::io_context io_;
  tcp::acceptor acceptor_;
  asio::signal_set signals_;
  std::uint16_t port_ = 0;
  int interrupted_on_start_ = 0;
  std::unique_ptr<ResultStore> store_;
  std::uint64_t next_session_id_ = 1;
  std::map<std::uint64_t, std::weak_ptr<Session>> sessions_;  // I/O thread only
  bool stopping_ = false;                                      // I/O thread only
  std::vector<std::function<void()>> shutdown_hooks_;          // Service::OnShutdown

  // Scheduling state, shared with the workers.
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<std::uint64_t, std::deque<std::shared_ptr<Job>>> queues_;  // per connection
  std::uint64_t last_served_session_ = 0;
  std::map<std::string, std::shared_ptr<Job>> active_;  // queued or running
  bool workers_stop_ = false;
  std::vector<std::thread> workers_;
  // Remote jobs, one thread each outside the worker pool (a job waiting on
  // its client must not hold a worker); joined when they end or in Run().
  std::map<std::string, std::thread> remote_threads_;

  // Check thread (scenario parsing off the I/O thread).
  std::mutex check_mutex_;
  std::condition_variable check_cv_;
  std::deque<PendingCheck> checks_;
  bool checks_stop_ = false;
  std::thread check_thread_;

  // Store thread (group commit).
  std::mutex insert_mutex_;
  std::condition_variable insert_cv_;
  std::vector<PendingInsert> inserts_;
  bool inserts_stop_ = false;
  std::thread store_thread_;
};

}  // namespace servobench::server
