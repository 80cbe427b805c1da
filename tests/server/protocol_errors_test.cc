// The wire protocol's error paths: the server reads bytes from anyone on
// the network, so every malformed or hostile line must come back as a typed
// error naming the bad field, never a throw, a crash or unbounded memory.
#include "servobench/server/protocol/protocol.h"

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "protocol_parse.h"

namespace servobench::server::protocol {
namespace {

using nlohmann::json;
using protocol_testing::MustFail;
using protocol_testing::MustParse;

// ------------------------------------------------------------- error paths

TEST(ProtocolErrors, MalformedAndTruncatedJson) {
  for (const char* bad : {"{", "{\"type\":\"status\",\"id\":1", "{\"type\":\"status\",\"id\":1}}", "nope",
                          "{'type':'status'}", "{\"type\":\"status\",\"id\":1,}", "{\"type\" \"status\"}",
                          "{\"type\":\"status\",\"id\":1} {\"type\":\"status\",\"id\":2}", "\"unterminated",
                          "{\"id\":1,\"type\":\"st\\x\"}", "{\"a\":\"\\ud800\"}", "{\"a\":\"raw\ttab\"}"}) {
    const auto e = MustFail(bad);
    EXPECT_EQ(e.code, ErrorCode::kBadJson) << bad;
    EXPECT_FALSE(e.message.empty());
    EXPECT_EQ(e.message.find("[json.exception"), std::string::npos) << e.message;
  }
}

TEST(ProtocolErrors, EmptyLine) {
  for (const char* blank : {"", " ", "\r", " \t "}) {
    const auto e = MustFail(blank);
    EXPECT_EQ(e.code, ErrorCode::kBadJson);
    EXPECT_EQ(e.message, "empty line, expected a JSON object");
  }
}

TEST(ProtocolErrors, NotAnObject) {
  for (const char* bad : {"[]", "[1,2]", "1", "\"hello\"", "null", "true"}) {
    const auto e = MustFail(bad);
    EXPECT_EQ(e.code, ErrorCode::kBadJson) << bad;
    EXPECT_EQ(e.message.rfind("request: expected a JSON object, got ", 0), 0u) << e.message;
  }
}

TEST(ProtocolErrors, MissingOrWrongType) {
  auto e = MustFail(R"({"id":7})");
  EXPECT_EQ(e.code, ErrorCode::kMissingField);
  EXPECT_EQ(e.id, json(7));
  EXPECT_EQ(e.message, "type: missing required field");
  e = MustFail(R"({"id":7,"type":3})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_EQ(e.message, "type: expected a string, got 3");
  e = MustFail(R"({"id":7,"type":"frobnicate"})");
  EXPECT_EQ(e.code, ErrorCode::kUnknownType);
  EXPECT_EQ(e.id, json(7));
  EXPECT_EQ(e.message,
            "type: unknown request type \"frobnicate\"; accepted: hello, submit, status, cancel, result, list, attach, "
            "command, resubmit");
}

TEST(ProtocolErrors, UnknownFieldsAreNamed) {
  // A typo ("detatch") must not silently run an attached job.
  auto e = MustFail(R"({"type":"status","id":1,"jobid":"x"})");
  EXPECT_EQ(e.code, ErrorCode::kUnknownField);
  EXPECT_EQ(e.id, json(1));
  EXPECT_EQ(e.message, "status: unknown field \"jobid\"");
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a: 1","options":{"detatch":true}})");
  EXPECT_EQ(e.code, ErrorCode::kUnknownField);
  EXPECT_EQ(e.message, "submit.options: unknown field \"detatch\"");
  e = MustFail(R"({"type":"list","id":1,"b":1,"a":2})");
  EXPECT_EQ(e.message, "list: unknown fields \"a\", \"b\"");
  e = MustFail(R"({"type":"hello","id":1,"password":"x"})");
  EXPECT_EQ(e.message, "hello: unknown field \"password\"");
}

TEST(ProtocolErrors, DuplicateKeys) {
  // Two "type"s could be read differently by two JSON libraries.
  auto e = MustFail(R"({"type":"status","id":1,"type":"cancel"})");
  EXPECT_EQ(e.code, ErrorCode::kBadJson);
  EXPECT_EQ(e.message, "duplicate key \"type\"");
  MustParse(R"({"type":"submit","id":1,"scenario":"a","kind":"run","options":{"seed":1}})");
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","options":{"seed":1,"seed":2}})");
  EXPECT_EQ(e.code, ErrorCode::kBadJson);
}

TEST(ProtocolErrors, WrongFieldTypes) {
  struct Case {
    const char* line;
    ErrorCode code;
    const char* message;
  };
  const Case cases[] = {
      {R"({"type":"submit","id":1})", ErrorCode::kMissingField, "submit.scenario: missing required field"},
      {R"({"type":"submit","id":1,"scenario":null})", ErrorCode::kMissingField, "submit.scenario: missing required field"},
      {R"({"type":"submit","id":1,"scenario":5})", ErrorCode::kBadField, "submit.scenario: expected a string, got 5"},
      {R"({"type":"submit","id":1,"scenario":""})", ErrorCode::kBadField, "submit.scenario: must not be empty"},
      {R"({"type":"submit","id":1,"scenario":{"a":1}})", ErrorCode::kBadField,
       "submit.scenario: expected a string, got an object"},
      {R"({"type":"submit","id":1,"scenario":"a","kind":"mc"})", ErrorCode::kBadField,
       "submit.kind: expected \"run\" or \"montecarlo\", got \"mc\""},
      {R"({"type":"submit","id":1,"scenario":"a","kind":1})", ErrorCode::kBadField,
       "submit.kind: expected a string, got 1"},
      {R"({"type":"submit","id":1,"scenario":"a","options":[]})", ErrorCode::kBadField,
       "submit.options: expected an object, got an array"},
      {R"({"type":"submit","id":1,"scenario":"a","options":{"detach":"yes"}})", ErrorCode::kBadField,
       "submit.options.detach: expected true or false, got \"yes\""},
      {R"({"type":"submit","id":1,"scenario":"a","options":{"seed":"42"}})", ErrorCode::kBadField,
       "submit.options.seed: expected an integer, got \"42\""},
      {R"({"type":"submit","id":1,"scenario":"a","options":{"seed":4.5}})", ErrorCode::kBadField,
       "submit.options.seed: expected an integer, got 4.5"},
      {R"({"type":"submit","id":1,"scenario":"a","options":{"trials":5}})", ErrorCode::kBadField,
       "submit.options.trials: only allowed with kind \"montecarlo\", got kind \"run\""},
      {R"({"type":"hello","id":1,"version":"1"})", ErrorCode::kBadField, "hello.version: expected an integer, got \"1\""},
      {R"({"type":"hello","id":1,"version":0})", ErrorCode::kBadField, "hello.version: must be in [1, 2147483647], got 0"},
      {R"({"type":"hello","id":1,"token":7})", ErrorCode::kBadField, "hello.token: expected a string, got 7"},
      {R"({"type":"hello","id":1,"client":false})", ErrorCode::kBadField, "hello.client: expected a string, got false"},
      {R"({"type":"cancel","id":1})", ErrorCode::kMissingField, "cancel.job_id: missing required field"},
      {R"({"type":"cancel","id":1,"job_id":""})", ErrorCode::kBadField, "cancel.job_id: must not be empty"},
      {R"({"type":"result","id":1,"job_id":12})", ErrorCode::kBadField, "result.job_id: expected a string, got 12"},
      {R"({"type":"status","id":1,"job_id":[]})", ErrorCode::kBadField, "status.job_id: expected a string, got an array"},
      {R"({"type":"list","id":1,"limit":0})", ErrorCode::kBadField, "list.limit: must be in [1, 1000], got 0"},
      {R"({"type":"list","id":1,"limit":1001})", ErrorCode::kBadField, "list.limit: must be in [1, 1000], got 1001"},
      {R"({"type":"list","id":1,"limit":1e3})", ErrorCode::kBadField, "list.limit: expected an integer, got 1000.0"},
      {R"({"type":"list","id":1,"limit":5.0})", ErrorCode::kBadField, "list.limit: expected an integer, got 5.0"},
      {R"({"type":"list","id":1,"limit":1e4})", ErrorCode::kBadField, "list.limit: must be in [1, 1000], got 10000.0"},
      {R"({"type":"list","id":1,"limit":"10"})", ErrorCode::kBadField, "list.limit: expected an integer, got \"10\""},
  };
  for (const Case& c : cases) {
    const auto e = MustFail(c.line);
    EXPECT_EQ(e.code, c.code) << c.line << " -> " << e.message;
    EXPECT_EQ(e.message, c.message) << c.line;
    EXPECT_EQ(e.id, json(1)) << c.line;
  }
}

TEST(ProtocolErrors, NumbersOutOfRange) {
  // The brief's example message, and the edges of each range.
  auto e = MustFail(R"({"type":"submit","id":1,"scenario":"a","kind":"montecarlo","options":{"trials":0}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_EQ(e.message, "submit.options.trials: must be in [1, 10000000], got 0");
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","kind":"montecarlo","options":{"trials":10000001}})");
  EXPECT_EQ(e.message, "submit.options.trials: must be in [1, 10000000], got 10000001");
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","kind":"montecarlo","options":{"trials":-5}})");
  EXPECT_EQ(e.message, "submit.options.trials: must be in [1, 10000000], got -5");
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","options":{"seed":-1}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_EQ(e.message, "submit.options.seed: must be in [0, 18446744073709551615], got -1");
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","options":{"seed":-9223372036854775808}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
}

TEST(ProtocolErrors, HugeNumbersAreErrorsNotCrashes) {
  // Beyond uint64 nlohmann lexes a double; beyond double it throws out_of_range.
  auto e = MustFail(R"({"type":"submit","id":1,"scenario":"a","options":{"seed":18446744073709551616}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_EQ(e.message.rfind("submit.options.seed: must be in [0, 18446744073709551615], got ", 0), 0u) << e.message;
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","options":{"seed":99999999999999999999999}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","kind":"montecarlo","options":{"trials":1e300}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  e = MustFail(R"({"type":"submit","id":1,"scenario":"a","options":{"seed":1e400}})");
  EXPECT_EQ(e.code, ErrorCode::kBadJson);
  EXPECT_NE(e.message.find("number overflow"), std::string::npos) << e.message;
  e = MustFail(R"({"type":"status","id":1e400})");
  EXPECT_EQ(e.code, ErrorCode::kBadJson);
  e = MustFail(R"({"type":"status","id":99999999999999999999999})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);   // a double, so not an integer id
  e = MustFail(R"({"type":"list","id":1,"limit":)" + std::string(5000, '9') + "}");
  EXPECT_EQ(e.code, ErrorCode::kBadJson);    // overflows double
  EXPECT_LT(e.message.size(), 300u);          // the token is truncated in the message
}

TEST(ProtocolErrors, InvalidUtf8) {
  // Each byte pattern a UTF-8 decoder must refuse, inside a string and outside.
  const std::string patterns[] = {
      "\x80",              // lone continuation byte
      "\xBF",              // lone continuation byte
      "\xC0\xAF",          // overlong '/'
      "\xC1\xBF",          // overlong
      "\xE0\x80\xAF",      // overlong 3-byte
      "\xF0\x80\x80\xAF",  // overlong 4-byte
      "\xED\xA0\x80",      // UTF-16 surrogate U+D800
      "\xED\xBF\xBF",      // surrogate U+DFFF
      "\xC3",              // truncated 2-byte
      "\xE2\x82",          // truncated 3-byte
      "\xF0\x9F\x98",      // truncated 4-byte
      "\xF4\x90\x80\x80",  // above U+10FFFF
      "\xF5\x80\x80\x80",  // invalid lead
      "\xFF",              // invalid byte
      "\xC3\x28",          // lead followed by a non-continuation
  };
  for (const std::string& p : patterns) {
    const std::string in_string = R"({"type":"hello","id":1,"client":")" + p + "\"}";
    auto e = MustFail(in_string);
    EXPECT_EQ(e.code, ErrorCode::kBadUtf8) << testing::PrintToString(p);
    const std::size_t at = in_string.size() - p.size() - 2;
    EXPECT_EQ(e.message.rfind("invalid UTF-8 at byte " + std::to_string(at) + " (0x", 0), 0u) << e.message;
    EXPECT_TRUE(e.id.is_null());
    const std::string at_end = R"({"type":"hello","id":1})" + p;
    EXPECT_EQ(MustFail(at_end).code, ErrorCode::kBadUtf8) << testing::PrintToString(p);
    EXPECT_TRUE(FindInvalidUtf8(p).has_value());
  }
  // Valid multibyte text passes: 2, 3 and 4 bytes, the edges of each range.
  for (const std::string ok : {"\xC2\x80", "\xDF\xBF", "\xE0\xA0\x80", "\xED\x9F\xBF", "\xEE\x80\x80",
                               "\xEF\xBF\xBF", "\xF0\x90\x80\x80", "\xF4\x8F\xBF\xBF", "caf\xC3\xA9 \xE2\x82\xAC"}) {
    EXPECT_FALSE(FindInvalidUtf8(ok).has_value()) << testing::PrintToString(ok);
    const Request r = MustParse(R"({"type":"hello","id":1,"client":")" + ok + "\"}");
    EXPECT_EQ(std::get<Hello>(r.body).client, ok);
  }
}

TEST(ProtocolErrors, DeepNestingIsRefusedWithoutRecursion) {
  // 100000 '[' would overflow the stack of a recursive parser (run under ASan).
  for (const std::size_t n : {std::size_t{100000}, std::size_t{1000000}}) {
    auto e = MustFail(std::string(n, '['));
    EXPECT_EQ(e.code, ErrorCode::kBadJson);
    EXPECT_EQ(e.message, "nested deeper than 32 arrays/objects");
    e = MustFail(R"({"type":"submit","id":1,"scenario":)" + std::string(n, '['));
    EXPECT_EQ(e.code, ErrorCode::kBadJson);
    std::string balanced = R"({"type":"status","id":1,"x":)";
    balanced += std::string(n, '[') + std::string(n, ']') + "}";
    EXPECT_EQ(MustFail(balanced).code, ErrorCode::kBadJson);
  }
  // Exactly the limit: the request object is level 1, so 31 more levels parse
  // as JSON (and then fail as an unknown field, not as bad JSON).
  const auto nested = [](int levels) {
    return R"({"type":"status","id":1,"x":)" + std::string(levels, '[') + std::string(levels, ']') + "}";
  };
  auto e = MustFail(nested(kMaxJsonDepth - 1));
  EXPECT_EQ(e.code, ErrorCode::kUnknownField);
  e = MustFail(nested(kMaxJsonDepth));
  EXPECT_EQ(e.code, ErrorCode::kBadJson);
  // Brackets inside strings are text, not nesting.
  const Request r = MustParse(R"({"type":"hello","id":1,"client":")" + std::string(100, '[') + "\"}");
  EXPECT_EQ(std::get<Hello>(r.body).client.size(), 100u);
}

TEST(ProtocolErrors, EveryCodeHasAStableDistinctName) {
  // Clients switch on these strings; they are part of the protocol.
  const std::pair<ErrorCode, const char*> expected[] = {
      {ErrorCode::kBadJson, "bad_json"},
      {ErrorCode::kBadUtf8, "bad_utf8"},
      {ErrorCode::kLineTooLong, "line_too_long"},
      {ErrorCode::kUnknownType, "unknown_type"},
      {ErrorCode::kUnknownField, "unknown_field"},
      {ErrorCode::kMissingField, "missing_field"},
      {ErrorCode::kBadField, "bad_field"},
      {ErrorCode::kUnauthorized, "unauthorized"},
      {ErrorCode::kHelloRequired, "hello_required"},
      {ErrorCode::kScenarioInvalid, "scenario_invalid"},
      {ErrorCode::kLimitExceeded, "limit_exceeded"},
      {ErrorCode::kUnknownJob, "unknown_job"},
      {ErrorCode::kQueueFull, "queue_full"},
      {ErrorCode::kShuttingDown, "shutting_down"},
      {ErrorCode::kTimeout, "timeout"},
      {ErrorCode::kInternal, "internal"},
  };
  ASSERT_EQ(std::size(expected), kAllErrorCodes.size());
  for (const auto& [code, name] : expected) {
    EXPECT_EQ(ToString(code), name);
    EXPECT_EQ(ErrorCodeFromString(name), code);
  }
  EXPECT_FALSE(ErrorCodeFromString("nope").has_value());
  EXPECT_TRUE(ClosesConnection(ErrorCode::kLineTooLong));
  EXPECT_TRUE(ClosesConnection(ErrorCode::kUnauthorized));
  EXPECT_TRUE(ClosesConnection(ErrorCode::kTimeout));
  EXPECT_FALSE(ClosesConnection(ErrorCode::kBadJson));
  EXPECT_FALSE(ClosesConnection(ErrorCode::kBadUtf8));
}

TEST(ProtocolErrors, RandomBytesNeverThrow) {
  // Seeded fuzz: random bytes, and random mutations of valid requests (which
  // reach deeper into the field checks than pure noise does).
  std::mt19937_64 rng(20240501);
  const std::string seeds[] = {
      R"({"type":"submit","id":1,"scenario":"a: 1","kind":"montecarlo","options":{"seed":5,"trials":9,"detach":true}})",
      R"({"type":"hello","id":"x","version":1,"token":"t"})",
      R"({"type":"list","id":2,"limit":10})",
  };
  const std::string alphabet = "{}[]\":,0123456789-+.eE \\tuabcdnrlsf\x80\xC3\xED\xF0";
  int ok = 0, errors = 0;
  for (int i = 0; i < 20000; ++i) {
    std::string line;
    const int mode = static_cast<int>(rng() % 3);
    if (mode == 0) {
      const std::size_t n = rng() % 64;
      for (std::size_t k = 0; k < n; ++k) line += static_cast<char>(rng() & 0xFF);
    } else if (mode == 1) {
      const std::size_t n = rng() % 64;
      for (std::size_t k = 0; k < n; ++k) line += alphabet[rng() % alphabet.size()];
    } else {
      line = seeds[rng() % std::size(seeds)];
      const int edits = 1 + static_cast<int>(rng() % 3);
      for (int k = 0; k < edits && !line.empty(); ++k) {
        const std::size_t at = rng() % line.size();
        switch (rng() % 3) {
          case 0: line[at] = alphabet[rng() % alphabet.size()]; break;
          case 1: line.erase(at, 1); break;
          default: line.insert(at, 1, alphabet[rng() % alphabet.size()]); break;
        }
      }
    }
    std::variant<Request, RequestError> r;
    ASSERT_NO_THROW(r = ParseRequest(line)) << testing::PrintToString(line);
    if (std::holds_alternative<Request>(r)) {
      ++ok;
    } else {
      ++errors;
      const auto& e = std::get<RequestError>(r);
      EXPECT_NE(e.code, ErrorCode::kInternal) << testing::PrintToString(line) << ": " << e.message;
      EXPECT_FALSE(e.message.empty());
      // Every error is sendable: Serialize gives one line that parses back.
      const std::string reply = Serialize(Error(e));
      ASSERT_FALSE(std::holds_alternative<RequestError>(ParseReply(std::string_view(reply).substr(0, reply.size() - 1))));
    }
    ASSERT_NO_THROW((void)ParseReply(line));
  }
  EXPECT_EQ(ok + errors, 20000);
  EXPECT_GT(errors, 0);
  EXPECT_GT(ok, 0);   // the mutations also reach the accepting paths
}

}  // namespace
}  // namespace servobench::server::protocol
