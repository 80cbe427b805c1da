// The one error idiom of servobench: a function that can fail on bad input
// returns Result<T>, which holds either the value or an Error (a message for
// a person, naming the field and the accepted range, plus an optional code
// for a program). No `bool f(..., std::string* error)` out-parameters.
//
//   Result<std::shared_ptr<const MpcQp>> qp = MpcQp::Create(model, params, options);
//   if (!qp) return qp.error();
//   qp.value()->Solve(...);    // value() (or *qp) is the shared_ptr; operator-> reaches
//                              // members of the value itself (a struct result)
//
// Status is Result<void>: success, or an Error. Hot per-tick code does not
// use this (it cannot fail on input the factories accepted); it asserts in
// debug builds instead.
//
// Header-only, C++20, no dependency: every library of servobench may use it
// (target servobench::common).
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace servobench {

struct Error {
  std::string message;  // "path.to.field: must be > 0, got -1"
  int code = 0;         // 0, or a value of the failing function's own enum (documented there)

  Error() = default;
  explicit Error(std::string m, int c = 0) : message(std::move(m)), code(c) {}
  template <typename Enum>
    requires std::is_enum_v<Enum>
  Error(std::string m, Enum c) : message(std::move(m)), code(static_cast<int>(c)) {}

  // The code as the failing function's enum.
  template <typename Enum>
  [[nodiscard]] Enum code_as() const {
    return static_cast<Enum>(code);
  }
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: implicit on purpose
  Result(Error error) : state_(std::in_place_index<1>, std::move(error)) {}  // NOLINT

  [[nodiscard]] bool ok() const { return state_.index() == 0; }
  explicit operator bool() const { return ok(); }

  // Precondition: ok().
  [[nodiscard]] T& value() & {
    assert(ok());
    return std::get<0>(state_);
  }
  [[nodiscard]] const T& value() const& {
    assert(ok());
    return std::get<0>(state_);
  }
  [[nodiscard]] T&& value() && {
    assert(ok());
    return std::get<0>(std::move(state_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  // Precondition: !ok().
  [[nodiscard]] const Error& error() const {
    assert(!ok());
    return std::get<1>(state_);
  }

 private:
  std::variant<T, Error> state_;
};

template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;                                          // success
  Result(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit on purpose

  [[nodiscard]] bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  // Precondition: !ok().
  [[nodiscard]] const Error& error() const {
    assert(!ok_);
    return error_;
  }

 private:
  Error error_;
  bool ok_ = true;
};

using Status = Result<void>;

}  // namespace servobench
