#include "servobench/server/service/service.h"

#include <csignal>

#include "service_impl.h"
#include "session.h"

namespace servobench::server {

bool IsLoopbackAddress(const std::string& address) {
  if (address == "localhost") return true;
  boost::system::error_code ec;
  const auto a = asio::ip::make_address(address, ec);
  return !ec && a.is_loopback();
}

Status ServiceOptions::Validate() const {
  if (workers < 0) return Error("--workers: must be >= 0, got " + std::to_string(workers));
  if (max_line_bytes < 1024) return Error("--max-line-bytes: must be >= 1024, got " + std::to_string(max_line_bytes));
  if (max_queued_per_connection < 1) {
    return Error("--max-queued: must be >= 1, got " + std::to_string(max_queued_per_connection));
  }
  // !(x >= 0) also rejects NaN.
  if (!(line_timeout_s >= 0.0) || line_timeout_s > 86400.0) {
    return Error("--line-timeout-s: must be in [0, 86400] (0: none), got " + std::to_string(line_timeout_s));
  }
  if (!(idle_timeout_s >= 0.0) || idle_timeout_s > 86400.0 * 365) {
    return Error("--idle-timeout-s: must be in [0, 31536000] (0: none), got " + std::to_string(idle_timeout_s));
  }
  if (controller_timeout_ms < 1 || controller_timeout_ms > 3600000) {
    return Error("--controller-timeout-ms: must be in [1, 3600000], got " + std::to_string(controller_timeout_ms));
  }
  if (max_output_bytes < (64u << 10)) {
    return Error("--max-output-bytes: must be >= 65536, got " + std::to_string(max_output_bytes));
  }
  if (!IsLoopbackAddress(listen_address) && token.empty()) {
    return Error("--listen " + listen_address + ": a non-loopback address needs a token (--token-file)");
  }
  if (Status e = limits.Validate(); !e) return e;
  return {};
}

Status Service::Impl::Start() {
  if (Status e = options_.Validate(); !e) return e.error();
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

Service::Service(const ServiceOptions& options) : impl_(std::make_unique<Impl>(options)) {}
Service::~Service() = default;
Status Service::Start() { return impl_->Start(); }
void Service::Run() { impl_->Run(); }
void Service::Stop() { impl_->Stop(); }
std::uint16_t Service::port() const { return impl_->port(); }
int Service::interrupted_on_start() const { return impl_->interrupted_on_start(); }
int Service::resumed_on_start() const { return impl_->resumed_on_start(); }
int Service::given_up_on_start() const { return impl_->given_up_on_start(); }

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
