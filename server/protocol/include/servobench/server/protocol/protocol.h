// The servobench-server wire protocol (server/PROTOCOL.md), as a pure
// library: bytes in, typed requests or a parse error out; typed replies in,
// one JSON line out. No socket, no clock, no job state: the Asio server and
// the client share this file and are tested apart from it.
//
// Framing: one JSON object per line ('\n', an optional '\r' before it is
// dropped), at most max_line_bytes per line (default 4 MiB). A longer line
// is unrecoverable (the rest of it cannot be told from the next request), so
// after LineFramer::Next::kTooLong the server sends one `line_too_long` error
// and closes the connection.
//
// Parsing is strict, so that a typo is an error and never a silent default:
//   - the line must be valid UTF-8 (no overlong forms, no surrogates, nothing
//     above U+10FFFF, no truncated sequence): `bad_utf8`;
//   - one JSON value, nested at most kMaxJsonDepth arrays/objects deep (the
//     request object itself is level 1), no duplicate keys, no number beyond
//     double range (1e400): `bad_json`. nlohmann's parser is iterative; the
//     depth limit is enforced from its callback, which aborts the parse at
//     the first level too deep, so 100000 '[' cost neither stack nor memory;
//   - an object with "id" (string of at most kMaxIdBytes, or an integer) and
//     "type" (string); every other field is checked by type and range and
//     unknown fields are an error naming them.
// Messages follow the project's "field: reason, got value" style with the
// request type as the root, e.g.
//   submit.options.trials: must be in [1, 10000000], got 0
//
// Integers on the wire are JSON integers (no fraction, no exponent: 5.0 and
// 1e3 are not integers). An optional field may be given as null, meaning
// absent.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

namespace servobench::server::protocol {

inline constexpr int kProtocolVersion = 1;
inline constexpr std::size_t kDefaultMaxLineBytes = 4u << 20;   // 4 MiB
inline constexpr int kMaxJsonDepth = 32;
inline constexpr std::size_t kMaxIdBytes = 256;       // a string id is echoed in every reply and event
inline constexpr std::size_t kMaxJobIdBytes = 128;
inline constexpr std::size_t kMaxClientBytes = 256;   // hello.client, for logs
inline constexpr int kMinTrials = 1;
inline constexpr int kMaxTrials = 10'000'000;
inline constexpr int kMinListLimit = 1;
inline constexpr int kMaxListLimit = 1000;
inline constexpr int kDefaultListLimit = 50;

// Stable error codes: the wire carries ToString(code); clients switch on it.
// Never renumber the strings; add new codes at will.
enum class ErrorCode {
  kBadJson,             // not one JSON value, too deep, duplicate key, number overflow, empty line, not an object
  kBadUtf8,             // the line is not valid UTF-8
  kLineTooLong,         // the line exceeds the limit; the connection is closed
  kUnknownType,         // "type" names no request
  kUnknownField,        // a field the request does not have (named in the message)
  kMissingField,        // a required field is absent
  kBadField,            // a field has the wrong type or is out of range
  kUnauthorized,        // wrong or missing token, or no hello first on a token server; the connection is closed
  kHelloRequired,       // reserved: a request before hello (servobench 0.1.0 sends unauthorized instead)
  kScenarioInvalid,     // the scenario YAML does not load (message: the scenario loader's)
  kLimitExceeded,       // a server cap: scenario size, vehicles, duration, trials
  kUnknownJob,          // no job with this job_id
  kQueueFull,           // too many queued jobs for this connection (or in total)
  kShuttingDown,        // the server is stopping and accepts no new jobs
  kTimeout,             // a line left unfinished or a connection left idle too long; the connection is closed
  kInternal,            // a server bug; the message says what failed
};
inline constexpr std::array kAllErrorCodes = {
    ErrorCode::kBadJson,       ErrorCode::kBadUtf8,         ErrorCode::kLineTooLong,   ErrorCode::kUnknownType,
    ErrorCode::kUnknownField,  ErrorCode::kMissingField,    ErrorCode::kBadField,      ErrorCode::kUnauthorized,
    ErrorCode::kHelloRequired, ErrorCode::kScenarioInvalid, ErrorCode::kLimitExceeded, ErrorCode::kUnknownJob,
    ErrorCode::kQueueFull,     ErrorCode::kShuttingDown,    ErrorCode::kTimeout,       ErrorCode::kInternal,
};

// "bad_json", "bad_utf8", "line_too_long", "unknown_type", "unknown_field", "missing_field", "bad_field",
// "unauthorized", "hello_required", "scenario_invalid", "limit_exceeded",
// "unknown_job", "queue_full", "shutting_down", "timeout", "internal".
[[nodiscard]] std::string_view ToString(ErrorCode code);
[[nodiscard]] std::optional<ErrorCode> ErrorCodeFromString(std::string_view text);
// The server closes the connection after sending an error with this code
// (line_too_long, unauthorized, timeout); after any other error
// the connection keeps serving.
[[nodiscard]] bool ClosesConnection(ErrorCode code);

// ---------------------------------------------------------------- requests

struct Hello {
  int version = kProtocolVersion;
  std::string token;    // empty: none sent
  std::string client;   // free text for the server's log, e.g. "servobench 0.1.0 on lab-laptop"
};

enum class JobKind { kRun, kMonteCarlo };
[[nodiscard]] std::string_view ToString(JobKind kind);   // "run", "montecarlo"
[[nodiscard]] std::optional<JobKind> JobKindFromString(std::string_view text);

// Who drives a job's remote vehicles (controller type remote): the
// submitting connection, or one that sends `attach` later.
enum class ControllerMode { kSubmitter, kAttach };
[[nodiscard]] std::string_view ToString(ControllerMode mode);   // "submitter", "attach"

struct SubmitOptions {
  std::optional<std::uint64_t> seed;   // none: the scenario's seed
  std::optional<int> trials;           // montecarlo only, [kMinTrials, kMaxTrials]; none: the scenario's
  bool detach = false;                 // true: the job survives this connection
  ControllerMode controller = ControllerMode::kSubmitter;  // wire "controller"; only set when given
  bool controller_given = false;       // "controller" was in the request (ToJson writes it back)
};
struct Submit {
  std::string scenario_yaml;   // wire field "scenario": the YAML text itself (not a path)
  JobKind kind = JobKind::kRun;
  SubmitOptions options;
};
struct StatusRequest { std::optional<std::string> job_id; };   // none: all jobs of this connection
struct CancelRequest { std::string job_id; };
struct ResultRequest { std::string job_id; };
struct ListRequest { int limit = kDefaultListLimit; };
// This connection becomes the controller connection of the job (its remote vehicles).
struct AttachRequest { std::string job_id; };
// The remote vehicles' commands of one lockstep tick: commands[i] for the
// i-th vehicle of the observe (trial, tick). No reply on success.
struct CommandRequest {
  std::string job_id;
  std::int64_t trial = 0;
  std::int64_t tick = 0;
  std::vector<std::array<double, 4>> commands;
};

// A new job with a stored job's scenario text, kind and options (seed,
// trials, controller), as if this connection had submitted them: the same
// checks, then `accepted`, `progress` and `result` with this request's id.
// `detach` is this request's own (wire "options": {"detach": ...}).
struct ResubmitRequest {
  std::string job_id;
  bool detach = false;
};

using RequestBody = std::variant<Hello, Submit, StatusRequest, CancelRequest, ResultRequest, ListRequest, AttachRequest,
                                 CommandRequest, ResubmitRequest>;
struct Request {
  nlohmann::json id;   // string or integer, echoed in every reply
  RequestBody body;
};
struct RequestError {
  nlohmann::json id;   // null when it could not be read
  ErrorCode code = ErrorCode::kInternal;
  std::string message;
  // What could be read of the failed request, for routing: its "type" when
  // it was a string, its "job_id" when it was a string of at most
  // kMaxJobIdBytes (a malformed `command` ends its job's lockstep).
  std::string type{};
  std::optional<std::string> job_id{};
};

// "hello", "submit", "status", "cancel", "result", "list", "attach", "command", "resubmit".
[[nodiscard]] std::string_view TypeName(const RequestBody& body);

// One line without its '\n' (a trailing '\r' is tolerated as JSON
// whitespace). Never throws; every input gives a Request or a RequestError.
[[nodiscard]] std::variant<Request, RequestError> ParseRequest(std::string_view line);

// The wire form of a request (what a client sends): optional fields only
// when set, defaults left out. ParseRequest(Serialize(ToJson(r))) gives r back.
[[nodiscard]] nlohmann::json ToJson(const Request& request);

// The handshake policy, pure: the version must be kProtocolVersion
// (kBadField; the connection stays open) and, when required_token is non-empty, hello.token
// must equal it (kUnauthorized; compared in time independent of where the
// strings differ). An empty required_token accepts any token.
[[nodiscard]] std::optional<RequestError> CheckHello(const nlohmann::json& id, const Hello& hello,
                                                     std::string_view required_token);

// ----------------------------------------------------------------- framing

// Accumulates bytes, yields complete lines. The buffer holds at most the
// complete lines not yet popped plus max_line_bytes + 1 bytes of the line in
// progress (the +1 is a possible '\r'): a partial line that grows beyond that
// is dropped at once, and Pop returns kTooLong after the complete lines
// before it. kTooLong is final: later Appends are ignored, Pop keeps
// returning kTooLong, and the connection is to be closed.
// The limit counts the line's bytes without "\n" / "\r\n": a line of exactly
// max_line_bytes passes, one byte more is kTooLong.
class LineFramer {
 public:
  explicit LineFramer(std::size_t max_line_bytes = kDefaultMaxLineBytes);
  void Append(std::string_view bytes);
  enum class Next { kLine, kNeedMore, kTooLong };
  Next Pop(std::string* line);
  std::size_t buffered() const { return buffer_.size() - head_; }
  std::size_t max_line_bytes() const { return max_line_bytes_; }

 private:
  void Fail();

  std::size_t max_line_bytes_;
  std::string buffer_;
  std::size_t head_ = 0;            // first byte not yet popped
  std::size_t scanned_ = 0;         // bytes [head_, scanned_) hold no '\n'
  std::size_t partial_start_ = 0;   // first byte after the last '\n' in buffer_
  bool overflow_ = false;           // the line in progress was too long and dropped
  bool failed_ = false;             // kTooLong returned
};

// ---------------------------------------------------- replies and events
// Each is one JSON object with "type" and the "id" of the request it
// answers; field lists in PROTOCOL.md.

// {"type":"hello","id":..,"version":1,"server":"servobench 0.1.0"}
[[nodiscard]] nlohmann::json HelloReply(const nlohmann::json& id, std::string_view server_version);
// {"type":"accepted","id":..,"job_id":".."}
[[nodiscard]] nlohmann::json Accepted(const nlohmann::json& id, std::string_view job_id);
// {"type":"progress","id":..,"job_id":..,"done":n,"total":m,"unit":"ticks"|"trials"}
[[nodiscard]] nlohmann::json Progress(const nlohmann::json& id, std::string_view job_id, std::int64_t done,
                                      std::int64_t total, std::string_view unit);
// {"type":"result","id":..,"job_id":..,"state":..,"metrics":..} and "error" when non-empty (why the
// job failed or stopped). state: ToString(JobState) of result_store.h ("finished", "failed", ...);
// metrics: exactly what `servobench run --json` writes, null unless state "finished".
[[nodiscard]] nlohmann::json ResultReply(const nlohmann::json& id, std::string_view job_id, std::string_view state,
                                         const nlohmann::json& metrics, std::string_view error = {});
// {"type":"status","id":..,"jobs":[..]}; jobs: an array of job objects (PROTOCOL.md).
[[nodiscard]] nlohmann::json StatusReply(const nlohmann::json& id, const nlohmann::json& jobs);
// {"type":"list","id":..,"jobs":[..]}
[[nodiscard]] nlohmann::json ListReply(const nlohmann::json& id, const nlohmann::json& jobs);
// {"type":"cancelled","id":..,"job_id":..}
[[nodiscard]] nlohmann::json CancelledReply(const nlohmann::json& id, std::string_view job_id);
// {"type":"attached","id":..,"job_id":..}
[[nodiscard]] nlohmann::json AttachedReply(const nlohmann::json& id, std::string_view job_id);
// The lockstep events controller_start and observe are built by lockstep.h
// (servobench::lockstep), which knows the controllers' types.
// {"type":"error","id":..,"code":"bad_field","message":".."}
[[nodiscard]] nlohmann::json Error(const nlohmann::json& id, ErrorCode code, std::string_view message);
[[nodiscard]] nlohmann::json Error(const RequestError& error);

// One line: the compact dump plus '\n'. Strings are escaped, so the line
// holds no other '\n'; invalid UTF-8 in a message is replaced by U+FFFD
// instead of throwing.
[[nodiscard]] std::string Serialize(const nlohmann::json& message);

// Client side: a server line (without '\n') into JSON, with the same UTF-8,
// depth and duplicate-key checks; it must be an object with a string "type".
// Never throws. The RequestError's id is the line's id when it was readable.
[[nodiscard]] std::variant<nlohmann::json, RequestError> ParseReply(std::string_view line);

// The shared first stage of both parsers, exposed for tests: UTF-8 check,
// then nlohmann parse with the depth limit and duplicate-key check.
[[nodiscard]] std::variant<nlohmann::json, RequestError> ParseJsonLine(std::string_view line);
// Index of the first byte that is not valid UTF-8, or none.
[[nodiscard]] std::optional<std::size_t> FindInvalidUtf8(std::string_view bytes);

}  // namespace servobench::server::protocol
