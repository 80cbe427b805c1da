// A controller's `params`: a plain key-value tree, free of any file format.
//
// The scenario reader turns a vehicle's `controller.params` (YAML) into a
// Params tree and hands it to the controller type (controller.h), which
// checks it with a ParamReader. Scalars keep their text, so the controller
// decides what is a number, an integer, a flag or a word, and the messages
// for a wrong one are the same for every controller:
//
//   Status ValidateMyParams(const Params& params, MyOptions& out) {
//     ParamReader r(params, {"gain", "depth"});      // unknown keys are errors
//     r.Number("gain", out.gain);                     // absent: `out.gain` unchanged
//     r.Positive("gain", out.gain);
//     r.Text("depth", out.depth, {"current", "desired"});
//     return r.status();                              // the first error, if any
//   }
//
// Errors name the field relative to `params` ("gain: must be > 0, got -1");
// the scenario loader prefixes the YAML path
// ("vehicles[0].controller.params.gain: must be > 0, got -1").
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "servobench/common/result.h"

namespace servobench::controllers {

class Params {
 public:
  enum class Kind { kNull, kScalar, kList, kMap };

  Params() = default;  // null: no params given
  static Params Scalar(std::string text);
  static Params List(std::vector<Params> items);
  static Params Map(std::vector<std::pair<std::string, Params>> entries);  // keys unique, in the given order

  [[nodiscard]] Kind kind() const { return kind_; }
  [[nodiscard]] bool is_null() const { return kind_ == Kind::kNull; }
  [[nodiscard]] const std::string& scalar() const { return scalar_; }                // kScalar
  [[nodiscard]] const std::vector<Params>& items() const { return items_; }          // kList
  [[nodiscard]] const std::vector<std::pair<std::string, Params>>& entries() const { return entries_; }  // kMap
  // The value under `key` of a map, or null when absent (or not a map).
  [[nodiscard]] const Params* Find(std::string_view key) const;

  // "null", "a list", "a map" or the scalar in quotes: for error messages.
  [[nodiscard]] std::string Describe() const;

  friend bool operator==(const Params&, const Params&) = default;

 private:
  Kind kind_ = Kind::kNull;
  std::string scalar_;
  std::vector<Params> items_;
  std::vector<std::pair<std::string, Params>> entries_;
};

// Reads the fields of one Params map. Each reader leaves `out` unchanged
// when the key is absent and returns whether it read a value. The first
// error is kept (status()); after it, every call is a no-op returning false.
class ParamReader {
 public:
  // `params` must be a map (or null: all defaults) whose keys are all in `accepted`.
  ParamReader(const Params& params, std::vector<std::string> accepted, std::string path = {});

  bool Number(std::string_view key, double& out);             // finite
  bool Integer(std::string_view key, int& out);
  bool Bool(std::string_view key, bool& out);                 // true / false
  bool String(std::string_view key, std::string& out);
  // One of `accepted` words.
  bool Text(std::string_view key, std::string& out, std::initializer_list<std::string_view> accepted);
  template <int N>
  bool Vector(std::string_view key, Eigen::Matrix<double, N, 1>& out) {
    std::vector<double> values;
    if (!NumberList(key, N, values)) return false;
    for (int i = 0; i < N; ++i) out[i] = values[static_cast<std::size_t>(i)];
    return true;
  }
  // The nested map under `key`, for a nested ParamReader (null when absent).
  [[nodiscard]] const Params& Child(std::string_view key) const;
  [[nodiscard]] std::string Path(std::string_view key) const;

  // Range checks on values already read (they record an error naming `key`).
  void Positive(std::string_view key, double value);
  void NonNegative(std::string_view key, double value);
  void InRange(std::string_view key, double value, double lo, double hi);
  // A check of the caller's own: records "key: reason" unless `ok`.
  void Require(bool ok, std::string_view key, const std::string& reason);

  [[nodiscard]] bool ok() const { return status_.ok(); }
  [[nodiscard]] const Status& status() const { return status_; }

 private:
  const Params* Get(std::string_view key) const;
  bool NumberList(std::string_view key, int n, std::vector<double>& out);
  void Fail(const std::string& path, const std::string& reason);

  const Params& params_;
  std::string path_;
  Status status_;
};

// The number a scalar's text spells (finite; ".inf", "1e400" and words are
// errors naming `path`). Shared with the readers above.
[[nodiscard]] Result<double> ParseNumberText(const std::string& text, const std::string& path);

}  // namespace servobench::controllers
