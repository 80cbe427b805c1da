// The wire protocol's line framer (bounded memory whatever arrives) and the
// reply builders (one line each, with the documented fields).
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
