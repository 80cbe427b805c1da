// servobench-server: the scenario service over TCP (Boost.Asio), protocol in
// server/PROTOCOL.md (one JSON object per line, protocol.h).
//
// Threads: one I/O thread runs the io_context (accept, read, parse the
// request lines, write: every session is touched only there, so sessions
// need no locks); one check thread parses and validates submitted scenarios
// (which can take seconds: the I/O thread keeps serving meanwhile); one store
// thread commits accepted jobs (below); N worker threads run jobs
// (RunToMetrics, job.h), one job per worker. The check, store and worker
// threads hand their results (checked job, stored row, progress, result)
// back to the I/O thread with asio::post.
//
// Scheduling: each connection has its own queue; a free worker takes the
// next job round-robin over the connections that have one (fair: a client
// with 100 queued jobs does not starve one with 1).
//
// Durability: a job is stored (result_store.h) before it is accepted and
// again with its metrics when finished, and the store commits before the
// result is announced, so a result is never announced and then lost. The
// accepting insert runs on a store thread that commits every submit waiting
// at that moment in one transaction (group commit, one fsync), so the I/O
// thread never waits for the disk on a submit; `accepted` is sent when the
// row is durable. `result` reads the
// store: it works after the client reconnects and after the server restarts.
//
// Disconnects: a client that disconnects cancels its queued and running jobs
// (stored as `cancelled`), except those it submitted with `detach: true`.
//
// Shutdown (Stop(), SIGINT/SIGTERM in the executable): stop accepting, cancel
// the queued and running jobs (stored as `interrupted`, error "server shut
// down"), flush and close the store, return from Run(). A server killed
// without a shutdown leaves queued/running rows behind; the next start marks
// them `interrupted`.
//
// Security: listening on a non-loopback address requires a token; clients
// send it in `hello` as their first request (wrong or missing: an
// `unauthorized` error and the connection closed). On loopback without a
// token, `hello` is optional.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "servobench/common/result.h"
#include "servobench/server/service/job.h"

namespace boost::asio {
class io_context;
}  // namespace boost::asio

namespace servobench::server {

class ResultStore;

inline constexpr std::string_view kSoftwareVersion = "servobench 0.1.0";

struct ServiceOptions {
  std::string listen_address = "127.0.0.1";
  std::uint16_t port = 7878;                // 0: any free port (see Service::port())
  int workers = 0;                          // 0: hardware concurrency
  std::filesystem::path data_dir = "servobench-data";
  std::string token;                        // empty: none (loopback only)
  std::size_t max_line_bytes = 4u << 20;
  int max_queued_per_connection = 16;       // queued + running jobs of one connection
  // A line must be complete (its '\n' received) within this many seconds of
  // its first byte; a client that sends half a line and stalls gets a
  // `timeout` error and is disconnected. 0: no limit.
  double line_timeout_s = 30.0;
  // A connection with no queued or running job that sends nothing for this
  // long gets a `timeout` error and is disconnected (a client waiting for its
  // job's result is never idle). 0: no limit.
  double idle_timeout_s = 600.0;
  // Replies and events a client has not read yet (the server's own buffer,
  // beyond the kernel's socket buffers); a client that reads nothing back is
  // disconnected when it exceeds this, so memory stays bounded per connection.
  std::size_t max_output_bytes = 64u << 20;
  // Remote controllers (PROTOCOL.md): the longest wait for the command of
  // one lockstep tick; past it the job's remote vehicles end with
  // controller_timeout.
  int controller_timeout_ms = 1000;
  bool handle_signals = false;              // SIGINT/SIGTERM shut the service down (the executable sets it)
  // Detached jobs left queued or running by a crash or a shutdown run again
  // at the next start, in their submission order (result_store.h,
  // StoreRecovery); false: they are marked interrupted. The executable sets
  // it unless --no-resume.
  bool resume = false;
  int max_attempts = 3;                     // with resume: runs a job may start before it is failed
  JobLimits limits;
  // Test hooks, unset outside the tests: called on the check thread before a
  // submit's scenario is checked, and on a worker before a queued job runs
  // (with its id). A test that blocks in one holds a check or a job at a
  // known point, so what it asserts does not depend on how long a check or a
  // flight takes on a loaded machine (tests/server/service*_test.cc).
  std::function<void()> before_check;
  std::function<void(const std::string& job_id)> before_job;

  [[nodiscard]] Status Validate() const;
};

class Service {
 public:
  explicit Service(const ServiceOptions& options);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Opens the store and binds the socket. An Error (naming the option or
  // the path) when it cannot: bad options, data dir not writable, address
  // in use, non-loopback address without a token.
  Status Start();
  // Serves until Stop(). Call after Start(), on any one thread.
  void Run();
  // Thread-safe and signal-safe to call from another thread: asks Run() to
  // shut down as described above.
  void Stop();

  [[nodiscard]] std::uint16_t port() const;         // the bound port (after Start)
  [[nodiscard]] int interrupted_on_start() const;   // jobs a previous server left unfinished
  [[nodiscard]] int resumed_on_start() const;       // of those, queued again (ServiceOptions::resume)
  [[nodiscard]] int given_up_on_start() const;      // failed after max_attempts
  [[nodiscard]] const ServiceOptions& options() const;

  // For a front end on the same loop and store (the HTTP dashboard,
  // server/http), valid between Start() and the end of Run(): the I/O
  // thread's io_context, the result store (thread-safe), the queued and
  // running jobs as `status` job objects (thread-safe snapshot), and a hook
  // called on the I/O thread when the service shuts down (the front end
  // closes its sockets there, so that Run() can return).
  [[nodiscard]] boost::asio::io_context& io_context();
  [[nodiscard]] const ResultStore& store() const;
  [[nodiscard]] nlohmann::json ActiveJobs() const;
  void OnShutdown(std::function<void()> hook);

  class Impl;  // internal (service.cc); public only so that its sessions can name it

 private:
  std::unique_ptr<Impl> impl_;
};

// Whether an address is loopback (127.0.0.0/8, ::1, "localhost").
[[nodiscard]] bool IsLoopbackAddress(const std::string& address);

}  // namespace servobench::server
