// The fuzz targets' bodies, shared by the libFuzzer executables
// (tests/fuzz/*_fuzz.cc, clang, -DSERVOBENCH_FUZZ=ON) and by the GCC replay
// test (tests/fuzz/replay_test.cc), which runs every committed seed and every
// crash input kept under tests/fuzz/regressions/ through exactly the same code.
//
// Each check feeds one input to one parser and then tests properties that
// must hold for any input, beyond "does not crash":
//   protocol    ParseRequest never throws; an accepted request survives
//               ToJson -> Serialize -> ParseRequest unchanged; an error has a
//               non-empty message and its reply line parses back with the same
//               code; LineFramer, fed the same bytes in input-chosen chunks,
//               yields exactly the lines of a plain split on '\n' (one '\r'
//               dropped), and kTooLong exactly when a line passes the limit.
//   scenario    ParseScenario / ParseMonteCarlo give a scenario or a non-empty
//               error; an accepted scenario is self-consistent (>= 1 target,
//               >= 1 vehicle, each with a mission, target indices in range,
//               finite positive duration); an accepted Monte Carlo scenario
//               expands trial 0 of every variant into a scenario that loads.
//   flight_log  ParseFlightLogCsv gives a log or a non-empty error; an
//               accepted log has strictly increasing finite times and unit
//               quaternions, and FormatFlightLogCsv -> ParseFlightLogCsv gives
//               it back bit for bit (flight_log.h promises round trips).
//   ulog        ParseUlog never reads outside the input (every field of every
//               sample is read through UlogSample::Value), reports its size and
//               an error offset inside it, delivers every data message to a
//               visitor that subscribes to all; a log that reads cleanly, cut
//               anywhere after its header, is kOk or kTruncated (never an
//               error) with allow_truncated_end; SummarizeUlog and ExportUlog
//               never fail silently, and an exported flight log is one the
//               CSV reader accepts.
//
// A check returns nullopt when every property holds, else what broke. The
// fuzzers turn a violation into a crash (so libFuzzer keeps the input); the
// replay test reports it as a test failure.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace servobench::fuzz {

using CheckResult = std::optional<std::string>;

CheckResult CheckProtocol(std::string_view input);
CheckResult CheckScenario(std::string_view input);
CheckResult CheckFlightLog(std::string_view input);
CheckResult CheckUlog(std::string_view input);

struct Target {
  std::string_view name;  // the corpus / seeds / regressions folder name
  CheckResult (*check)(std::string_view);
};
// Every target built into this binary, by name.
std::vector<Target> Targets();

// For the libFuzzer entry points: runs the check, prints a violation and aborts.
int RunOrAbort(CheckResult (*check)(std::string_view), const std::uint8_t* data, std::size_t size);

}  // namespace servobench::fuzz
