#include "fuzz_checks.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <variant>

#include "servobench/server/scenario/montecarlo.h"
#include "servobench/server/lockstep/lockstep.h"
#include "servobench/server/protocol/protocol.h"
#include "servobench/server/scenario/scenario.h"
#include "servobench/estimation/flight_log.h"
#include <span>

#include "servobench/estimation/ulog.h"
#include "servobench/estimation/ulog_export.h"
#include "test_paths.h"

namespace servobench::fuzz {
namespace {

namespace protocol = server::protocol;

std::string Clip(std::string_view text, std::size_t max = 160) {
  std::string out(text.substr(0, max));
  if (text.size() > max) out += "...";
  return out;
}

// Doubles and Eigen vectors equal bit for bit (NaN equals NaN).
bool SameBits(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) || std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}
template <typename M>
bool SameBits(const M& a, const M& b) {
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (!SameBits(a.data()[i], b.data()[i])) return false;
  return true;
}

// ------------------------------------------------------------- protocol

// The line as a lockstep event a client reads (a hostile server): the
// readers never throw, and an accepted controller_start written back and
// read again is written the same (the encoding is exact).
CheckResult CheckLockstepEvent(std::string_view line) {
  auto reply = protocol::ParseReply(line);
  const auto* event = std::get_if<nlohmann::json>(&reply);
  if (event == nullptr) return std::nullopt;
  const std::string type = event->value("type", "");
  if (type == "observe") {
    server::lockstep::ObserveReader reader;
    const Status read = reader.Read(*event);
    if (!read && read.error().message.empty()) return "ObserveReader: rejected without a message";
    return std::nullopt;
  }
  if (type != "controller_start") return std::nullopt;
  const Result<server::lockstep::ControllerStart> start = server::lockstep::ReadControllerStart(*event);
  if (!start) {
    if (start.error().message.empty()) return "ReadControllerStart: rejected without a message";
    return std::nullopt;
  }
  const auto write = [](const server::lockstep::ControllerStart& s) {
    std::vector<server::lockstep::StartVehicle> vehicles;
    for (const auto& v : s.vehicles) vehicles.push_back({v.index, v.name, v.level, &v.setup});
    std::string out;
    server::lockstep::EventWriter(nullptr, s.job_id).ControllerStart(out, s.trial, s.variant, vehicles);
    return out;
  };
  const std::string first = write(*start);
  const auto again = protocol::ParseReply(std::string_view(first).substr(0, first.size() - 1));
  if (!std::holds_alternative<nlohmann::json>(again)) return "a written controller_start does not parse: " + Clip(first);
  const Result<server::lockstep::ControllerStart> reread =
      server::lockstep::ReadControllerStart(std::get<nlohmann::json>(again));
  if (!reread) return "a written controller_start does not read back: " + reread.error().message;
  if (write(*reread) != first) return "controller_start changes in a round trip: " + Clip(first);
  return std::nullopt;
}

// The fast paths (lockstep.h) accept only what the general readers accept,
// with the same values bit for bit.
CheckResult CheckLockstepFastPaths(std::string_view line) {
  protocol::Request fast;
  if (server::lockstep::ReadCommandLine(line, fast)) {
    auto parsed = protocol::ParseRequest(line);
    const auto* general = std::get_if<protocol::Request>(&parsed);
    if (general == nullptr)
      return "ReadCommandLine accepts a line ParseRequest refuses: " + std::get<protocol::RequestError>(parsed).message;
    if (protocol::ToJson(*general) != protocol::ToJson(fast)) return "ReadCommandLine reads another command: " + Clip(line);
    const auto& a = std::get<protocol::CommandRequest>(fast.body).commands;
    const auto& b = std::get<protocol::CommandRequest>(general->body).commands;
    for (std::size_t i = 0; i < a.size(); ++i)
      for (std::size_t k = 0; k < 4; ++k)
        if (!SameBits(a[i][k], b[i][k])) return "ReadCommandLine reads another number: " + Clip(line);
  }
  server::lockstep::ObserveReader fast_reader;
  if (fast_reader.ReadLine(line)) {
    auto reply = protocol::ParseReply(line);
    const auto* event = std::get_if<nlohmann::json>(&reply);
    if (event == nullptr) return "ObserveReader::ReadLine accepts a line ParseReply refuses: " + Clip(line);
    server::lockstep::ObserveReader general;
    const Status read = general.Read(*event);
    if (!read) return "ObserveReader::ReadLine accepts an observe Read refuses: " + read.error().message;
    if (fast_reader.size() != general.size() || fast_reader.tick() != general.tick() ||
        fast_reader.trial() != general.trial() || !SameBits(fast_reader.time_s(), general.time_s()))
      return "ObserveReader::ReadLine reads another tick: " + Clip(line);
    for (std::size_t i = 0; i < general.size(); ++i) {
      const controllers::Observation& x = fast_reader.observation(i);
      const controllers::Observation& y = general.observation(i);
      bool same = fast_reader.index(i) == general.index(i) && x.features.size() == y.features.size() &&
                  x.desired.size() == y.desired.size() && x.segment == y.segment && x.goal_changed == y.goal_changed &&
                  SameBits(x.goal_yaw_rad, y.goal_yaw_rad) && SameBits(x.p_W_m, y.p_W_m) &&
                  SameBits(x.v_W_mps, y.v_W_mps) && SameBits(x.q_WB.coeffs(), y.q_WB.coeffs()) &&
                  SameBits(x.rpy_rad, y.rpy_rad) && SameBits(x.omega_B_radps, y.omega_B_radps) &&
                  SameBits(x.specific_force_B_mps2, y.specific_force_B_mps2) &&
                  SameBits(x.last_command.value, y.last_command.value);
      for (std::size_t k = 0; same && k < x.features.size(); ++k)
        same = SameBits(x.features[k].pixel_px, y.features[k].pixel_px) &&
               SameBits(x.features[k].normalized, y.features[k].normalized) &&
               SameBits(x.features[k].depth_m, y.features[k].depth_m) && x.features[k].valid == y.features[k].valid;
      for (std::size_t k = 0; same && k < x.desired.size(); ++k)
        same = SameBits(x.desired[k].s, y.desired[k].s) && SameBits(x.desired[k].depth_m, y.desired[k].depth_m);
      if (!same) return "ObserveReader::ReadLine reads another vehicle " + std::to_string(i) + ": " + Clip(line);
    }
  }
  return std::nullopt;
}

CheckResult CheckRequestLine(std::string_view line) {
  if (auto r = CheckLockstepEvent(line)) return r;
  if (auto r = CheckLockstepFastPaths(line)) return r;
  auto parsed = protocol::ParseRequest(line);
  if (const auto* request = std::get_if<protocol::Request>(&parsed)) {
    const nlohmann::json wire = protocol::ToJson(*request);
    std::string again = protocol::Serialize(wire);
    if (again.empty() || again.back() != '\n' || std::count(again.begin(), again.end(), '\n') != 1)
      return "Serialize(ToJson(request)) is not exactly one line: " + Clip(again);
    again.pop_back();
    auto reparsed = protocol::ParseRequest(again);
    if (const auto* e = std::get_if<protocol::RequestError>(&reparsed))
      return "an accepted request does not parse back: " + std::string(protocol::ToString(e->code)) + ": " +
             e->message + " (line " + Clip(again) + ")";
    if (protocol::ToJson(std::get<protocol::Request>(reparsed)) != wire)
      return "an accepted request changes in a round trip: " + Clip(again);
    return std::nullopt;
  }
  const auto& error = std::get<protocol::RequestError>(parsed);
  if (error.message.empty()) return "an error without a message, code " + std::string(protocol::ToString(error.code));
  if (!error.id.is_null() && !error.id.is_string() && !error.id.is_number_integer())
    return "an error echoes an id that is neither null, a string nor an integer: " + error.id.dump();
  // The reply the server would send must be one valid line a client reads back.
  std::string reply = protocol::Serialize(protocol::Error(error));
  if (reply.empty() || reply.back() != '\n' || std::count(reply.begin(), reply.end(), '\n') != 1)
    return "the error reply is not exactly one line: " + Clip(reply);
  reply.pop_back();
  auto back = protocol::ParseReply(reply);
  if (const auto* e = std::get_if<protocol::RequestError>(&back))
    return "the error reply does not parse as a reply: " + e->message + " (" + Clip(reply) + ")";
  const nlohmann::json& j = std::get<nlohmann::json>(back);
  if (!j.contains("code") || !j["code"].is_string() ||
      protocol::ErrorCodeFromString(j["code"].get<std::string>()) != error.code)
    return "the error code does not survive the reply: " + Clip(reply);
  return std::nullopt;
}

// Feeds `stream` to a LineFramer in chunks whose sizes come from `sizes`
// and compares with the documented framing done the simple way.
CheckResult CheckFramer(std::string_view stream, std::size_t max_line_bytes, std::string_view sizes) {
  // Reference: complete lines in order, one trailing '\r' dropped; a complete
  // line longer than the limit, or an unfinished one longer than limit + 1
  // (it may still end in "\r\n"), ends the stream with kTooLong.
  std::vector<std::string> expected;
  bool expect_too_long = false;
  std::size_t start = 0;
  while (true) {
    const std::size_t nl = stream.find('\n', start);
    if (nl == std::string_view::npos) {
      expect_too_long = stream.size() - start > max_line_bytes + 1;
      break;
    }
    std::string_view line = stream.substr(start, nl - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.size() > max_line_bytes) {
      expect_too_long = true;
      break;
    }
    expected.emplace_back(line);
    start = nl + 1;
  }

  protocol::LineFramer framer(max_line_bytes);
  std::vector<std::string> got;
  bool too_long = false;
  std::size_t pos = 0, k = 0;
  std::string line;
  auto drain = [&] {
    while (!too_long) {
      const auto next = framer.Pop(&line);
      if (next == protocol::LineFramer::Next::kLine) {
        got.push_back(line);
      } else {
        too_long = next == protocol::LineFramer::Next::kTooLong;
        return;
      }
    }
  };
  while (pos < stream.size() && !too_long) {
    const std::size_t chunk =
        sizes.empty() ? stream.size() : 1 + static_cast<unsigned char>(sizes[k++ % sizes.size()]) % 32;
    framer.Append(stream.substr(pos, chunk));
    pos += std::min(chunk, stream.size() - pos);
    if (framer.buffered() > stream.size())
      return "LineFramer buffers more than it was given: " + std::to_string(framer.buffered());
    drain();
  }
  drain();
  if (got.size() > expected.size() || !std::equal(got.begin(), got.end(), expected.begin()))
    return "LineFramer yields lines that the plain split does not (limit " + std::to_string(max_line_bytes) + ")";
  if (too_long != expect_too_long || (!too_long && got.size() != expected.size()))
    return "LineFramer: " + std::to_string(got.size()) + " lines and kTooLong " + (too_long ? "yes" : "no") +
           ", expected " + std::to_string(expected.size()) + " lines and kTooLong " +
           (expect_too_long ? "yes" : "no") + " (limit " + std::to_string(max_line_bytes) + ")";
  return std::nullopt;
}

// ------------------------------------------------------------- scenario

std::filesystem::path ScenarioBaseDir() { return servobench::testing::SourceDir() / "scenarios"; }

CheckResult CheckLoadedScenario(const server::ScenarioLoad& load, std::string_view what) {
  const std::string prefix(what);
  if (!load.scenario) {
    if (load.error.empty()) return prefix + ": rejected without an error message";
    return std::nullopt;
  }
  if (!load.error.empty()) return prefix + ": accepted and an error at once: " + load.error;
  const server::Scenario& s = *load.scenario;
  if (s.targets.empty()) return prefix + ": accepted with no target";
  if (s.vehicles.empty()) return prefix + ": accepted with no vehicle";
  for (const auto& v : s.vehicles) {
    if (v.mission.empty()) return prefix + ": vehicle '" + v.name + "' has no mission";
    if (v.target_index < 0 || static_cast<std::size_t>(v.target_index) >= s.targets.size())
      return prefix + ": vehicle '" + v.name + "' has target index " + std::to_string(v.target_index);
    for (const auto& seg : v.mission)
      if (!(std::isfinite(seg.duration_s) && seg.duration_s > 0.0))
        return prefix + ": segment '" + seg.name + "' has duration " + std::to_string(seg.duration_s);
    if (!v.initial.p_W_m.allFinite() || !v.initial.q_WB.coeffs().allFinite())
      return prefix + ": vehicle '" + v.name + "' has a non-finite initial pose";
  }
  const double duration = s.DurationS();
  if (!(std::isfinite(duration) && duration > 0.0)) return prefix + ": duration " + std::to_string(duration);
  return std::nullopt;
}

// ------------------------------------------------------------ flight log

bool SameColumns(const estimation::FlightLogColumns& a, const estimation::FlightLogColumns& b) {
  return a.position == b.position && a.velocity == b.velocity && a.wrench_cmd == b.wrench_cmd &&
         a.rotor_cmd == b.rotor_cmd && a.motor_u == b.motor_u && a.rotor_thrust == b.rotor_thrust;
}

}  // namespace

CheckResult CheckProtocol(std::string_view input) {
  // The whole input as one request line (what ParseRequest sees after framing).
  if (auto r = CheckRequestLine(input)) return r;
  // The input as a byte stream: every line through the parser, and the framer
  // against the reference with a limit and chunk sizes taken from the input.
  if (input.size() >= 2) {
    const std::size_t limit = 1 + static_cast<unsigned char>(input[0]) % 64;
    const std::string_view sizes = input.substr(1, std::min<std::size_t>(8, input.size() - 1));
    if (auto r = CheckFramer(input, limit, sizes)) return r;
  }
  std::size_t start = 0;
  for (int lines = 0; lines < 64 && start < input.size(); ++lines) {
    const std::size_t nl = input.find('\n', start);
    const std::string_view line = input.substr(start, nl == std::string_view::npos ? std::string_view::npos : nl - start);
    if (line.size() != input.size())
      if (auto r = CheckRequestLine(line)) return r;
    if (nl == std::string_view::npos) break;
    start = nl + 1;
  }
  return std::nullopt;
}

CheckResult CheckScenario(std::string_view input) {
  const std::string text(input);
  const std::filesystem::path base = ScenarioBaseDir();
  if (auto r = CheckLoadedScenario(server::ParseScenario(text, base), "ParseScenario")) return r;

  const server::MonteCarloLoad mc = server::ParseMonteCarlo(text, base);
  if (!mc.spec) {
    if (mc.error.empty()) return "ParseMonteCarlo: rejected without an error message";
    return std::nullopt;
  }
  if (!mc.has_montecarlo) return std::nullopt;
  // ParseMonteCarlo validated trial 0 of every variant: each must load.
  const int variants = std::min(mc.spec->VariantCount(), 8);
  for (int v = 0; v < variants; ++v) {
    const Result<server::TrialScenario> trial = server::ExpandTrial(*mc.spec, mc.base_yaml, 0, v);
    if (!trial) {
      return "ParseMonteCarlo accepted variant " + std::to_string(v) + " but it does not expand: " +
             trial.error().message;
    }
    const server::ScenarioLoad load = server::ParseScenario(trial->yaml, base);
    if (!load.scenario)
      return "ParseMonteCarlo accepted variant " + std::to_string(v) + " but its trial 0 does not load: " + load.error;
    if (auto r = CheckLoadedScenario(load, "ExpandTrial(0, " + std::to_string(v) + ")")) return r;
  }
  return std::nullopt;
}

CheckResult CheckFlightLog(std::string_view input) {
  const estimation::FlightLogRead read = estimation::ParseFlightLogCsv(input, "fuzz.csv");
  if (!read.log) {
    if (read.error.empty()) return "ParseFlightLogCsv: rejected without an error message";
    return std::nullopt;
  }
  const estimation::FlightLog& log = *read.log;
  for (std::size_t i = 0; i < log.samples.size(); ++i) {
    const auto& s = log.samples[i];
    if (!std::isfinite(s.t_s)) return "sample " + std::to_string(i) + ": non-finite t_s";
    if (i > 0 && !(s.t_s > log.samples[i - 1].t_s)) return "sample " + std::to_string(i) + ": t_s not increasing";
    if (!s.q_WB.coeffs().allFinite() || std::abs(s.q_WB.norm() - 1.0) > 1e-9)
      return "sample " + std::to_string(i) + ": quaternion not normalised, |q| = " + std::to_string(s.q_WB.norm());
    if (!s.omega_B_radps.allFinite() || !s.specific_force_B_mps2.allFinite())
      return "sample " + std::to_string(i) + ": a required value is not finite";
  }
  const std::string text = estimation::FormatFlightLogCsv(log);
  const estimation::FlightLogRead again = estimation::ParseFlightLogCsv(text, "round trip");
  if (!again.log) return "a log read and written does not read back: " + again.error;
  const estimation::FlightLog& b = *again.log;
  if (!SameColumns(log.columns, b.columns)) return "the column groups change in a round trip";
  if (b.samples.size() != log.samples.size()) return "the sample count changes in a round trip";
  for (std::size_t i = 0; i < b.samples.size(); ++i) {
    const auto& x = log.samples[i];
    const auto& y = b.samples[i];
    const bool same = SameBits(x.t_s, y.t_s) && SameBits(x.q_WB.coeffs(), y.q_WB.coeffs()) &&
                      SameBits(x.omega_B_radps, y.omega_B_radps) &&
                      SameBits(x.specific_force_B_mps2, y.specific_force_B_mps2) &&
                      (!log.columns.position || SameBits(x.p_W_m, y.p_W_m)) &&
                      (!log.columns.velocity || SameBits(x.v_W_mps, y.v_W_mps)) &&
                      (!log.columns.wrench_cmd || (SameBits(x.thrust_cmd_n, y.thrust_cmd_n) &&
                                                   SameBits(x.tau_cmd_nm, y.tau_cmd_nm))) &&
                      (!log.columns.rotor_cmd || SameBits(x.rotor_cmd_n, y.rotor_cmd_n)) &&
                      (!log.columns.motor_u || SameBits(x.motor_u, y.motor_u)) &&
                      (!log.columns.rotor_thrust || SameBits(x.rotor_thrust_n, y.rotor_thrust_n));
    if (!same) return "sample " + std::to_string(i) + " changes in a write/read round trip";
  }
  return std::nullopt;
}

namespace {

// Subscribes to everything and reads every element of every field of every
// sample, so that each byte the reader hands out is touched (ASan sees any
// span that points outside the input).
class ReadEverything : public estimation::UlogVisitor {
 public:
  bool OnSubscription(const estimation::UlogSubscription& subscription) override {
    if (!subscription.layout) violation = "a subscription without a layout: " + subscription.name;
    return true;
  }
  void OnData(const estimation::UlogSample& sample) override {
    ++samples;
    if (sample.subscription == nullptr || !sample.subscription->layout) {
      violation = "a sample without its subscription";
      return;
    }
    const estimation::UlogTopicLayout& layout = *sample.subscription->layout;
    if (sample.data.size() < layout.min_size_bytes || sample.data.size() > layout.size_bytes)
      violation = "sample of " + std::to_string(sample.data.size()) + " bytes for a layout of [" +
                  std::to_string(layout.min_size_bytes) + ", " + std::to_string(layout.size_bytes) + "]";
    for (const auto& field : layout.fields)
      for (std::uint32_t e = 0; e < field.count && e < 64; ++e) checksum += sample.Value(field, e) != 0.0;
  }
  void OnInfo(const estimation::UlogInfo& info) override {
    checksum += estimation::UlogValueToString(info.type, info.value).size();
  }
  void OnParameter(const estimation::UlogParameter& parameter) override {
    checksum += estimation::UlogValueToString(parameter.type, parameter.value).size();
  }
  std::uint64_t samples = 0;
  std::uint64_t checksum = 0;
  std::optional<std::string> violation;
};

CheckResult CheckUlogResult(const estimation::UlogParseResult& r, std::size_t size, const std::string& what) {
  if (r.bytes != size) return what + ": bytes " + std::to_string(r.bytes) + " for an input of " + std::to_string(size);
  if (r.status != estimation::UlogParseStatus::kOk && r.error.empty()) return what + ": not ok without an error";
  if (r.status != estimation::UlogParseStatus::kOk && r.error_offset > size)
    return what + ": error offset " + std::to_string(r.error_offset) + " past the end (" + std::to_string(size) + ")";
  return std::nullopt;
}

}  // namespace

CheckResult CheckUlog(std::string_view input) {
  const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(input.data()), input.size());
  ReadEverything visitor;
  const estimation::UlogParseResult strict = estimation::ParseUlog(bytes, visitor);
  if (visitor.violation) return visitor.violation;
  if (auto r = CheckUlogResult(strict, input.size(), "ParseUlog")) return r;
  if (strict.status == estimation::UlogParseStatus::kTruncated)
    return "ParseUlog reports kTruncated without allow_truncated_end";
  if (strict.ok() && visitor.samples != strict.data_messages)
    return "every data message was subscribed, yet " + std::to_string(visitor.samples) + " samples for " +
           std::to_string(strict.data_messages) + " data messages";

  // A log that reads cleanly, cut anywhere after its header, reads as
  // kOk or kTruncated with allow_truncated_end (what a power loss leaves).
  estimation::UlogParseOptions tolerant;
  tolerant.allow_truncated_end = true;
  if (strict.ok() && input.size() > 16) {
    const std::size_t cut = 16 + (input.size() * 7919u + static_cast<unsigned char>(input.back())) % (input.size() - 16);
    ReadEverything v2;
    const estimation::UlogParseResult r2 = estimation::ParseUlog(bytes.first(cut), v2, tolerant);
    if (v2.violation) return v2.violation;
    if (auto r = CheckUlogResult(r2, cut, "ParseUlog(cut)")) return r;
    if (!r2.ok())
      return "a clean log cut at byte " + std::to_string(cut) + " is an error with allow_truncated_end: " + r2.error;
  }

  const estimation::UlogSummary summary = estimation::SummarizeUlog(bytes, tolerant);
  if (auto r = CheckUlogResult(summary.parse, input.size(), "SummarizeUlog")) return r;
  const Result<estimation::FlightLog> log =
      estimation::ExportUlog(bytes, estimation::UlogExportMapping{}, nullptr, tolerant);
  if (!log && log.error().message.empty()) return "ExportUlog failed without an error";
  // What the exporter produces, identification reads: it must be a valid log.
  if (log && !log->samples.empty()) {
    const estimation::FlightLogRead back = estimation::ParseFlightLogCsv(estimation::FormatFlightLogCsv(*log), "export");
    if (!back.log) return "ExportUlog wrote a flight log its reader rejects: " + back.error;
  }
  return std::nullopt;
}

std::vector<Target> Targets() {
  std::vector<Target> targets = {{"protocol", &CheckProtocol}, {"scenario", &CheckScenario}};
  targets.push_back({"flight_log", &CheckFlightLog});
  targets.push_back({"ulog", &CheckUlog});
  return targets;
}

int RunOrAbort(CheckResult (*check)(std::string_view), const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  if (const CheckResult violation = check(input)) {
    std::fprintf(stderr, "fuzz property violated: %s\n", violation->c_str());
    std::abort();
  }
  return 0;
}

}  // namespace servobench::fuzz
