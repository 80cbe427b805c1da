// Fault injection against the service: clients that misbehave on
// purpose, a server killed with SIGKILL in the middle of a job, a data
// directory the server cannot write. The promise under test is the one in
// service.h and PROTOCOL.md: one bad client never stops the others from
// being served, the server's memory stays bounded whatever a client does,
// and a result that was announced is never lost.
#include "result_value.h"
#include "servobench/server/service/service.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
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

using servobench::testing::IsOk;

extern char** environ;

namespace servobench::server {
namespace {

using nlohmann::json;
using servobench::testing::Client;
using servobench::testing::Gate;
using servobench::testing::OpenOnExit;
using servobench::testing::FreshDir;
using servobench::testing::PaperSimWithSegments;
using servobench::testing::ReadText;
using servobench::testing::RunningService;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

json Submit(const std::string& yaml, const std::string& id, bool detach) {
  return {{"type", "submit"}, {"id", id}, {"kind", "run"}, {"scenario", yaml}, {"options", {{"detach", detach}}}};
}

ServiceOptions Options(const std::filesystem::path& dir) {
  ServiceOptions o;
  o.port = 0;
  o.workers = 2;
  o.data_dir = dir;
  return o;
}

TEST(ServiceFault, HalfALineThatStallsIsTimedOutWhileOthersAreServed) {
  // A client that opens a line and never finishes it (or trickles a byte at a
  // time, "slowloris") would otherwise hold a connection and its buffer forever.
  const auto dir = FreshDir("stall");
  ServiceOptions o = Options(dir);
  o.line_timeout_s = 0.5;
  o.idle_timeout_s = 0;
  RunningService server(o);
  Client stalled(server.port());
  Client trickle(server.port());
  const auto t0 = Clock::now();
  ASSERT_TRUE(stalled.SendRaw(R"({"type":"status","id":)"));
  ASSERT_TRUE(trickle.SendRaw("{"));

  // Meanwhile another client is served at once, several times over.
  Client other(server.port());
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(other.Send({{"type", "status"}, {"id", i}}));
    auto reply = other.Read(10.0);
    ASSERT_TRUE(reply);
    EXPECT_EQ((*reply)["type"], "status") << reply->dump();
    EXPECT_EQ((*reply)["id"], i);
    // Bytes without a newline do not move the line's deadline.
    trickle.SendRaw("\"");
  }

  auto error = stalled.Read(30.0);
  const double waited_s = SecondsSince(t0);
  ASSERT_TRUE(error);
  EXPECT_EQ((*error)["type"], "error") << error->dump();
  EXPECT_EQ((*error)["code"], "timeout") << error->dump();
  EXPECT_TRUE((*error)["id"].is_null());
  EXPECT_NE((*error)["message"].get<std::string>().find("--line-timeout-s"), std::string::npos) << error->dump();
  EXPECT_GE(waited_s, 0.45);
  EXPECT_TRUE(stalled.DrainUntilClosed(10.0));
  for (int i = 0; i < 40 && trickle.SendRaw("a"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  auto trickle_error = trickle.Read(30.0);
  ASSERT_TRUE(trickle_error);
  EXPECT_EQ((*trickle_error)["code"], "timeout") << trickle_error->dump();
  EXPECT_TRUE(trickle.DrainUntilClosed(10.0));

  // A complete line, even a slow one, is fine, and the server still serves.
  Client slow(server.port());
  ASSERT_TRUE(slow.SendRaw(R"({"type":"status",)"));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_TRUE(slow.SendRaw("\"id\":9}\n"));
  auto ok = slow.Read(10.0);
  ASSERT_TRUE(ok);
  EXPECT_EQ((*ok)["type"], "status") << ok->dump();
  std::filesystem::remove_all(dir);
}

TEST(ServiceFault, IdleConnectionIsClosedButOneWaitingForItsJobIsNot) {
  // Silent connections cost a socket each; a client waiting for its result
  // is silent too, and must not be cut off. The waiting client's job is held
  // at the worker (before_job) until the idle one has been closed and three
  // more idle timeouts have passed, so the property does not depend on how
  // long the flight takes.
  const auto dir = FreshDir("idle");
  Gate job_gate;
  ServiceOptions o = Options(dir);
  o.idle_timeout_s = 0.2;
  o.before_job = [&](const std::string&) { job_gate.Pass(); };
  RunningService server(o);
  const OpenOnExit release{job_gate};
  Client idle(server.port());
  Client waiting(server.port());
  ASSERT_TRUE(waiting.Send(Submit(PaperSimWithSegments(1.0), "w", /*detach=*/false)));
  ASSERT_TRUE(job_gate.WaitForArrivals(1, 60.0));  // the job is held: `waiting` has a job, and is silent
  auto error = idle.Read(30.0);
  ASSERT_TRUE(error);
  EXPECT_EQ((*error)["code"], "timeout") << error->dump();
  EXPECT_NE((*error)["message"].get<std::string>().find("--idle-timeout-s"), std::string::npos) << error->dump();
  EXPECT_TRUE(idle.DrainUntilClosed(10.0));
  // Silent for at least three more idle timeouts (a loaded machine makes it longer, never shorter).
  std::this_thread::sleep_for(std::chrono::duration<double>(3 * o.idle_timeout_s));
  job_gate.Open();
  auto result = waiting.ReadUntilOrError("result");
  ASSERT_TRUE(result);
  EXPECT_EQ((*result)["state"], "finished") << result->dump().substr(0, 300);
  std::filesystem::remove_all(dir);
}

TEST(ServiceFault, ClientThatReadsNothingIsDisconnectedAndOthersAreServed) {
  // Every `result` request is answered with the full metrics; a client that
  // sends many and reads none would make the server buffer them all.
  const auto dir = FreshDir("noread");
  ServiceOptions o = Options(dir);
  o.max_output_bytes = 64u << 10;
  RunningService server(o);
  Client submitter(server.port());
  ASSERT_TRUE(submitter.Send(Submit(PaperSimWithSegments(1.0), "s", /*detach=*/true)));
  auto finished = submitter.ReadUntilOrError("result");
  ASSERT_TRUE(finished);
  ASSERT_EQ((*finished)["state"], "finished");
  const std::string job_id = (*finished)["job_id"];
  const std::size_t reply_bytes = (*finished).dump().size();
  ASSERT_GT(reply_bytes, 1000u);

  Client deaf(server.port(), /*receive_buffer_bytes=*/4096);
  const json request = {{"type", "result"}, {"id", 1}, {"job_id", job_id}};
  constexpr int kRequests = 20000;  // replies: kRequests * reply_bytes, tens of MB
  std::string batch;
  for (int i = 0; i < kRequests; ++i) batch += request.dump() + "\n";
  // The server closes the connection part-way; a failed write ends the flood.
  std::size_t sent_bytes = 0;
  while (sent_bytes < batch.size() && deaf.SendRaw(batch.substr(sent_bytes, 4096))) sent_bytes += 4096;
  ASSERT_GT(sent_bytes, 0u);

  // Served meanwhile.
  Client other(server.port());
  ASSERT_TRUE(other.Send({{"type", "result"}, {"id", 2}, {"job_id", job_id}}));
  auto reply = other.Read(30.0);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["state"], "finished");

  // The deaf client was cut off: it gets EOF having received far less than
  // what it asked for (what the kernel buffers held plus at most the limit).
  ASSERT_TRUE(deaf.DrainUntilClosed(60.0));
  EXPECT_LT(deaf.received_bytes(), static_cast<std::size_t>(kRequests) * reply_bytes / 2)
      << "received " << deaf.received_bytes();
  std::filesystem::remove_all(dir);
}

TEST(ServiceFault, AcceptedMeansStoredUnderABurstOfSubmits) {
  // The accepting insert is committed off the I/O thread in groups; the
  // promise is unchanged: once `accepted` is on the wire, the row is on disk
  // (a reader of the data directory sees it, a crash right now keeps it).
  const auto dir = FreshDir("burst");
  ServiceOptions o = Options(dir);
  o.workers = 1;
  RunningService server(o);
  constexpr int kClients = 5;
  constexpr int kJobs = 4;
  std::vector<std::unique_ptr<Client>> clients;
  const std::string yaml = PaperSimWithSegments(0.5);
  for (int c = 0; c < kClients; ++c) {
    clients.push_back(std::make_unique<Client>(server.port()));
    std::string burst;
    for (int j = 0; j < kJobs; ++j) burst += Submit(yaml, std::to_string(c * 10 + j), /*detach=*/false).dump() + "\n";
    ASSERT_TRUE(clients.back()->SendRaw(burst));  // pipelined: all at once
  }
  auto opened = ResultStore::OpenReadOnly(dir);
  ASSERT_TRUE(opened) << opened.error().message;
  const std::unique_ptr<ResultStore> reader = std::move(opened).value();
  std::set<std::string> ids;
  for (auto& c : clients) {
    int accepted = 0;
    int results = 0;
    while (accepted < kJobs || results < kJobs) {
      auto m = c->Read(300.0);
      ASSERT_TRUE(m) << "accepted " << accepted << ", results " << results;
      ASSERT_NE((*m)["type"], "error") << m->dump();
      if ((*m)["type"] == "accepted") {
        ++accepted;
        const std::string id = (*m)["job_id"];
        const auto row = reader->Get(id);
        ASSERT_TRUE(row) << id << " was accepted but is not in the store";
        EXPECT_EQ(row->scenario_yaml, yaml);
        ids.insert(id);
      } else if ((*m)["type"] == "result") {
        ++results;
        EXPECT_EQ((*m)["state"], "finished") << m->dump().substr(0, 200);
        EXPECT_EQ(ids.count((*m)["job_id"].get<std::string>()), 1u) << "a result before its accepted";
      }
    }
  }
  EXPECT_EQ(ids.size(), static_cast<std::size_t>(kClients * kJobs));
  std::filesystem::remove_all(dir);
}

// ---- the servobench-server executable, as a child process

struct ChildOutput {
  pid_t pid = -1;
  int out_fd = -1;
  int err_fd = -1;
};

ChildOutput Spawn(const std::vector<std::string>& args) {
  int out[2];
  int err[2];
  EXPECT_EQ(::pipe(out), 0);
  EXPECT_EQ(::pipe(err), 0);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err[1], 2);
  posix_spawn_file_actions_addclose(&actions, out[0]);
  posix_spawn_file_actions_addclose(&actions, err[0]);
  std::vector<char*> argv;
  const std::string server = servobench::testing::BuiltExecutable("server/apps/servobench-server");
  argv.push_back(const_cast<char*>(server.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  ChildOutput child;
  EXPECT_EQ(posix_spawn(&child.pid, server.c_str(), &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out[1]);
  ::close(err[1]);
  child.out_fd = out[0];
  child.err_fd = err[0];
  return child;
}

// Reads fd until a full line, EOF or the timeout.
std::string ReadLineFrom(int fd, double timeout_s) {
  std::string line;
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < deadline) {
    pollfd pfd{fd, POLLIN, 0};
    if (::poll(&pfd, 1, 50) <= 0) continue;
    char c;
    if (::read(fd, &c, 1) != 1) break;
    if (c == '\n') return line;
    line += c;
  }
  return line;
}

std::string ReadAllFrom(int fd) {
  std::string text;
  char data[4096];
  ssize_t n;
  while ((n = ::read(fd, data, sizeof data)) > 0) text.append(data, static_cast<std::size_t>(n));
  return text;
}

// Exit status of a child, -1 when it did not exit within the timeout.
int WaitExit(pid_t pid, double timeout_s, int* signal_number = nullptr) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < deadline) {
    int status = 0;
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) {
      if (WIFSIGNALED(status) && signal_number != nullptr) *signal_number = WTERMSIG(status);
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return -1;
}

// "servobench-server listening on 127.0.0.1:PORT (...)": the port.
std::uint16_t PortFrom(const std::string& banner) {
  const auto colon = banner.find("127.0.0.1:");
  if (colon == std::string::npos) return 0;
  return static_cast<std::uint16_t>(std::stoi(banner.substr(colon + 10)));
}

// A scenario can take long to check (a Monte Carlo scenario expands and
// parses trial 0 of each of up to 100 variants; a document may hold 100000
// YAML nodes). The check runs off the I/O thread, so meanwhile every other
// connection is served: here a `list` sent while a heavy submit is being
// checked is answered long before that submit is accepted. (When the I/O
// thread did the check, the list waited for all of it and came back a disk
// flush before the `accepted`.)
TEST(ServiceFault, ASlowScenarioCheckDoesNotHoldUpOtherConnections) {
  // A submit's scenario is checked (parsed, expanded) off the I/O thread: a
  // heavy one (thousands of vehicles, many variants) must not stall every
  // other connection. The check is held at the check thread (before_check)
  // for as long as the test likes; another connection's request must be
  // answered meanwhile, and the submit accepted once the check goes on.
  const auto dir = FreshDir("slow_check");
  Gate check_gate;
  ServiceOptions o = Options(dir);
  o.before_check = [&] { check_gate.Pass(); };
  RunningService server(o);
  const OpenOnExit release{check_gate};
  Client a(server.port());
  Client b(server.port());
  ASSERT_TRUE(a.Send(Submit(PaperSimWithSegments(0.5), "heavy", /*detach=*/false)));
  ASSERT_TRUE(check_gate.WaitForArrivals(1, 60.0));  // A's check is in progress, and stays so
  ASSERT_TRUE(b.Send({{"type", "list"}, {"id", "b"}}));
  const auto listed = b.Read(60.0);
  ASSERT_TRUE(listed);
  EXPECT_EQ((*listed)["type"], "list") << listed->dump();
  EXPECT_EQ(check_gate.arrived(), 1);
  check_gate.Open();
  const auto accepted = a.ReadUntilOrError("accepted");
  ASSERT_TRUE(accepted);
  EXPECT_EQ((*accepted)["type"], "accepted") << accepted->dump();
  std::filesystem::remove_all(dir);
}

TEST(ServiceFault, KillDashNineKeepsFinishedResultsAndMarksTheRunningJobInterrupted) {
  // SIGKILL runs no destructor and no shutdown: only what the store made
  // durable before announcing survives, and the job that was running must
  // not look queued or running forever after a restart.
  const auto dir = FreshDir("kill9");
  std::filesystem::create_directories(dir);
  // --no-resume: the unfinished job is marked interrupted (the resuming default: http_resume_test.cc).
  const std::vector<std::string> args = {"--listen", "127.0.0.1:0", "--workers", "1", "--data-dir", dir.string(),
                                         "--no-resume"};
  ChildOutput first = Spawn(args);
  const std::string banner = ReadLineFrom(first.out_fd, 60.0);
  const std::uint16_t port = PortFrom(banner);
  ASSERT_NE(port, 0) << "banner: '" << banner << "'";

  json finished_metrics;
  std::string finished_id;
  std::string running_id;
  {
    Client c(port);
    ASSERT_TRUE(c.Send(Submit(PaperSimWithSegments(1.0), "done", /*detach=*/true)));
    auto result = c.ReadUntilOrError("result");
    ASSERT_TRUE(result);
    ASSERT_EQ((*result)["state"], "finished") << result->dump().substr(0, 300);
    finished_id = (*result)["job_id"];
    finished_metrics = (*result)["metrics"];
    ASSERT_TRUE(c.Send(Submit(PaperSimWithSegments(900.0), "long", /*detach=*/true)));
    auto accepted = c.ReadUntilOrError("accepted");
    ASSERT_TRUE(accepted);
    ASSERT_EQ((*accepted)["type"], "accepted") << accepted->dump();
    running_id = (*accepted)["job_id"];
    ASSERT_TRUE(c.ReadUntilOrError("progress"));  // it runs
    ASSERT_EQ(::kill(first.pid, SIGKILL), 0);
    int sig = 0;
    EXPECT_EQ(WaitExit(first.pid, 30.0, &sig), 128 + SIGKILL);
    EXPECT_EQ(sig, SIGKILL);
  }
  ::close(first.out_fd);
  ::close(first.err_fd);

  ChildOutput second = Spawn(args);
  const std::string banner2 = ReadLineFrom(second.out_fd, 60.0);
  const std::uint16_t port2 = PortFrom(banner2);
  ASSERT_NE(port2, 0) << "banner: '" << banner2 << "'";
  const std::string recovered = ReadLineFrom(second.out_fd, 10.0);
  EXPECT_NE(recovered.find("1 job(s) left unfinished by a previous server are marked interrupted"), std::string::npos)
      << recovered;
  {
    Client c(port2);
    ASSERT_TRUE(c.Send({{"type", "result"}, {"id", 1}, {"job_id", finished_id}}));
    auto stored = c.Read();
    ASSERT_TRUE(stored);
    EXPECT_EQ((*stored)["state"], "finished");
    EXPECT_EQ((*stored)["metrics"], finished_metrics);  // every field, as announced before the kill

    ASSERT_TRUE(c.Send({{"type", "status"}, {"id", 2}, {"job_id", running_id}}));
    auto status = c.Read();
    ASSERT_TRUE(status);
    ASSERT_EQ((*status)["type"], "status") << status->dump();
    ASSERT_EQ((*status)["jobs"].size(), 1u) << status->dump();
    EXPECT_EQ((*status)["jobs"][0]["state"], "interrupted") << status->dump();
    EXPECT_EQ((*status)["jobs"][0]["error"], std::string(kInterruptedError)) << status->dump();

    ASSERT_TRUE(c.Send({{"type", "result"}, {"id", 3}, {"job_id", running_id}}));
    auto interrupted = c.Read();
    ASSERT_TRUE(interrupted);
    EXPECT_EQ((*interrupted)["state"], "interrupted") << interrupted->dump();
    EXPECT_TRUE((*interrupted)["metrics"].is_null()) << interrupted->dump();
  }
  ASSERT_EQ(::kill(second.pid, SIGTERM), 0);
  EXPECT_EQ(WaitExit(second.pid, 60.0), 0) << ReadAllFrom(second.err_fd);
  ::close(second.out_fd);
  ::close(second.err_fd);
  std::filesystem::remove_all(dir);
}

TEST(ServiceFault, UnwritableDataDirIsAStartErrorNamingThePath) {
  // The operator must learn at start-up, not at the first submit, that
  // results cannot be stored, and which path is at fault.
  const auto file = FreshDir("datafile");
  std::ofstream(file.string()) << "not a directory";
  std::vector<std::filesystem::path> bad = {file / "sub"};
  const auto ro = FreshDir("readonly");
  if (::geteuid() != 0) {
    // Permission bits bind everybody but root (CI runs as root: a path under
    // a regular file fails for root too, so that case is always tested).
    std::filesystem::create_directories(ro);
    ::chmod(ro.c_str(), 0500);
    bad.push_back(ro);
  }
  for (const auto& path : bad) {
    ChildOutput child = Spawn({"--listen", "127.0.0.1:0", "--data-dir", path.string()});
    const int code = WaitExit(child.pid, 60.0);
    const std::string err = ReadAllFrom(child.err_fd);
    const std::string out = ReadAllFrom(child.out_fd);
    EXPECT_EQ(code, 2) << err;
    EXPECT_NE(err.find("error: --data-dir: data dir " + path.string()), std::string::npos) << err;
    EXPECT_EQ(out.find("listening"), std::string::npos) << out;
    ::close(child.out_fd);
    ::close(child.err_fd);
  }
  ::chmod(ro.c_str(), 0700);
  std::filesystem::remove_all(ro);
  std::filesystem::remove(file);
}

TEST(ServiceFault, NewLimitsAreValidatedNamingTheOption) {
  ServiceOptions o = Options(FreshDir("limits"));
  o.line_timeout_s = -1;
  ASSERT_FALSE(o.Validate().ok());
  EXPECT_NE(o.Validate().error().message.find("--line-timeout-s"), std::string::npos) << o.Validate().error().message;
  o.line_timeout_s = std::nan("");
  ASSERT_FALSE(o.Validate().ok());
  o = Options(FreshDir("limits"));
  o.idle_timeout_s = -0.5;
  ASSERT_FALSE(o.Validate().ok());
  EXPECT_NE(o.Validate().error().message.find("--idle-timeout-s"), std::string::npos) << o.Validate().error().message;
  o = Options(FreshDir("limits"));
  o.max_output_bytes = 100;
  ASSERT_FALSE(o.Validate().ok());
  EXPECT_NE(o.Validate().error().message.find("--max-output-bytes: must be >= 65536, got 100"), std::string::npos) << o.Validate().error().message;
  o = Options(FreshDir("limits"));
  EXPECT_TRUE(IsOk(o.Validate()));
}

}  // namespace
}  // namespace servobench::server
