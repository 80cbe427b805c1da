// Stored results of the service: one SQLite row per submitted job (scenario
// text, its SHA-256, the software version, submit options, state, metrics
// JSON, timestamps), so that `result` works after a client reconnects and
// after the server restarts ("Stored results").
//
// File: <data_dir>/results.sqlite3, WAL journal, synchronous=FULL: every
// write is its own transaction and is on disk (WAL fsynced) when the call
// returns success, so the server may announce a result only after Finish()
// returned. A process killed at any point leaves either the old or the new
// row, never a torn one.
//
// Schema (PRAGMA user_version = 1, PRAGMA application_id = 0x53425253 "SBRS"):
//   jobs(seq INTEGER PRIMARY KEY            -- insertion order, List() sorts by it
//        job_id TEXT NOT NULL UNIQUE, kind TEXT, state TEXT CHECK(one of
//        ToString(JobState)), scenario_name, scenario_yaml, scenario_hash,
//        software_version, options_json, metrics_json, error, client TEXT,
//        detached INTEGER 0/1, submitted_unix_ms, started_unix_ms,
//        finished_unix_ms INTEGER)          -- 0 = not yet
//   meta(key TEXT PRIMARY KEY, value INTEGER) -- 'job_seq_reserved'
// A file with other tables, another application_id or a newer user_version
// is refused with a message, never modified. Later schema versions migrate
// step by step from the version found (there is only version 1 so far).
//
// One writer per data directory: Open() holds an exclusive flock on
// <data_dir>/results.lock for the store's lifetime (released by the kernel
// when the process dies, also on SIGKILL). That is what makes the recovery
// on open correct: a job found queued or running cannot belong to a live
// server, so it is marked interrupted. OpenReadOnly() (for `servobench
// results` reading a data dir directly) takes no lock and changes nothing.
//
// Job ids "j-<seq, 6+ digits>-<8 random hex>": the sequence is unique across
// restarts (blocks of 1000 are reserved in `meta` before use, so a restart
// skips at most the rest of a block); the random part makes ids of other
// clients' jobs hard to guess.
//
// Thread-safe: one mutex around the connection and its cached prepared
// statements (user data is only ever bound, never spliced into SQL). Do not
// carry a store across fork(); open a new one in the child.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "servobench/common/result.h"

struct sqlite3;
struct sqlite3_stmt;

namespace servobench::server {

enum class JobState { kQueued, kRunning, kFinished, kFailed, kCancelled, kInterrupted };

// "queued", "running", "finished", "failed", "cancelled", "interrupted".
std::string_view ToString(JobState state);
std::optional<JobState> ParseJobState(std::string_view text);
// finished, failed, cancelled, interrupted: no further transition.
bool IsTerminal(JobState state);

struct JobRecord {
  std::string job_id;            // "j-000042-1a2b3c4d", from ResultStore::NextJobId()
  std::string kind;              // "run" | "montecarlo"
  JobState state = JobState::kQueued;
  std::string scenario_name;
  std::string scenario_yaml;     // the text as submitted
  std::string scenario_hash;     // Sha256Hex(scenario_yaml); Insert() fills it in when empty
  std::string software_version;  // "servobench 0.1.0"
  std::string options_json;      // submit options as JSON text
  std::string metrics_json;      // exactly what `servobench run --json` writes; empty until finished
  std::string error;             // failed / cancelled / interrupted: why
  std::string client;            // who submitted (peer address / hello.client)
  bool detached = false;
  std::int64_t submitted_unix_ms = 0;
  std::int64_t started_unix_ms = 0;   // 0 = never ran
  std::int64_t finished_unix_ms = 0;  // 0 = not finished
};

// SHA-256 (FIPS 180-4) of `data`, 64 lowercase hex digits.
std::string Sha256Hex(std::string_view data);

// Milliseconds since the Unix epoch (system clock), for the *_unix_ms fields.
std::int64_t UnixMsNow();

inline constexpr std::string_view kInterruptedError = "server stopped before the job finished";

// What Open() does with the jobs a previous server left queued or running.
// Default: mark them interrupted. With resume: detached jobs (those meant to
// outlive their client) stay queued, a running one back to queued
// (started_unix_ms 0) with one more attempt counted in meta
// ('attempts:<job_id>'); a job that was running at max_attempts stops is
// failed instead ("...: given up after N attempts"), so a job that kills its
// server is not retried forever. Jobs of a client connection (not detached)
// are interrupted as before: their client is gone.
struct StoreRecovery {
  bool resume = false;
  int max_attempts = 3;
};

class ResultStore {
 public:
  static constexpr int kSchemaVersion = 1;

  // Creates data_dir if needed, opens/creates <data_dir>/results.sqlite3,
  // creates the schema, WAL journal, synchronous=FULL, and marks every job
  // found queued or running as interrupted (error kInterruptedError,
  // finished_unix_ms = now); their count is interrupted_on_open(). On
  // failure, an Error whose message names the path, e.g.
  //   "data dir /x: not writable (Permission denied)"
  //   "data dir /x/afile/sub: cannot create (Not a directory)"
  //   "results file /x/results.sqlite3: not an SQLite database (file is not a database)"
  //   "data dir /x: in use by another servobench-server (results.lock is locked)"
  static Result<std::unique_ptr<ResultStore>> Open(const std::filesystem::path& data_dir,
                                                   const StoreRecovery& recovery = {});
  // Reads an existing store without the writer lock, recovery or schema
  // creation; every write method fails on it. For tools that inspect results.
  static Result<std::unique_ptr<ResultStore>> OpenReadOnly(const std::filesystem::path& data_dir);

  ResultStore(const ResultStore&) = delete;
  ResultStore& operator=(const ResultStore&) = delete;
  ~ResultStore();

  const std::filesystem::path& database_path() const { return db_path_; }
  int interrupted_on_open() const { return interrupted_on_open_; }
  int resumed_on_open() const { return resumed_on_open_; }     // left queued for a rerun (StoreRecovery)
  int given_up_on_open() const { return given_up_on_open_; }   // failed after max_attempts

  // Unique across calls, threads and restarts of a writer store.
  std::string NextJobId();

  // A new row. job_id must be new (a duplicate is an error naming it),
  // kind non-empty, state queued or running; scenario_hash, if given, must be
  // Sha256Hex(scenario_yaml).
  Status Insert(const JobRecord& job);
  // Several new rows in one transaction (one WAL fsync for all: the
  // service's group commit of accepted jobs). Per row: success when it is
  // stored, else an Error saying why (the checks of Insert(), or the commit
  // failed, which fails every row). Durable when it returns.
  std::vector<Status> InsertBatch(const std::vector<JobRecord>& jobs);
  // queued -> running. Fails (naming the state) if the job is not queued,
  // e.g. cancelled in the meantime, and if there is no such job.
  Status MarkRunning(const std::string& job_id, std::int64_t started_unix_ms);
  // queued|running -> a terminal state: finished (metrics_json must not be
  // empty) or failed/cancelled/interrupted (error_text says why). Durable
  // when it returns success. A job already in a terminal state is not changed
  // (an error), so a result is never overwritten or announced twice.
  Status Finish(const std::string& job_id, JobState state, const std::string& metrics_json,
                const std::string& error_text, std::int64_t finished_unix_ms);

  // running -> queued (started_unix_ms 0): a job a stopping server will run
  // again after its restart (StoreRecovery::resume).
  Status Requeue(const std::string& job_id);
  // The full records of the queued jobs, oldest first (submission order).
  std::vector<JobRecord> Queued() const;

  // The full record; nullopt if there is no such job (or the read failed).
  std::optional<JobRecord> Get(const std::string& job_id) const;
  // Newest first (insertion order), at most `limit` (none for limit <= 0);
  // summaries: scenario_yaml and metrics_json are left empty.
  std::vector<JobRecord> List(int limit) const;

 private:
  ResultStore() = default;
  static Result<std::unique_ptr<ResultStore>> OpenImpl(const std::filesystem::path& data_dir, bool read_only,
                                                       const StoreRecovery& recovery = {});
  // The steps of OpenImpl, in order (read_only_ decides which apply).
  Status OpenDataDir();                    // writer: create the directory, take the lock
  Status OpenConnection();                 // sqlite3_open_v2, busy timeout
  Result<std::int64_t> CountSchemaObjects() const;  // first read; a writer also checks the file is writable
  Status ConfigureJournal();               // writer: WAL, synchronous=FULL
  Status CreateSchema();                   // an empty file
  Status CheckSchema() const;              // application_id and user_version
  Status RecoverUnfinished(const StoreRecovery& recovery);  // writer: queued/running -> interrupted (or resumed)
  Status ResumeUnfinished(const StoreRecovery& recovery);   // the resume part of it, in one transaction
  void InitJobIds();
  Status Prepare();
  // sqlite3_exec; the error is "results file <path>: <what> (<sqlite message>)".
  Status Exec(const char* sql, std::string_view what) const;
  // The first column of the first row, -1 when there is none.
  std::int64_t QueryInt(const char* sql) const;
  Status InsertLocked(const JobRecord& job, const std::string& hash);  // mutex_ held
  std::string DbError(std::string_view what) const;  // "results file <path>: <what> (<sqlite message>)"
  // Why an UPDATE touched no row: "no job <id>" or "job <id> is <state>, not <expected>".
  std::string DescribeMissing(const std::string& job_id, std::string_view expected) const;

  std::filesystem::path data_dir_;
  std::filesystem::path db_path_;
  bool read_only_ = false;
  int lock_fd_ = -1;
  int interrupted_on_open_ = 0;
  int resumed_on_open_ = 0;
  int given_up_on_open_ = 0;
  std::int64_t next_seq_ = 1;
  std::int64_t reserved_seq_ = 1;  // ids below this may have been handed out
  std::mt19937_64 rng_;

  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
  sqlite3_stmt* mark_running_ = nullptr;
  sqlite3_stmt* finish_ = nullptr;
  sqlite3_stmt* get_ = nullptr;
  sqlite3_stmt* list_ = nullptr;
  sqlite3_stmt* state_of_ = nullptr;
  sqlite3_stmt* reserve_ = nullptr;
  mutable std::mutex mutex_;
};

}  // namespace servobench::server
