// Result<T> and Status (controllers/common/include/servobench/common/result.h):
// the one error idiom. A value or an error, never both; the error's code
// round-trips through the caller's enum; move-only values work.
#include "servobench/common/result.h"

#include <memory>
#include <string>

#include <gtest/gtest.h>

namespace servobench {
namespace {

enum class Why { kBadInput = 1, kIllConditioned = 2 };

Result<std::unique_ptr<int>> MakePositive(int x) {
  if (x <= 0) return Error("x: must be > 0, got " + std::to_string(x), Why::kBadInput);
  return std::make_unique<int>(x);
}

Status Check(bool fine) {
  if (!fine) return Error("check: failed");
  return {};
}

TEST(Result, HoldsTheValueOrTheError) {
  Result<std::unique_ptr<int>> good = MakePositive(3);
  ASSERT_TRUE(good.ok());
  EXPECT_EQ(**good, 3);
  std::unique_ptr<int> taken = std::move(good).value();
  EXPECT_EQ(*taken, 3);

  const Result<std::unique_ptr<int>> bad = MakePositive(-1);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "x: must be > 0, got -1");
  EXPECT_EQ(bad.error().code_as<Why>(), Why::kBadInput);
}

TEST(Result, StatusIsSuccessOrAnError) {
  EXPECT_TRUE(Check(true).ok());
  const Status s = Check(false);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().message, "check: failed");
  EXPECT_EQ(s.error().code, 0);
}

}  // namespace
}  // namespace servobench
