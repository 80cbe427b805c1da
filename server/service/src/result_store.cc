#include "servobench/server/service/result_store.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <system_error>
#include <utility>

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <unistd.h>

namespace servobench::server {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------- SHA-256
// FIPS 180-4, section 6.2: 64 rounds over 512-bit blocks, big-endian words.

constexpr std::array<std::uint32_t, 64> kK = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

constexpr std::uint32_t Rotr(std::uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

class Sha256 {
 public:
  void Update(const unsigned char* data, std::size_t size) {
    length_bytes_ += size;
    if (buffered_ > 0) {
      const std::size_t take = std::min(size, block_.size() - buffered_);
      std::memcpy(block_.data() + buffered_, data, take);
      buffered_ += take;
      data += take;
      size -= take;
      if (buffered_ < block_.size()) return;
      Compress(block_.data());
      buffered_ = 0;
    }
    for (; size >= 64; data += 64, size -= 64) Compress(data);
    std::memcpy(block_.data(), data, size);
    buffered_ = size;
  }

  std::array<unsigned char, 32> Final() {
    const std::uint64_t length_bits = length_bytes_ * 8;
    // 0x80, zeros up to 56 mod 64, then the 64-bit big-endian bit length.
    unsigned char pad[72] = {0x80};
    const std::size_t pad_size = (buffered_ < 56 ? 56 : 120) - buffered_;
    for (int i = 0; i < 8; ++i) pad[pad_size + i] = static_cast<unsigned char>(length_bits >> (56 - 8 * i));
    Update(pad, pad_size + 8);
    std::array<unsigned char, 32> digest{};
    for (int i = 0; i < 8; ++i) {
      for (int j = 0; j < 4; ++j) digest[4 * i + j] = static_cast<unsigned char>(h_[i] >> (24 - 8 * j));
    }
    return digest;
  }

 private:
  void Compress(const unsigned char* p) {
    std::array<std::uint32_t, 64> w;
    for (int t = 0; t < 16; ++t) {
      w[t] = (std::uint32_t{p[4 * t]} << 24) | (std::uint32_t{p[4 * t + 1]} << 16) |
             (std::uint32_t{p[4 * t + 2]} << 8) | std::uint32_t{p[4 * t + 3]};
    }
    for (int t = 16; t < 64; ++t) {
      const std::uint32_t s0 = Rotr(w[t - 15], 7) ^ Rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
      const std::uint32_t s1 = Rotr(w[t - 2], 17) ^ Rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
      w[t] = w[t - 16] + s0 + w[t - 7] + s1;
    }
    std::uint32_t a = h_[0], b = h_[1], c = h_[2], d = h_[3], e = h_[4], f = h_[5], g = h_[6], h = h_[7];
    for (int t = 0; t < 64; ++t) {
      const std::uint32_t t1 = h + (Rotr(e, 6) ^ Rotr(e, 11) ^ Rotr(e, 25)) + ((e & f) ^ (~e & g)) + kK[t] + w[t];
      const std::uint32_t t2 = (Rotr(a, 2) ^ Rotr(a, 13) ^ Rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
      h = g;
      g = f;
      f = e;
      e = d + t1;
      d = c;
      c = b;
      b = a;
      a = t1 + t2;
    }
    h_[0] += a;
    h_[1] += b;
    h_[2] += c;
    h_[3] += d;
    h_[4] += e;
    h_[5] += f;
    h_[6] += g;
    h_[7] += h;
  }

  std::array<std::uint32_t, 8> h_ = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                     0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  std::array<unsigned char, 64> block_{};
  std::size_t buffered_ = 0;
  std::uint64_t length_bytes_ = 0;
};

// ---------------------------------------------------------------- SQLite helpers

constexpr std::int32_t kApplicationId = 0x53425253;  // "SBRS"
constexpr std::int64_t kSeqBlock = 1000;
constexpr const char* kSeqKey = "job_seq_reserved";
constexpr int kBusyTimeoutMs = 10000;

constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE jobs (
  seq INTEGER PRIMARY KEY,
  job_id TEXT NOT NULL UNIQUE,
  kind TEXT NOT NULL,
  state TEXT NOT NULL CHECK (state IN ('queued','running','finished','failed','cancelled','interrupted')),
  scenario_name TEXT NOT NULL,
  scenario_yaml TEXT NOT NULL,
  scenario_hash TEXT NOT NULL,
  software_version TEXT NOT NULL,
  options_json TEXT NOT NULL,
  metrics_json TEXT NOT NULL,
  error TEXT NOT NULL,
  client TEXT NOT NULL,
  detached INTEGER NOT NULL,
  submitted_unix_ms INTEGER NOT NULL,
  started_unix_ms INTEGER NOT NULL,
  finished_unix_ms INTEGER NOT NULL
);
CREATE INDEX jobs_by_state ON jobs(state);
CREATE TABLE meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
)sql";

// Column order shared by Get and List (ReadRow relies on it).
constexpr const char* kSelectFull =
    "SELECT job_id, kind, state, scenario_name, scenario_yaml, scenario_hash, software_version, options_json, "
    "metrics_json, error, client, detached, submitted_unix_ms, started_unix_ms, finished_unix_ms "
    "FROM jobs WHERE job_id = ?1";
constexpr const char* kSelectSummaries =
    "SELECT job_id, kind, state, scenario_name, '', scenario_hash, software_version, options_json, "
    "'', error, client, detached, submitted_unix_ms, started_unix_ms, finished_unix_ms "
    "FROM jobs ORDER BY seq DESC LIMIT ?1";

// Resets and unbinds a cached statement when a call leaves, whatever the path.
class StatementUse {
 public:
  explicit StatementUse(sqlite3_stmt* stmt) : stmt_(stmt) {}
  StatementUse(const StatementUse&) = delete;
  StatementUse& operator=(const StatementUse&) = delete;
  ~StatementUse() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  sqlite3_stmt* get() const { return stmt_; }

 private:
  sqlite3_stmt* stmt_;
};

// The strings outlive the step (bound, stepped and reset within one call).
int BindText(sqlite3_stmt* stmt, int index, std::string_view text) {
  return sqlite3_bind_text64(stmt, index, text.data(), text.size(), SQLITE_STATIC, SQLITE_UTF8);
}

std::string ColumnText(sqlite3_stmt* stmt, int column) {
  const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(stmt, column));
  const int size = sqlite3_column_bytes(stmt, column);
  return text ? std::string(text, static_cast<std::size_t>(size)) : std::string();
}

JobRecord ReadRow(sqlite3_stmt* stmt) {
  JobRecord job;
  job.job_id = ColumnText(stmt, 0);
  job.kind = ColumnText(stmt, 1);
  // The CHECK constraint keeps unknown states out of the table.
  job.state = ParseJobState(ColumnText(stmt, 2)).value_or(JobState::kInterrupted);
  job.scenario_name = ColumnText(stmt, 3);
  job.scenario_yaml = ColumnText(stmt, 4);
  job.scenario_hash = ColumnText(stmt, 5);
  job.software_version = ColumnText(stmt, 6);
  job.options_json = ColumnText(stmt, 7);
  job.metrics_json = ColumnText(stmt, 8);
  job.error = ColumnText(stmt, 9);
  job.client = ColumnText(stmt, 10);
  job.detached = sqlite3_column_int64(stmt, 11) != 0;
  job.submitted_unix_ms = sqlite3_column_int64(stmt, 12);
  job.started_unix_ms = sqlite3_column_int64(stmt, 13);
  job.finished_unix_ms = sqlite3_column_int64(stmt, 14);
  return job;
}

std::string ErrnoText(int err) { return std::error_code(err, std::generic_category()).message(); }

}  // namespace

std::string_view ToString(JobState state) {
  switch (state) {
    case JobState::kQueued: return "queued";
    case JobState::kRunning: return "running";
    case JobState::kFinished: return "finished";
    case JobState::kFailed: return "failed";
    case JobState::kCancelled: return "cancelled";
    case JobState::kInterrupted: return "interrupted";
  }
  return "unknown";
}

std::optional<JobState> ParseJobState(std::string_view text) {
  for (JobState s : {JobState::kQueued, JobState::kRunning, JobState::kFinished, JobState::kFailed,
                     JobState::kCancelled, JobState::kInterrupted}) {
    if (ToString(s) == text) return s;
  }
  return std::nullopt;
}

bool IsTerminal(JobState state) { return state != JobState::kQueued && state != JobState::kRunning; }

std::string Sha256Hex(std::string_view data) {
  Sha256 sha;
  sha.Update(reinterpret_cast<const unsigned char*>(data.data()), data.size());
  const auto digest = sha.Final();
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex(64, '0');
  for (std::size_t i = 0; i < digest.size(); ++i) {
    hex[2 * i] = kHex[digest[i] >> 4];
    hex[2 * i + 1] = kHex[digest[i] & 0xf];
  }
  return hex;
}

std::int64_t UnixMsNow() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// ---------------------------------------------------------------- ResultStore

Result<std::unique_ptr<ResultStore>> ResultStore::Open(const fs::path& data_dir, const StoreRecovery& recovery) {
  return OpenImpl(data_dir, /*read_only=*/false, recovery);
}

Result<std::unique_ptr<ResultStore>> ResultStore::OpenReadOnly(const fs::path& data_dir) {
  return OpenImpl(data_dir, /*read_only=*/true);
}

Result<std::unique_ptr<ResultStore>> ResultStore::OpenImpl(const fs::path& data_dir, bool read_only,
                                                           const StoreRecovery& recovery) {
  std::unique_ptr<ResultStore> store(new ResultStore());
  store->data_dir_ = data_dir;
  store->db_path_ = data_dir / "results.sqlite3";
  store->read_only_ = read_only;
  if (Status s = store->OpenDataDir(); !s) return s.error();
  if (Status s = store->OpenConnection(); !s) return s.error();
  const Result<std::int64_t> num_objects = store->CountSchemaObjects();
  if (!num_objects) return num_objects.error();
  if (!read_only) {
    if (Status s = store->ConfigureJournal(); !s) return s.error();
  }
  if (Status s = *num_objects == 0 ? store->CreateSchema() : store->CheckSchema(); !s) return s.error();
  if (!read_only) {
    if (Status s = store->RecoverUnfinished(recovery); !s) return s.error();
  }
  store->InitJobIds();
  if (Status s = store->Prepare(); !s) return s.error();
  return store;
}

// The directory: create it, and prove it writable by creating the lock file
// in it (access(2) says yes to root even where writes fail, e.g. on a
// read-only mount). A reader only needs the file to exist.
Status ResultStore::OpenDataDir() {
  const std::string dir = data_dir_.string();
  std::error_code ec;
  if (read_only_) {
    if (!fs::exists(db_path_, ec)) return Error("data dir " + dir + ": no results.sqlite3 (nothing stored there yet)");
    return {};
  }
  if (!fs::exists(data_dir_, ec)) {
    fs::create_directories(data_dir_, ec);
    if (ec) return Error("data dir " + dir + ": cannot create (" + ec.message() + ")");
  }
  if (!fs::is_directory(data_dir_, ec)) return Error("data dir " + dir + ": not a directory");
  const std::string lock_path = (data_dir_ / "results.lock").string();
  lock_fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) return Error("data dir " + dir + ": not writable (" + ErrnoText(errno) + ")");
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    if (errno == EWOULDBLOCK) {
      return Error("data dir " + dir + ": in use by another servobench-server (results.lock is locked)");
    }
    return Error("data dir " + dir + ": cannot lock results.lock (" + ErrnoText(errno) + ")");
  }
  return {};
}

// The connection. Our mutex serializes all use, so SQLite's own is off.
Status ResultStore::OpenConnection() {
  const int flags = (read_only_ ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE) |
                    SQLITE_OPEN_NOMUTEX;
  if (sqlite3_open_v2(db_path_.string().c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    return Error(db_ ? DbError("cannot open") : "results file " + db_path_.string() + ": cannot open (out of memory)");
  }
  sqlite3_extended_result_codes(db_, 1);
  sqlite3_busy_timeout(db_, kBusyTimeoutMs);
  return {};
}

// The first read: this is where a file that is not a database shows.
Result<std::int64_t> ResultStore::CountSchemaObjects() const {
  const std::int64_t num_objects = QueryInt("SELECT count(*) FROM sqlite_master");
  if (num_objects < 0) {
    const int code = sqlite3_errcode(db_) & 0xff;
    return Error(DbError(code == SQLITE_NOTADB ? "not an SQLite database" : "cannot read"));
  }
  if (!read_only_ && sqlite3_db_readonly(db_, "main") == 1) {
    return Error("results file " + db_path_.string() + ": not writable");
  }
  return num_objects;
}

// WAL: readers never block the writer; FULL: the WAL is fsynced at every
// commit, so a returned Finish() survives power loss, not just a crash.
Status ResultStore::ConfigureJournal() {
  sqlite3_stmt* s = nullptr;
  std::string mode;
  if (sqlite3_prepare_v2(db_, "PRAGMA journal_mode=WAL", -1, &s, nullptr) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW) {
    mode = ColumnText(s, 0);
  }
  sqlite3_finalize(s);
  if (mode != "wal") return Error(DbError("cannot switch to WAL journal (journal_mode is '" + mode + "')"));
  return Exec("PRAGMA synchronous=FULL", "cannot set synchronous=FULL");
}

Status ResultStore::CreateSchema() {
  if (read_only_) return Error("results file " + db_path_.string() + ": empty (no servobench results schema)");
  const std::string create = std::string("BEGIN IMMEDIATE;") + kSchemaV1 + "PRAGMA application_id=" +
                             std::to_string(kApplicationId) + ";PRAGMA user_version=" +
                             std::to_string(kSchemaVersion) + ";COMMIT;";
  Status created = Exec(create.c_str(), "cannot create the schema");
  if (!created) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  return created;
}

Status ResultStore::CheckSchema() const {
  const std::string file = db_path_.string();
  const std::int64_t app_id = QueryInt("PRAGMA application_id");
  const std::int64_t version = QueryInt("PRAGMA user_version");
  if (app_id != kApplicationId) {
    return Error("results file " + file + ": not a servobench results database (application_id " +
                 std::to_string(app_id) + ")");
  }
  if (version < 1 || version > kSchemaVersion) {
    return Error("results file " + file + ": schema version " + std::to_string(version) +
                 " (this servobench reads versions 1 to " + std::to_string(kSchemaVersion) +
                 "; a newer servobench wrote it?)");
  }
  // Migrations from older versions go here, one step per version.
  return {};
}

// Recovery. We hold the writer lock, so nothing queued or running has a live
// server behind it.
Status ResultStore::RecoverUnfinished(const StoreRecovery& recovery) {
  if (recovery.resume) {
    if (Status resumed = ResumeUnfinished(recovery); !resumed) return resumed;
  }
  sqlite3_stmt* s = nullptr;
  // With resume, the detached ones are queued for a rerun by now: only the others.
  const char* sql = recovery.resume ? "UPDATE jobs SET state = 'interrupted', error = ?1, finished_unix_ms = ?2 "
                                      "WHERE state IN ('queued', 'running') AND detached = 0"
                                    : "UPDATE jobs SET state = 'interrupted', error = ?1, finished_unix_ms = ?2 "
                                      "WHERE state IN ('queued', 'running')";
  if (sqlite3_prepare_v2(db_, sql, -1, &s, nullptr) != SQLITE_OK) return Error(DbError("cannot mark unfinished jobs"));
  BindText(s, 1, kInterruptedError);
  sqlite3_bind_int64(s, 2, UnixMsNow());
  const int rc = sqlite3_step(s);
  sqlite3_finalize(s);
  if (rc != SQLITE_DONE) return Error(DbError("cannot mark unfinished jobs"));
  interrupted_on_open_ = sqlite3_changes(db_);
  return {};
}

// Detached jobs: running -> queued with one more attempt, or failed at
// max_attempts; queued ones stay. What is left unfinished after this (jobs
// of a client connection) RecoverUnfinished marks interrupted.
Status ResultStore::ResumeUnfinished(const StoreRecovery& recovery) {
  if (Status begin = Exec("BEGIN IMMEDIATE", "cannot resume unfinished jobs"); !begin) return begin;
  const char* sql =
      "SELECT job_id, state FROM jobs WHERE detached = 1 AND state IN ('queued', 'running') ORDER BY seq";
  sqlite3_stmt* s = nullptr;
  std::vector<std::pair<std::string, bool>> jobs;  // id, was running
  if (sqlite3_prepare_v2(db_, sql, -1, &s, nullptr) == SQLITE_OK) {
    while (sqlite3_step(s) == SQLITE_ROW) {
      jobs.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(s, 0)),
                        std::string_view(reinterpret_cast<const char*>(sqlite3_column_text(s, 1))) == "running");
    }
  }
  sqlite3_finalize(s);
  bool ok = true;
  for (const auto& [id, running] : jobs) {
    if (!running) {
      ++resumed_on_open_;
      continue;
    }
    sqlite3_stmt* u = nullptr;
    sqlite3_prepare_v2(db_,
                       "INSERT INTO meta(key, value) VALUES ('attempts:' || ?1, 1) "
                       "ON CONFLICT(key) DO UPDATE SET value = value + 1 RETURNING value",
                       -1, &u, nullptr);
    BindText(u, 1, id);
    const std::int64_t attempts = sqlite3_step(u) == SQLITE_ROW ? sqlite3_column_int64(u, 0) : -1;
    sqlite3_finalize(u);
    ok = ok && attempts > 0;
    const bool give_up = attempts >= recovery.max_attempts;
    sqlite3_prepare_v2(db_,
                       give_up ? "UPDATE jobs SET state = 'failed', error = ?2, finished_unix_ms = ?3 WHERE job_id = ?1"
                               : "UPDATE jobs SET state = 'queued', started_unix_ms = 0 WHERE job_id = ?1",
                       -1, &u, nullptr);
    BindText(u, 1, id);
    const std::string why = "the server stopped while the job ran, " + std::to_string(attempts) +
                            " times: given up after " + std::to_string(attempts) + " attempts";
    if (give_up) {
      BindText(u, 2, why);
      sqlite3_bind_int64(u, 3, UnixMsNow());
    }
    ok = ok && sqlite3_step(u) == SQLITE_DONE;
    sqlite3_finalize(u);
    ++(give_up ? given_up_on_open_ : resumed_on_open_);
  }
  if (!ok) {
    static_cast<void>(Exec("ROLLBACK", "cannot resume unfinished jobs"));
    return Error(DbError("cannot resume unfinished jobs"));
  }
  return Exec("COMMIT", "cannot resume unfinished jobs");
}

Status ResultStore::Requeue(const std::string& job_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(db_, "UPDATE jobs SET state = 'queued', started_unix_ms = 0 WHERE job_id = ?1 AND state = 'running'",
                     -1, &s, nullptr);
  BindText(s, 1, job_id);
  const int rc = sqlite3_step(s);
  sqlite3_finalize(s);
  if (rc != SQLITE_DONE) return Error(DbError("requeue " + job_id + " failed"));
  if (sqlite3_changes(db_) == 1) return {};
  return Error("requeue: " + DescribeMissing(job_id, "running"));
}

std::vector<JobRecord> ResultStore::Queued() const {
  std::vector<JobRecord> jobs;
  std::lock_guard<std::mutex> lock(mutex_);
  sqlite3_stmt* s = nullptr;
  const std::string sql = std::string(kSelectFull).replace(std::string(kSelectFull).find("WHERE job_id = ?1"),
                                                           std::string("WHERE job_id = ?1").size(),
                                                           "WHERE state = 'queued' ORDER BY seq");
  if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &s, nullptr) != SQLITE_OK) return jobs;
  while (sqlite3_step(s) == SQLITE_ROW) jobs.push_back(ReadRow(s));
  sqlite3_finalize(s);
  return jobs;
}

void ResultStore::InitJobIds() {
  const std::int64_t reserved = QueryInt("SELECT value FROM meta WHERE key = 'job_seq_reserved'");
  reserved_seq_ = std::max<std::int64_t>(reserved, 1);
  next_seq_ = reserved_seq_;
  std::random_device device;
  rng_.seed((std::uint64_t{device()} << 32) ^ device() ^ static_cast<std::uint64_t>(UnixMsNow()));
}

Status ResultStore::Exec(const char* sql, std::string_view what) const {
  char* message = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) == SQLITE_OK) return {};
  Error error("results file " + db_path_.string() + ": " + std::string(what) + " (" +
              (message ? message : sqlite3_errmsg(db_)) + ")");
  sqlite3_free(message);
  return error;
}

std::int64_t ResultStore::QueryInt(const char* sql) const {
  sqlite3_stmt* s = nullptr;
  std::int64_t value = -1;
  if (sqlite3_prepare_v2(db_, sql, -1, &s, nullptr) == SQLITE_OK && sqlite3_step(s) == SQLITE_ROW) {
    value = sqlite3_column_int64(s, 0);
  }
  sqlite3_finalize(s);
  return value;
}

Status ResultStore::Prepare() {
  struct Entry {
    sqlite3_stmt** stmt;
    const char* sql;
  };
  const Entry entries[] = {
      {&insert_,
       "INSERT INTO jobs (job_id, kind, state, scenario_name, scenario_yaml, scenario_hash, software_version, "
       "options_json, metrics_json, error, client, detached, submitted_unix_ms, started_unix_ms, finished_unix_ms) "
       "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)"},
      {&mark_running_, "UPDATE jobs SET state = 'running', started_unix_ms = ?2 WHERE job_id = ?1 AND state = 'queued'"},
      {&finish_,
       "UPDATE jobs SET state = ?2, metrics_json = ?3, error = ?4, finished_unix_ms = ?5 "
       "WHERE job_id = ?1 AND state IN ('queued', 'running')"},
      {&get_, kSelectFull},
      {&list_, kSelectSummaries},
      {&state_of_, "SELECT state FROM jobs WHERE job_id = ?1"},
      {&reserve_, "INSERT INTO meta (key, value) VALUES (?1, ?2) ON CONFLICT(key) DO UPDATE SET value = excluded.value"},
  };
  for (const Entry& e : entries) {
    if (sqlite3_prepare_v3(db_, e.sql, -1, SQLITE_PREPARE_PERSISTENT, e.stmt, nullptr) != SQLITE_OK) {
      return Error(DbError("cannot prepare statements"));
    }
  }
  return {};
}

ResultStore::~ResultStore() {
  for (sqlite3_stmt* s : {insert_, mark_running_, finish_, get_, list_, state_of_, reserve_}) sqlite3_finalize(s);
  // The last connection to close checkpoints the WAL into the main file.
  if (db_) sqlite3_close_v2(db_);
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
}

std::string ResultStore::DbError(std::string_view what) const {
  return "results file " + db_path_.string() + ": " + std::string(what) + " (" + sqlite3_errmsg(db_) + ")";
}

std::string ResultStore::DescribeMissing(const std::string& job_id, std::string_view expected) const {
  StatementUse use(state_of_);
  BindText(state_of_, 1, job_id);
  if (sqlite3_step(state_of_) != SQLITE_ROW) return "no job " + job_id;
  return "job " + job_id + " is " + ColumnText(state_of_, 0) + ", not " + std::string(expected);
}

std::string ResultStore::NextJobId() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (next_seq_ >= reserved_seq_) {
    // Persist the end of the next block before handing out any id from it.
    // If that fails the id is still very likely unique (random part), and
    // the UNIQUE constraint makes a collision an Insert error, never a mixup.
    const std::int64_t new_reserved = next_seq_ + kSeqBlock;
    StatementUse use(reserve_);
    BindText(reserve_, 1, kSeqKey);
    sqlite3_bind_int64(reserve_, 2, new_reserved);
    if (sqlite3_step(reserve_) == SQLITE_DONE) reserved_seq_ = new_reserved;
  }
  const std::int64_t seq = next_seq_++;
  const auto suffix = static_cast<std::uint32_t>(rng_());
  char id[48];
  std::snprintf(id, sizeof id, "j-%06lld-%08x", static_cast<long long>(seq), static_cast<unsigned>(suffix));
  return id;
}

namespace {

// The checks Insert() makes before touching the database; the hash to store.
Result<std::string> CheckNewJob(const JobRecord& job) {
  if (job.job_id.empty()) return Error("insert: job_id is empty");
  if (job.kind.empty()) return Error("insert " + job.job_id + ": kind is empty");
  if (IsTerminal(job.state)) {
    return Error("insert " + job.job_id + ": state " + std::string(ToString(job.state)) +
                 " (a new job is queued or running; Finish() sets the rest)");
  }
  std::string hash = Sha256Hex(job.scenario_yaml);
  if (!job.scenario_hash.empty() && job.scenario_hash != hash) {
    return Error("insert " + job.job_id + ": scenario_hash " + job.scenario_hash +
                 " is not the SHA-256 of scenario_yaml (" + hash + ")");
  }
  return hash;
}

}  // namespace

Status ResultStore::InsertLocked(const JobRecord& job, const std::string& hash) {
  StatementUse use(insert_);
  sqlite3_stmt* s = insert_;
  BindText(s, 1, job.job_id);
  BindText(s, 2, job.kind);
  BindText(s, 3, ToString(job.state));
  BindText(s, 4, job.scenario_name);
  BindText(s, 5, job.scenario_yaml);
  BindText(s, 6, hash);
  BindText(s, 7, job.software_version);
  BindText(s, 8, job.options_json);
  BindText(s, 9, job.metrics_json);
  BindText(s, 10, job.error);
  BindText(s, 11, job.client);
  sqlite3_bind_int64(s, 12, job.detached ? 1 : 0);
  sqlite3_bind_int64(s, 13, job.submitted_unix_ms);
  sqlite3_bind_int64(s, 14, job.started_unix_ms);
  sqlite3_bind_int64(s, 15, job.finished_unix_ms);
  const int rc = sqlite3_step(s);
  if (rc == SQLITE_DONE) return {};
  if (rc == SQLITE_CONSTRAINT_UNIQUE || rc == SQLITE_CONSTRAINT_PRIMARYKEY) {
    return Error("insert " + job.job_id + ": a job with this id already exists");
  }
  return Error(DbError("insert " + job.job_id + " failed"));
}

Status ResultStore::Insert(const JobRecord& job) {
  const Result<std::string> hash = CheckNewJob(job);
  if (!hash) return hash.error();
  std::lock_guard<std::mutex> lock(mutex_);
  return InsertLocked(job, *hash);
}

std::vector<Status> ResultStore::InsertBatch(const std::vector<JobRecord>& jobs) {
  std::vector<Result<std::string>> hashes;
  hashes.reserve(jobs.size());
  for (const JobRecord& job : jobs) hashes.push_back(CheckNewJob(job));
  std::vector<Status> stored;
  stored.reserve(jobs.size());
  for (const auto& hash : hashes) stored.push_back(hash ? Status() : Status(hash.error()));
  std::lock_guard<std::mutex> lock(mutex_);
  char* message = nullptr;
  if (sqlite3_exec(db_, "BEGIN IMMEDIATE", nullptr, nullptr, &message) != SQLITE_OK) {
    sqlite3_free(message);
    const Error e(DbError("insert: begin failed"));
    for (Status& row : stored) {
      if (row) row = e;
    }
    return stored;
  }
  // A failed row (duplicate id) undoes only its own statement.
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    if (hashes[i]) stored[i] = InsertLocked(jobs[i], *hashes[i]);
  }
  if (sqlite3_exec(db_, "COMMIT", nullptr, nullptr, &message) != SQLITE_OK) {
    sqlite3_free(message);
    const Error e(DbError("insert: commit failed"));
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    for (Status& row : stored) {
      if (row) row = e;
    }
  }
  return stored;
}

Status ResultStore::MarkRunning(const std::string& job_id, std::int64_t started_unix_ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  {
    StatementUse use(mark_running_);
    BindText(mark_running_, 1, job_id);
    sqlite3_bind_int64(mark_running_, 2, started_unix_ms);
    if (sqlite3_step(mark_running_) != SQLITE_DONE) return Error(DbError("mark " + job_id + " running failed"));
  }
  if (sqlite3_changes(db_) == 1) return {};
  return Error("mark running: " + DescribeMissing(job_id, "queued"));
}

Status ResultStore::Finish(const std::string& job_id, JobState state, const std::string& metrics_json,
                           const std::string& error_text, std::int64_t finished_unix_ms) {
  if (!IsTerminal(state)) {
    return Error("finish " + job_id + ": state " + std::string(ToString(state)) +
                 " is not final (finished, failed, cancelled or interrupted)");
  }
  if (state == JobState::kFinished && metrics_json.empty()) {
    return Error("finish " + job_id + ": finished without metrics_json");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  {
    StatementUse use(finish_);
    BindText(finish_, 1, job_id);
    BindText(finish_, 2, ToString(state));
    BindText(finish_, 3, metrics_json);
    BindText(finish_, 4, error_text);
    sqlite3_bind_int64(finish_, 5, finished_unix_ms);
    // An autocommit statement: SQLITE_DONE means committed and, with
    // synchronous=FULL, the WAL fsynced.
    if (sqlite3_step(finish_) != SQLITE_DONE) return Error(DbError("finish " + job_id + " failed"));
  }
  if (sqlite3_changes(db_) == 1) return {};
  return Error("finish: " + DescribeMissing(job_id, "queued or running"));
}

std::optional<JobRecord> ResultStore::Get(const std::string& job_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  StatementUse use(get_);
  BindText(get_, 1, job_id);
  if (sqlite3_step(get_) != SQLITE_ROW) return std::nullopt;
  return ReadRow(get_);
}

std::vector<JobRecord> ResultStore::List(int limit) const {
  std::vector<JobRecord> jobs;
  if (limit <= 0) return jobs;
  std::lock_guard<std::mutex> lock(mutex_);
  StatementUse use(list_);
  sqlite3_bind_int64(list_, 1, limit);
  while (sqlite3_step(list_) == SQLITE_ROW) jobs.push_back(ReadRow(list_));
  return jobs;
}

}  // namespace servobench::server
