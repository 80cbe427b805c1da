// Load over loopback, bounded in count: 50 concurrent clients each submit 4
// short scenarios to one Service. Every job must get exactly one result
// (none lost, none duplicated, each on the connection that submitted it).
// It prints the throughput and the p50/p99 time from submit to `accepted`;
// those are measurements, not pass/fail criteria.
#include <algorithm>
#include <cmath>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/service/service.h"
#include "files.h"
#include "loopback_client.h"
#include "running_service.h"

namespace servobench::server {
namespace {

using nlohmann::json;
using servobench::testing::Client;
using servobench::testing::FreshDir;
using servobench::testing::RunningService;
using Clock = std::chrono::steady_clock;

constexpr int kClients = 50;
constexpr int kJobsPerClient = 4;

// A 2 s flight of the paper vehicle (200 control ticks).
const char* kShortScenario = R"(
name: load
world: {physics_rate_hz: 1000, control_rate_hz: 100}
targets:
  - {name: t0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
vehicles:
  - name: v
    target: t0
    initial: {goal: {distance_m: 1.4}}
    mission: [{name: m, duration_s: 2, goal: {distance_m: 1.3}}]
)";

struct ClientOutcome {
  std::vector<double> accept_latency_ms;
  std::vector<std::string> accepted_ids;
  std::vector<std::string> result_ids;
  std::vector<std::string> request_ids_of_results;
  std::string failure;
};

void RunClient(std::uint16_t port, int client, ClientOutcome* out) {
  boost::system::error_code ec;
  Client connection(port, /*receive_buffer_bytes=*/0, &ec);  // no throw: this runs on its own thread
  if (ec) {
    out->failure = "connect: " + ec.message();
    return;
  }
  // The next line within 120 s; false on EOF or timeout.
  auto read_line = [&](std::string* line) -> bool {
    std::optional<std::string> next = connection.ReadLine(120.0);
    if (!next) return false;
    *line = std::move(*next);
    return true;
  };
  int results = 0;
  std::string line;
  for (int j = 0; j < kJobsPerClient; ++j) {
    const std::string id = "c" + std::to_string(client) + "-" + std::to_string(j);
    const json submit = {{"type", "submit"}, {"id", id}, {"kind", "run"}, {"scenario", kShortScenario}};
    const auto t0 = Clock::now();
    connection.Send(submit);  // a failed write shows as a missing `accepted`
    // Read until this submit's `accepted`, keeping any result that arrives first.
    for (;;) {
      if (!read_line(&line)) {
        out->failure = "no accepted for " + id;
        return;
      }
      const json m = json::parse(line);
      if (m["type"] == "accepted") {
        out->accept_latency_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        out->accepted_ids.push_back(m["job_id"]);
        break;
      }
      if (m["type"] == "result") {
        out->result_ids.push_back(m["job_id"]);
        out->request_ids_of_results.push_back(m["id"]);
        ++results;
      } else if (m["type"] == "error") {
        out->failure = "error: " + m.dump();
        return;
      }
    }
  }
  while (results < kJobsPerClient) {
    if (!read_line(&line)) {
      out->failure = "missing results: got " + std::to_string(results);
      return;
    }
    const json m = json::parse(line);
    if (m["type"] == "result") {
      if (m["state"] != "finished") out->failure = "result not finished: " + m.dump().substr(0, 200);
      out->result_ids.push_back(m["job_id"]);
      out->request_ids_of_results.push_back(m["id"]);
      ++results;
    }
  }
}

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const std::size_t k = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size())));
  return v[std::max<std::size_t>(k, 1) - 1];
}

TEST(ServiceLoadTest, FiftyClientsFourJobsEachEveryJobExactlyOneResult) {
  const auto dir = FreshDir("load");
  ServiceOptions options;
  options.port = 0;
  options.workers = 2;
  options.data_dir = dir;
  RunningService service(options);
  ASSERT_TRUE(service.started());

  std::vector<ClientOutcome> outcomes(kClients);
  const auto t0 = Clock::now();
  {
    std::vector<std::thread> clients;
    for (int c = 0; c < kClients; ++c) clients.emplace_back(RunClient, service.port(), c, &outcomes[static_cast<std::size_t>(c)]);
    for (auto& t : clients) t.join();
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  service.Stop();

  std::set<std::string> accepted;
  std::set<std::string> resulted;
  std::vector<double> latencies;
  std::size_t results = 0;
  for (int c = 0; c < kClients; ++c) {
    const ClientOutcome& o = outcomes[static_cast<std::size_t>(c)];
    ASSERT_TRUE(o.failure.empty()) << "client " << c << ": " << o.failure;
    ASSERT_EQ(o.accepted_ids.size(), static_cast<std::size_t>(kJobsPerClient));
    ASSERT_EQ(o.result_ids.size(), static_cast<std::size_t>(kJobsPerClient));
    // Each result is one of this client's own jobs, each once.
    const std::set<std::string> mine(o.accepted_ids.begin(), o.accepted_ids.end());
    const std::set<std::string> got(o.result_ids.begin(), o.result_ids.end());
    EXPECT_EQ(mine, got) << "client " << c;
    std::string prefix = "c";  // built in steps: GCC 12 warns (-Wrestrict, falsely) on "c" + to_string(c) + "-"
    prefix += std::to_string(c);
    prefix += '-';
    for (const auto& rid : o.request_ids_of_results) EXPECT_EQ(rid.rfind(prefix, 0), 0u) << rid;
    accepted.insert(o.accepted_ids.begin(), o.accepted_ids.end());
    resulted.insert(o.result_ids.begin(), o.result_ids.end());
    results += o.result_ids.size();
    latencies.insert(latencies.end(), o.accept_latency_ms.begin(), o.accept_latency_ms.end());
  }
  EXPECT_EQ(accepted.size(), static_cast<std::size_t>(kClients * kJobsPerClient));  // unique job ids
  EXPECT_EQ(resulted, accepted);
  EXPECT_EQ(results, accepted.size());  // no duplicates
  std::printf("load: %d clients x %d jobs (2 s flights), %zu results in %.2f s: %.1f jobs/s; submit -> accepted "
              "p50 %.2f ms, p99 %.2f ms\n",
              kClients, kJobsPerClient, results, wall_s, static_cast<double>(results) / wall_s,
              Percentile(latencies, 50), Percentile(latencies, 99));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace servobench::server
