// Replays the fuzz corpora that are committed: every file under
// tests/fuzz/seeds/<target>/ (a small hand-picked seed set) and
// tests/fuzz/regressions/<target>/ (inputs that once crashed, hung or broke
// a property, kept by tests/fuzz/run.sh) goes through the same checks as the
// libFuzzer targets (fuzz_checks.h). This runs in the normal GCC build, so a
// fixed parser bug stays fixed without clang or a fuzzing session.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "files.h"
#include "fuzz_checks.h"
#include "http_checks.h"
#include "test_paths.h"

namespace servobench::fuzz {
namespace {

namespace fs = std::filesystem;
using servobench::testing::ReadText;

const fs::path kFuzzDir = servobench::testing::SourceDir() / "tests" / "fuzz";

std::vector<fs::path> FilesUnder(const fs::path& dir) {
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (entry.is_regular_file() && entry.path().filename() != "README.md") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

int ReplayDir(const Target& target, const fs::path& dir) {
  int count = 0;
  for (const fs::path& file : FilesUnder(dir)) {
    SCOPED_TRACE(file.string());
    const CheckResult violation = target.check(ReadText(file));
    EXPECT_FALSE(violation.has_value()) << file << ": " << violation.value_or("");
    ++count;
  }
  return count;
}

// The parsers' targets and the HTTP one (built apart in the fuzz tree).
std::vector<Target> AllTargets() {
  std::vector<Target> targets = Targets();
  targets.push_back(Target{"http", &CheckHttp});
  return targets;
}

class Replay : public ::testing::TestWithParam<Target> {};

TEST_P(Replay, SeedsPassEveryProperty) {
  // The seeds are the starting corpus: a property that fails on one of them
  // is a parser bug reachable from a shipped input.
  const int count = ReplayDir(GetParam(), kFuzzDir / "seeds" / GetParam().name);
  EXPECT_GT(count, 0) << "no seeds for " << GetParam().name << " under " << kFuzzDir / "seeds";
}

TEST_P(Replay, RegressionsPassEveryProperty) {
  // Inputs that once crashed or broke a property, or hostile inputs a parser
  // must refuse cleanly: each must now give a result or an error, and never
  // abort. An empty corpus would make this test pass while checking nothing.
  const int count = ReplayDir(GetParam(), kFuzzDir / "regressions" / GetParam().name);
  EXPECT_GT(count, 0) << "no regression inputs for " << GetParam().name << " under " << kFuzzDir / "regressions";
}

INSTANTIATE_TEST_SUITE_P(Fuzz, Replay, ::testing::ValuesIn(AllTargets()),
                         [](const ::testing::TestParamInfo<Target>& param_info) { return std::string(param_info.param.name); });

TEST(ReplayCorpus, EveryFolderNamesATarget) {
  // A folder with a misspelt target name would silently never run.
  const std::vector<std::string> names = {"protocol", "scenario", "flight_log", "ulog", "http"};
  for (const char* kind : {"seeds", "regressions"}) {
    const fs::path dir = kFuzzDir / kind;
    if (!fs::is_directory(dir)) continue;
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (!entry.is_directory()) continue;
      EXPECT_NE(std::find(names.begin(), names.end(), entry.path().filename().string()), names.end())
          << entry.path() << " is not a fuzz target";
    }
  }
}

}  // namespace
}  // namespace servobench::fuzz
