// PX4 ULog reader (estimation/ulog.h): the reference comparison with
// pyulog's output for the shipped real logs, synthetic logs of known content
// (nested types, padding, multi instances, appended data), clear errors for
// every kind of corruption, robustness against arbitrary bytes, and memory
// that does not grow with the file.
#include "servobench/estimation/ulog.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "allocation_counter.h"
#include "files.h"
#include "ulog_writer.h"
#include "test_paths.h"

namespace servobench::estimation {
namespace {

using testing::UlogWriter;
using servobench::testing::ReadText;

const std::filesystem::path kDataDir = servobench::testing::SourceDir() / "tests" / "data" / "px4-ulog";

std::span<const std::uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

// The topic with nested types and trailing padding used by the synthetic logs:
// 8 (timestamp) + 12 (gyro) + 12 (acc.x/y/z) + 2 (flags) = 34 bytes logged,
// + 6 bytes of trailing padding that PX4 does not write (40 in the format).
std::string ImuData(std::uint64_t t_us, float g, float a, bool with_padding = false) {
  std::string d = UlogWriter::Pod(t_us);
  for (int i = 0; i < 3; ++i) d += UlogWriter::Pod(g + static_cast<float>(i));
  for (int i = 0; i < 3; ++i) d += UlogWriter::Pod(a * static_cast<float>(i + 1));
  d += std::string("\x07\x09", 2);
  if (with_padding) d += std::string(6, '\0');
  return d;
}

void Definitions(UlogWriter& w) {
  w.Header(1'000'000).FlagBits(1, 0);
  w.Format("vec3:float x;float y;float z;");
  w.Format("imu:uint64_t timestamp;float[3] gyro;vec3 acc;uint8_t[2] flags;uint8_t[6] _padding0;");
  w.Format("pair:vec3[2] v;uint64_t timestamp;");
  w.InfoString("sys_name", "PX4");
  w.Info("int32_t ver_count", UlogWriter::Pod(std::int32_t{-5}));
  w.Info("float ratio", UlogWriter::Pod(0.1f));
  w.Info("uint8_t[3] blob", std::string("a\x01'", 3));
  w.InfoMultiple(false, "char[3] boot", "abc");
  w.InfoMultiple(true, "char[3] boot", "def");
  w.InfoMultiple(false, "char[3] boot", "ghi");
  w.ParamFloat("PWM_MAIN_MIN", 1100.0f);
  w.ParamInt("SYS_AUTOSTART", 4001);
  w.DefaultParamFloat(3, "PWM_MAIN_MIN", 1000.0f);
}

// A small log with every message type, two instances of one topic and a nested array topic.
std::string SmallLog(UlogWriter* out = nullptr) {
  UlogWriter local;
  UlogWriter& w = out ? *out : local;
  Definitions(w);
  w.Subscribe(0, 3, "imu").Subscribe(1, 7, "imu").Subscribe(0, 9, "pair");
  for (int i = 0; i < 10; ++i) {
    w.Data(3, ImuData(2'000'000 + 10'000 * static_cast<std::uint64_t>(i), 0.5f * static_cast<float>(i), 9.0f));
    if (i % 2 == 0) w.Data(7, ImuData(2'000'000 + 10'000 * static_cast<std::uint64_t>(i), 1.0f, 2.0f, true));
  }
  std::string pair;
  for (int i = 0; i < 6; ++i) pair += UlogWriter::Pod(static_cast<float>(i));
  pair += UlogWriter::Pod(std::uint64_t{2'500'000});
  w.Data(9, pair);
  w.Logging('6', 2'050'000, "hello").TaggedLogging('4', 2, 2'060'000, "tagged").Dropout(30).Dropout(45).Sync();
  w.Message('Z', "a future message type");
  w.ParamFloat("PWM_MAIN_MIN", 1200.0f);  // changed in flight
  w.Unsubscribe(7);
  w.Data(3, ImuData(2'200'000, 0.0f, 1.0f));
  return w.bytes();
}

// A visitor that records samples of all topics.
struct Recorder : UlogVisitor {
  std::vector<UlogSubscription> subs;
  std::vector<std::pair<std::uint16_t, std::vector<double>>> samples;  // msg_id, decoded fields
  std::vector<UlogInfo> infos;
  std::vector<UlogParameter> params;
  std::vector<UlogLogging> logs;
  std::vector<UlogDropout> dropouts;
  int syncs = 0, formats = 0, unsubscriptions = 0;
  UlogFlagBits flags;
  void OnFlagBits(const UlogFlagBits& f) override { flags = f; }
  void OnFormat(const UlogFormat&) override { ++formats; }
  void OnInfo(const UlogInfo& i) override { infos.push_back(i); }
  void OnParameter(const UlogParameter& p) override { params.push_back(p); }
  bool OnSubscription(const UlogSubscription& s) override {
    subs.push_back(s);
    return true;
  }
  void OnUnsubscription(const UlogSubscription&) override { ++unsubscriptions; }
  void OnData(const UlogSample& s) override {
    std::vector<double> v;
    for (const UlogField& f : s.subscription->layout->fields) {
      for (std::uint32_t e = 0; e < f.count; ++e) v.push_back(s.Value(f, e));
    }
    samples.emplace_back(s.subscription->msg_id, v);
  }
  void OnLogging(const UlogLogging& l) override { logs.push_back(l); }
  void OnDropout(const UlogDropout& d) override { dropouts.push_back(d); }
  void OnSync(std::uint64_t) override { ++syncs; }
};

struct RefTopic {
  std::string name;
  int multi_id, size;
  long long count, total;
};

// The table of a pyulog *_info.txt.
std::vector<RefTopic> ReferenceTable(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<RefTopic> out;
  bool table = false;
  while (std::getline(in, line)) {
    if (line.rfind("Name (multi id", 0) == 0) {
      table = true;
      continue;
    }
    if (!table || line.empty()) continue;
    RefTopic t;
    char name[256];
    if (std::sscanf(line.c_str(), " %255s (%d, %d) %lld %lld", name, &t.multi_id, &t.size, &t.count, &t.total) == 5) {
      t.name = name;
      out.push_back(t);
    }
  }
  return out;
}

// --- the reference -------------------------------------------------------------

// The acceptance check: topic names, multi ids, message sizes and
// counts of both real logs equal pyulog's (the text itself is compared byte
// for byte in tests/client/log_command_test.cc).
TEST(UlogReference, TopicTablesEqualPyulogForBothShippedLogs) {
  for (const char* name : {"sample_log_small", "sample_px4_events"}) {
    SCOPED_TRACE(name);
    const auto ref = ReferenceTable(kDataDir / (std::string(name) + "_info.txt"));
    ASSERT_GT(ref.size(), 50u) << "reference table not found in " << kDataDir;
    const UlogSummary s = SummarizeUlogFile(kDataDir / (std::string(name) + ".ulg"));
    ASSERT_EQ(s.parse.status, UlogParseStatus::kOk) << s.parse.error;
    EXPECT_EQ(s.parse.unknown_messages, 0u);
    ASSERT_EQ(s.topics.size(), ref.size());
    for (std::size_t i = 0; i < ref.size(); ++i) {
      EXPECT_EQ(s.topics[i].name, ref[i].name) << i;
      EXPECT_EQ(s.topics[i].multi_id, ref[i].multi_id) << ref[i].name;
      EXPECT_EQ(static_cast<int>(s.topics[i].message_size_bytes), ref[i].size) << ref[i].name;
      EXPECT_EQ(static_cast<long long>(s.topics[i].data_points), ref[i].count) << ref[i].name;
    }
  }
}

// The in-memory entry point (the fuzz target) sees the same file as the streaming one.
TEST(UlogReference, SpanAndFileParsingAgree) {
  const std::string bytes = ReadText(kDataDir / "sample_px4_events.ulg");
  ASSERT_FALSE(bytes.empty());
  const UlogSummary a = SummarizeUlog(Bytes(bytes));
  const UlogSummary b = SummarizeUlogFile(kDataDir / "sample_px4_events.ulg");
  ASSERT_TRUE(a.parse.ok() && b.parse.ok());
  EXPECT_EQ(a.parse.messages, b.parse.messages);
  EXPECT_EQ(a.parse.data_messages, b.parse.data_messages);
  EXPECT_EQ(a.info, b.info);
  EXPECT_EQ(a.last_timestamp_us, b.last_timestamp_us);
  ASSERT_EQ(a.topics.size(), b.topics.size());
}

// --- synthetic logs of known content ------------------------------------------

// Nested types are flattened with pyulog's names, trailing padding is
// optional in data, values decode exactly, and every message type arrives.
TEST(UlogReader, DecodesEveryMessageTypeOfASyntheticLog) {
  const std::string log = SmallLog();
  Recorder r;
  const UlogParseResult res = ParseUlog(Bytes(log), r);
  ASSERT_EQ(res.status, UlogParseStatus::kOk) << res.error;
  EXPECT_EQ(res.unknown_messages, 1u);
  EXPECT_EQ(r.formats, 3);
  EXPECT_EQ(r.flags.compat_flags[0], 1);
  ASSERT_EQ(r.subs.size(), 3u);
  const UlogTopicLayout& imu = *r.subs[0].layout;
  EXPECT_EQ(r.subs[0].layout, r.subs[1].layout);  // shared between instances
  EXPECT_EQ(imu.size_bytes, 40u);
  EXPECT_EQ(imu.min_size_bytes, 34u);
  std::uint32_t element = 0;
  const UlogField* acc_y = imu.FindField("acc.y", &element);
  ASSERT_NE(acc_y, nullptr);
  EXPECT_EQ(acc_y->offset, 24u);
  const UlogField* gyro2 = imu.FindField("gyro[2]", &element);
  ASSERT_NE(gyro2, nullptr);
  EXPECT_EQ(element, 2u);
  EXPECT_EQ(imu.FindField("gyro[3]"), nullptr);
  EXPECT_EQ(imu.FindField("nope"), nullptr);
  const UlogTopicLayout& pair = *r.subs[2].layout;
  ASSERT_NE(pair.FindField("v[1].z"), nullptr);
  EXPECT_EQ(pair.FindField("v[1].z")->offset, 20u);
  EXPECT_EQ(pair.timestamp_offset, 24u);

  // 10 + 5 + 1 + 1 samples; the first imu sample: t, gyro 0,1,2, acc 9,18,27, flags 7,9.
  ASSERT_EQ(r.samples.size(), 17u);
  const std::vector<double> first = {2e6, 0, 1, 2, 9, 18, 27, 7, 9};
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(r.samples[0].second[i], first[i]) << i;
  EXPECT_TRUE(std::isnan(r.samples[0].second.back()));  // padding that was not written
  EXPECT_EQ(r.samples[1].first, 7);
  EXPECT_EQ(r.samples[1].second.back(), 0.0);  // written padding decodes

  ASSERT_EQ(r.logs.size(), 2u);
  EXPECT_EQ(r.logs[0].message, "hello");
  EXPECT_EQ(UlogLogLevelName(r.logs[0].log_level), "INFO");
  EXPECT_TRUE(r.logs[1].tagged);
  EXPECT_EQ(r.logs[1].tag, 2);
  EXPECT_EQ(UlogLogLevelName(r.logs[1].log_level), "WARNING");
  ASSERT_EQ(r.dropouts.size(), 2u);
  EXPECT_EQ(r.dropouts[1].duration_ms, 45);
  EXPECT_EQ(r.dropouts[0].last_timestamp_us, 2'500'000u);  // the newest data timestamp before it (pair)
  EXPECT_EQ(r.syncs, 1);
  EXPECT_EQ(r.unsubscriptions, 1);
  ASSERT_EQ(r.params.size(), 4u);
  EXPECT_TRUE(r.params[2].is_default);
  EXPECT_EQ(r.params[2].default_types, 3);
  EXPECT_TRUE(r.params[3].in_data_section);
  EXPECT_EQ(UlogScalarValue(r.params[3].type, r.params[3].value), 1200.0);
}

TEST(UlogReader, SummaryCountsLikePyulog) {
  const std::string log = SmallLog();
  const UlogSummary s = SummarizeUlog(Bytes(log));
  ASSERT_EQ(s.parse.status, UlogParseStatus::kOk) << s.parse.error;
  ASSERT_EQ(s.topics.size(), 3u);  // sorted by name + multi id
  EXPECT_EQ(s.topics[0].name, "imu");
  EXPECT_EQ(s.topics[0].data_points, 11u);
  EXPECT_EQ(s.topics[0].message_size_bytes, 34u);
  EXPECT_EQ(s.topics[1].multi_id, 1);
  EXPECT_EQ(s.topics[1].data_points, 5u);
  EXPECT_EQ(s.topics[2].name, "pair");
  EXPECT_EQ(s.last_timestamp_us, 2'500'000u);
  EXPECT_EQ(s.info.at("sys_name"), "PX4");
  EXPECT_EQ(s.info.at("ver_count"), "-5");
  EXPECT_EQ(s.info.at("ratio"), "0.10000000149011612");  // Python's repr of float32(0.1)
  EXPECT_EQ(s.info.at("blob"), "b\"a\\x01'\"");
  ASSERT_EQ(s.info_multiple.at("boot").size(), 2u);
  ASSERT_EQ(s.info_multiple.at("boot")[0].size(), 2u);  // 'def' continues 'abc'; 'ghi' starts the second
  EXPECT_EQ(s.info_multiple.at("boot")[0][1].value, "def");
  EXPECT_TRUE(s.info_multiple.at("boot")[0][1].text);
  EXPECT_EQ(s.info_multiple.at("boot")[1][0].value, "ghi");
  EXPECT_EQ(s.dropouts_ms.size(), 2u);
}

// pyulog's split: 'P' before the first data message is initial (the last
// wins), after it a change stamped with the newest data timestamp; 'Q' goes
// to the default map of each of its default_types bits.
TEST(UlogReader, SummarySplitsParametersLikePyulog) {
  const UlogSummary s = SummarizeUlog(Bytes(SmallLog()));
  ASSERT_EQ(s.parse.status, UlogParseStatus::kOk) << s.parse.error;
  ASSERT_EQ(s.initial_parameters.size(), 2u);
  EXPECT_EQ(s.initial_parameters.at("PWM_MAIN_MIN").text, "1100.0");
  EXPECT_TRUE(s.initial_parameters.at("PWM_MAIN_MIN").is_float);
  EXPECT_EQ(s.initial_parameters.at("SYS_AUTOSTART").text, "4001");
  EXPECT_FALSE(s.initial_parameters.at("SYS_AUTOSTART").is_float);
  ASSERT_EQ(s.changed_parameters.size(), 1u);
  EXPECT_EQ(s.changed_parameters[0].name, "PWM_MAIN_MIN");
  EXPECT_EQ(s.changed_parameters[0].value.value, 1200.0);
  EXPECT_EQ(s.changed_parameters[0].timestamp_us, 2'500'000u);
  for (const auto& defaults : s.default_parameters) {  // default_types = 3: both
    ASSERT_EQ(defaults.size(), 1u);
    EXPECT_EQ(defaults.at("PWM_MAIN_MIN").text, "1000.0");
  }
}

// The cases of Python's repr(str) that a log can hold; the expected strings
// are what CPython 3 prints for the same text.
TEST(UlogReader, PythonStrReprMatchesPython) {
  EXPECT_EQ(PythonStrRepr("abc"), "'abc'");
  EXPECT_EQ(PythonStrRepr(""), "''");
  EXPECT_EQ(PythonStrRepr("it's"), "\"it's\"");
  EXPECT_EQ(PythonStrRepr("'\""), "'\\'\"'");  // both quotes: single, the single escaped
  EXPECT_EQ(PythonStrRepr("a\nb\tc\rd\\"), "'a\\nb\\tc\\rd\\\\'");
  EXPECT_EQ(PythonStrRepr(std::string("\x01\x1b\x7f", 3)), "'\\x01\\x1b\\x7f'");
  EXPECT_EQ(PythonStrRepr("\xc3\xa9t\xc3\xa9"), "'\xc3\xa9t\xc3\xa9'");  // 'été' stays as it is
  EXPECT_EQ(PythonStrRepr("\xc2\xa0"), "'\\xa0'");                    // no-break space is not printable
  EXPECT_EQ(PythonStrRepr("\xe2\x80\x8b"), "'\\u200b'");             // zero-width space
  EXPECT_EQ(PythonStrRepr("a\xff" "b"), "'a\xef\xbf\xbd" "b'");             // invalid UTF-8 -> U+FFFD
  EXPECT_EQ(PythonStrRepr("\xc0\x80"), "'\xef\xbf\xbd\xef\xbf\xbd'");  // overlong: two bad bytes
}

TEST(UlogReader, PythonFloatReprMatchesPython) {
  EXPECT_EQ(PythonFloatRepr(0.1), "0.1");
  EXPECT_EQ(PythonFloatRepr(1.0), "1.0");
  EXPECT_EQ(PythonFloatRepr(-0.0), "-0.0");
  EXPECT_EQ(PythonFloatRepr(1e-5), "1e-05");
  EXPECT_EQ(PythonFloatRepr(0.0001), "0.0001");
  EXPECT_EQ(PythonFloatRepr(1.5e16), "1.5e+16");
  EXPECT_EQ(PythonFloatRepr(1e15), "1000000000000000.0");
  EXPECT_EQ(PythonFloatRepr(123.456), "123.456");
  EXPECT_EQ(PythonFloatRepr(std::nan("")), "nan");
  EXPECT_EQ(UlogValueToString("bool", std::string(1, '\1')), "True");
}

// Appended data (crash dumps): the message cut at the appended offset is
// dropped and reading continues there.
TEST(UlogReader, FollowsAppendedDataOffsets) {
  UlogWriter w;
  w.Header(0);
  const std::uint64_t flags_at = w.size();
  w.FlagBits(0, 1, 0);
  w.Format("t:uint64_t timestamp;float v;");
  w.Subscribe(0, 1, "t");
  w.Data(1, UlogWriter::Pod(std::uint64_t{10}) + UlogWriter::Pod(1.0f));
  w.Raw(std::string("\x0e\x00\x44\x01\x00\x14\x00", 7));  // a 'D' cut after 4 of its 14 bytes
  const std::uint64_t appended = w.size();
  w.Data(1, UlogWriter::Pod(std::uint64_t{30}) + UlogWriter::Pod(3.0f));
  std::string log = w.bytes();
  std::memcpy(log.data() + flags_at + 3 + 16, &appended, 8);  // patch appended_offsets[0]
  Recorder r;
  const UlogParseResult res = ParseUlog(Bytes(log), r);
  ASSERT_EQ(res.status, UlogParseStatus::kOk) << res.error;
  EXPECT_EQ(res.appended_jumps, 1u);
  ASSERT_EQ(r.samples.size(), 2u);
  EXPECT_EQ(r.samples[1].second[0], 30.0);
  ASSERT_EQ(r.flags.appended_offsets.size(), 1u);
  EXPECT_EQ(r.flags.appended_offsets[0], appended);
}

// All three appended offsets, each after a message the crash cut: pyulog's
// reading (core.py: read up to each offset, dropping a message that crosses
// it, then seek to the offset; after the last, read to the end) keeps the
// six whole samples, and the summary counts exactly those.
TEST(UlogReader, FollowsEveryAppendedOffsetAsPyulog) {
  UlogWriter w;
  w.Header(0);
  const std::uint64_t flags_at = w.size();
  w.FlagBits(0, 1, 0);
  w.Format("t:uint64_t timestamp;float v;");
  w.Subscribe(0, 1, "t");
  const auto data = [&](std::uint64_t t) { w.Data(1, UlogWriter::Pod(t) + UlogWriter::Pod(static_cast<float>(t))); };
  const std::string cut("\x0e\x00\x44\x01\x00\x14\x00", 7);  // a 'D' cut after 4 of its 14 bytes
  std::array<std::uint64_t, 3> offsets{};
  data(10);
  w.Raw(cut);
  offsets[0] = w.size();
  data(20);
  data(30);
  w.Raw(cut);
  offsets[1] = w.size();
  data(40);
  w.Raw(cut);
  offsets[2] = w.size();
  data(50);
  data(60);
  std::string log = w.bytes();
  std::memcpy(log.data() + flags_at + 3 + 16, offsets.data(), 24);  // appended_offsets[0..2]
  Recorder r;
  const UlogParseResult res = ParseUlog(Bytes(log), r);
  ASSERT_EQ(res.status, UlogParseStatus::kOk) << res.error;
  EXPECT_EQ(res.appended_jumps, 3u);
  ASSERT_EQ(r.samples.size(), 6u);
  for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(r.samples[i].second[0], 10.0 * static_cast<double>(i + 1));
  const UlogSummary s = SummarizeUlog(Bytes(log));
  ASSERT_EQ(s.topics.size(), 1u);
  EXPECT_EQ(s.topics[0].data_points, 6u);
  EXPECT_EQ(s.last_timestamp_us, 60u);
  EXPECT_EQ(s.flags.appended_offsets, std::vector<std::uint64_t>(offsets.begin(), offsets.end()));
}

// --- errors ----------------------------------------------------------------------

struct Outcome {
  UlogParseResult result;
  std::string error;
};
Outcome Parse(const std::string& bytes, bool allow_truncated = false) {
  Recorder r;
  UlogParseOptions options;
  options.allow_truncated_end = allow_truncated;
  Outcome o{ParseUlog(Bytes(bytes), r, options), ""};
  o.error = o.result.error;
  return o;
}

// Every cut point of a log: at a message boundary the shorter log is valid;
// anywhere else it is a truncation error naming the offset of the cut
// message, and allow_truncated_end keeps everything before it.
TEST(UlogErrors, EveryCutPointIsATruncationErrorOrAValidShorterLog) {
  UlogWriter w;
  const std::string log = SmallLog(&w);
  std::vector<std::uint64_t> boundaries = w.offsets();
  boundaries.push_back(log.size());
  std::size_t truncations = 0;
  for (std::size_t cut = 0; cut < log.size(); ++cut) {
    const Outcome o = Parse(log.substr(0, cut));
    if (cut < 7) {
      EXPECT_NE(o.error.find("not a ULog file"), std::string::npos) << cut;
      continue;
    }
    if (std::find(boundaries.begin(), boundaries.end(), cut) != boundaries.end()) {
      EXPECT_EQ(o.result.status, UlogParseStatus::kOk) << cut << ": " << o.error;
      continue;
    }
    ++truncations;
    ASSERT_EQ(o.result.status, UlogParseStatus::kError) << cut;
    EXPECT_NE(o.error.find("truncated file"), std::string::npos) << o.error;
    if (cut >= 16) {
      const auto start = *(std::upper_bound(boundaries.begin(), boundaries.end(), cut) - 1);
      EXPECT_EQ(o.result.error_offset, start) << o.error;
      EXPECT_NE(o.error.find("offset " + std::to_string(start)), std::string::npos) << o.error;
    }
    const Outcome tolerant = Parse(log.substr(0, cut), true);
    EXPECT_EQ(tolerant.result.status, UlogParseStatus::kTruncated) << cut;
  }
  EXPECT_GT(truncations, log.size() / 2);
}

// The real log cut at 20 places: always a clean error or a valid prefix, never a crash.
TEST(UlogErrors, RealLogCutAnywhereFailsCleanly) {
  const std::string log = ReadText(kDataDir / "sample_log_small.ulg");
  ASSERT_FALSE(log.empty());
  std::mt19937_64 rng(7);
  for (int i = 0; i < 20; ++i) {
    const std::size_t cut = std::uniform_int_distribution<std::size_t>(16, log.size() - 1)(rng);
    const Outcome o = Parse(log.substr(0, cut));
    if (o.result.status == UlogParseStatus::kOk) continue;  // cut on a boundary
    EXPECT_NE(o.error.find("truncated file"), std::string::npos) << cut << ": " << o.error;
    EXPECT_EQ(Parse(log.substr(0, cut), true).result.status, UlogParseStatus::kTruncated);
  }
}

TEST(UlogErrors, WrongMagicNamesTheExpectedBytes) {
  std::string log = SmallLog();
  log[3] = 'X';
  const Outcome o = Parse(log);
  EXPECT_EQ(o.result.status, UlogParseStatus::kError);
  EXPECT_NE(o.error.find("not a ULog file"), std::string::npos) << o.error;
  EXPECT_NE(o.error.find("55 4c 6f 67 01 12 35"), std::string::npos) << o.error;
  EXPECT_NE(Parse("").error.find("not a ULog file"), std::string::npos);
}

TEST(UlogErrors, MessageLengthPastTheEnd) {
  UlogWriter w;
  std::string log = SmallLog(&w);
  const std::uint64_t last = w.offsets().back();
  const std::uint16_t huge = 60000;
  std::memcpy(log.data() + last, &huge, 2);
  const Outcome o = Parse(log);
  EXPECT_EQ(o.result.status, UlogParseStatus::kError);
  EXPECT_EQ(o.result.error_offset, last);
  EXPECT_NE(o.error.find("'D' message: declares 60000 payload bytes"), std::string::npos) << o.error;
}

std::string WithFormat(std::string_view format, std::string_view topic = "t") {
  UlogWriter w;
  w.Header(0).Format(format).Subscribe(0, 1, topic);
  return w.bytes();
}

TEST(UlogErrors, BadFormatStringsAreClearErrors) {
  struct Case {
    std::string format, topic, expect;
  };
  const std::vector<Case> cases = {
      {"no colon here", "t", "no ':'"},
      {":uint64_t timestamp;", "t", "empty format name"},
      {"t:uint64_t timestamp;floatx;", "t", "is not 'type name'"},
      {"t:uint64_t timestamp;float[abc] x;", "t", "array length 'abc' is not a number"},
      {"t:uint64_t timestamp;float[4294967296] x;", "t", "array length 4294967296 outside [1, 65535]"},
      {"t:uint64_t timestamp;float[0] x;", "t", "outside [1, 65535]"},
      {"t:uint64_t timestamp;float[3 x;", "t", "malformed array type"},
      {"t:uint64_t timestamp;mystery m;", "t", "no format definition ('F' message) named 'mystery'"},
      {"t:uint64_t timestamp;t inner;", "t", "contains itself"},
      {"t:uint64_t timestamp;uint8_t[65535] a;uint8_t[65535] b;", "t", "larger than 65533 bytes"},
      {"t:float x;", "t", "no 'uint64_t timestamp' field"},
      {"t:uint32_t timestamp;", "t", "no 'uint64_t timestamp' field"},
      {"t:uint64_t timestamp;", "other", "named 'other'"},
  };
  for (const Case& c : cases) {
    const Outcome o = Parse(WithFormat(c.format, c.topic));
    EXPECT_EQ(o.result.status, UlogParseStatus::kError) << c.format;
    EXPECT_NE(o.error.find(c.expect), std::string::npos) << c.format << " -> " << o.error;
    EXPECT_EQ(o.error.rfind("offset ", 0), 0u) << o.error;
  }
  // A 4 GB array nested inside arrays is refused before any size is multiplied out.
  UlogWriter w;
  w.Header(0).Format("a:uint8_t[65535] x;").Format("b:a[65535] y;").Format("t:uint64_t timestamp;b[65535] z;");
  w.Subscribe(0, 1, "t");
  EXPECT_NE(Parse(w.bytes()).error.find("larger than 65533 bytes"), std::string::npos);
}

TEST(UlogErrors, CorruptDataSectionMessagesAreClearErrors) {
  auto base = [] {
    auto w = std::make_unique<UlogWriter>();
    w->Header(0).Format("t:uint64_t timestamp;float v;").Subscribe(0, 1, "t");
    return w;
  };
  {
    auto w = base();
    w->Data(2, std::string(12, '\0'));
    const Outcome o = Parse(w->bytes());
    EXPECT_NE(o.error.find("data for msg_id 2, which has no subscription"), std::string::npos) << o.error;
  }
  {
    auto w = base();
    w->Data(1, std::string(11, '\0'));
    const Outcome o = Parse(w->bytes());
    EXPECT_NE(o.error.find("has 11 bytes, its format needs 12"), std::string::npos) << o.error;
  }
  {
    auto w = base();
    w->Unsubscribe(5);
    EXPECT_NE(Parse(w->bytes()).error.find("removes msg_id 5"), std::string::npos);
  }
  {
    auto w = base();
    w->Message('S', "12345678");
    EXPECT_NE(Parse(w->bytes()).error.find("sync magic"), std::string::npos);
  }
  {
    auto w = base();
    w->Message('L', "6abc");
    EXPECT_NE(Parse(w->bytes()).error.find("4 payload bytes, at least 9 expected"), std::string::npos);
  }
  {
    auto w = base();
    w->Message('I', std::string("\x30", 1) + "int32_t x");
    EXPECT_NE(Parse(w->bytes()).error.find("key_len 48 runs past the message"), std::string::npos);
  }
  {
    auto w = base();
    w->Info("int32_t x", "12");
    EXPECT_NE(Parse(w->bytes()).error.find("value of 'x' has 2 bytes, type int32_t needs 4"), std::string::npos);
  }
  {
    UlogWriter w;
    w.Header(0).FlagBits(0, 2);
    EXPECT_NE(Parse(w.bytes()).error.find("unknown incompatible flag"), std::string::npos);
    UlogWriter w2;
    w2.Header(0).FlagBits(0, 0, 0, 1);
    EXPECT_NE(Parse(w2.bytes()).error.find("incompat_flags[1]"), std::string::npos);
    UlogWriter w3;
    w3.Header(0).Format("t:uint64_t timestamp;").FlagBits(0, 0);
    EXPECT_NE(Parse(w3.bytes()).error.find("must be the first message"), std::string::npos);
    UlogWriter w4;
    w4.Header(0).FlagBits(0, 1, 1u << 30);
    EXPECT_NE(Parse(w4.bytes()).error.find("appended_offsets[0]"), std::string::npos);
  }
}

// Arbitrary bytes never crash or read out of bounds (ASan/UBSan run this too).
TEST(UlogErrors, RandomCorruptionNeverCrashes) {
  const std::string log = SmallLog();
  std::mt19937_64 rng(11);
  int errors = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string bad = log;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) {
      bad[16 + rng() % (bad.size() - 16)] = static_cast<char>(rng() & 0xff);
    }
    const Outcome o = Parse(bad);
    if (!o.result.ok()) {
      ++errors;
      EXPECT_EQ(o.error.rfind("offset ", 0), 0u) << o.error;
    }
  }
  EXPECT_GT(errors, 100);
}

// --- streaming -----------------------------------------------------------------

struct CountingVisitor : UlogVisitor {
  std::uint64_t samples = 0;
  double sum = 0;
  const UlogField* field = nullptr;
  bool OnSubscription(const UlogSubscription& s) override {
    field = s.layout->FindField("acc.x");
    return true;
  }
  void OnData(const UlogSample& s) override {
    ++samples;
    sum += s.Value(*field);
  }
};

// Memory does not grow with the file: parsing a log 20x longer makes the same
// number of heap allocations (the file is read through one fixed chunk, no
// per-message allocation). The ~100 MB RSS figure is in the README.
TEST(UlogStreaming, HeapAllocationsDoNotGrowWithTheFile) {
  const auto dir = std::filesystem::temp_directory_path();
  auto write = [&](const std::string& name, int n) {
    const auto path = dir / name;
    std::ofstream out(path, std::ios::binary);
    UlogWriter w(&out);
    Definitions(w);
    w.Subscribe(0, 3, "imu");
    for (int i = 0; i < n; ++i) {
      w.Data(3, ImuData(static_cast<std::uint64_t>(i) * 1000, 0.0f, 1.0f));
      if (i % 100 == 0) w.Logging('6', static_cast<std::uint64_t>(i) * 1000, "tick");
    }
    return path;
  };
  const auto small = write("servobench_ulog_small.ulg", 5'000);
  const auto large = write("servobench_ulog_large.ulg", 100'000);
  auto allocations = [](const std::filesystem::path& p, std::uint64_t* samples) {
    CountingVisitor v;
    const long before = testing::HeapAllocations();
    const UlogParseResult r = ParseUlogFile(p, v);
    const long after = testing::HeapAllocations();
    EXPECT_EQ(r.status, UlogParseStatus::kOk) << r.error;
    *samples = v.samples;
    EXPECT_EQ(v.sum, static_cast<double>(v.samples));
    return after - before;
  };
  std::uint64_t n_small = 0, n_large = 0;
  const long a_small = allocations(small, &n_small);
  const long a_large = allocations(large, &n_large);
  EXPECT_EQ(n_small, 5'000u);
  EXPECT_EQ(n_large, 100'000u);
  EXPECT_GT(std::filesystem::file_size(large), 3'500'000u);
  EXPECT_EQ(a_large, a_small) << "allocations grow with the file";
  std::filesystem::remove(small);
  std::filesystem::remove(large);
}

}  // namespace
}  // namespace servobench::estimation
