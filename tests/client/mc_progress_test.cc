// `servobench mc` progress (client/mc_command.h): it counts what it says,
// runs of trials x variants, not "trials" for every run (issue: 200 "trials"
// printed for 40 trials x 5 variants).
#include <string>

#include <gtest/gtest.h>

#include "servobench/client/mc_command.h"

namespace {

std::string Printed(int variants, int done, int total, int successes) {
  const auto print = servobench::client::McProgressPrinter(variants);
  testing::internal::CaptureStderr();
  print(done, total, successes);
  return testing::internal::GetCapturedStderr();
}

TEST(McProgress, CountsRunsOfTrialsTimesVariants) {
  const std::string five = Printed(5, 100, 200, 90);  // stderr is not a terminal here: one line per 10%
  EXPECT_NE(five.find("100 / 200 runs (40 trials x 5 variants), 90 succeeded"), std::string::npos) << five;
  const std::string one = Printed(1, 20, 40, 20);
  EXPECT_NE(one.find("20 / 40 trials, 20 succeeded"), std::string::npos) << one;
}

}  // namespace
