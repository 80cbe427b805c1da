// Internal to report/: a struct's JSON fields declared once, as a table of
// (name, member), from which both the writer and the reader work, so a
// metric's name is written in one place.
//
// Conventions of the result contract: a non-finite double is written as null
// and read back as NaN; an empty optional<double> is null; a missing or
// mistyped field reads as the type's zero (NaN for doubles, nullopt,
// false, "") rather than throwing: the reader takes results that came back
// from a server or a store of an older version.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <variant>

#include <nlohmann/json.hpp>

namespace servobench::server::internal {

template <typename S>
struct JsonField {
  const char* name;
  std::variant<double S::*, std::optional<double> S::*, std::int64_t S::*, int S::*, std::uint64_t S::*, bool S::*,
               std::string S::*>
      member;
};

inline nlohmann::json JsonNumber(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

template <typename S>
void WriteJsonFields(const S& s, std::span<const JsonField<S>> fields, nlohmann::json& j) {
  for (const JsonField<S>& f : fields) {
    std::visit(
        [&](auto member) {
          using T = std::remove_cvref_t<decltype(s.*member)>;
          if constexpr (std::is_same_v<T, double>) {
            j[f.name] = JsonNumber(s.*member);
          } else if constexpr (std::is_same_v<T, std::optional<double>>) {
            j[f.name] = (s.*member) ? JsonNumber(*(s.*member)) : nlohmann::json(nullptr);
          } else {
            j[f.name] = s.*member;
          }
        },
        f.member);
  }
}

template <typename S>
void ReadJsonFields(const nlohmann::json& j, std::span<const JsonField<S>> fields, S& s) {
  for (const JsonField<S>& f : fields) {
    const auto it = j.find(f.name);
    const bool present = it != j.end();
    std::visit(
        [&](auto member) {
          using T = std::remove_cvref_t<decltype(s.*member)>;
          if constexpr (std::is_same_v<T, double>) {
            s.*member = present && it->is_number() ? it->template get<double>() : std::numeric_limits<double>::quiet_NaN();
          } else if constexpr (std::is_same_v<T, std::optional<double>>) {
            s.*member = present && it->is_number() ? std::optional<double>(it->template get<double>()) : std::nullopt;
          } else if constexpr (std::is_same_v<T, std::uint64_t>) {
            s.*member = present && it->is_number_unsigned() ? it->template get<std::uint64_t>() : 0;
          } else if constexpr (std::is_same_v<T, bool>) {
            s.*member = present && it->is_boolean() && it->template get<bool>();
          } else if constexpr (std::is_same_v<T, std::string>) {
            s.*member = present && it->is_string() ? it->template get<std::string>() : std::string();
          } else {  // int64_t, int
            s.*member = present && it->is_number_integer() ? static_cast<T>(it->template get<std::int64_t>()) : T{0};
          }
        },
        f.member);
  }
}

}  // namespace servobench::server::internal
