#include "servobench/server/protocol/protocol.h"

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <exception>
#include <limits>
#include <set>
#include <utility>
#include <vector>

namespace servobench::server::protocol {
namespace {

using nlohmann::json;

// Thrown inside this file only, turned into a RequestError at the edge.
struct Failure {
  ErrorCode code;
  std::string message;
};

[[noreturn]] void Fail(ErrorCode code, std::string message) { throw Failure{code, std::move(message)}; }

// Cuts at a UTF-8 boundary so a truncated message stays valid UTF-8.
std::string Truncate(std::string text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return text;
  std::size_t n = max_bytes;
  while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;
  text.resize(n);
  text += "...";
  return text;
}

// The "got ..." part of a message: scalars as JSON text, containers by kind.
std::string Describe(const json& value) {
  switch (value.type()) {
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::discarded: return "nothing";
    default: return Truncate(value.dump(-1, ' ', false, json::error_handler_t::replace), 64);
  }
}

std::string Quote(std::string_view text) {
  return Truncate(json(std::string(text)).dump(-1, ' ', false, json::error_handler_t::replace), 64);
}

// nlohmann's what() starts with "[json.exception.parse_error.101] "; the
// code number means nothing to a client.
std::string CleanNlohmannMessage(const char* what) {
  std::string text = what;
  if (!text.empty() && text[0] == '[') {
    const auto close = text.find("] ");
    if (close != std::string::npos) text.erase(0, close + 2);
  }
  return Truncate(std::move(text), 240);
}

// Parser callback state: depth limit and duplicate keys. The callback runs
// at each object/array start before anything nested is read, so throwing
// there stops a deep input at level kMaxJsonDepth + 1.
struct ParseGuard {
  std::vector<std::set<std::string>> keys;   // one set per open object
  std::vector<bool> is_object;               // per open container
};

struct GuardFailure {
  std::string message;
};

bool Guard(ParseGuard& g, int depth, json::parse_event_t event, json& parsed) {
  switch (event) {
    case json::parse_event_t::object_start:
    case json::parse_event_t::array_start:
      // depth counts the containers already open: the top level is 0.
      if (depth + 1 > kMaxJsonDepth) {
        throw GuardFailure{"nested deeper than " + std::to_string(kMaxJsonDepth) + " arrays/objects"};
      }
      g.is_object.push_back(event == json::parse_event_t::object_start);
      if (event == json::parse_event_t::object_start) g.keys.emplace_back();
      break;
    case json::parse_event_t::object_end:
    case json::parse_event_t::array_end:
      if (!g.is_object.empty()) {
        if (g.is_object.back() && !g.keys.empty()) g.keys.pop_back();
        g.is_object.pop_back();
      }
      break;
    case json::parse_event_t::key:
      if (!g.keys.empty() && parsed.is_string()) {
        const auto& key = parsed.get_ref<const std::string&>();
        if (!g.keys.back().insert(key).second) throw GuardFailure{"duplicate key " + Quote(key)};
      }
      break;
    case json::parse_event_t::value: break;
  }
  return true;
}

bool IsBlank(std::string_view line) {
  for (const char c : line) {
    if (c != ' ' && c != '\t' && c != '\r' && c != '\n') return false;
  }
  return true;
}

json ParseJsonOrFail(std::string_view line) {
  if (IsBlank(line)) Fail(ErrorCode::kBadJson, "empty line, expected a JSON object");
  if (const auto bad = FindInvalidUtf8(line)) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned>(static_cast<unsigned char>(line[*bad])));
    Fail(ErrorCode::kBadUtf8, "invalid UTF-8 at byte " + std::to_string(*bad) + " (" + hex + ")");
  }
  ParseGuard guard;
  try {
    return json::parse(line.begin(), line.end(),
                       [&guard](int depth, json::parse_event_t event, json& parsed) {
                         return Guard(guard, depth, event, parsed);
                       });
  } catch (const GuardFailure& e) {
    Fail(ErrorCode::kBadJson, e.message);
  } catch (const json::exception& e) {
    // parse_error (syntax, truncation) and out_of_range.406 (1e400).
    Fail(ErrorCode::kBadJson, CleanNlohmannMessage(e.what()));
  }
}

// Reads the fields of one JSON object, records which were read, and reports
// the rest as unknown. path is the message root ("submit", "submit.options").
class Fields {
 public:
  Fields(const json& object, std::string path) : object_(object), path_(std::move(path)) {}

  // The field, or nullptr when absent or null (null means absent).
  const json* Find(const char* key) {
    read_.insert(key);
    const auto it = object_.find(key);
    if (it == object_.end() || it->is_null()) return nullptr;
    return &*it;
  }
  const json& Required(const char* key) {
    const json* v = Find(key);
    if (v == nullptr) Fail(ErrorCode::kMissingField, Path(key) + ": missing required field");
    return *v;
  }

  std::string String(const json& v, const char* key, std::size_t max_bytes) {
    if (!v.is_string()) Fail(ErrorCode::kBadField, Path(key) + ": expected a string, got " + Describe(v));
    const auto& s = v.get_ref<const std::string&>();
    if (s.size() > max_bytes) {
      Fail(ErrorCode::kBadField, Path(key) + ": must be at most " + std::to_string(max_bytes) + " bytes, got " +
                                     std::to_string(s.size()));
    }
    return s;
  }
  std::optional<std::string> OptionalString(const char* key, std::size_t max_bytes) {
    const json* v = Find(key);
    if (v == nullptr) return std::nullopt;
    return String(*v, key, max_bytes);
  }
  std::string RequiredString(const char* key, std::size_t max_bytes) {
    return String(Required(key), key, max_bytes);
  }
  std::string RequiredNonEmptyString(const char* key, std::size_t max_bytes) {
    std::string s = RequiredString(key, max_bytes);
    if (s.empty()) Fail(ErrorCode::kBadField, Path(key) + ": must not be empty");
    return s;
  }

  // An integer in [lo, hi]. Beyond 64 bits nlohmann lexes a double
  // (99999999999999999999), which gets the range message.
  std::optional<std::uint64_t> OptionalUnsigned(const char* key, std::uint64_t lo, std::uint64_t hi) {
    const json* v = Find(key);
    if (v == nullptr) return std::nullopt;
    const auto range = [&] {
      Fail(ErrorCode::kBadField, Path(key) + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                     "], got " + Describe(*v));
    };
    if (v->is_number_unsigned()) {
      const auto x = v->get<std::uint64_t>();
      if (x < lo || x > hi) range();
      return x;
    }
    if (v->is_number_integer()) range();   // negative
    if (v->is_number_float()) {
      // 5.0 is refused as not an integer, 1e23 as out of range.
      const double x = v->get<double>();
      if (std::isfinite(x) && x == std::trunc(x) &&
          // 2^64 itself: double(UINT64_MAX) rounds up to it.
          (x < static_cast<double>(lo) || x > static_cast<double>(hi) || x >= 18446744073709551616.0)) {
        range();
      }
    }
    Fail(ErrorCode::kBadField, Path(key) + ": expected an integer, got " + Describe(*v));
  }
  std::optional<int> OptionalInt(const char* key, int lo, int hi) {
    // lo >= 0 for every int field of the protocol.
    const auto x = OptionalUnsigned(key, static_cast<std::uint64_t>(lo), static_cast<std::uint64_t>(hi));
    if (!x) return std::nullopt;
    return static_cast<int>(*x);
  }
  std::optional<bool> OptionalBool(const char* key) {
    const json* v = Find(key);
    if (v == nullptr) return std::nullopt;
    if (!v->is_boolean()) Fail(ErrorCode::kBadField, Path(key) + ": expected true or false, got " + Describe(*v));
    return v->get<bool>();
  }
  const json* OptionalObject(const char* key) {
    const json* v = Find(key);
    if (v != nullptr && !v->is_object()) {
      Fail(ErrorCode::kBadField, Path(key) + ": expected an object, got " + Describe(*v));
    }
    return v;
  }

  // Call after reading every known field.
  void RejectUnknown() const {
    std::vector<std::string> unknown;
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (read_.count(it.key()) == 0) unknown.push_back(it.key());
    }
    if (unknown.empty()) return;
    if (unknown.size() == 1) Fail(ErrorCode::kUnknownField, path_ + ": unknown field " + Quote(unknown[0]));
    std::string names;
    for (std::size_t i = 0; i < unknown.size() && i < 8; ++i) names += (i ? ", " : "") + Quote(unknown[i]);
    if (unknown.size() > 8) names += ", ... (" + std::to_string(unknown.size()) + " in all)";
    Fail(ErrorCode::kUnknownField, path_ + ": unknown fields " + names);
  }

  std::string Path(const char* key) const { return path_ + "." + key; }

 private:
  const json& object_;
  std::string path_;
  std::set<std::string, std::less<>> read_;
};

Hello ReadHello(Fields& f) {
  Hello h;
  if (const auto v = f.OptionalInt("version", 1, std::numeric_limits<int>::max())) h.version = *v;
  if (auto t = f.OptionalString("token", kDefaultMaxLineBytes)) h.token = std::move(*t);
  if (auto c = f.OptionalString("client", kMaxClientBytes)) h.client = std::move(*c);
  return h;
}

Submit ReadSubmit(Fields& f) {
  Submit s;
  s.scenario_yaml = f.RequiredNonEmptyString("scenario", kDefaultMaxLineBytes);
  if (const json* kind = f.Find("kind")) {
    if (!kind->is_string()) Fail(ErrorCode::kBadField, f.Path("kind") + ": expected a string, got " + Describe(*kind));
    const auto k = JobKindFromString(kind->get_ref<const std::string&>());
    if (!k) {
      Fail(ErrorCode::kBadField, f.Path("kind") + ": expected \"run\" or \"montecarlo\", got " + Describe(*kind));
    }
    s.kind = *k;
  }
  if (const json* options = f.OptionalObject("options")) {
    Fields o(*options, f.Path("options"));
    s.options.seed = o.OptionalUnsigned("seed", 0, std::numeric_limits<std::uint64_t>::max());
    s.options.trials = o.OptionalInt("trials", kMinTrials, kMaxTrials);
    if (const auto d = o.OptionalBool("detach")) s.options.detach = *d;
    if (const json* c = o.Find("controller")) {
      const std::string_view text = c->is_string() ? std::string_view(c->get_ref<const std::string&>()) : "";
      if (text == "submitter") {
        s.options.controller = ControllerMode::kSubmitter;
      } else if (text == "attach") {
        s.options.controller = ControllerMode::kAttach;
      } else {
        Fail(ErrorCode::kBadField, o.Path("controller") + ": expected \"submitter\" or \"attach\", got " + Describe(*c));
      }
      s.options.controller_given = true;
    }
    o.RejectUnknown();
    if (s.options.trials && s.kind != JobKind::kMonteCarlo) {
      Fail(ErrorCode::kBadField,
           o.Path("trials") + ": only allowed with kind \"montecarlo\", got kind \"" + std::string(ToString(s.kind)) +
               "\"");
    }
  }
  return s;
}

// An integer in [0, 2^63 - 1] that must be there.
std::int64_t RequiredCount(Fields& f, const char* key) {
  f.Required(key);
  return static_cast<std::int64_t>(*f.OptionalUnsigned(key, 0, std::numeric_limits<std::int64_t>::max()));
}

CommandRequest ReadCommand(Fields& f) {
  CommandRequest c;
  c.job_id = f.RequiredNonEmptyString("job_id", kMaxJobIdBytes);
  c.trial = RequiredCount(f, "trial");
  c.tick = RequiredCount(f, "tick");
  const json& commands = f.Required("commands");
  const std::string path = f.Path("commands");
  if (!commands.is_array()) Fail(ErrorCode::kBadField, path + ": expected an array, got " + Describe(commands));
  c.commands.resize(commands.size());
  for (std::size_t i = 0; i < commands.size(); ++i) {
    const json& values = commands[i];
    const std::string item = path + "[" + std::to_string(i) + "]";
    if (!values.is_array()) {
      Fail(ErrorCode::kBadField, item + ": expected an array of 4 numbers, got " + Describe(values));
    }
    if (values.size() != 4) {
      Fail(ErrorCode::kBadField,
           item + ": expected an array of 4 numbers, got " + std::to_string(values.size()) + " values");
    }
    for (std::size_t k = 0; k < 4; ++k) {
      const json& x = values[k];
      // JSON has no NaN or Inf, and 1e400 fails as a number overflow: a
      // number here is finite; the check stays for what a library may add.
      if (!x.is_number() || !std::isfinite(x.get<double>())) {
        Fail(ErrorCode::kBadField,
             item + "[" + std::to_string(k) + "]: expected a number, got " + Describe(x));
      }
      c.commands[i][k] = x.get<double>();
    }
  }
  return c;
}

ResubmitRequest ReadResubmit(Fields& f) {
  ResubmitRequest r;
  r.job_id = f.RequiredNonEmptyString("job_id", kMaxJobIdBytes);
  if (const json* options = f.OptionalObject("options")) {
    Fields o(*options, f.Path("options"));
    if (const auto d = o.OptionalBool("detach")) r.detach = *d;
    o.RejectUnknown();
  }
  return r;
}

RequestBody ReadBody(std::string_view type, Fields& f) {
  if (type == "hello") return ReadHello(f);
  if (type == "submit") return ReadSubmit(f);
  if (type == "status") return StatusRequest{f.OptionalString("job_id", kMaxJobIdBytes)};
  if (type == "cancel") return CancelRequest{f.RequiredNonEmptyString("job_id", kMaxJobIdBytes)};
  if (type == "result") return ResultRequest{f.RequiredNonEmptyString("job_id", kMaxJobIdBytes)};
  if (type == "list") {
    ListRequest l;
    if (const auto v = f.OptionalInt("limit", kMinListLimit, kMaxListLimit)) l.limit = *v;
    return l;
  }
  if (type == "attach") return AttachRequest{f.RequiredNonEmptyString("job_id", kMaxJobIdBytes)};
  if (type == "command") return ReadCommand(f);
  if (type == "resubmit") return ReadResubmit(f);
  Fail(ErrorCode::kUnknownType, "type: unknown request type " + Quote(type) +
                                    "; accepted: hello, submit, status, cancel, result, list, attach, command, resubmit");
}

// The id of a parsed object if it is a valid one, else null.
json ReadableId(const json& object) {
  const auto it = object.find("id");
  if (it == object.end()) return nullptr;
  if (it->is_number_integer()) return *it;   // also unsigned
  if (it->is_string() && it->get_ref<const std::string&>().size() <= kMaxIdBytes) return *it;
  return nullptr;
}

}  // namespace

// ------------------------------------------------------------------ codes

std::string_view ToString(ErrorCode code) {
  switch (code) {
    case ErrorCode::kBadJson: return "bad_json";
    case ErrorCode::kBadUtf8: return "bad_utf8";
    case ErrorCode::kLineTooLong: return "line_too_long";
    case ErrorCode::kUnknownType: return "unknown_type";
    case ErrorCode::kUnknownField: return "unknown_field";
    case ErrorCode::kMissingField: return "missing_field";
    case ErrorCode::kBadField: return "bad_field";
    case ErrorCode::kUnauthorized: return "unauthorized";
    case ErrorCode::kHelloRequired: return "hello_required";
    case ErrorCode::kScenarioInvalid: return "scenario_invalid";
    case ErrorCode::kLimitExceeded: return "limit_exceeded";
    case ErrorCode::kUnknownJob: return "unknown_job";
    case ErrorCode::kQueueFull: return "queue_full";
    case ErrorCode::kShuttingDown: return "shutting_down";
    case ErrorCode::kTimeout: return "timeout";
    case ErrorCode::kInternal: return "internal";
  }
  return "internal";
}

std::optional<ErrorCode> ErrorCodeFromString(std::string_view text) {
  for (const ErrorCode c : kAllErrorCodes) {
    if (ToString(c) == text) return c;
  }
  return std::nullopt;
}

bool ClosesConnection(ErrorCode code) {
  return code == ErrorCode::kLineTooLong || code == ErrorCode::kUnauthorized || code == ErrorCode::kTimeout;
}

std::string_view ToString(JobKind kind) { return kind == JobKind::kMonteCarlo ? "montecarlo" : "run"; }

std::string_view ToString(ControllerMode mode) { return mode == ControllerMode::kAttach ? "attach" : "submitter"; }

std::optional<JobKind> JobKindFromString(std::string_view text) {
  if (text == "run") return JobKind::kRun;
  if (text == "montecarlo") return JobKind::kMonteCarlo;
  return std::nullopt;
}

std::string_view TypeName(const RequestBody& body) {
  static constexpr std::string_view kNames[] = {"hello", "submit", "status",  "cancel",  "result",
                                                "list",  "attach", "command", "resubmit"};
  return kNames[body.index()];
}

// ---------------------------------------------------------------- parsing

std::variant<json, RequestError> ParseJsonLine(std::string_view line) {
  try {
    return ParseJsonOrFail(line);
  } catch (const Failure& f) {
    return RequestError{nullptr, f.code, f.message};
  } catch (const std::exception& e) {   // bad_alloc on a hostile line, or a library surprise
    return RequestError{nullptr, ErrorCode::kInternal, Truncate(e.what(), 240)};
  }
}

std::variant<Request, RequestError> ParseRequest(std::string_view line) {
  json id = nullptr;
  std::string type_read;
  std::optional<std::string> job_id_read;
  try {
    const json object = ParseJsonOrFail(line);
    if (!object.is_object()) Fail(ErrorCode::kBadJson, "request: expected a JSON object, got " + Describe(object));
    id = ReadableId(object);
    if (const auto t = object.find("type"); t != object.end() && t->is_string()) {
      type_read = t->get_ref<const std::string&>();
    }
    if (const auto j = object.find("job_id"); j != object.end() && j->is_string() &&
                                              j->get_ref<const std::string&>().size() <= kMaxJobIdBytes) {
      job_id_read = j->get_ref<const std::string&>();
    }
    // id first: every later error can then echo it.
    const auto raw_id = object.find("id");
    if (raw_id == object.end()) Fail(ErrorCode::kMissingField, "id: missing required field");
    if (raw_id->is_string()) {
      const auto size = raw_id->get_ref<const std::string&>().size();
      if (size > kMaxIdBytes) {
        Fail(ErrorCode::kBadField,
             "id: must be at most " + std::to_string(kMaxIdBytes) + " bytes, got " + std::to_string(size));
      }
    } else if (!raw_id->is_number_integer()) {
      Fail(ErrorCode::kBadField, "id: expected a string or an integer, got " + Describe(*raw_id));
    }
    const auto type = object.find("type");
    if (type == object.end()) Fail(ErrorCode::kMissingField, "type: missing required field");
    if (!type->is_string()) Fail(ErrorCode::kBadField, "type: expected a string, got " + Describe(*type));
    const auto& type_name = type->get_ref<const std::string&>();
    Fields fields(object, type_name);
    fields.Find("id");
    fields.Find("type");
    RequestBody body = ReadBody(type_name, fields);
    fields.RejectUnknown();
    return Request{id, std::move(body)};
  } catch (const Failure& f) {
    return RequestError{id, f.code, f.message, std::move(type_read), std::move(job_id_read)};
  } catch (const std::exception& e) {
    return RequestError{id, ErrorCode::kInternal, Truncate(e.what(), 240), std::move(type_read), std::move(job_id_read)};
  }
}

std::variant<json, RequestError> ParseReply(std::string_view line) {
  json id = nullptr;
  try {
    json object = ParseJsonOrFail(line);
    if (!object.is_object()) Fail(ErrorCode::kBadJson, "reply: expected a JSON object, got " + Describe(object));
    id = ReadableId(object);
    const auto type = object.find("type");
    if (type == object.end()) Fail(ErrorCode::kMissingField, "type: missing required field");
    if (!type->is_string()) Fail(ErrorCode::kBadField, "type: expected a string, got " + Describe(*type));
    return object;
  } catch (const Failure& f) {
    return RequestError{id, f.code, f.message};
  } catch (const std::exception& e) {
    return RequestError{id, ErrorCode::kInternal, Truncate(e.what(), 240)};
  }
}

json ToJson(const Request& request) {
  json j = {{"type", std::string(TypeName(request.body))}, {"id", request.id}};
  std::visit(
      [&j](const auto& b) {
        using T = std::decay_t<decltype(b)>;
        if constexpr (std::is_same_v<T, Hello>) {
          j["version"] = b.version;
          if (!b.token.empty()) j["token"] = b.token;
          if (!b.client.empty()) j["client"] = b.client;
        } else if constexpr (std::is_same_v<T, Submit>) {
          j["scenario"] = b.scenario_yaml;
          j["kind"] = std::string(ToString(b.kind));
          json options = json::object();
          if (b.options.seed) options["seed"] = *b.options.seed;
          if (b.options.trials) options["trials"] = *b.options.trials;
          if (b.options.detach) options["detach"] = true;
          if (b.options.controller_given) options["controller"] = std::string(ToString(b.options.controller));
          if (!options.empty()) j["options"] = std::move(options);
        } else if constexpr (std::is_same_v<T, StatusRequest>) {
          if (b.job_id) j["job_id"] = *b.job_id;
        } else if constexpr (std::is_same_v<T, CancelRequest> || std::is_same_v<T, ResultRequest>) {
          j["job_id"] = b.job_id;
        } else if constexpr (std::is_same_v<T, ListRequest>) {
          j["limit"] = b.limit;
        } else if constexpr (std::is_same_v<T, AttachRequest>) {
          j["job_id"] = b.job_id;
        } else if constexpr (std::is_same_v<T, CommandRequest>) {
          j["job_id"] = b.job_id;
          j["trial"] = b.trial;
          j["tick"] = b.tick;
          json commands = json::array();
          for (const auto& c : b.commands) commands.push_back({c[0], c[1], c[2], c[3]});
          j["commands"] = std::move(commands);
        } else if constexpr (std::is_same_v<T, ResubmitRequest>) {
          j["job_id"] = b.job_id;
          if (b.detach) j["options"] = {{"detach", true}};
        }
      },
      request.body);
  return j;
}

std::optional<RequestError> CheckHello(const json& id, const Hello& hello, std::string_view required_token) {
  if (hello.version != kProtocolVersion) {
    return RequestError{id, ErrorCode::kBadField,
                        "hello.version: unsupported protocol version, got " + std::to_string(hello.version) +
                            "; this server speaks " + std::to_string(kProtocolVersion)};
  }
  if (required_token.empty()) return std::nullopt;
  // Constant time in the content: every byte of the expected token is looked at.
  const std::string_view given = hello.token;
  unsigned diff = given.size() == required_token.size() ? 0u : 1u;
  for (std::size_t i = 0; i < required_token.size(); ++i) {
    const char g = i < given.size() ? given[i] : '\0';
    diff |= static_cast<unsigned char>(g ^ required_token[i]);
  }
  if (diff != 0) {
    return RequestError{id, ErrorCode::kUnauthorized,
                        given.empty() ? "hello.token: this server requires a token, got none"
                                      : "hello.token: wrong token"};
  }
  return std::nullopt;
}

}  // namespace servobench::server::protocol
