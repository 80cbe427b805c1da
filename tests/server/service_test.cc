// The service end to end over loopback: a Service on a free port, raw
// socket clients speaking the line protocol (server/PROTOCOL.md).
#include "servobench/server/service/service.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "servobench/server/service/job.h"
#include "servobench/server/service/result_store.h"
#include "files.h"
#include "gate.h"
#include "loopback_client.h"
#include "mission_yaml.h"
#include "running_service.h"
#include "test_paths.h"
#include "result_value.h"

namespace servobench::server {
namespace {

using nlohmann::json;
using servobench::testing::Client;
using servobench::testing::FreshDir;
using servobench::testing::PaperSimWithSegments;
using servobench::testing::Gate;
using servobench::testing::OpenOnExit;
using servobench::testing::ReadText;
using servobench::testing::RunningService;

ServiceOptions Options(const std::filesystem::path& dir) {
  ServiceOptions o;
  o.port = 0;
  o.workers = 2;
  o.data_dir = dir;
  return o;
}

// "a3": built in steps, because GCC 12 warns falsely (-Wrestrict) on "a" + std::to_string(i).
std::string Id(char prefix, int i) {
  std::string id(1, prefix);
  id += std::to_string(i);
  return id;
}

json Submit(const std::string& yaml, const std::string& id, bool detach = false) {
  return {{"type", "submit"}, {"id", id}, {"kind", "run"}, {"scenario", yaml}, {"options", {{"detach", detach}}}};
}

// Everything but what measures the machine (wall clock, solve times).

TEST(ServiceTest, SubmitGivesTheSameMetricsAsAnInProcessRun) {
  const auto dir = FreshDir("same");
  RunningService server(Options(dir));
  Client c(server.port());
  c.Send({{"type", "hello"}, {"id", 1}, {"version", 1}});
  auto hello = c.Read();
  ASSERT_TRUE(hello);
  EXPECT_EQ((*hello)["type"], "hello");
  const std::string yaml = PaperSimWithSegments(3.0);
  c.Send(Submit(yaml, "job-a"));
  auto accepted = c.Read();
  ASSERT_TRUE(accepted);
  ASSERT_EQ((*accepted)["type"], "accepted") << accepted->dump();
  EXPECT_EQ((*accepted)["id"], "job-a");
  int progress = 0;
  auto result = c.ReadUntil("result", &progress);
  ASSERT_TRUE(result);
  EXPECT_EQ((*result)["id"], "job-a");
  EXPECT_EQ((*result)["state"], "finished") << result->dump();
  EXPECT_GE(progress, 10);

  JobCheck check = CheckScenario(yaml, JobLimits{});
  ASSERT_TRUE(check.scenario) << check.error;
  const json local = servobench::testing::ValueOrFail(RunToMetrics(*check.scenario, EpisodeOptions{}));
  EXPECT_EQ(DeterministicMetrics((*result)["metrics"]), DeterministicMetrics(local));

  // `result` later, from another connection, reads the store.
  Client d(server.port());
  d.Send({{"type", "result"}, {"id", 7}, {"job_id", (*accepted)["job_id"]}});
  auto stored = d.Read();
  ASSERT_TRUE(stored);
  EXPECT_EQ((*stored)["metrics"], (*result)["metrics"]);
  std::filesystem::remove_all(dir);
}

TEST(ServiceTest, TwoClientsAtOnceBothGetTheirResults) {
  const auto dir = FreshDir("two");
  RunningService server(Options(dir));
  Client a(server.port());
  Client b(server.port());
  a.Send(Submit(PaperSimWithSegments(1.0), "a"));
  b.Send(Submit(PaperSimWithSegments(1.0), "b"));
  auto ra = a.ReadUntil("result");
  auto rb = b.ReadUntil("result");
  ASSERT_TRUE(ra && rb);
  EXPECT_EQ((*ra)["id"], "a");
  EXPECT_EQ((*rb)["id"], "b");
  EXPECT_EQ((*ra)["state"], "finished");
  EXPECT_EQ((*rb)["state"], "finished");
  EXPECT_NE((*ra)["job_id"], (*rb)["job_id"]);
  std::filesystem::remove_all(dir);
}

TEST(ServiceTest, DisconnectCancelsButADetachedJobSurvivesClientAndRestart) {
  const auto dir = FreshDir("detach");
  std::string cancelled_id;
  std::string detached_id;
  {
    RunningService server(Options(dir));
    {
      Client c(server.port());
      c.Send(Submit(PaperSimWithSegments(200.0), "long"));  // 800 s simulated: still running when we leave
      auto accepted = c.Read();
      ASSERT_TRUE(accepted);
      cancelled_id = (*accepted)["job_id"];
      c.Send(Submit(PaperSimWithSegments(1.0), "kept", /*detach=*/true));
      auto accepted2 = c.Read();
      ASSERT_TRUE(accepted2);
      detached_id = (*accepted2)["job_id"];
      c.ReadUntil("progress");
      c.Close();
    }
    // The detached job finishes on its own; the other one is cancelled.
    Client watcher(server.port());
    for (int attempt = 0; attempt < 600; ++attempt) {
      watcher.Send({{"type", "status"}, {"id", attempt}, {"job_id", detached_id}});
      auto s = watcher.Read();
      ASSERT_TRUE(s);
      if ((*s)["jobs"][0]["state"] == "finished") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    // The cancelled one stops within a tick of the flag; poll until it is stored.
    json r;
    for (int attempt = 0; attempt < 600; ++attempt) {
      watcher.Send({{"type", "result"}, {"id", "c"}, {"job_id", cancelled_id}});
      auto reply = watcher.Read();
      ASSERT_TRUE(reply);
      r = *reply;
      if (r["state"] != "running" && r["state"] != "queued") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_EQ(r["state"], "cancelled") << r.dump();
  }
  // A new server on the same data directory still has the detached result.
  RunningService restarted(Options(dir));
  Client c(restarted.port());
  c.Send({{"type", "result"}, {"id", "d"}, {"job_id", detached_id}});
  auto r = c.Read();
  ASSERT_TRUE(r);
  EXPECT_EQ((*r)["state"], "finished") << r->dump();
  EXPECT_TRUE((*r)["metrics"].is_object());
  std::filesystem::remove_all(dir);
}

TEST(ServiceTest, ShutdownInterruptsTheRunningJobAndStoresIt) {
  const auto dir = FreshDir("shutdown");
  std::string job_id;
  {
    RunningService server(Options(dir));
    Client c(server.port());
    c.Send(Submit(PaperSimWithSegments(200.0), "long", /*detach=*/true));
    auto accepted = c.Read();
    ASSERT_TRUE(accepted);
    job_id = (*accepted)["job_id"];
    c.ReadUntil("progress");
    server.Stop();
    EXPECT_TRUE(c.Closed());
  }
  auto opened = ResultStore::Open(dir);
  ASSERT_TRUE(opened) << opened.error().message;
  std::unique_ptr<ResultStore> store = std::move(opened).value();
  const auto record = store->Get(job_id);
  ASSERT_TRUE(record);
  EXPECT_EQ(record->state, JobState::kInterrupted);
  store.reset();
  std::filesystem::remove_all(dir);
}

TEST(ServiceTest, WrongTokenIsRejectedAndTheConnectionClosed) {
  const auto dir = FreshDir("token");
  ServiceOptions o = Options(dir);
  o.token = "s3cret";
  RunningService server(o);
  {
    Client c(server.port());
    c.Send({{"type", "hello"}, {"id", 1}, {"version", 1}, {"token", "wrong"}});
    auto e = c.Read();
    ASSERT_TRUE(e);
    EXPECT_EQ((*e)["type"], "error");
    EXPECT_EQ((*e)["code"], "unauthorized");
    EXPECT_TRUE(c.Closed());
  }
  {
    Client c(server.port());  // no hello at all
    c.Send({{"type", "list"}, {"id", 1}});
    auto e = c.Read();
    ASSERT_TRUE(e);
    EXPECT_EQ((*e)["code"], "unauthorized");
    EXPECT_TRUE(c.Closed());
  }
  Client ok(server.port());
  ok.Send({{"type", "hello"}, {"id", 1}, {"version", 1}, {"token", "s3cret"}});
  auto h = ok.Read();
  ASSERT_TRUE(h);
  EXPECT_EQ((*h)["type"], "hello");
  ok.Send({{"type", "list"}, {"id", 2}});
  auto l = ok.Read();
  ASSERT_TRUE(l);
  EXPECT_EQ((*l)["type"], "list");
  std::filesystem::remove_all(dir);
}

TEST(ServiceTest, BadInputGetsErrorsAndTheServerKeepsServing) {
  const auto dir = FreshDir("bad");
  ServiceOptions o = Options(dir);
  o.max_line_bytes = 64 * 1024;
  o.max_queued_per_connection = 1;
  o.limits.max_vehicles = 2;
  RunningService server(o);
  Client c(server.port());
  auto expect_error = [&](const std::string& raw, const std::string& code) {
    c.SendRaw(raw);
    auto e = c.Read();
    ASSERT_TRUE(e) << raw.substr(0, 60);
    EXPECT_EQ((*e)["type"], "error") << e->dump();
    EXPECT_EQ((*e)["code"], code) << raw.substr(0, 60) << " -> " << e->dump();
  };
  expect_error("{not json\n", "bad_json");
  expect_error("{\"type\": \"submit\", \"id\": 3, \"scenario\": \"name: x\n", "bad_json");  // truncated
  expect_error("{\"type\": \"fly\", \"id\": 4}\n", "unknown_type");
  expect_error("{\"type\": \"submit\", \"id\": 5, \"kind\": \"run\", \"scenario\": \"x\", \"options\": {\"seed\": 1e400}}\n",
               "bad_json");  // a number JSON cannot hold
  expect_error("{\"type\": \"submit\", \"id\": 5, \"kind\": \"run\", \"scenario\": \"x\", \"options\": {\"seed\": -3}}\n",
               "bad_field");
  expect_error("\xff\xfe\x80garbage\n", "bad_utf8");
  expect_error(std::string(2000, '[') + "\n", "bad_json");
  expect_error(Submit("name: x\nvehicles: []\n", "6").dump() + "\n", "scenario_invalid");
  // Too many vehicles for this server.
  std::string three = PaperSimWithSegments(1.0);
  const auto pos = three.find("vehicles:");
  ASSERT_NE(pos, std::string::npos);
  three.replace(pos, 9, "vehicles:\n  - {name: extra1, target: tag0}\n  - {name: extra2, target: tag0}");
  expect_error(Submit(three, "7").dump() + "\n", "limit_exceeded");
  // One job at a time on this connection.
  c.Send(Submit(PaperSimWithSegments(50.0), "8"));
  auto accepted = c.Read();
  ASSERT_TRUE(accepted);
  EXPECT_EQ((*accepted)["type"], "accepted");
  expect_error(Submit(PaperSimWithSegments(1.0), "9").dump() + "\n", "queue_full");
  c.Send({{"type", "cancel"}, {"id", 10}, {"job_id", (*accepted)["job_id"]}});
  auto cancelled = c.ReadUntil("cancelled");
  ASSERT_TRUE(cancelled);
  // Oversize line: an error, then the connection is closed.
  c.SendRaw(std::string(100 * 1024, 'x'));
  auto e = c.ReadUntil("error");
  ASSERT_TRUE(e);
  EXPECT_EQ((*e)["code"], "line_too_long");
  EXPECT_TRUE(c.Closed());
  // ... and the next client is served.
  Client next(server.port());
  next.Send({{"type", "list"}, {"id", 11}});
  auto l = next.Read();
  ASSERT_TRUE(l);
  EXPECT_EQ((*l)["type"], "list");
  std::filesystem::remove_all(dir);
}

// One worker, A queues six jobs, then B one: B's job runs second (round
// robin between connections), not seventh.
TEST(ServiceTest, QueuesAreFairBetweenConnections) {
  // One connection's long queue must not starve another's: with one worker,
  // a job B submits after A queued six starts right after the job A had
  // running. The worker is held at A's first job (before_job) until both
  // queues are in place, and the hook records the order jobs start in, so
  // nothing depends on how long a flight takes.
  const auto dir = FreshDir("fair");
  Gate first_job;
  std::mutex order_mutex;
  std::vector<std::string> started;
  ServiceOptions o = Options(dir);
  o.workers = 1;
  o.before_job = [&](const std::string& job_id) {
    bool first = false;
    {
      const std::lock_guard<std::mutex> lock(order_mutex);
      started.push_back(job_id);
      first = started.size() == 1;
    }
    if (first) first_job.Pass();
  };
  RunningService server(o);
  const OpenOnExit release{first_job};
  Client a(server.port());
  Client b(server.port());
  std::vector<std::string> a_jobs;
  for (int i = 0; i < 6; ++i) {
    ASSERT_TRUE(a.Send(Submit(PaperSimWithSegments(0.5), Id('a', i))));
    auto accepted = a.ReadUntil("accepted");
    ASSERT_TRUE(accepted);
    a_jobs.push_back((*accepted)["job_id"]);
  }
  ASSERT_TRUE(first_job.WaitForArrivals(1, 60.0));  // A's first job holds the worker; five wait
  ASSERT_TRUE(b.Send(Submit(PaperSimWithSegments(0.5), "b0")));
  auto b_acc = b.ReadUntil("accepted");
  ASSERT_TRUE(b_acc);
  const std::string b_job = (*b_acc)["job_id"];
  first_job.Open();
  ASSERT_TRUE(b.ReadUntil("result"));
  {
    const std::lock_guard<std::mutex> lock(order_mutex);
    ASSERT_GE(started.size(), 2u);
    EXPECT_EQ(started[0], a_jobs[0]);
    EXPECT_EQ(started[1], b_job) << "B waited behind A's queue";
  }
  // Done: cancel the rest of A's queue rather than fly it.
  for (const auto& id : a_jobs) a.Send({{"type", "cancel"}, {"id", "x" + id}, {"job_id", id}});
  for (int results = 0; results < 6; ++results) ASSERT_TRUE(a.ReadUntil("result"));
  std::filesystem::remove_all(dir);
}

// The state a client sees must never run ahead of the store: the next
// start counts an attempt only for a row that says running, so a job shown
// running while its row is still queued would lose that attempt if the
// server died in between. The worker is held after taking the job off its
// queue and before the store marks it (before_job): the job must read
// queued, in memory and in the store; once it is seen running, the store
// must have it running (or already ended) too.
TEST(ServiceTest, AJobIsReportedRunningOnlyOnceTheStoreHasItRunning) {
  const auto dir = FreshDir("running_follows_store");
  Gate taken;
  ServiceOptions o = Options(dir);
  o.workers = 1;
  o.before_job = [&](const std::string&) { taken.Pass(); };
  RunningService server(o);
  const OpenOnExit release{taken};
  Client submitter(server.port());
  Client watcher(server.port());
  ASSERT_TRUE(submitter.Send(Submit(PaperSimWithSegments(0.5), "s")));
  auto accepted = submitter.ReadUntil("accepted");
  ASSERT_TRUE(accepted);
  const std::string job = (*accepted)["job_id"];
  ASSERT_TRUE(taken.WaitForArrivals(1, 60.0));
  const auto status = [&]() -> std::string {
    watcher.Send({{"type", "status"}, {"id", "w"}, {"job_id", job}});
    auto reply = watcher.ReadUntil("status");
    return reply ? (*reply)["jobs"][0].value("state", "") : "no reply";
  };
  const auto stored = [&] {
    const auto record = server.service().store().Get(job);
    return record ? std::string(ToString(record->state)) : "missing";
  };
  EXPECT_EQ(status(), "queued") << "taken by a worker, not yet marked running in the store";
  EXPECT_EQ(stored(), "queued");
  EXPECT_EQ(server.service().ActiveJobs()[0].value("state", ""), "queued");
  taken.Open();
  for (std::string state = status(); state == "queued" || state == "running"; state = status()) {
    if (state == "running") {
      EXPECT_NE(stored(), "queued");
    }
  }
  auto result = submitter.ReadUntil("result");
  ASSERT_TRUE(result);
  EXPECT_EQ((*result)["state"], "finished");
  EXPECT_EQ(stored(), "finished");
  std::filesystem::remove_all(dir);
}

// A stored job must be re-runnable as it was submitted: `resubmit` takes
// the stored scenario text, kind and seed, so the new job's metrics equal
// the original's (runs are deterministic), and an unknown id is an error.
TEST(ServiceTest, ResubmitRunsTheStoredScenarioAndSeedAgainBitForBit) {
  const auto dir = FreshDir("resubmit");
  RunningService server(Options(dir));
  Client c(server.port());
  json submit = Submit(PaperSimWithSegments(0.5), "first");
  submit["options"]["seed"] = 7;
  ASSERT_TRUE(c.Send(submit));
  auto first = c.ReadUntil("result");
  ASSERT_TRUE(first);
  ASSERT_EQ((*first)["state"], "finished") << first->dump();
  const std::string original = (*first)["job_id"];

  ASSERT_TRUE(c.Send({{"type", "resubmit"}, {"id", "again"}, {"job_id", original}}));
  auto accepted = c.ReadUntil("accepted");
  ASSERT_TRUE(accepted);
  EXPECT_EQ((*accepted)["id"], "again");
  const std::string rerun = (*accepted)["job_id"];
  EXPECT_NE(rerun, original);
  auto second = c.ReadUntil("result");
  ASSERT_TRUE(second);
  EXPECT_EQ((*second)["id"], "again");
  ASSERT_EQ((*second)["state"], "finished") << second->dump();
  EXPECT_EQ((*second)["metrics"]["seed"], 7);
  EXPECT_EQ(DeterministicMetrics((*second)["metrics"]), DeterministicMetrics((*first)["metrics"]));
  const auto a = server.service().store().Get(original);
  const auto b = server.service().store().Get(rerun);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(b->scenario_yaml, a->scenario_yaml);
  EXPECT_EQ(b->kind, "run");
  EXPECT_EQ(json::parse(b->options_json)["seed"], 7);

  ASSERT_TRUE(c.Send({{"type", "resubmit"}, {"id", "nope"}, {"job_id", "j-999999-00000000"}}));
  auto error = c.ReadUntil("error");
  ASSERT_TRUE(error);
  EXPECT_EQ((*error)["code"], "unknown_job");
  EXPECT_EQ((*error)["message"], "resubmit.job_id: no job 'j-999999-00000000'");
  std::filesystem::remove_all(dir);
}

TEST(ServiceTest, NonLoopbackWithoutTokenAndUnwritableDataDirAreStartErrors) {
  ServiceOptions o = Options(FreshDir("start"));
  o.listen_address = "0.0.0.0";
  Service a(o);
  const Status a_start = a.Start();
  ASSERT_FALSE(a_start);
  EXPECT_NE(a_start.error().message.find("token"), std::string::npos) << a_start.error().message;

  const auto file = FreshDir("start_file");
  std::ofstream(file.string()) << "x";
  ServiceOptions b_options = Options(file / "sub");
  Service b(b_options);
  const Status b_start = b.Start();
  ASSERT_FALSE(b_start);
  EXPECT_NE(b_start.error().message.find("--data-dir"), std::string::npos) << b_start.error().message;
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace servobench::server
