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
#include <variant>
#include <vector>

#include <csignal>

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
namespace {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
namespace proto = protocol;

std::int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

bool IsLoopbackAddress(const std::string& address) {
  if (address == "localhost") return true;
  boost::system::error_code ec;
  const auto a = asio::ip::make_address(address, ec);
  return !ec && a.is_loopback();
}

std::optional<std::string> ServiceOptions::Validate() const {
  if (workers < 0) return "--workers: must be >= 0, got " + std::to_string(workers);
  if (max_line_bytes < 1024) return "--max-line-bytes: must be >= 1024, got " + std::to_string(max_line_bytes);
  if (max_queued_per_connection < 1) {
    return "--max-queued: must be >= 1, got " + std::to_string(max_queued_per_connection);
  }
  // !(x >= 0) also rejects NaN.
  if (!(line_timeout_s >= 0.0) || line_timeout_s > 86400.0) {
    return "--line-timeout-s: must be in [0, 86400] (0: none), got " + std::to_string(line_timeout_s);
  }
  if (!(idle_timeout_s >= 0.0) || idle_timeout_s > 86400.0 * 365) {
    return "--idle-timeout-s: must be in [0, 31536000] (0: none), got " + std::to_string(idle_timeout_s);
  }
  if (controller_timeout_ms < 1 || controller_timeout_ms > 3600000) {
    return "--controller-timeout-ms: must be in [1, 3600000], got " + std::to_string(controller_timeout_ms);
  }
  if (max_output_bytes < (64u << 10)) {
    return "--max-output-bytes: must be >= 65536, got " + std::to_string(max_output_bytes);
  }
  if (!IsLoopbackAddress(listen_address) && token.empty()) {
    return "--listen " + listen_address + ": a non-loopback address needs a token (--token-file)";
  }
  if (auto e = limits.Validate()) return *e;
  return std::nullopt;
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

// One connection: reads lines, hands requests to the service, writes replies
// in order. Lives on the I/O thread only.
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(Service::Impl& service, tcp::socket socket, std::uint64_t id)
      : service_(service),
        socket_(std::move(socket)),
        timer_(socket_.get_executor()),
        framer_(service.options().max_line_bytes),
        id_(id),
        last_request_(Clock::now()) {
    boost::system::error_code ec;
    const auto peer = socket_.remote_endpoint(ec);
    peer_ = ec ? std::string("unknown") : peer.address().to_string() + ":" + std::to_string(peer.port());
  }

  void Start() {
    Read();
    ArmTimer();
  }
  std::uint64_t id() const { return id_; }
  const std::string& peer() const { return peer_; }
  bool authorized() const { return authorized_ || service_.options().token.empty(); }
  void set_authorized() { authorized_ = true; }
  std::set<std::string>& jobs() { return jobs_; }
  std::set<std::string>& controlled() { return controlled_; }  // jobs this connection is the controller of
  int& pending_submits() { return pending_submits_; }  // submits being checked or stored, not yet queued
  bool closed() const { return closed_; }

  void Send(const json& message) {
    if (closed_) return;
    std::string line = proto::Serialize(message);
    pending_bytes_ += line.size();
    if (pending_bytes_ > service_.options().max_output_bytes) {
      // The client reads nothing back: do not buffer without bound. No
      // error reply: it would only queue behind what was not read.
      Close();
      return;
    }
    out_.push_back(std::move(line));
    if (!writing_) Write();
  }

  // A line built elsewhere (the lockstep events), with its '\n'.
  void SendLine(std::string line) {
    if (closed_) return;
    pending_bytes_ += line.size();
    if (pending_bytes_ > service_.options().max_output_bytes) {
      Close();
      return;
    }
    out_.push_back(std::move(line));
    if (!writing_) Write();
  }

  // Sends the last message, then closes (errors that end the connection).
  void SendAndClose(const json& message) {
    Send(message);
    close_after_write_ = true;
    if (!writing_) Close();
  }

  void Close() {
    if (closed_) return;
    closed_ = true;
    timer_.cancel();
    boost::system::error_code ec;
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
    if (!writing_) {
      out_.clear();  // a write in flight still uses out_.front(); its handler clears
      pending_bytes_ = 0;
    }
    service_.OnDisconnect(id_);
  }

 private:
  using Clock = std::chrono::steady_clock;

  // One timer per connection, set to the earliest of: the line deadline
  // (first byte of an unfinished line + line_timeout_s) and the idle
  // deadline (last request + idle_timeout_s). When it fires, the deadline
  // that passed closes the connection with a `timeout` error; an idle
  // deadline reached while a job of this connection is queued or running
  // only moves on (waiting for a result is not idleness).
  void ArmTimer() {
    if (closed_ || close_after_write_) return;
    const ServiceOptions& o = service_.options();
    std::optional<Clock::time_point> deadline;
    if (line_started_ && o.line_timeout_s > 0) deadline = *line_started_ + ToDuration(o.line_timeout_s);
    if (o.idle_timeout_s > 0) {
      const auto idle = last_request_ + ToDuration(o.idle_timeout_s);
      if (!deadline || idle < *deadline) deadline = idle;
    }
    if (!deadline) return;
    timer_.expires_at(*deadline);  // cancels a pending wait (its handler sees operation_aborted)
    timer_.async_wait([this, self = shared_from_this()](boost::system::error_code ec) {
      if (ec || closed_ || close_after_write_) return;
      OnTimer();
    });
  }

  void OnTimer() {
    const ServiceOptions& o = service_.options();
    const auto now = Clock::now();
    if (line_started_ && o.line_timeout_s > 0 && now >= *line_started_ + ToDuration(o.line_timeout_s)) {
      SendAndClose(proto::Error(nullptr, proto::ErrorCode::kTimeout,
                                "a line was started " + FormatSeconds(o.line_timeout_s) +
                                    " s ago and not finished (--line-timeout-s); closing the connection"));
      return;
    }
    if (o.idle_timeout_s > 0 && now >= last_request_ + ToDuration(o.idle_timeout_s)) {
      if (pending_submits_ > 0 || service_.HasActiveJobs(jobs_) || service_.HasActiveJobs(controlled_)) {
        last_request_ = now;
      } else {
        SendAndClose(proto::Error(nullptr, proto::ErrorCode::kTimeout,
                                  "no request for " + FormatSeconds(o.idle_timeout_s) +
                                      " s and no job queued or running (--idle-timeout-s); closing the connection"));
        return;
      }
    }
    ArmTimer();
  }

  static Clock::duration ToDuration(double seconds) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  }
  static std::string FormatSeconds(double seconds) {
    std::ostringstream os;
    os << seconds;
    return os.str();
  }

  void Read() {
    auto self = shared_from_this();
    socket_.async_read_some(asio::buffer(buffer_), [this, self](boost::system::error_code ec, std::size_t n) {
      if (ec) {
        Close();
        return;
      }
      framer_.Append(std::string_view(buffer_.data(), n));
      std::string line;
      bool popped = false;
      for (;;) {
        if (closed_ || close_after_write_) return;
        const auto next = framer_.Pop(&line);
        if (next == proto::LineFramer::Next::kNeedMore) break;
        popped = true;
        if (next == proto::LineFramer::Next::kTooLong) {
          SendAndClose(proto::Error(nullptr, proto::ErrorCode::kLineTooLong,
                                    "line longer than " + std::to_string(service_.options().max_line_bytes) +
                                        " bytes; closing the connection"));
          return;
        }
        if (line.empty()) continue;
        // Lockstep commands in the layout the C++ client writes skip the JSON tree.
        if (authorized() && line.starts_with("{\"type\":\"command\",")) {
          proto::Request command;
          if (lockstep::ReadCommandLine(line, command)) {
            service_.OnRequest(self, std::move(command));
            continue;
          }
        }
        auto parsed = proto::ParseRequest(line);
        if (auto* err = std::get_if<proto::RequestError>(&parsed)) {
          if (!authorized()) {
            SendAndClose(proto::Error(err->id, proto::ErrorCode::kUnauthorized, "the first request must be hello with the token"));
            return;
          }
          Send(proto::Error(err->id, err->code, err->message));
          if (err->type == "command") service_.OnBadCommand(self, *err);
          continue;
        }
        service_.OnRequest(self, std::move(std::get<proto::Request>(parsed)));
      }
      if (closed_ || close_after_write_) return;
      // The line clock runs from the first byte of the line still unfinished.
      const auto now = Clock::now();
      if (popped) last_request_ = now;
      if (framer_.buffered() == 0) {
        line_started_.reset();
      } else if (popped || !line_started_) {
        line_started_ = now;
      }
      ArmTimer();
      Read();
    });
  }

  void Write() {
    writing_ = true;
    auto self = shared_from_this();
    asio::async_write(socket_, asio::buffer(out_.front()), [this, self](boost::system::error_code ec, std::size_t) {
      pending_bytes_ -= out_.front().size();
      out_.pop_front();
      writing_ = false;
      if (ec || closed_) {
        out_.clear();
        pending_bytes_ = 0;
        Close();
        return;
      }
      if (!out_.empty()) {
        Write();
      } else if (close_after_write_) {
        Close();
      }
    });
  }

  Service::Impl& service_;
  tcp::socket socket_;
  asio::steady_timer timer_;
  proto::LineFramer framer_;
  std::uint64_t id_;
  Clock::time_point last_request_;                 // last complete line (or the connection)
  std::optional<Clock::time_point> line_started_;  // first byte of the unfinished line
  std::string peer_;
  std::array<char, 64 * 1024> buffer_{};
  std::deque<std::string> out_;
  std::size_t pending_bytes_ = 0;
  bool writing_ = false;
  bool closed_ = false;
  bool close_after_write_ = false;
  bool authorized_ = false;
  int pending_submits_ = 0;
  std::set<std::string> jobs_;
  std::set<std::string> controlled_;
};

Status Service::Impl::Start() {
  if (auto e = options_.Validate()) return Error(*e);
  Result<std::unique_ptr<ResultStore>> store =
      ResultStore::Open(options_.data_dir, StoreRecovery{options_.resume, options_.max_attempts});
  if (!store) return Error("--data-dir: " + store.error().message);
  store_ = std::move(store).value();
  interrupted_on_start_ = store_->interrupted_on_open();
  if (options_.resume) RequeueStored();
  boost::system::error_code ec;
  const std::string host = options_.listen_address == "localhost" ? "127.0.0.1" : options_.listen_address;
  const auto address = asio::ip::make_address(host, ec);
  if (ec) return Error("--listen " + options_.listen_address + ": not an IP address (" + ec.message() + ")");
  const tcp::endpoint endpoint(address, options_.port);
  acceptor_.open(endpoint.protocol(), ec);
  if (!ec) acceptor_.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) acceptor_.bind(endpoint, ec);
  if (!ec) acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) {
    return Error("--listen " + options_.listen_address + ":" + std::to_string(options_.port) + ": " + ec.message());
  }
  port_ = acceptor_.local_endpoint().port();
  if (options_.handle_signals) {
    signals_.add(SIGINT);
    signals_.add(SIGTERM);
    signals_.async_wait([this](boost::system::error_code wait_ec, int) {
      if (!wait_ec) Shutdown();
    });
  }
  int workers = options_.workers > 0 ? options_.workers : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (int w = 0; w < workers; ++w) workers_.emplace_back([this] { WorkerLoop(); });
  store_thread_ = std::thread([this] { StoreLoop(); });
  check_thread_ = std::thread([this] { CheckLoop(); });
  Accept();
  return {};
}

void Service::Impl::Run() {
  io_.run();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    workers_stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : workers_) t.join();
  workers_.clear();
  // Remote jobs: cancelled by Shutdown (their lockstep wait wakes on the flag).
  std::map<std::string, std::thread> remote;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    remote.swap(remote_threads_);
  }
  for (auto& [jid, t] : remote) t.join();
  // Rows the store thread committed after the loop stopped: their OnStored
  // (posted, not run) marks them interrupted; everything else left in the
  // loop belongs to closed connections and finds nothing to do (OnChecked
  // drops what the check thread posts: nothing of it was stored).
  StopCheckThread();
  StopStoreThread();
  io_.restart();
  io_.poll();
  store_.reset();  // closes the database
}

void Service::Impl::StopStoreThread() {
  {
    std::lock_guard<std::mutex> lock(insert_mutex_);
    inserts_stop_ = true;
  }
  insert_cv_.notify_all();
  if (store_thread_.joinable()) store_thread_.join();
}

void Service::Impl::StopCheckThread() {
  {
    std::lock_guard<std::mutex> lock(check_mutex_);
    checks_stop_ = true;
  }
  check_cv_.notify_all();
  if (check_thread_.joinable()) check_thread_.join();
}

void Service::Impl::CheckLoop() {
  for (;;) {
    auto item = std::make_shared<PendingCheck>();
    {
      std::unique_lock<std::mutex> lock(check_mutex_);
      check_cv_.wait(lock, [this] { return checks_stop_ || !checks_.empty(); });
      if (checks_stop_) return;  // what is left belongs to connections being closed
      *item = std::move(checks_.front());
      checks_.pop_front();
    }
    if (options_.before_check) options_.before_check();
    auto checked = std::make_shared<CheckedSubmit>(Check(*item));
    asio::post(io_, [this, item, checked] { OnChecked(*item, std::move(*checked)); });
  }
}

void Service::Impl::StoreLoop() {
  for (;;) {
    auto batch = std::make_shared<std::vector<PendingInsert>>();
    {
      std::unique_lock<std::mutex> lock(insert_mutex_);
      insert_cv_.wait(lock, [this] { return inserts_stop_ || !inserts_.empty(); });
      if (inserts_.empty()) return;  // stopping, and nothing left to store
      batch->swap(inserts_);
    }
    std::vector<JobRecord> records;
    records.reserve(batch->size());
    for (const auto& item : *batch) records.push_back(item.record);
    auto stored = std::make_shared<std::vector<Status>>(store_->InsertBatch(records));
    asio::post(io_, [this, batch, stored] {
      for (std::size_t i = 0; i < batch->size(); ++i) OnStored((*batch)[i], (*stored)[i]);
    });
  }
}

void Service::Impl::OnStored(PendingInsert& item, const Status& stored) {
  const std::shared_ptr<Session> s = item.session.lock();
  if (s) --s->pending_submits();
  const std::shared_ptr<Job>& job = item.job;
  if (!stored) {
    if (s) {
      s->Send(proto::Error(item.request_id, proto::ErrorCode::kInternal,
                           "submit: cannot store the job: " + stored.error().message));
    }
    return;
  }
  if (stopping_) {
    if (!Resumable(*job)) FinishUnrun(job->id, JobState::kInterrupted, "server shut down before the job ran");
    return;
  }
  if ((!s || s->closed()) && !job->options.detach) {
    FinishUnrun(job->id, JobState::kCancelled, "the client disconnected before the job ran");
    return;
  }
  if (s) s->jobs().insert(job->id);
  if (job->remote) {
    job->link = std::make_unique<RemoteLink>(job->id, std::chrono::milliseconds(options_.controller_timeout_ms),
                                             &job->cancel);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      active_[job->id] = job;  // queued until its controller connection is known
    }
    if (s) s->Send(proto::Accepted(item.request_id, job->id));
    if (job->options.controller == proto::ControllerMode::kSubmitter) {
      if (s && !s->closed()) {
        ConnectController(job, s, item.request_id);
      } else {  // detached, and the submitter is already gone: nobody drives it
        StartRemoteJob(job);
      }
    }
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queues_[job->session_id].push_back(job);
    active_[job->id] = job;
  }
  if (s) s->Send(proto::Accepted(item.request_id, job->id));
  cv_.notify_one();
}

void Service::Impl::ConnectController(const std::shared_ptr<Job>& job, const std::shared_ptr<Session>& s,
                                      const json& event_id) {
  job->controller_session_id = s->id();
  job->controller = s;
  job->controller_request_id = event_id;
  s->controlled().insert(job->id);
  std::weak_ptr<Session> weak = s;
  job->link->Connect(
      [this, weak](std::string line) {
        asio::post(io_, [weak, line = std::move(line)]() mutable {
          if (auto session = weak.lock()) session->SendLine(std::move(line));
        });
      },
      event_id);
  StartRemoteJob(job);
}

void Service::Impl::StartRemoteJob(const std::shared_ptr<Job>& job) {
  if (!job->controller_session_id) {
    // Nobody to drive it (a detached job whose submitter left before it was
    // stored): the lockstep fails at its first tick.
    job->link->Connect([](std::string) {}, nullptr);
    job->link->Fail(RemoteControllers::Failure::kDisconnected, "the controller connection closed");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  job->taken = true;
  const std::string id = job->id;
  remote_threads_[id] = std::thread([this, job, id] {
    RunJob(job);
    // Joined on the I/O thread (in Run() when the loop has stopped).
    asio::post(io_, [this, id] {
      std::thread t;
      {
        std::lock_guard<std::mutex> inner(mutex_);
        auto it = remote_threads_.find(id);
        if (it == remote_threads_.end()) return;
        t = std::move(it->second);
        remote_threads_.erase(it);
      }
      t.join();
    });
  });
}

std::shared_ptr<Job> Service::Impl::FindActive(const std::string& job_id, const char* field,
                                               const std::shared_ptr<Session>& s, const json& id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto a = active_.find(job_id);
    if (a != active_.end()) return a->second;
  }
  const auto record = store_->Get(job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, std::string(field) + ": no job '" + job_id + "'"));
  } else {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField,
                         std::string(field) + ": job '" + job_id + "' has ended (" + std::string(ToString(record->state)) +
                             ")"));
  }
  return nullptr;
}

void Service::Impl::HandleAttach(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id) {
  const std::shared_ptr<Job> job = FindActive(job_id, "attach.job_id", s, id);
  if (!job) return;
  std::string refused;
  if (!job->remote) {
    refused = "job '" + job_id + "' has no remote vehicles (controller type remote)";
  } else if (job->options.controller != proto::ControllerMode::kAttach) {
    refused = "job '" + job_id + "' is driven by its submitting connection (options.controller \"submitter\")";
  } else if (job->controller_session_id != 0) {
    refused = "job '" + job_id + "' already has a controller connection";
  }
  if (!refused.empty()) {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField, "attach.job_id: " + refused));
    return;
  }
  s->Send(proto::AttachedReply(id, job_id));
  ConnectController(job, s, id);
}

void Service::Impl::HandleCommand(const std::shared_ptr<Session>& s, const json& id, proto::CommandRequest command) {
  const std::shared_ptr<Job> job = FindActive(command.job_id, "command.job_id", s, id);
  if (!job) return;
  if (!job->remote || job->controller_session_id != s->id()) {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField,
                         "command.job_id: this connection is not the controller connection of job '" + command.job_id +
                             "'"));
    return;
  }
  if (const auto refused = job->link->Deliver(std::move(command))) {
    s->Send(proto::Error(id, proto::ErrorCode::kBadField, *refused));
  }
}

void Service::Impl::OnBadCommand(const std::shared_ptr<Session>& s, const proto::RequestError& error) {
  // The job named by the line, else every job this connection drives.
  std::vector<std::shared_ptr<Job>> jobs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& jid : s->controlled()) {
      if (error.job_id && *error.job_id != jid) continue;
      auto a = active_.find(jid);
      if (a != active_.end() && a->second->link) jobs.push_back(a->second);
    }
  }
  for (const auto& job : jobs) job->link->Fail(RemoteControllers::Failure::kError, error.message);
}

void Service::Impl::Accept() {
  acceptor_.async_accept([this](boost::system::error_code ec, tcp::socket socket) {
    if (stopping_) return;
    if (!ec) {
      const std::uint64_t id = next_session_id_++;
      boost::system::error_code nodelay_ec;  // lockstep ticks are small lines both ways: no Nagle delay
      socket.set_option(tcp::no_delay(true), nodelay_ec);
      auto session = std::make_shared<Session>(*this, std::move(socket), id);
      sessions_[id] = session;
      session->Start();
    }
    Accept();
  });
}

void Service::Impl::Shutdown() {
  if (stopping_) return;
  stopping_ = true;
  boost::system::error_code ec;
  acceptor_.close(ec);
  signals_.cancel(ec);
  for (auto& hook : shutdown_hooks_) hook();
  // Cancel every job: queued ones are stored now, running ones when their
  // worker returns (it sees the flag within one control tick).
  std::vector<std::shared_ptr<Job>> queued;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto& [sid, q] : queues_) {
      for (auto& j : q) queued.push_back(j);
    }
    queues_.clear();
    for (auto& [jid, j] : active_) {
      j->shutdown = true;
      j->cancel = true;
      if (j->link) j->link->Wake();
      // A remote job still waiting for its controller to attach never ran.
      if (j->remote && !j->taken) queued.push_back(j);
    }
    workers_stop_ = true;
  }
  cv_.notify_all();
  for (auto& j : queued) {
    if (!Resumable(*j)) FinishUnrun(j->id, JobState::kInterrupted, "server shut down before the job ran");
    std::lock_guard<std::mutex> lock(mutex_);
    active_.erase(j->id);
  }
  // Close every connection (OnDisconnect then finds nothing left to cancel).
  std::vector<std::shared_ptr<Session>> open;
  for (auto& [sid, weak] : sessions_) {
    if (auto s = weak.lock()) open.push_back(s);
  }
  sessions_.clear();
  for (auto& s : open) s->Close();
  // io_.run() returns when the last handler is done; the workers post their
  // final events into a stopped loop, which drops them (nobody is connected).
  io_.stop();
}

void Service::Impl::OnDisconnect(std::uint64_t session_id) {
  auto it = sessions_.find(session_id);
  if (it == sessions_.end()) return;
  std::set<std::string> jobs;
  std::set<std::string> controlled;
  if (auto s = it->second.lock()) {
    jobs = s->jobs();
    controlled = s->controlled();
  }
  sessions_.erase(it);
  // The jobs this connection drove end with controller_disconnected (stored
  // as finished, with the metrics), also when it submitted them: the
  // controller leaving is a result of the flight, not a cancel.
  std::vector<std::shared_ptr<Job>> waiting;  // remote jobs of this submitter that never got a controller
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& jid : controlled) {
      auto a = active_.find(jid);
      if (a != active_.end() && a->second->link) {
        a->second->link->Fail(RemoteControllers::Failure::kDisconnected, "the controller connection closed");
      }
    }
    for (const auto& jid : jobs) {
      auto a = active_.find(jid);
      if (a == active_.end() || !a->second->remote || a->second->options.detach) continue;
      if (!a->second->taken) {
        waiting.push_back(a->second);
        active_.erase(a);
      }
    }
  }
  for (auto& j : waiting) FinishUnrun(j->id, JobState::kCancelled, "the client disconnected before the job ran");
  // Cancel this connection's jobs unless detached.
  std::vector<std::shared_ptr<Job>> dropped;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto q = queues_.find(session_id);
    if (q != queues_.end()) {
      std::deque<std::shared_ptr<Job>> keep;
      for (auto& j : q->second) {
        if (j->options.detach) {
          keep.push_back(j);
        } else {
          dropped.push_back(j);
        }
      }
      if (keep.empty()) {
        queues_.erase(q);
      } else {
        q->second = std::move(keep);
      }
    }
    for (const auto& jid : jobs) {
      auto a = active_.find(jid);
      if (a == active_.end() || !a->second->taken || a->second->options.detach) continue;
      if (a->second->controller_session_id == session_id) continue;  // controller_disconnected above
      a->second->cancel = true;
      if (a->second->link) a->second->link->Wake();
    }
    for (auto& j : dropped) active_.erase(j->id);
  }
  for (auto& j : dropped) FinishUnrun(j->id, JobState::kCancelled, "the client disconnected before the job ran");
}

bool Service::Impl::HasActiveJobs(const std::set<std::string>& jobs) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& jid : jobs) {
    if (active_.count(jid) > 0) return true;
  }
  return false;
}

void Service::Impl::OnRequest(const std::shared_ptr<Session>& s, proto::Request request) {
  const json& id = request.id;
  if (auto* hello = std::get_if<proto::Hello>(&request.body)) {
    // Version and token (compared in constant time); a bad token ends the connection.
    if (auto refused = proto::CheckHello(id, *hello, options_.token)) {
      if (proto::ClosesConnection(refused->code)) {
        s->SendAndClose(proto::Error(*refused));
      } else {
        s->Send(proto::Error(*refused));
      }
      return;
    }
    s->set_authorized();
    s->Send(proto::HelloReply(id, kSoftwareVersion));
    return;
  }
  if (!s->authorized()) {
    s->SendAndClose(proto::Error(id, proto::ErrorCode::kUnauthorized, "the first request must be hello with the token"));
    return;
  }
  if (stopping_) {
    s->Send(proto::Error(id, proto::ErrorCode::kShuttingDown, "the server is shutting down"));
    return;
  }
  if (auto* submit = std::get_if<proto::Submit>(&request.body)) {
    HandleSubmit(s, id, std::move(*submit));
  } else if (auto* cancel = std::get_if<proto::CancelRequest>(&request.body)) {
    HandleCancel(s, id, cancel->job_id);
  } else if (auto* status = std::get_if<proto::StatusRequest>(&request.body)) {
    HandleStatus(s, id, *status);
  } else if (auto* result = std::get_if<proto::ResultRequest>(&request.body)) {
    HandleResult(s, id, result->job_id);
  } else if (auto* list = std::get_if<proto::ListRequest>(&request.body)) {
    HandleList(s, id, list->limit);
  } else if (auto* attach = std::get_if<proto::AttachRequest>(&request.body)) {
    HandleAttach(s, id, attach->job_id);
  } else if (auto* command = std::get_if<proto::CommandRequest>(&request.body)) {
    HandleCommand(s, id, std::move(*command));
  } else if (auto* resubmit = std::get_if<proto::ResubmitRequest>(&request.body)) {
    HandleResubmit(s, id, *resubmit);
  }
}

void Service::Impl::HandleStatus(const std::shared_ptr<Session>& s, const json& id,
                                 const proto::StatusRequest& status) {
  json jobs = json::array();
  if (status.job_id) {
    json one = JobStatus(*status.job_id);
    if (one.is_null()) {
      s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "status.job_id: no job '" + *status.job_id + "'"));
      return;
    }
    jobs.push_back(one);
  } else {
    for (const auto& jid : s->jobs()) {
      json one = JobStatus(jid);
      if (!one.is_null()) jobs.push_back(one);
    }
  }
  s->Send(proto::StatusReply(id, jobs));
}

void Service::Impl::HandleResult(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id) {
  const auto record = store_->Get(job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "result.job_id: no job '" + job_id + "'"));
    return;
  }
  json metrics = nullptr;
  if (!record->metrics_json.empty()) metrics = json::parse(record->metrics_json, nullptr, false);
  json reply = proto::ResultReply(id, record->job_id, ToString(record->state), metrics);
  if (!record->error.empty()) reply["error"] = record->error;
  s->Send(reply);
}

void Service::Impl::HandleList(const std::shared_ptr<Session>& s, const json& id, int limit) {
  json jobs = json::array();
  for (const auto& r : store_->List(limit)) {
    jobs.push_back({{"job_id", r.job_id},
                    {"kind", r.kind},
                    {"state", ToString(r.state)},
                    {"scenario", r.scenario_name},
                    {"scenario_hash", r.scenario_hash},
                    {"submitted_unix_ms", r.submitted_unix_ms},
                    {"finished_unix_ms", r.finished_unix_ms}});
  }
  s->Send(proto::ListReply(id, jobs));
}

void Service::Impl::HandleSubmit(const std::shared_ptr<Session>& s, const json& id, proto::Submit submit) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    int mine = 0;
    for (const auto& jid : s->jobs()) mine += active_.count(jid) > 0 ? 1 : 0;
    mine += s->pending_submits();
    if (mine >= options_.max_queued_per_connection) {
      s->Send(proto::Error(id, proto::ErrorCode::kQueueFull,
                           "submit: this connection has " + std::to_string(mine) + " queued or running jobs, the limit is " +
                               std::to_string(options_.max_queued_per_connection)));
      return;
    }
  }
  ++s->pending_submits();
  {
    std::lock_guard<std::mutex> lock(check_mutex_);
    checks_.push_back(PendingCheck{std::move(submit), s, s->id(), s->peer(), id});
  }
  check_cv_.notify_one();
}

namespace {

// The row of a checked submit (job_id and submitted_unix_ms still unset).
JobRecord NewJobRecord(const proto::Submit& submit, const Job& job, const std::string& peer) {
  JobRecord record;
  record.kind = job.montecarlo ? "montecarlo" : "run";
  record.state = JobState::kQueued;
  record.scenario_name = job.scenario.name;
  record.scenario_yaml = submit.scenario_yaml;
  record.scenario_hash = Sha256Hex(submit.scenario_yaml);
  record.software_version = std::string(kSoftwareVersion);
  json options_json = {{"detach", submit.options.detach}};
  if (submit.options.seed) options_json["seed"] = *submit.options.seed;
  if (submit.options.trials) options_json["trials"] = *submit.options.trials;
  if (job.remote) options_json["controller"] = std::string(proto::ToString(submit.options.controller));
  record.options_json = options_json.dump();
  record.client = peer;
  record.detached = submit.options.detach;
  return record;
}

// The submit a stored row came from (the inverse of NewJobRecord): its
// scenario text, kind and options. For a resumed or resubmitted job.
proto::Submit StoredSubmit(const JobRecord& record) {
  proto::Submit submit;
  submit.scenario_yaml = record.scenario_yaml;
  submit.kind = record.kind == "montecarlo" ? proto::JobKind::kMonteCarlo : proto::JobKind::kRun;
  const json stored = json::parse(record.options_json.empty() ? "{}" : record.options_json, nullptr, false);
  if (!stored.is_object()) return submit;
  if (stored.contains("seed") && stored["seed"].is_number_unsigned()) submit.options.seed = stored["seed"].get<std::uint64_t>();
  if (stored.contains("trials") && stored["trials"].is_number_integer()) submit.options.trials = stored["trials"].get<int>();
  if (stored.contains("detach") && stored["detach"].is_boolean()) submit.options.detach = stored["detach"].get<bool>();
  if (stored.value("controller", "") == "attach") {
    submit.options.controller = proto::ControllerMode::kAttach;
    submit.options.controller_given = true;
  }
  return submit;
}

}  // namespace

// A stored job submitted again, by this connection: the same path (checks,
// queue limit, store, `accepted`) as the submit it came from.
void Service::Impl::HandleResubmit(const std::shared_ptr<Session>& s, const json& id,
                                   const proto::ResubmitRequest& resubmit) {
  const auto record = store_->Get(resubmit.job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "resubmit.job_id: no job '" + resubmit.job_id + "'"));
    return;
  }
  proto::Submit submit = StoredSubmit(*record);
  submit.options.detach = resubmit.detach;
  HandleSubmit(s, id, std::move(submit));
}

Service::Impl::CheckedSubmit Service::Impl::Check(const PendingCheck& item) const {
  const proto::Submit& submit = item.submit;
  const json& id = item.request_id;
  CheckedSubmit out;
  std::optional<MonteCarloSpec> montecarlo;
  std::string scenario_yaml = submit.scenario_yaml;
  if (submit.kind == proto::JobKind::kMonteCarlo) {
    if (submit.scenario_yaml.size() > options_.limits.max_scenario_bytes) {
      out.error = proto::Error(id, proto::ErrorCode::kLimitExceeded,
                               "scenario: " + std::to_string(submit.scenario_yaml.size()) + " bytes, the limit is " +
                                   std::to_string(options_.limits.max_scenario_bytes) + " (--max-scenario-bytes)");
      return out;
    }
    MonteCarloLoad mc = ParseMonteCarlo(submit.scenario_yaml);
    if (!mc.spec) {
      out.error = proto::Error(id, proto::ErrorCode::kScenarioInvalid, mc.error);
      return out;
    }
    if (submit.options.trials) mc.spec->trials = *submit.options.trials;
    if (mc.spec->trials > options_.limits.max_trials) {
      out.error = proto::Error(id, proto::ErrorCode::kLimitExceeded,
                               "montecarlo.trials: " + std::to_string(mc.spec->trials) + ", the limit is " +
                                   std::to_string(options_.limits.max_trials) + " (--max-trials)");
      return out;
    }
    montecarlo = std::move(mc.spec);
    scenario_yaml = std::move(mc.base_yaml);  // the limits below apply to the base scenario
  }
  JobCheck check = CheckScenario(scenario_yaml, options_.limits);
  if (!check.scenario) {
    out.error = proto::Error(id,
                             check.error_kind == JobCheckError::kLimitExceeded ? proto::ErrorCode::kLimitExceeded
                                                                               : proto::ErrorCode::kScenarioInvalid,
                             check.error);
    return out;
  }
  const auto has_remote = [](const Scenario& scenario) {
    for (const VehicleSpec& v : scenario.vehicles) {
      if (v.controller.type == controllers::kRemoteControllerType) return true;
    }
    return false;
  };
  bool remote = has_remote(*check.scenario);
  // A Monte Carlo variant may make a vehicle remote (its controller override).
  for (int v = 0; montecarlo && !remote && !montecarlo->variants.empty() && v < montecarlo->VariantCount(); ++v) {
    const ScenarioLoad trial = ParseScenario(ExpandTrial(*montecarlo, scenario_yaml, 0, v).yaml);
    remote = trial.scenario && has_remote(*trial.scenario);
  }
  if (!remote && submit.options.controller == proto::ControllerMode::kAttach) {
    out.error = proto::Error(id, proto::ErrorCode::kBadField,
                             "submit.options.controller: \"attach\" needs a vehicle with controller type remote; the "
                             "scenario has none");
    return out;
  }
  auto job = std::make_shared<Job>();
  job->remote = remote;
  job->request_id = id;
  job->scenario = std::move(*check.scenario);
  job->options = submit.options;
  job->session_id = item.session_id;
  job->session = item.session;
  job->total_ticks = std::llround(job->scenario.DurationS() / job->scenario.world.control_period_s);
  if (montecarlo) {
    const int variants = std::max<int>(1, static_cast<int>(montecarlo->variants.size()));
    job->total_ticks = static_cast<std::int64_t>(montecarlo->trials) * variants;
    job->base_yaml = scenario_yaml;
    job->montecarlo = std::move(montecarlo);
  }
  out.record = NewJobRecord(submit, *job, item.peer);
  out.job = std::move(job);
  return out;
}

void Service::Impl::OnChecked(const PendingCheck& item, CheckedSubmit checked) {
  const std::shared_ptr<Session> s = item.session.lock();
  const bool gone = !s || s->closed();
  if (!checked.job) {  // refused
    if (s) --s->pending_submits();
    if (!gone && !stopping_) s->Send(checked.error);
    return;
  }
  // Nothing is stored yet: a stopping server (it has closed every
  // connection) drops the submit, and so does a connection that is gone,
  // unless the job was to outlive it (detach), as in OnStored.
  if (stopping_ || (gone && !checked.job->options.detach)) {
    if (s) --s->pending_submits();
    return;
  }
  JobRecord record = std::move(checked.record);
  record.job_id = store_->NextJobId();
  record.submitted_unix_ms = NowUnixMs();
  checked.job->id = record.job_id;
  {
    std::lock_guard<std::mutex> lock(insert_mutex_);
    inserts_.push_back(PendingInsert{std::move(record), checked.job, s, item.request_id});
  }
  insert_cv_.notify_one();  // queued and `accepted` in OnStored, once the row is durable
}

void Service::Impl::HandleCancel(const std::shared_ptr<Session>& s, const json& id, const std::string& job_id) {
  std::shared_ptr<Job> queued;
  bool running = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto a = active_.find(job_id);
    if (a != active_.end()) {
      if (a->second->taken) {
        a->second->cancel = true;
        if (a->second->link) a->second->link->Wake();
        running = true;
      } else {
        queued = a->second;
        auto& q = queues_[queued->session_id];
        q.erase(std::remove(q.begin(), q.end(), queued), q.end());
        if (q.empty()) queues_.erase(queued->session_id);
        active_.erase(a);
      }
    }
  }
  if (queued) {
    FinishUnrun(job_id, JobState::kCancelled, "cancelled before it ran");
    s->Send(proto::CancelledReply(id, job_id));
    // The submitter's result event, as for a job cancelled while running.
    if (auto owner = queued->session.lock()) owner->Send(proto::ResultReply(queued->request_id, job_id, "cancelled", nullptr));
    return;
  }
  if (running) {
    s->Send(proto::CancelledReply(id, job_id));  // its result event follows when the worker stops
    return;
  }
  const auto record = store_->Get(job_id);
  if (!record) {
    s->Send(proto::Error(id, proto::ErrorCode::kUnknownJob, "cancel.job_id: no job '" + job_id + "'"));
    return;
  }
  s->Send(proto::Error(id, proto::ErrorCode::kBadField,
                       "cancel.job_id: job '" + job_id + "' already ended (" + std::string(ToString(record->state)) + ")"));
}

json Service::Impl::JobStatus(const std::string& job_id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto a = active_.find(job_id);
    if (a != active_.end()) {
      const Job& j = *a->second;
      return {{"job_id", j.id},
              {"state", j.running ? "running" : "queued"},
              {"done", j.done_ticks.load()},
              {"total", j.total_ticks},
              {"unit", j.montecarlo ? "trials" : "ticks"}};
    }
  }
  const auto record = store_->Get(job_id);
  if (!record) return nullptr;
  return {{"job_id", record->job_id}, {"state", ToString(record->state)}, {"error", record->error}};
}

void Service::Impl::FinishUnrun(const std::string& job_id, JobState state, const std::string& why) {
  static_cast<void>(store_->Finish(job_id, state, "", why, NowUnixMs()));
}

std::shared_ptr<Job> Service::Impl::NextJob() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [this] { return workers_stop_ || !queues_.empty(); });
  if (workers_stop_) return nullptr;
  // Round-robin over connections: the first session after the last served one.
  auto it = queues_.upper_bound(last_served_session_);
  if (it == queues_.end()) it = queues_.begin();
  std::shared_ptr<Job> job = it->second.front();
  it->second.pop_front();
  last_served_session_ = it->first;
  if (it->second.empty()) queues_.erase(it);
  job->taken = true;  // reported running once the store says so (RunJob)
  return job;
}

void Service::Impl::WorkerLoop() {
  while (auto job = NextJob()) RunJob(job);
}

void Service::Impl::RunJob(const std::shared_ptr<Job>& job) {
  if (options_.before_job) options_.before_job(job->id);
  // The store first, then memory: a job is reported running only once its
  // row says so, and a job the store cannot mark running is not run (its
  // attempt could not be counted if the server died during it).
  JobOutcome outcome;
  if (Status marked = store_->MarkRunning(job->id, NowUnixMs()); !marked) {
    outcome.state = JobState::kFailed;
    outcome.error_text = "not run: the result store could not mark it running (" + marked.error().message + ")";
  } else {
    job->running = true;
    outcome = Execute(job);
    if (job->shutdown && Resumable(*job) && store_->Requeue(job->id)) return;  // runs again after the restart
  }
  auto& [metrics, state, error_text] = outcome;
  // Stored (and committed) before it is announced.
  if (Status stored = store_->Finish(job->id, state, state == JobState::kFinished ? metrics.dump() : "", error_text,
                                     NowUnixMs());
      !stored) {
    state = JobState::kFailed;
    error_text = "the result could not be stored: " + stored.error().message;
  }
  json reply = proto::ResultReply(job->request_id, job->id, ToString(state), state == JobState::kFinished ? metrics : json());
  if (!error_text.empty()) reply["error"] = error_text;
  // The job stays active until its result is on its way, in the same I/O
  // handler: a connection waiting for it is never idle in between (the idle
  // timer could otherwise close it after the job ended and before the result
  // was sent). A cancel or status in that instant still sees the job
  // running; the result event that follows is what counts.
  asio::post(io_, [this, job, reply = std::move(reply)] {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      active_.erase(job->id);
    }
    if (auto s = job->session.lock()) s->Send(reply);
    // An attached controller connection learns the end of its job too (with the attach's id).
    if (job->remote && job->controller_session_id != 0 && job->controller_session_id != job->session_id) {
      if (auto c = job->controller.lock()) {
        json copy = reply;
        copy["id"] = job->controller_request_id;
        c->Send(copy);
      }
    }
  });
}

Service::Impl::JobOutcome Service::Impl::Execute(const std::shared_ptr<Job>& job) {
  JobOutcome out;
  try {
    bool cancelled = false;
    if (job->montecarlo) {
      const McRunResult r = RunMonteCarloJob(job);
      out.metrics = ToJson(r.summary);
      cancelled = r.cancelled;
    } else {
      out.metrics = RunToMetrics(job->scenario, EpisodeOptionsFor(job), &cancelled);
    }
    if (cancelled) {
      out.state = job->shutdown ? JobState::kInterrupted : JobState::kCancelled;
      out.error_text = job->shutdown ? "server shut down while the job ran" : "cancelled while running";
    }
  } catch (const std::exception& e) {
    out.state = JobState::kFailed;
    out.error_text = e.what();
  }
  return out;
}

EpisodeOptions Service::Impl::EpisodeOptionsFor(const std::shared_ptr<Job>& job) {
  EpisodeOptions episode;
  episode.threads = 1;  // parallelism is across jobs
  episode.seed = job->options.seed;
  episode.cancel = &job->cancel;
  if (job->link) {
    job->link->BeginEpisode(0, std::nullopt);
    episode.remote = job->link.get();
  }
  const double h = job->scenario.world.control_period_s;
  episode.progress = [this, job, h](double done_s, double total_s) {
    job->done_ticks = std::llround(done_s / h);
    const std::int64_t done = job->done_ticks;
    const std::int64_t total = std::llround(total_s / h);
    asio::post(io_, [job, done, total] {
      if (auto s = job->session.lock()) s->Send(proto::Progress(job->request_id, job->id, done, total, "ticks"));
    });
  };
  return episode;
}

// Monte Carlo: the trials on this worker alone (parallelism is across jobs), progress in trials.
McRunResult Service::Impl::RunMonteCarloJob(const std::shared_ptr<Job>& job) {
  McRunOptions mc;
  mc.jobs = 1;
  mc.cancel = &job->cancel;
  if (job->link) {
    RemoteLink* link = job->link.get();
    mc.remote = [link](int trial, int variant) -> RemoteControllers* {
      link->BeginEpisode(trial, variant);
      return link;
    };
  }
  mc.progress = [this, job](int done, int total, int) {
    job->done_ticks = done;
    asio::post(io_, [job, done, total] {
      if (auto s = job->session.lock()) s->Send(proto::Progress(job->request_id, job->id, done, total, "trials"));
    });
  };
  return RunMonteCarlo(*job->montecarlo, job->base_yaml, job->scenario.name, mc);
}

Service::Service(const ServiceOptions& options) : impl_(std::make_unique<Impl>(options)) {}
Service::~Service() = default;
Status Service::Start() { return impl_->Start(); }
void Service::Run() { impl_->Run(); }
void Service::Stop() { impl_->Stop(); }
std::uint16_t Service::port() const { return impl_->port(); }
int Service::interrupted_on_start() const { return impl_->interrupted_on_start(); }
int Service::resumed_on_start() const { return impl_->resumed_on_start(); }
int Service::given_up_on_start() const { return impl_->given_up_on_start(); }

void Service::Impl::RequeueStored() {
  std::map<std::string, std::uint64_t> client_queue;  // fairness between the stored jobs' clients
  for (const JobRecord& record : store_->Queued()) {
    proto::Submit submit = StoredSubmit(record);
    submit.options.detach = true;
    auto& queue = client_queue[record.client];
    if (queue == 0) queue = next_session_id_++;
    CheckedSubmit checked = Check(PendingCheck{std::move(submit), {}, queue, record.client, json(record.job_id)});
    if (!checked.job || checked.job->remote) {
      FinishUnrun(record.job_id, JobState::kInterrupted,
                  checked.job ? "server stopped before the job finished (remote controllers cannot be resumed)"
                              : "cannot resume: " + checked.error.value("message", std::string()));
      continue;
    }
    checked.job->id = record.job_id;
    std::lock_guard<std::mutex> lock(mutex_);
    queues_[queue].push_back(checked.job);
    active_[record.job_id] = checked.job;
  }
}
const ServiceOptions& Service::options() const { return impl_->options(); }
boost::asio::io_context& Service::io_context() { return impl_->io(); }
const ResultStore& Service::store() const { return impl_->store(); }
json Service::ActiveJobs() const { return impl_->ActiveJobs(); }
void Service::OnShutdown(std::function<void()> hook) { impl_->OnShutdown(std::move(hook)); }

json Service::Impl::ActiveJobs() {
  json jobs = json::array();
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [jid, j] : active_) {
    jobs.push_back({{"job_id", j->id},
                    {"state", j->running ? "running" : "queued"},
                    {"done", j->done_ticks.load()},
                    {"total", j->total_ticks},
                    {"unit", j->montecarlo ? "trials" : "ticks"}});
  }
  return jobs;
}

}  // namespace servobench::server
