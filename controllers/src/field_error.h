// Internal: the one format of validation messages in controllers/,
// "field: reason, got value" (the field as the user spells it).
#pragma once

#include <sstream>
#include <string>
#include <string_view>

namespace servobench::controllers::internal {

template <typename T>
std::string FieldError(std::string_view field, std::string_view reason, const T& value) {
  std::ostringstream os;
  os << field << ": " << reason << ", got " << value;
  return os.str();
}

}  // namespace servobench::controllers::internal
