// libFuzzer entry point: the bytes of one HTTP connection to the dashboard
// (server/http). The properties checked are in http_checks.h; run with
// tests/fuzz/run.sh SECONDS http.
// (RunOrAbort's body: this executable does not link fuzz_checks.cc, whose
// parsers come here from the plain service libraries instead.)
#include <cstdio>
#include <cstdlib>

#include "http_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto violation =
      servobench::fuzz::CheckHttp(std::string_view(reinterpret_cast<const char*>(data), size));
  if (violation) {
    std::fprintf(stderr, "property violated: %s\n", violation->c_str());
    std::abort();
  }
  return 0;
}
