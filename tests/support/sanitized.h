// Whether this test binary is built with AddressSanitizer. Tests that repeat
// one check over many random instances run fewer of them there: the same code
// paths at a fraction of the cost, while the Release tree runs the full set.
// GCC defines __SANITIZE_ADDRESS__; clang has the feature test.
#pragma once

namespace servobench::testing {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif
#else
inline constexpr bool kSanitized = false;
#endif

}  // namespace servobench::testing
