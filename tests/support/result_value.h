// Test helper for servobench::Result (controllers/common/.../result.h).
#pragma once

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

}  // namespace servobench::testing
