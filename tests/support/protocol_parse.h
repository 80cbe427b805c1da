// Shared by the protocol tests (tests/server/protocol*_test.cc): a request
// line that must parse, or must fail with a typed error.
#pragma once

#include <string_view>
#include <variant>

#include <gtest/gtest.h>

#include "servobench/server/protocol/protocol.h"

namespace servobench::server::protocol::protocol_testing {

inline Request MustParse(std::string_view line) {
  auto r = ParseRequest(line);
  if (auto* e = std::get_if<RequestError>(&r)) {
    ADD_FAILURE() << "unexpected error for " << line << ": " << ToString(e->code) << ": " << e->message;
    return {};
  }
  return std::get<Request>(std::move(r));
}

inline RequestError MustFail(std::string_view line) {
  auto r = ParseRequest(line);
  if (std::holds_alternative<Request>(r)) {
    ADD_FAILURE() << "unexpected success for " << line.substr(0, 200);
    return {};
  }
  return std::get<RequestError>(std::move(r));
}

}  // namespace servobench::server::protocol::protocol_testing
