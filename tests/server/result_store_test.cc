// The result store is the service's promise that nothing submitted is lost:
// a finished result must be on disk before it is announced, survive the
// process (exit, crash, SIGKILL) and a reopen, and jobs a dead server left
// behind must show up as interrupted, not as forever running.
#include "servobench/server/service/result_store.h"

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "files.h"

namespace servobench::server {
namespace {

namespace fs = std::filesystem;
using servobench::testing::FreshDir;  // under this process's scratch root, removed after the last test

std::unique_ptr<ResultStore> OpenOrFail(const fs::path& dir) {
  auto store = ResultStore::Open(dir);
  EXPECT_TRUE(store) << store.error().message;
  return store ? std::move(store).value() : nullptr;
}

::testing::AssertionResult Ok(const Status& status) {
  if (status) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << status.error().message;
}

// The message of a failed call; empty when it succeeded.
template <typename T>
std::string FailureOf(const Result<T>& result) {
  return result ? std::string() : result.error().message;
}

JobRecord SampleJob(const std::string& id) {
  JobRecord job;
  job.job_id = id;
  job.kind = "run";
  job.scenario_name = "paper_sim";
  job.scenario_yaml = "name: paper_sim\nduration_s: 10\n";
  job.software_version = "servobench 0.1.0";
  job.options_json = R"({"seed":7})";
  job.client = "127.0.0.1:50000";
  job.submitted_unix_ms = 1700000000000;
  return job;
}

void ExpectSameRecord(const JobRecord& a, const JobRecord& b) {
  EXPECT_EQ(a.job_id, b.job_id);
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.state, b.state);
  EXPECT_EQ(a.scenario_name, b.scenario_name);
  EXPECT_EQ(a.scenario_yaml, b.scenario_yaml);
  EXPECT_EQ(a.scenario_hash, b.scenario_hash);
  EXPECT_EQ(a.software_version, b.software_version);
  EXPECT_EQ(a.options_json, b.options_json);
  EXPECT_EQ(a.metrics_json, b.metrics_json);
  EXPECT_EQ(a.error, b.error);
  EXPECT_EQ(a.client, b.client);
  EXPECT_EQ(a.detached, b.detached);
  EXPECT_EQ(a.submitted_unix_ms, b.submitted_unix_ms);
  EXPECT_EQ(a.started_unix_ms, b.started_unix_ms);
  EXPECT_EQ(a.finished_unix_ms, b.finished_unix_ms);
}

// The scenario hash identifies what was run; a wrong digest would make two
// different scenarios look alike. FIPS 180-2 appendix B / NIST test vectors.
TEST(Sha256, MatchesStandardTestVectors) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // 896-bit message (two blocks of padding logic: length fits only in a second block).
  EXPECT_EQ(Sha256Hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqrlmnopqrs"
                      "mnopqrstnopqrstu"),
            "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

// Lengths around the 55/56/64-byte padding boundaries: every length must give
// a distinct, stable digest (a padding bug typically collides or crashes here).
TEST(Sha256, PaddingBoundariesGiveDistinctDigests) {
  std::set<std::string> digests;
  for (int n = 50; n <= 130; ++n) digests.insert(Sha256Hex(std::string(static_cast<std::size_t>(n), 'x')));
  EXPECT_EQ(digests.size(), 81u);
}

TEST(JobState, NamesRoundTrip) {
  for (JobState s : {JobState::kQueued, JobState::kRunning, JobState::kFinished, JobState::kFailed,
                     JobState::kCancelled, JobState::kInterrupted}) {
    EXPECT_EQ(ParseJobState(ToString(s)), s);
  }
  EXPECT_EQ(ToString(JobState::kInterrupted), "interrupted");
  EXPECT_EQ(ParseJobState("done"), std::nullopt);
}

// A server's first start on a new machine must just work.
TEST(ResultStore, OpenInFreshDirCreatesTheFile) {
  const fs::path dir = FreshDir("fresh") / "nested" / "data";
  auto store = OpenOrFail(dir);
  ASSERT_NE(store, nullptr);
  EXPECT_TRUE(fs::is_regular_file(dir / "results.sqlite3"));
  EXPECT_EQ(store->database_path(), dir / "results.sqlite3");
  EXPECT_EQ(store->interrupted_on_open(), 0);
  EXPECT_TRUE(store->List(10).empty());
}

// Every field must come back byte for byte: the result is compared against
// local runs, and the scenario text is the record of what was run.
TEST(ResultStore, InsertGetRoundTripsEveryField) {
  auto store = OpenOrFail(FreshDir("roundtrip"));
  ASSERT_NE(store, nullptr);
  JobRecord job = SampleJob(store->NextJobId());
  job.kind = "montecarlo";
  job.scenario_name = "Überflug ✈ 無人機";
  std::string big;
  big.reserve(1 << 20);
  while (big.size() < (1u << 20)) big += "vehicles:\n  - name: \"ドローン\" # ü\n";
  job.scenario_yaml = big;
  job.scenario_hash = Sha256Hex(big);
  job.options_json = R"({"trials":100,"note":"ünïcödé \"quoted\""})";
  job.client = "[::1]:40000 alice";
  job.detached = true;
  job.submitted_unix_ms = 1712345678901;
  ASSERT_TRUE(Ok(store->Insert(job)));

  const auto got = store->Get(job.job_id);
  ASSERT_TRUE(got.has_value());
  ExpectSameRecord(*got, job);
  EXPECT_FALSE(store->Get("j-999999-00000000").has_value());
}

TEST(ResultStore, InsertFillsInTheHashAndRejectsAWrongOne) {
  auto store = OpenOrFail(FreshDir("hash"));
  ASSERT_NE(store, nullptr);
  JobRecord job = SampleJob("j-1");
  std::string error;
  ASSERT_TRUE(Ok(store->Insert(job)));
  EXPECT_EQ(store->Get("j-1")->scenario_hash, Sha256Hex(job.scenario_yaml));

  JobRecord wrong = SampleJob("j-2");
  wrong.scenario_hash = Sha256Hex("something else");
  error = FailureOf(store->Insert(wrong));
  EXPECT_NE(error.find("scenario_hash"), std::string::npos) << error;
}

// A duplicate id would let one client's result replace another's.
TEST(ResultStore, RejectsDuplicateJobId) {
  auto store = OpenOrFail(FreshDir("dup"));
  ASSERT_NE(store, nullptr);
  std::string error;
  ASSERT_TRUE(Ok(store->Insert(SampleJob("j-same"))));
  error = FailureOf(store->Insert(SampleJob("j-same")));
  EXPECT_NE(error.find("j-same"), std::string::npos) << error;
  EXPECT_NE(error.find("already exists"), std::string::npos) << error;
}

// `list` answers over the network: it must be newest first, bounded, and must
// not ship megabytes of scenario text and metrics for every row.
TEST(ResultStore, ListIsNewestFirstLimitedAndOmitsBigFields) {
  auto store = OpenOrFail(FreshDir("list"));
  ASSERT_NE(store, nullptr);
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) {
    JobRecord job = SampleJob(store->NextJobId());
    job.submitted_unix_ms = 1000 + i;
    ids.push_back(job.job_id);
    ASSERT_TRUE(Ok(store->Insert(job)));
    ASSERT_TRUE(Ok(store->Finish(job.job_id, JobState::kFinished, R"({"ok":true})", "", 2000 + i)));
  }
  const auto all = store->List(100);
  ASSERT_EQ(all.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(all[static_cast<std::size_t>(i)].job_id, ids[static_cast<std::size_t>(4 - i)]);
    EXPECT_TRUE(all[static_cast<std::size_t>(i)].scenario_yaml.empty());
    EXPECT_TRUE(all[static_cast<std::size_t>(i)].metrics_json.empty());
    EXPECT_EQ(all[static_cast<std::size_t>(i)].state, JobState::kFinished);
    EXPECT_EQ(all[static_cast<std::size_t>(i)].scenario_name, "paper_sim");
    EXPECT_FALSE(all[static_cast<std::size_t>(i)].scenario_hash.empty());
    EXPECT_EQ(all[static_cast<std::size_t>(i)].finished_unix_ms, 2000 + (4 - i));
  }
  const auto two = store->List(2);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].job_id, ids[4]);
  EXPECT_EQ(two[1].job_id, ids[3]);
  EXPECT_TRUE(store->List(0).empty());
}

// The state machine is what keeps a result from being announced twice or a
// cancelled job from being started.
TEST(ResultStore, MarkRunningAndFinishFollowTheStateMachine) {
  auto store = OpenOrFail(FreshDir("transitions"));
  ASSERT_NE(store, nullptr);
  std::string error;
  ASSERT_TRUE(Ok(store->Insert(SampleJob("j-a"))));
  ASSERT_TRUE(Ok(store->MarkRunning("j-a", 1700000000500)));
  auto got = store->Get("j-a");
  ASSERT_TRUE(got);
  EXPECT_EQ(got->state, JobState::kRunning);
  EXPECT_EQ(got->started_unix_ms, 1700000000500);
  EXPECT_EQ(got->finished_unix_ms, 0);

  error = FailureOf(store->MarkRunning("j-a", 1));
  EXPECT_NE(error.find("is running, not queued"), std::string::npos) << error;

  const std::string metrics = R"({"vehicles":[{"name":"uav","feature_rms_px":0.5}]})";
  ASSERT_TRUE(Ok(store->Finish("j-a", JobState::kFinished, metrics, "", 1700000009000)));
  got = store->Get("j-a");
  ASSERT_TRUE(got);
  EXPECT_EQ(got->state, JobState::kFinished);
  EXPECT_EQ(got->metrics_json, metrics);
  EXPECT_EQ(got->started_unix_ms, 1700000000500);
  EXPECT_EQ(got->finished_unix_ms, 1700000009000);

  // Terminal: no second result, no restart.
  error = FailureOf(store->Finish("j-a", JobState::kFailed, "", "late", 1700000010000));
  EXPECT_NE(error.find("is finished"), std::string::npos) << error;
  EXPECT_EQ(store->Get("j-a")->metrics_json, metrics);
  EXPECT_FALSE(store->MarkRunning("j-a", 1));

  // A queued job may be cancelled directly and then never runs.
  ASSERT_TRUE(Ok(store->Insert(SampleJob("j-b"))));
  ASSERT_TRUE(Ok(store->Finish("j-b", JobState::kCancelled, "", "client disconnected", 1700000001000)));
  got = store->Get("j-b");
  EXPECT_EQ(got->state, JobState::kCancelled);
  EXPECT_EQ(got->error, "client disconnected");
  EXPECT_EQ(got->started_unix_ms, 0);
  error = FailureOf(store->MarkRunning("j-b", 1));
  EXPECT_NE(error.find("cancelled"), std::string::npos) << error;

  // Misuse is an error that says what is wrong.
  error = FailureOf(store->MarkRunning("j-missing", 1));
  EXPECT_EQ(error, "mark running: no job j-missing");
  error = FailureOf(store->Finish("j-missing", JobState::kFailed, "", "x", 1));
  EXPECT_NE(error.find("no job j-missing"), std::string::npos) << error;
  ASSERT_TRUE(Ok(store->Insert(SampleJob("j-c"))));
  EXPECT_FALSE(store->Finish("j-c", JobState::kRunning, "", "", 1));
  error = FailureOf(store->Finish("j-c", JobState::kFinished, "", "", 1));
  EXPECT_NE(error.find("metrics_json"), std::string::npos) << error;
  JobRecord terminal = SampleJob("j-d");
  terminal.state = JobState::kFinished;
  EXPECT_FALSE(store->Insert(terminal));
}

// `result` must work after a server restart.
TEST(ResultStore, FinishedRecordSurvivesReopen) {
  const fs::path dir = FreshDir("reopen");
  JobRecord job;
  {
    auto store = OpenOrFail(dir);
    ASSERT_NE(store, nullptr);
    job = SampleJob(store->NextJobId());
    ASSERT_TRUE(Ok(store->Insert(job)));
    ASSERT_TRUE(Ok(store->MarkRunning(job.job_id, 1700000000100)));
    ASSERT_TRUE(Ok(store->Finish(job.job_id, JobState::kFinished, R"({"m":1})", "", 1700000000200)));
  }
  job.state = JobState::kFinished;
  job.scenario_hash = Sha256Hex(job.scenario_yaml);
  job.metrics_json = R"({"m":1})";
  job.started_unix_ms = 1700000000100;
  job.finished_unix_ms = 1700000000200;

  auto store = OpenOrFail(dir);
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->interrupted_on_open(), 0);
  const auto got = store->Get(job.job_id);
  ASSERT_TRUE(got);
  ExpectSameRecord(*got, job);
}

// A job the previous server never finished must not look like it is still
// running: the client polling it would wait forever.
TEST(ResultStore, UnfinishedJobsAreMarkedInterruptedOnReopen) {
  const fs::path dir = FreshDir("interrupted");
  {
    auto store = OpenOrFail(dir);
    ASSERT_NE(store, nullptr);
    ASSERT_TRUE(Ok(store->Insert(SampleJob("j-queued"))));
    ASSERT_TRUE(Ok(store->Insert(SampleJob("j-running"))));
    ASSERT_TRUE(Ok(store->MarkRunning("j-running", 1700000000100)));
    ASSERT_TRUE(Ok(store->Insert(SampleJob("j-done"))));
    ASSERT_TRUE(Ok(store->Finish("j-done", JobState::kFinished, "{}", "", 1700000000300)));
  }
  const std::int64_t before_ms = UnixMsNow();
  auto store = OpenOrFail(dir);
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->interrupted_on_open(), 2);
  for (const char* id : {"j-queued", "j-running"}) {
    const auto got = store->Get(id);
    ASSERT_TRUE(got) << id;
    EXPECT_EQ(got->state, JobState::kInterrupted) << id;
    EXPECT_EQ(got->error, "server stopped before the job finished") << id;
    EXPECT_GE(got->finished_unix_ms, before_ms) << id;
  }
  EXPECT_EQ(store->Get("j-running")->started_unix_ms, 1700000000100);
  EXPECT_EQ(store->Get("j-done")->state, JobState::kFinished);
  EXPECT_EQ(store->Get("j-done")->finished_unix_ms, 1700000000300);
  store.reset();
  // Counted once: a second reopen finds nothing left to interrupt.
  store = OpenOrFail(dir);
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->interrupted_on_open(), 0);
}

// Ids name results across restarts; a reused id would return someone else's
// result for an old id.
TEST(ResultStore, NextJobIdIsUniqueAcrossCallsAndReopen) {
  const fs::path dir = FreshDir("ids");
  std::set<std::string> ids;
  std::set<std::string> sequences;
  auto add = [&](const std::string& id) {
    EXPECT_TRUE(ids.insert(id).second) << id;
    ASSERT_EQ(id.size(), 2 + 6 + 1 + 8u) << id;
    EXPECT_EQ(id.substr(0, 2), "j-");
    EXPECT_EQ(id[8], '-');
    EXPECT_TRUE(sequences.insert(id.substr(0, 8)).second) << id;
  };
  {
    auto store = OpenOrFail(dir);
    ASSERT_NE(store, nullptr);
    for (int i = 0; i < 10000; ++i) add(store->NextJobId());
  }
  {
    auto store = OpenOrFail(dir);
    ASSERT_NE(store, nullptr);
    for (int i = 0; i < 100; ++i) add(store->NextJobId());
  }
  EXPECT_EQ(ids.size(), 10100u);
}

// A misconfigured --data-dir must be a message the operator can act on, not
// a crash or a silent in-memory store.
TEST(ResultStore, UnwritableDataDirGivesAClearError) {
  const fs::path root = FreshDir("unwritable");
  fs::create_directories(root);
  fs::path dir;
  std::string expected;
  if (::geteuid() == 0) {
    // root writes through chmod 0500; a path under a regular file cannot be
    // created by anyone.
    std::ofstream(root / "afile") << "x";
    dir = root / "afile" / "sub";
    expected = "data dir " + dir.string() + ": cannot create (Not a directory)";
  } else {
    dir = root / "ro";
    fs::create_directories(dir);
    ::chmod(dir.c_str(), 0500);
    expected = "data dir " + dir.string() + ": not writable (Permission denied)";
  }
  const std::string error = FailureOf(ResultStore::Open(dir));
  EXPECT_EQ(error, expected);
  ::chmod(dir.c_str(), 0700);
}

TEST(ResultStore, DataDirThatIsAFileGivesAClearError) {
  const fs::path root = FreshDir("isfile");
  fs::create_directories(root);
  std::ofstream(root / "plain") << "x";
  const std::string error = FailureOf(ResultStore::Open(root / "plain"));
  EXPECT_EQ(error, "data dir " + (root / "plain").string() + ": not a directory");
}

// Pointing --data-dir at the wrong place must not overwrite the file there.
TEST(ResultStore, NonDatabaseFileGivesAClearError) {
  const fs::path dir = FreshDir("notadb");
  fs::create_directories(dir);
  std::string junk;
  for (int i = 0; i < 100; ++i) junk += "this is a text file, not an SQLite database\n";
  std::ofstream(dir / "results.sqlite3") << junk;
  const std::string error = FailureOf(ResultStore::Open(dir));
  EXPECT_EQ(error, "results file " + (dir / "results.sqlite3").string() +
                       ": not an SQLite database (file is not a database)");
  std::ifstream in(dir / "results.sqlite3");
  const std::string after((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(after, junk);
}

// Two servers on one data dir would interrupt each other's running jobs.
TEST(ResultStore, SecondWriterOnTheSameDirIsRefused) {
  const fs::path dir = FreshDir("twowriters");
  auto first = OpenOrFail(dir);
  ASSERT_NE(first, nullptr);
  const std::string error = FailureOf(ResultStore::Open(dir));
  EXPECT_NE(error.find("in use by another servobench-server"), std::string::npos) << error;

  // A reader may look while the server runs, and changes nothing.
  ASSERT_TRUE(Ok(first->Insert(SampleJob("j-live"))));
  auto opened = ResultStore::OpenReadOnly(dir);
  ASSERT_TRUE(opened) << opened.error().message;
  const std::unique_ptr<ResultStore> reader = std::move(opened).value();
  EXPECT_EQ(reader->interrupted_on_open(), 0);
  ASSERT_TRUE(reader->Get("j-live"));
  EXPECT_EQ(reader->Get("j-live")->state, JobState::kQueued);
  EXPECT_FALSE(reader->Insert(SampleJob("j-reader")));

  first.reset();
  EXPECT_NE(OpenOrFail(dir), nullptr);
}

// The server calls the store from its worker threads and its I/O thread.
TEST(ResultStore, ConcurrentInsertAndFinishKeepEveryJob) {
  auto store = OpenOrFail(FreshDir("concurrent"));
  ASSERT_NE(store, nullptr);
  constexpr int kThreads = 4;
  constexpr int kJobsPerThread = 100;
  std::vector<std::vector<std::string>> ids(kThreads);
  std::vector<int> failures(kThreads, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kJobsPerThread; ++i) {
        JobRecord job = SampleJob(store->NextJobId());
        job.client = "thread " + std::to_string(t);
        ids[static_cast<std::size_t>(t)].push_back(job.job_id);
        const std::string metrics = "{\"thread\":" + std::to_string(t) + ",\"i\":" + std::to_string(i) + "}";
        if (!store->Insert(job) || !store->MarkRunning(job.job_id, 1) ||
            !store->Finish(job.job_id, JobState::kFinished, metrics, "", 2)) {
          ++failures[static_cast<std::size_t>(t)];
        }
        (void)store->Get(job.job_id);
        (void)store->List(5);
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(failures[static_cast<std::size_t>(t)], 0) << "thread " << t;
    for (int i = 0; i < kJobsPerThread; ++i) {
      const auto got = store->Get(ids[static_cast<std::size_t>(t)][static_cast<std::size_t>(i)]);
      ASSERT_TRUE(got);
      EXPECT_EQ(got->state, JobState::kFinished);
      EXPECT_EQ(got->client, "thread " + std::to_string(t));
      EXPECT_EQ(got->metrics_json, "{\"thread\":" + std::to_string(t) + ",\"i\":" + std::to_string(i) + "}");
    }
  }
  EXPECT_EQ(store->List(1000).size(), static_cast<std::size_t>(kThreads * kJobsPerThread));
}

// Runs `body` in a child process; returns its pid. The child never returns
// into gtest: it _exit()s (or is killed), skipping every destructor, as a
// crashing server would.
template <typename Body>
pid_t RunInChild(Body body) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    body();
    ::_exit(0);
  }
  return pid;
}

// "Written before announced" only means something if a process that dies
// right after Finish() returned leaves the result on disk.
TEST(ResultStore, SurvivesExitWithoutDestructorsAndSigkill) {
  const fs::path dir = FreshDir("crash");
  const std::string metrics = R"({"vehicles":[{"name":"uav","status":"converged"}]})";

  // Child 1: insert + finish, then _exit(0) with the store still open.
  const pid_t first = RunInChild([&] {
    auto opened = ResultStore::Open(dir);
    if (!opened) ::_exit(10);
    std::unique_ptr<ResultStore> store = std::move(opened).value();
    JobRecord job = SampleJob("j-exited");
    if (!store->Insert(job)) ::_exit(11);
    if (!store->MarkRunning("j-exited", 1700000000100)) ::_exit(12);
    if (!store->Finish("j-exited", JobState::kFinished, metrics, "", 1700000000200)) ::_exit(13);
    (void)store.release();  // never closed: no checkpoint, no unlock by us
    ::_exit(0);
  });
  ASSERT_GT(first, 0);
  int status = 0;
  ASSERT_EQ(::waitpid(first, &status, 0), first);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);

  // Child 2: insert a running job, tell the parent, wait to be killed.
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t second = RunInChild([&] {
    ::close(ready[0]);
    auto opened = ResultStore::Open(dir);
    if (!opened) ::_exit(20);
    std::unique_ptr<ResultStore> store = std::move(opened).value();
    if (!store->Insert(SampleJob("j-killed"))) ::_exit(21);
    if (!store->MarkRunning("j-killed", 1700000000300)) ::_exit(22);
    const char byte = 'r';
    if (::write(ready[1], &byte, 1) != 1) ::_exit(23);
    for (;;) ::pause();
  });
  ASSERT_GT(second, 0);
  ::close(ready[1]);
  char byte = 0;
  const ssize_t n = ::read(ready[0], &byte, 1);
  ::close(ready[0]);
  ::kill(second, SIGKILL);
  ASSERT_EQ(::waitpid(second, &status, 0), second);
  ASSERT_EQ(n, 1) << "child 2 failed before it was ready";
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_EQ(WTERMSIG(status), SIGKILL);

  auto store = OpenOrFail(dir);
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->interrupted_on_open(), 1);
  const auto exited = store->Get("j-exited");
  ASSERT_TRUE(exited);
  JobRecord expected = SampleJob("j-exited");
  expected.state = JobState::kFinished;
  expected.scenario_hash = Sha256Hex(expected.scenario_yaml);
  expected.metrics_json = metrics;
  expected.started_unix_ms = 1700000000100;
  expected.finished_unix_ms = 1700000000200;
  ExpectSameRecord(*exited, expected);

  const auto killed = store->Get("j-killed");
  ASSERT_TRUE(killed);
  EXPECT_EQ(killed->state, JobState::kInterrupted);
  EXPECT_EQ(killed->error, "server stopped before the job finished");
  EXPECT_EQ(killed->started_unix_ms, 1700000000300);
}

}  // namespace
}  // namespace servobench::server
