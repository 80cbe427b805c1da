// libFuzzer entry point: scenario YAML text (ParseScenario, ParseMonteCarlo).
// The properties checked are in fuzz_checks.h; run with tests/fuzz/run.sh.
#include "fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return servobench::fuzz::RunOrAbort(&servobench::fuzz::CheckScenario, data, size);
}
