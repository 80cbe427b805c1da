// Accepted (detached) jobs survive the server: killed with SIGKILL or shut
// down with SIGTERM, the next servobench-server on the same data dir runs
// them again, in submission order, to the same metrics as an uninterrupted
// run; a job that was running at every one of --max-attempts stops is failed
// with the reason instead of being retried forever.
#include <signal.h>

#include <chrono>
#include <sstream>
#include <thread>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "files.h"
#include "loopback_client.h"
#include "mission_yaml.h"
#include "server_process.h"
#include "servobench/server/service/job.h"
#include "servobench/server/service/result_store.h"
#include "test_paths.h"
#include "result_value.h"

namespace {

using nlohmann::json;
using servobench::testing::Client;
using servobench::testing::FreshDir;
using servobench::testing::ServerProcess;

// Submits detached; the job id.
std::string Submit(Client& c, const std::string& yaml) {
  EXPECT_TRUE(c.Send({{"type", "submit"}, {"id", "s"}, {"scenario", yaml}, {"options", {{"detach", true}}}}));
  const auto accepted = c.ReadUntilOrError("accepted");
  EXPECT_TRUE(accepted && (*accepted)["type"] == "accepted") << (accepted ? accepted->dump() : "nothing");
  return accepted ? accepted->value("job_id", "") : "";
}

// Polls `status` until the job is in `state` (or 120 s); the last status object.
// Running with ticks done: the store's row says running by then (the worker
// marks it before the episode starts; the in-memory state turns "running" a
// moment earlier, and a kill in between would not count as an attempt).
void WaitRunningInStore(std::uint16_t port, const std::string& job_id);

json WaitState(std::uint16_t port, const std::string& job_id, const std::string& state) {
  Client c(port);
  json last;
  for (int i = 0; i < 1200; ++i) {
    EXPECT_TRUE(c.Send({{"type", "status"}, {"id", i}, {"job_id", job_id}}));
    const auto reply = c.ReadUntilOrError("status");
    if (!reply || (*reply)["type"] != "status") return reply ? *reply : json();
    last = (*reply)["jobs"][0];
    if (last["state"] == state) return last;
    if (last["state"] != "queued" && last["state"] != "running") break;  // ended otherwise
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ADD_FAILURE() << job_id << " never became " << state << ": " << last.dump();
  return last;
}

json Result(std::uint16_t port, const std::string& job_id) {
  Client c(port);
  EXPECT_TRUE(c.Send({{"type", "result"}, {"id", 1}, {"job_id", job_id}}));
  const auto r = c.ReadUntilOrError("result");
  return r ? *r : json();
}

void WaitRunningInStore(std::uint16_t port, const std::string& job_id) {
  Client c(port);
  for (int i = 0; i < 1200; ++i) {
    ASSERT_TRUE(c.Send({{"type", "status"}, {"id", i}, {"job_id", job_id}}));
    const auto reply = c.ReadUntilOrError("status");
    ASSERT_TRUE(reply && (*reply)["type"] == "status");
    const json& job = (*reply)["jobs"][0];
    if (job["state"] == "running" && job.value("done", 0) > 0) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ADD_FAILURE() << job_id << " never ran a tick";
}

TEST(ServiceResume, JobsLeftByAKilledServerRunAgainInOrderWithTheSameMetrics) {
  const auto dir = FreshDir("resume_kill");
  const std::vector<std::string> args = {"--workers", "1", "--data-dir", dir.string()};
  const std::string long_yaml = servobench::testing::PaperSimWithSegments(120.0);
  std::vector<std::string> ids;
  {
    ServerProcess first(args);
    ASSERT_TRUE(first.started()) << first.stderr_text();
    Client c(first.port());
    ids.push_back(Submit(c, long_yaml));
    ids.push_back(Submit(c, servobench::testing::PaperSimWithSegments(2.0)));
    ids.push_back(Submit(c, servobench::testing::PaperSimWithSegments(3.0)));
    WaitState(first.port(), ids[0], "running");
    first.Kill(SIGKILL);
  }
  {
    ServerProcess second(args);
    ASSERT_TRUE(second.started()) << second.stderr_text();
    for (const std::string& id : ids) EXPECT_EQ(WaitState(second.port(), id, "finished")["state"], "finished") << id;
    const json rerun = Result(second.port(), ids[0]);
    ASSERT_EQ(rerun["state"], "finished") << rerun.dump().substr(0, 300);
    // Every metric but the wall-clock ones, against an uninterrupted local run.
    const auto check = servobench::server::CheckScenario(long_yaml, {});
    ASSERT_TRUE(check.scenario.has_value());
    EXPECT_EQ(servobench::server::DeterministicMetrics(rerun["metrics"]),
              servobench::server::DeterministicMetrics(
                  servobench::testing::ValueOrFail(servobench::server::RunToMetrics(*check.scenario, {}))));
  }
  auto store = servobench::server::ResultStore::OpenReadOnly(dir);
  ASSERT_TRUE(store) << store.error().message;
  std::int64_t previous = 0;
  for (const std::string& id : ids) {  // submission order
    const auto record = (*store)->Get(id);
    ASSERT_TRUE(record.has_value());
    EXPECT_GE(record->started_unix_ms, previous) << id;
    previous = record->started_unix_ms;
  }
}

TEST(ServiceResume, AShutDownServerResumesToo_AndAJobThatKeepsDyingIsFailed) {
  const auto dir = FreshDir("resume_term");
  const std::vector<std::string> args = {"--workers", "1", "--data-dir", dir.string(), "--max-attempts", "2"};
  std::string resumed, doomed;
  {
    ServerProcess first(args);
    ASSERT_TRUE(first.started());
    Client c(first.port());
    resumed = Submit(c, servobench::testing::PaperSimWithSegments(60.0));
    WaitState(first.port(), resumed, "running");
    first.Kill(SIGTERM);
    EXPECT_EQ(first.exit_code(), 0);
  }
  {
    ServerProcess second(args);
    ASSERT_TRUE(second.started());
    EXPECT_EQ(WaitState(second.port(), resumed, "finished")["state"], "finished");
    Client c(second.port());
    doomed = Submit(c, servobench::testing::PaperSimWithSegments(900.0));
    WaitRunningInStore(second.port(), doomed);
    second.Kill(SIGKILL);  // attempt 1
  }
  {
    ServerProcess third(args);
    ASSERT_TRUE(third.started());
    WaitRunningInStore(third.port(), doomed);
    third.Kill(SIGKILL);  // attempt 2 = --max-attempts
  }
  ServerProcess fourth(args);
  ASSERT_TRUE(fourth.started());
  const json r = Result(fourth.port(), doomed);
  EXPECT_EQ(r["state"], "failed") << r.dump();
  EXPECT_EQ(r.value("error", ""), "the server stopped while the job ran, 2 times: given up after 2 attempts");
}

TEST(ServiceResume, NoResumeMarksThemInterrupted) {
  const auto dir = FreshDir("resume_off");
  std::string id;
  {
    ServerProcess first({"--workers", "1", "--data-dir", dir.string()});
    ASSERT_TRUE(first.started());
    Client c(first.port());
    id = Submit(c, servobench::testing::PaperSimWithSegments(900.0));
    WaitState(first.port(), id, "running");
    first.Kill(SIGKILL);
  }
  ServerProcess second({"--workers", "1", "--data-dir", dir.string(), "--no-resume"});
  ASSERT_TRUE(second.started());
  EXPECT_EQ(Result(second.port(), id)["state"], "interrupted");
}

}  // namespace
