// The dashboard under load (docs/performance.md, "Dashboard"): a service with
// two workers runs two long paper_sim jobs; first the simulation's throughput
// (control ticks per second of both jobs, from their progress) is measured
// with nobody looking, then again while N clients (default 50) request the
// API (GET /api/jobs, GET /api/jobs/ID) and the pages (/jobs, /jobs/ID) as
// fast as they can, each on its own connection per request. Prints the p50,
// p99 and max latency of API and page requests and the throughput ratio
// (the acceptance asks for a drop of at most 5%).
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
#include <fstream>
#include <sstream>
#include <unistd.h>
#include <mutex>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "http_client.h"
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
  servobench::server::HttpServer http(service, ho);
  if (!http.Start()) return 2;
  std::thread io([&] { service.Run(); });
  const std::uint16_t port = http.port();
  std::ifstream in(st::SourceDir() / "scenarios/paper_sim.yaml");
  std::stringstream text;
  text << in.rdbuf();
  const std::string yaml =
      std::regex_replace(text.str(), std::regex("duration_s: [0-9.]+"), "duration_s: " + std::to_string(segment_s));
  const double idle = RunTwoJobs(port, yaml);
  const std::string any_job =
      nlohmann::json::parse(st::Http(port, "GET", "/api/jobs?limit=1").body)["jobs"][0]["job_id"];
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::vector<double> api_ms, page_ms;
  int errors = 0;
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      const std::string targets[] = {"/api/jobs", "/api/jobs/" + any_job, "/jobs", "/jobs/" + any_job};
      for (int i = c; !stop; ++i) {
        const auto t0 = Clock::now();
        unsigned status = 0;
        try {
          status = st::Http(port, "GET", targets[i % 4]).status;
        } catch (const std::exception&) {
        }
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        std::lock_guard<std::mutex> lock(mutex);
        (i % 4 < 2 ? api_ms : page_ms).push_back(ms);
        errors += status == 200 ? 0 : 1;
      }
    });
  }
  const double loaded = RunTwoJobs(port, yaml);
  stop = true;
  for (auto& t : threads) t.join();
  std::printf("dashboard_load: %d clients, 2 running paper_sim jobs (segments %.0f s, 2 workers)\n", clients, segment_s);
  std::printf("  API   requests %zu  p50 %.2f ms  p99 %.2f ms  max %.2f ms\n", api_ms.size(), Percentile(api_ms, 0.5),
              Percentile(api_ms, 0.99), Percentile(api_ms, 1.0));
  std::printf("  pages requests %zu  p50 %.2f ms  p99 %.2f ms  max %.2f ms\n", page_ms.size(), Percentile(page_ms, 0.5),
              Percentile(page_ms, 0.99), Percentile(page_ms, 1.0));
  std::printf("  errors %d\n", errors);
  std::printf("  simulation: realtime factor %.1f idle, %.1f under load (%.1f%% of idle)\n", idle, loaded,
              100.0 * loaded / idle);
  service.Stop();
  io.join();
  std::filesystem::remove_all(so.data_dir);
  return errors == 0 ? 0 : 1;
}
