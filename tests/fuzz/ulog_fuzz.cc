// libFuzzer entry point: PX4 ULog bytes (ParseUlog, SummarizeUlog, ExportUlog).
// The properties checked are in fuzz_checks.h; run with tests/fuzz/run.sh.
#include "fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return servobench::fuzz::RunOrAbort(&servobench::fuzz::CheckUlog, data, size);
}
