// The wire protocol without sockets: the server reads bytes from anyone on
// the network, so every malformed or hostile line must come back as a typed
// error naming the bad field (never a throw, a crash or unbounded memory),
// and every well-formed request must come back with exactly its fields.
// This unit: well-formed requests, ids and the handshake; errors:
// protocol_errors_test.cc; line framing and replies: protocol_framing_test.cc.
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

TEST(ProtocolParse, ResubmitTakesAJobIdAndOnlyTheDetachOption) {
  // A resubmit re-runs what is stored: seed, trials and the scenario come
  // from the stored job, so the request must not carry them (a typo or a
  // seed would otherwise be silently ignored).
  const auto plain = std::get<ResubmitRequest>(MustParse(R"({"type":"resubmit","id":1,"job_id":"j7"})").body);
  EXPECT_EQ(plain.job_id, "j7");
  EXPECT_FALSE(plain.detach);
  EXPECT_TRUE(std::get<ResubmitRequest>(
                  MustParse(R"({"type":"resubmit","id":1,"job_id":"j7","options":{"detach":true}})").body)
                  .detach);
  auto e = MustFail(R"({"type":"resubmit","id":1})");
  EXPECT_EQ(e.code, ErrorCode::kMissingField);
  EXPECT_EQ(e.message, "resubmit.job_id: missing required field");
  e = MustFail(R"({"type":"resubmit","id":1,"job_id":"j","options":{"seed":3}})");
  EXPECT_EQ(e.code, ErrorCode::kUnknownField);
  EXPECT_EQ(e.message, "resubmit.options: unknown field \"seed\"");
  e = MustFail(R"({"type":"resubmit","id":1,"job_id":"j","options":{"detach":1}})");
  EXPECT_EQ(e.code, ErrorCode::kBadField);
  EXPECT_EQ(e.message, "resubmit.options.detach: expected true or false, got 1");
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
      {json(12), ResubmitRequest{"j", false}},
      {json(13), ResubmitRequest{"j-000001-5f3a9c1e", true}},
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

}  // namespace
}  // namespace servobench::server::protocol
