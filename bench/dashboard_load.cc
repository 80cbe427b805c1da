// The dashboard under load (docs/performance.md, "Dashboard"): a service with
// two workers runs two long paper_sim jobs, three times over, and measures the
// simulation's throughput (the jobs' mean realtime factor) each time:
//   1. idle: nobody looks;
//   2. open: N clients (default 50) each have the dashboard open as a browser
//      does: GET /jobs once, then the page's live-progress stream
//      (GET /api/events, one event per second) held for the whole phase;
//   3. hammer: N clients request the API (GET /api/jobs, GET /api/jobs/ID) and
//      the pages (/jobs, /jobs/ID) as fast as they can, each on its own
//      connection per request.
// Prints the latency (p50, p99, max) of the page loads of phase 2 and of the
// API and page requests of phase 3, the events received, the errors and the
// throughput of phases 2 and 3 relative to phase 1 (the acceptance asks for a
// drop of at most 5% while the dashboard is open).
//   dashboard_load [--clients N] [--segment-s S]
// Measure on an otherwise idle machine: the clients, the server and the two
// workers share its cores.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <poll.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "http_client.h"
#include "mission_yaml.h"
#include "servobench/server/http/http_server.h"
#include "servobench/server/service/service.h"
#include "test_paths.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace st = servobench::testing;

// Submits two jobs through the API and waits for both; their mean realtime
// factor (simulated s per wall s, from the stored metrics).
double RunTwoJobs(std::uint16_t port, const std::string& yaml) {
  std::vector<std::string> ids;
  for (int j = 0; j < 2; ++j) {
    const auto r = st::Http(port, "POST", "/api/jobs", nlohmann::json{{"scenario", yaml}}.dump());
    ids.push_back(nlohmann::json::parse(r.body).value("job_id", ""));
  }
  double sum = 0;
  for (const std::string& id : ids) {
    for (;;) {
      const auto r = st::Http(port, "GET", "/api/jobs/" + id + "/metrics");
      if (r.status == 200) {
        sum += nlohmann::json::parse(r.body).value("realtime_factor", 0.0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  return sum / 2;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

// What the clients of one phase saw.
struct Observed {
  std::mutex mutex;
  std::vector<double> api_ms, page_ms;
  long events = 0;
  int errors = 0;

  void Add(bool api, double ms, bool ok) {
    std::lock_guard<std::mutex> lock(mutex);
    (api ? api_ms : page_ms).push_back(ms);
    errors += ok ? 0 : 1;
  }
};

// One request; its latency goes to `seen` (a refused or broken connection counts as an error).
void TimedGet(std::uint16_t port, const std::string& target, bool api, Observed& seen) {
  const auto t0 = Clock::now();
  unsigned status = 0;
  try {
    status = st::Http(port, "GET", target).status;
  } catch (const std::exception&) {
  }
  seen.Add(api, std::chrono::duration<double, std::milli>(Clock::now() - t0).count(), status == 200);
}

// A browser tab on the job list: the page once, then its live-progress
// stream held until `stop`; counts the events the stream delivered.
void OpenDashboard(std::uint16_t port, const std::atomic<bool>& stop, Observed& seen) {
  TimedGet(port, "/jobs", false, seen);
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket socket(io);
  boost::system::error_code ec;
  socket.connect(boost::asio::ip::tcp::endpoint(boost::asio::ip::make_address("127.0.0.1"), port), ec);
  const std::string request = "GET /api/events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  if (!ec) boost::asio::write(socket, boost::asio::buffer(request), ec);
  long events = 0;
  std::string tail;
  while (!ec && !stop) {
    pollfd pfd{socket.native_handle(), POLLIN, 0};
    if (::poll(&pfd, 1, 100) <= 0) continue;
    char data[65536];
    const std::size_t n = socket.read_some(boost::asio::buffer(data), ec);
    tail.append(data, n);
    for (std::size_t at; (at = tail.find("event: jobs")) != std::string::npos;) {
      ++events;
      tail.erase(0, at + 11);
    }
    if (tail.size() > 16) tail.erase(0, tail.size() - 16);
  }
  std::lock_guard<std::mutex> lock(seen.mutex);
  seen.events += events;
  seen.errors += ec ? 1 : 0;
}

// A client that requests the API and the pages as fast as it can until `stop`.
void Hammer(std::uint16_t port, int c, const std::string& job, const std::atomic<bool>& stop, Observed& seen) {
  const std::string targets[] = {"/api/jobs", "/api/jobs/" + job, "/jobs", "/jobs/" + job};
  for (int i = c; !stop; ++i) TimedGet(port, targets[i % 4], i % 4 < 2, seen);
}

// Runs two jobs while `clients` threads run `client(c, stop)`; the jobs' mean realtime factor.
template <typename Client>
double RunTwoJobsWhile(std::uint16_t port, const std::string& yaml, int clients, Client client) {
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) threads.emplace_back([&, c] { client(c, stop); });
  const double factor = RunTwoJobs(port, yaml);
  stop = true;
  for (auto& t : threads) t.join();
  return factor;
}

void PrintLatency(const char* what, const std::vector<double>& ms) {
  std::printf("  %-22s requests %6zu  p50 %7.2f ms  p99 %7.2f ms  max %7.2f ms\n", what, ms.size(),
              Percentile(ms, 0.5), Percentile(ms, 0.99), Percentile(ms, 1.0));
}

}  // namespace

int main(int argc, char** argv) {
  int clients = 50;
  double segment_s = 600;  // each of paper_sim's 7 segments
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--clients") == 0) clients = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--segment-s") == 0) segment_s = std::atof(argv[i + 1]);
  }
  servobench::server::ServiceOptions so;
  so.port = 0;
  so.workers = 2;
  so.limits.max_duration_s = 1e6;
  so.data_dir = std::filesystem::temp_directory_path() / ("servobench_dashboard_load_" + std::to_string(::getpid()));
  servobench::server::Service service(so);
  if (!service.Start()) return 2;
  servobench::server::HttpOptions ho;
  ho.port = 0;
  ho.max_connections = std::max(ho.max_connections, 2 * clients + 16);
  servobench::server::HttpServer http(service, ho);
  if (!http.Start()) return 2;
  std::thread io([&] { service.Run(); });
  const std::uint16_t port = http.port();
  const std::string yaml = st::PaperSimWithSegments(segment_s);

  const double idle = RunTwoJobs(port, yaml);
  Observed open;
  const double opened = RunTwoJobsWhile(port, yaml, clients, [&](int, const std::atomic<bool>& stop) {
    OpenDashboard(port, stop, open);
  });
  const std::string job = nlohmann::json::parse(st::Http(port, "GET", "/api/jobs?limit=1").body)["jobs"][0]["job_id"];
  Observed hammer;
  const double hammered = RunTwoJobsWhile(port, yaml, clients, [&](int c, const std::atomic<bool>& stop) {
    Hammer(port, c, job, stop, hammer);
  });

  std::printf("dashboard_load: %d clients, 2 running paper_sim jobs (segments %.0f s, 2 workers)\n", clients, segment_s);
  std::printf("idle: realtime factor %.1f\n", idle);
  std::printf("open (each client: GET /jobs, then the live-progress stream):\n");
  PrintLatency("page loads", open.page_ms);
  std::printf("  events received %ld, errors %d\n", open.events, open.errors);
  std::printf("  realtime factor %.1f (%.1f%% of idle)\n", opened, 100.0 * opened / idle);
  std::printf("hammer (each client: API and pages back to back, a connection per request):\n");
  PrintLatency("API", hammer.api_ms);
  PrintLatency("pages", hammer.page_ms);
  std::printf("  errors %d\n", hammer.errors);
  std::printf("  realtime factor %.1f (%.1f%% of idle)\n", hammered, 100.0 * hammered / idle);
  service.Stop();
  io.join();
  std::filesystem::remove_all(so.data_dir);
  return open.errors + hammer.errors == 0 ? 0 : 1;
}
