// Test helper for servobench::Result (controllers/common/.../result.h).
#pragma once

#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "servobench/common/result.h"

namespace servobench::testing {

// The value of a Result the test expects to hold one. On an Error the test
// fails (non-fatally) with the Error's message and gets T{}, e.g. a null
// pointer for the factories, which the test's ASSERT_TRUE then stops at.
template <typename T>
T ValueOrFail(Result<T> result) {
  EXPECT_TRUE(result.ok()) << result.error().message;
  if (!result) return T{};
  return std::move(result).value();
}

// For EXPECT_TRUE(IsOk(status)): on an Error gtest prints its message.
inline ::testing::AssertionResult IsOk(const Status& status) {
  if (status) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << status.error().message;
}

// The message of a Status the test expects to fail, or `if_ok` when it
// succeeded, so that EXPECT_EQ against the expected message shows either.
inline std::string ErrorText(const Status& status, const std::string& if_ok) {
  return status ? if_ok : status.error().message;
}
template <typename T>
std::string ErrorText(const Result<T>& result, const std::string& if_ok) {
  return result ? if_ok : result.error().message;
}

}  // namespace servobench::testing
