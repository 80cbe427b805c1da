// The wire protocol without sockets: the server reads bytes from anyone on
// the network, so every malformed or hostile line must come back as a typed
// error naming the bad field (never a throw, a crash or unbounded memory),
// and every well-formed request must come back with exactly its fields.
#include "servobench/server/protocol/protocol.h"

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <variant>

#include <gtest/gtest.h>

namespace servobench::server::protocol {
namespace {

using nlohmann::json;

Request MustParse(std::string_view line) {
  auto r = ParseRequest(line);
  if (auto* e = std::get_if<RequestError>(&r)) {
    ADD_FAILURE() << "unexpected error for " << line << ": " << ToString(e->code) << ": " << e->message;
    return {};
  }
  return std::get<Request>(std::move(r));
}

RequestError MustFail(std::string_view line) {
  auto r = ParseRequest(line);
  if (std::holds_alternative<Request>(r)) {
    ADD_FAILURE() << "unexpected success for " << line.substr(0, 200);
    return {};
  }
  return std::get<RequestError>(std::move(r));
}

// --------------------------------------------------------------- requests

TEST(ProtocolParse, HelloWithAllFields) {
  // The handshake carries the token: its fields must arrive intact.
  const Request r = MustParse(R"({"type":"hello","id":1,"version":1,"token":"s3cret","client":"laptop"})");
  EXPECT_EQ(r.id, json(1));
  const auto& h = std::get<Hello>(r.body);
  EXPECT_EQ(h.version, 1);
  EXPECT_EQ(h.token, "s3cret");
  EXPECT_EQ(h.client, "laptop");
  EXPECT_EQ(TypeName(r.body), "hello");
}

TEST(ProtocolParse, HelloDefaults) {
  const Request r = MustParse(R"({"type":"hello","id":"h"})");
  const auto& h = std::get<Hello>(r.body);
  EXPECT_EQ(h.version, kProtocolVersion);
  EXPECT_TRUE(h.token.empty());
  EXPECT_TRUE(h.client.empty());
}

TEST(ProtocolParse, SubmitWithAllFields) {
  const Request r = MustParse(
      R"({"type":"submit","id":"a-7","scenario":"name: x\nvehicles: []\n","kind":"montecarlo",)"
      R"("options":{"seed":18446744073709551615,"trials":10000000,"detach":true}})");
  EXPECT_EQ(r.id, json("a-7"));
  const auto& s = std::get<Submit>(r.body);
  EXPECT_EQ(s.scenario_yaml, "name: x\nvehicles: []\n");
  EXPECT_EQ(s.kind, JobKind::kMonteCarlo);
  ASSERT_TRUE(s.options.seed.has_value());
  EXPECT_EQ(*s.options.seed, UINT64_MAX);
  ASSERT_TRUE(s.options.trials.has_value());
  EXPECT_EQ(*s.options.trials, 10000000);
  EXPECT_TRUE(s.options.detach);
}

TEST(ProtocolParse, SubmitDefaultsAndNullMeansAbsent) {
  const Request r = MustParse(R"({"type":"submit","id":2,"scenario":"a: 1","options":{"seed":null,"detach":null}})");
  const auto& s = std::get<Submit>(r.body);
  EXPECT_EQ(s.kind, JobKind::kRun);
  EXPECT_FALSE(s.options.seed.has_value());
  EXPECT_FALSE(s.options.trials.has_value());
  EXPECT_FALSE(s.options.detach);
  const Request r2 = MustParse(R"({"type":"submit","id":2,"scenario":"a: 1","options":{"seed":0,"trials":null}})");
  EXPECT_EQ(std::get<Submit>(r2.body).options.seed, std::optional<std::uint64_t>(0));
}

TEST(ProtocolParse, StatusCancelResultList) {
  const Request all = MustParse(R"({"type":"status","id":3})");
  EXPECT_FALSE(std::get<StatusRequest>(all.body).job_id.has_value());
  const Request one = MustParse(R"({"type":"status","id":3,"job_id":"j1"})");
  EXPECT_EQ(std::get<StatusRequest>(one.body).job_id, std::optional<std::string>("j1"));
  EXPECT_EQ(std::get<CancelRequest>(MustParse(R"({"type":"cancel","id":4,"job_id":"j2"})").body).job_id, "j2");
  EXPECT_EQ(std::get<ResultRequest>(MustParse(R"({"type":"result","id":5,"job_id":"j3"})").body).job_id, "j3");
  EXPECT_EQ(std::get<ListRequest>(MustParse(R"({"type":"list","id":6})").body).limit, kDefaultListLimit);
  EXPECT_EQ(std::get<ListRequest>(MustParse(R"({"type":"list","id":6,"limit":1000})").body).limit, 1000);
  EXPECT_EQ(std::get<ListRequest>(MustParse(R"({"type":"list","id":6,"limit":1})").body).limit, 1);
}

TEST(ProtocolParse, AttachCommandAndTheControllerOption) {
  EXPECT_EQ(std::get<AttachRequest>(MustParse(R"({"type":"attach","id":1,"job_id":"j7"})").body).job_id, "j7");
  const Request c = MustParse(
      R"({"type":"command","id":2,"job_id":"j7","trial":3,"tick":9223372036854775807,)"
      R"("commands":[[0,-0.0,1.5e-300,14.715],[1,2,3,4]]})");
  EXPECT_EQ(TypeName(c.body), "command");
  const auto& command = std::get<CommandRequest>(c.body);
  EXPECT_EQ(command.job_id, "j7");
  EXPECT_EQ(command.trial, 3);
  EXPECT_EQ(command.tick, INT64_MAX);
  ASSERT_EQ(command.commands.size(), 2u);
  EXPECT_EQ(command.commands[0][2], 1.5e-300);
  EXPECT_EQ(command.commands[0][3], 14.715);
  EXPECT_TRUE(std::signbit(command.commands[0][1]));
  EXPECT_EQ(command.commands[1][3], 4.0);
  EXPECT_TRUE(std::get<CommandRequest>(MustParse(R"({"type":"command","id":2,"job_id":"j","trial":0,"tick":0,"commands":[]})").body)
                  .commands.empty());
  const Submit attach = std::get<Submit>(MustParse(R"({"type":"submit","id":3,"scenario":"a","options":{"controller":"attach"}})").body);
  EXPECT_EQ(attach.options.controller, ControllerMode::kAttach);
  EXPECT_TRUE(attach.options.controller_given);
  const Submit plain = std::get<Submit>(MustParse(R"({"type":"submit","id":3,"scenario":"a"})").body);
  EXPECT_EQ(plain.options.controller, ControllerMode::kSubmitter);
  EXPECT_FALSE(plain.options.controller_given);
}

TEST(ProtocolParse, AMalformedCommandNamesTheValueAndCarriesItsJob) {
  struct Case {
    const char* line;
    ErrorCode code;
    const char* message;
  };
  const Case cases[] = {
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[0,0,0,"x"]]})", ErrorCode::kBadField,
       R"(command.commands[0][3]: expected a number, got "x")"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[1,2,3,4],[0,0,0]]})",
       ErrorCode::kBadField, "command.commands[1]: expected an array of 4 numbers, got 3 values"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[{"a":1}]})", ErrorCode::kBadField,
       "command.commands[0]: expected an array of 4 numbers, got an object"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":{}})", ErrorCode::kBadField,
       "command.commands: expected an array, got an object"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[[true,0,0,0]]})", ErrorCode::kBadField,
       "command.commands[0][0]: expected a number, got true"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":-1,"commands":[]})", ErrorCode::kBadField,
       "command.tick: must be in [0, 9223372036854775807], got -1"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0.5,"tick":0,"commands":[]})", ErrorCode::kBadField,
       "command.trial: expected an integer, got 0.5"},
      {R"({"type":"command","id":1,"job_id":"j","tick":0,"commands":[]})", ErrorCode::kMissingField,
       "command.trial: missing required field"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0})", ErrorCode::kMissingField,
       "command.commands: missing required field"},
      {R"({"type":"command","id":1,"job_id":"j","trial":0,"tick":0,"commands":[],"x":1})", ErrorCode::kUnknownField,
       R"(command: unknown field "x")"},
      {R"({"type":"submit","id":1,"scenario":"a","options":{"controller":"client"}})", ErrorCode::kBadField,
       R"(submit.options.controller: expected "submitter" or "attach", got "client")"},
      {R"({"type":"attach","id":1,"job_id":""})", ErrorCode::kBadField, "attach.job_id: must not be empty"},
  };
  for (const Case& c : cases) {
    const RequestError e = MustFail(c.line);
    EXPECT_EQ(e.code, c.code) << c.line;
    EXPECT_EQ(e.message, c.message) << c.line;
    EXPECT_EQ(e.id, json(1)) << c.line;
  }
  // What the service routes a refused command by.
  RequestError e = MustFail(R"({"type":"command","id":1,"job_id":"j-7","trial":0,"tick":0,"commands":[[0]]})");
  EXPECT_EQ(e.type, "command");
  EXPECT_EQ(e.job_id, std::optional<std::string>("j-7"));
  e = MustFail(R"({"type":"command","id":1,"job_id":5,"trial":0,"tick":0,"commands":[]})");
  EXPECT_EQ(e.type, "command");
  EXPECT_FALSE(e.job_id.has_value());
  EXPECT_EQ(MustFail("{\"type\":\"command\"").type, "");  // unreadable line: nothing to route by
}

TEST(ProtocolParse, WhitespaceAndCarriageReturnAreAccepted) {
  const Request r = MustParse(" \t{ \"type\" : \"status\" , \"id\" : 9 }\r");
  EXPECT_EQ(r.id, json(9));
}

TEST(ProtocolParse, RoundTripThroughToJson) {
  // What the client builds is what the server reads.
  Submit s;
  s.scenario_yaml = "vehicles:\n  - name: \"q\\u00e9\"\n";
  s.kind = JobKind::kMonteCarlo;
  s.options.seed = 42;
  s.options.trials = 100;
  s.options.detach = true;
  const std::vector<Request> requests = {
      {json(1), Hello{1, "tok", "cli"}}, {json("s"), s},           {json(-3), StatusRequest{}},
      {json(4), StatusRequest{"j"}},     {json(5), CancelRequest{"j"}}, {json(6), ResultRequest{"j"}},
      {json(7), ListRequest{17}},        {json(8), Submit{"x: 1", JobKind::kRun, {}}},
      {json(9), AttachRequest{"j"}},
      {json(10), CommandRequest{"j", 2, 77, {{0.1, -0.0, 1e-310, 14.715}, {1, 2, 3, 4}}}},
      {json(11), Submit{"x: 1", JobKind::kRun, {std::nullopt, std::nullopt, false, ControllerMode::kAttach, true}}},
  };
  for (const Request& in : requests) {
    const std::string line = Serialize(ToJson(in));
    const Request out = MustParse(std::string_view(line).substr(0, line.size() - 1));
    EXPECT_EQ(out.id, in.id);
    EXPECT_EQ(out.body.index(), in.body.index());
    EXPECT_EQ(ToJson(out), ToJson(in)) << line;
  }
}

// ---------------------------------------------------------------------- id

TEST(ProtocolId, StringAndIntegerEchoedInErrors) {
  // A client matches replies to requests by id, errors included.
  EXPECT_EQ(MustFail(R"({"type":"nope","id":"abc"})").id, json("abc"));
  EXPECT_EQ(MustFail(R"({"type":"nope","id":-12})").id, json(-12));
  EXPECT_EQ(MustFail(R"({"type":"submit","id":12345678901234})").id, json(12345678901234));
  EXPECT_EQ(MustParse(R"({"type":"status","id":18446744073709551615})").id, json(UINT64_MAX));
}

TEST(ProtocolId, MissingOrInvalidId) {
  auto e = MustFail(R"({"type":"status"})");
  EXPECT_EQ(e.code, ErrorCode::kMissingField);
  EXPECT_TRUE(e.id.is_null());
  EXPECT_EQ(e.message, "id: missing required field");
  e = MustFail(R"({"type":"status","id":1.5})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_TRUE(e.id.is_null());
  EXPECT_EQ(e.message, "id: expected a string or an integer, got 1.5");
  for (const char* bad : {R"({"type":"status","id":null})", R"({"type":"status","id":true})",
                          R"({"type":"status","id":[1]})", R"({"type":"status","id":{"a":1}})"}) {
    e = MustFail(bad);
    EXPECT_EQ(e.code, ErrorCode::kBadField) << bad;
    EXPECT_TRUE(e.id.is_null()) << bad;
  }
  e = MustFail(R"({"type":"status","id":")" + std::string(kMaxIdBytes + 1, 'x') + "\"}");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_TRUE(e.id.is_null());
  EXPECT_EQ(e.message, "id: must be at most 256 bytes, got 257");
  EXPECT_EQ(MustParse(R"({"type":"status","id":")" + std::string(kMaxIdBytes, 'x') + "\"}").id,
            json(std::string(kMaxIdBytes, 'x')));
}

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
            "command");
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

// --------------------------------------------------------------- handshake

TEST(ProtocolHello, TokenAndVersionPolicy) {
  const json id = 1;
  EXPECT_FALSE(CheckHello(id, Hello{1, "", ""}, "").has_value());
  EXPECT_FALSE(CheckHello(id, Hello{1, "anything", ""}, "").has_value());
  EXPECT_FALSE(CheckHello(id, Hello{1, "s3cret", ""}, "s3cret").has_value());
  for (const char* wrong : {"", "s3cre", "s3cret!", "S3cret", "x"}) {
    const auto e = CheckHello(id, Hello{1, wrong, ""}, "s3cret");
    ASSERT_TRUE(e.has_value()) << wrong;
    EXPECT_EQ(e->code, ErrorCode::kUnauthorized);
    EXPECT_EQ(e->id, id);
    EXPECT_EQ(e->message.find("s3cret"), std::string::npos);   // never echo the real token
  }
  const auto v = CheckHello(id, Hello{2, "s3cret", ""}, "s3cret");
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->code, ErrorCode::kBadField);
  EXPECT_EQ(v->message, "hello.version: unsupported protocol version, got 2; this server speaks 1");
}

// ----------------------------------------------------------------- framing

std::vector<std::string> Drain(LineFramer& f) {
  std::vector<std::string> lines;
  std::string line;
  while (f.Pop(&line) == LineFramer::Next::kLine) lines.push_back(line);
  return lines;
}

TEST(ProtocolFramer, LinesSplitAcrossAppends) {
  LineFramer f(100);
  std::string line;
  f.Append("{\"a\":");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kNeedMore);
  f.Append("1}");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kNeedMore);
  f.Append("\n{\"b\"");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kLine);
  EXPECT_EQ(line, "{\"a\":1}");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kNeedMore);
  EXPECT_EQ(f.buffered(), 4u);
  f.Append(":2}\n");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kLine);
  EXPECT_EQ(line, "{\"b\":2}");
  EXPECT_EQ(f.buffered(), 0u);
}

TEST(ProtocolFramer, ByteByByte) {
  LineFramer f(100);
  const std::string stream = "one\r\ntwo\n\nthree\n";
  std::vector<std::string> lines;
  for (const char c : stream) {
    f.Append(std::string_view(&c, 1));
    for (auto& l : Drain(f)) lines.push_back(l);
  }
  EXPECT_EQ(lines, (std::vector<std::string>{"one", "two", "", "three"}));
}

TEST(ProtocolFramer, SeveralLinesInOneAppendAndCrLf) {
  LineFramer f(100);
  f.Append("a\r\nb\nc\r\n\r\nd");
  EXPECT_EQ(Drain(f), (std::vector<std::string>{"a", "b", "c", ""}));
  EXPECT_EQ(f.buffered(), 1u);
  f.Append("\r");
  std::string line;
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kNeedMore);
  f.Append("\n");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kLine);
  EXPECT_EQ(line, "d");
  // A '\r' not before '\n' is kept (JSON whitespace, for the parser to judge).
  f.Append("x\ry\n");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kLine);
  EXPECT_EQ(line, "x\ry");
}

TEST(ProtocolFramer, ExactlyAtTheLimitPassesOneOverFails) {
  // The limit is on the content: "\n" and "\r\n" do not count.
  const std::size_t max = 64;
  for (const char* ending : {"\n", "\r\n"}) {
    for (const bool in_pieces : {false, true}) {
      LineFramer ok(max);
      const std::string at = std::string(max, 'x') + ending;
      if (in_pieces) {
        for (const char c : at) ok.Append(std::string_view(&c, 1));
      } else {
        ok.Append(at);
      }
      std::string line;
      EXPECT_EQ(ok.Pop(&line), LineFramer::Next::kLine) << ending << in_pieces;
      EXPECT_EQ(line.size(), max);

      LineFramer over(max);
      const std::string above = std::string(max + 1, 'x') + ending;
      if (in_pieces) {
        for (const char c : above) over.Append(std::string_view(&c, 1));
      } else {
        over.Append(above);
      }
      EXPECT_EQ(over.Pop(&line), LineFramer::Next::kTooLong) << ending << in_pieces;
    }
  }
}

TEST(ProtocolFramer, TooLongAfterGoodLinesAndIsFinal) {
  LineFramer f(8);
  f.Append("ok1\nok2\n" + std::string(100, 'y'));
  EXPECT_EQ(Drain(f), (std::vector<std::string>{"ok1", "ok2"}));
  std::string line;
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kTooLong);
  f.Append("\nfine\n");
  EXPECT_EQ(f.Pop(&line), LineFramer::Next::kTooLong);
  EXPECT_EQ(f.buffered(), 0u);
}

TEST(ProtocolFramer, BufferStaysBoundedWithoutNewline) {
  // A client streaming 10 MiB with no '\n' must not make the server hold it.
  LineFramer f;   // 4 MiB
  const std::string chunk(64 * 1024, 'z');
  std::size_t max_buffered = 0;
  std::string line;
  LineFramer::Next last = LineFramer::Next::kNeedMore;
  for (std::size_t fed = 0; fed < (10u << 20); fed += chunk.size()) {
    f.Append(chunk);
    max_buffered = std::max(max_buffered, f.buffered());
    last = f.Pop(&line);
    if (last == LineFramer::Next::kTooLong) break;
    ASSERT_EQ(last, LineFramer::Next::kNeedMore);
  }
  EXPECT_EQ(last, LineFramer::Next::kTooLong);
  EXPECT_LE(max_buffered, kDefaultMaxLineBytes + 1);
  // Appends that are never popped are bounded too.
  LineFramer g(1000);
  for (int i = 0; i < 200; ++i) g.Append(chunk);
  EXPECT_LE(g.buffered(), 1001u);
  EXPECT_EQ(g.Pop(&line), LineFramer::Next::kTooLong);
}

TEST(ProtocolFramer, ManyLinesKeepMemorySmall) {
  // Popped lines are dropped: a long-lived connection does not grow.
  LineFramer f(100);
  std::string line;
  for (int i = 0; i < 100000; ++i) {
    const std::string expected = "{\"type\":\"status\",\"id\":" + std::to_string(i) + "}";
    f.Append(std::string_view(expected).substr(0, 10));
    f.Append(std::string(std::string_view(expected).substr(10)) + "\n");
    ASSERT_EQ(f.Pop(&line), LineFramer::Next::kLine);
    ASSERT_EQ(line, expected);
    ASSERT_EQ(f.Pop(&line), LineFramer::Next::kNeedMore);
    ASSERT_EQ(f.buffered(), 0u);
  }
}

// ----------------------------------------------------------------- replies

json MustParseReply(const std::string& serialized) {
  EXPECT_FALSE(serialized.empty());
  EXPECT_EQ(serialized.back(), '\n');
  EXPECT_EQ(serialized.find('\n'), serialized.size() - 1) << "more than one line";
  auto r = ParseReply(std::string_view(serialized).substr(0, serialized.size() - 1));
  if (auto* e = std::get_if<RequestError>(&r)) {
    ADD_FAILURE() << e->message;
    return {};
  }
  return std::get<json>(r);
}

TEST(ProtocolReplies, BuildersHaveTheDocumentedFields) {
  // PROTOCOL.md lists these fields; the client reads them by name.
  const json id = "req-1";
  EXPECT_EQ(HelloReply(id, "servobench 0.1.0"),
            json::parse(R"({"type":"hello","id":"req-1","version":1,"server":"servobench 0.1.0"})"));
  EXPECT_EQ(Accepted(7, "j42"), json::parse(R"({"type":"accepted","id":7,"job_id":"j42"})"));
  EXPECT_EQ(Progress(7, "j42", 150, 1000, "ticks"),
            json::parse(R"({"type":"progress","id":7,"job_id":"j42","done":150,"total":1000,"unit":"ticks"})"));
  const json metrics = {{"scenario", "paper_sim"}, {"seed", 1}, {"vehicles", json::array()}};
  EXPECT_EQ(ResultReply(7, "j42", "finished", metrics),
            (json{{"type", "result"}, {"id", 7}, {"job_id", "j42"}, {"state", "finished"}, {"metrics", metrics}}));
  EXPECT_EQ(ResultReply(7, "j42", "failed", nullptr, "boom"),
            json::parse(R"({"type":"result","id":7,"job_id":"j42","state":"failed","metrics":null,"error":"boom"})"));
  const json jobs = json::parse(R"([{"job_id":"j1","state":"running","done":3,"total":10,"unit":"ticks"}])");
  EXPECT_EQ(StatusReply(7, jobs), (json{{"type", "status"}, {"id", 7}, {"jobs", jobs}}));
  EXPECT_EQ(ListReply(7, jobs), (json{{"type", "list"}, {"id", 7}, {"jobs", jobs}}));
  EXPECT_EQ(CancelledReply(7, "j42"), json::parse(R"({"type":"cancelled","id":7,"job_id":"j42"})"));
  EXPECT_EQ(Error(nullptr, ErrorCode::kLineTooLong, "line: longer than 4194304 bytes"),
            json::parse(R"({"type":"error","id":null,"code":"line_too_long","message":"line: longer than 4194304 bytes"})"));
}

TEST(ProtocolReplies, SerializeIsOneLineAndRoundTrips) {
  const json metrics = {{"text", "line1\nline2\r\n\ttab \"quoted\" caf\xC3\xA9"},
                        {"nested", {{"a", json::array({1, 2.5, nullptr, true})}}},
                        {"big", UINT64_MAX},
                        {"neg", INT64_MIN}};
  const json messages[] = {
      HelloReply(1, "servobench 0.1.0"), Accepted("x", "j"), Progress(1, "j", 1, 2, "trials"),
      ResultReply(1, "j", "finished", metrics), StatusReply(1, json::array()), ListReply(1, json::array()),
      CancelledReply(1, "j"), Error(1, ErrorCode::kScenarioInvalid, "vehicles[0].body.mass_kg: must be > 0, got -1"),
  };
  for (const json& m : messages) {
    EXPECT_EQ(MustParseReply(Serialize(m)), m);
  }
}

TEST(ProtocolReplies, InvalidUtf8InAMessageIsReplacedNotThrown) {
  // Messages can quote client bytes; a bad byte must not kill the reply.
  std::string s;
  ASSERT_NO_THROW(s = Serialize(Error(1, ErrorCode::kBadField, "client: got \xFF\xC0 bytes")));
  const json back = MustParseReply(s);
  EXPECT_EQ(back["message"], "client: got \xEF\xBF\xBD\xEF\xBF\xBD bytes");
}

TEST(ProtocolReplies, ParseReplyChecks) {
  auto r = ParseReply("[1]");
  ASSERT_TRUE(std::holds_alternative<RequestError>(r));
  EXPECT_EQ(std::get<RequestError>(r).code, ErrorCode::kBadJson);
  r = ParseReply(R"({"id":3})");
  ASSERT_TRUE(std::holds_alternative<RequestError>(r));
  EXPECT_EQ(std::get<RequestError>(r).code, ErrorCode::kMissingField);
  EXPECT_EQ(std::get<RequestError>(r).id, json(3));
  r = ParseReply("{\"type\":\"error\",\"message\":\"\xC0\"}");
  ASSERT_TRUE(std::holds_alternative<RequestError>(r));
  EXPECT_EQ(std::get<RequestError>(r).code, ErrorCode::kBadUtf8);
  r = ParseReply(std::string(100000, '{'));
  ASSERT_TRUE(std::holds_alternative<RequestError>(r));
  EXPECT_EQ(std::get<RequestError>(r).code, ErrorCode::kBadJson);
  r = ParseReply(R"({"type":"future_event","id":1,"extra":{"x":1}})");   // unknown replies pass: forward compatible
  ASSERT_TRUE(std::holds_alternative<json>(r));
}

}  // namespace
}  // namespace servobench::server::protocol
