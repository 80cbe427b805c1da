// The one YAML field reader of scenario/: the scenario, the Monte Carlo
// sections and model files are all read through it, so the same mistake gets
// the same message everywhere (`.inf` and `1e400` are "must be finite", a
// list of the wrong length says how long it was, an unknown key lists the
// accepted ones).
//
// Every reader knows the YAML path of the node it reads
// ("vehicles[1].body.mass_kg") and throws ParseError with "path: reason";
// the loaders catch it at their boundary and return it as their error.
// Internal to scenario/ (yaml-cpp stays private to this target).
#pragma once

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "servobench/common/result.h"

#include "schema_blocks.h"

namespace servobench::server::yaml {

constexpr double kDegToRad = std::numbers::pi / 180.0;

struct ParseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] inline void Fail(const std::string& path, const std::string& reason) {
  throw ParseError(path.empty() ? reason : path + ": " + reason);
}

template <typename T>
std::string Str(const T& value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

inline std::string Join(const std::vector<std::string>& names, std::size_t max_names = 0) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (max_names > 0 && i == max_names) {
      out += ", ... (" + std::to_string(names.size() - max_names) + " more)";
      break;
    }
    if (i > 0) out += ", ";
    out += names[i];
  }
  return out;
}

inline std::string Describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Map: return "a map";
    case YAML::NodeType::Scalar: return "'" + node.Scalar() + "'";
    case YAML::NodeType::Undefined: break;
  }
  return "nothing";
}

inline std::string Child(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}
inline std::string Index(const std::string& path, std::size_t i) { return path + "[" + std::to_string(i) + "]"; }

// ---------------------------------------------------------------- scalars

inline double ReadNumber(const YAML::Node& node, const std::string& path) {
  if (!node.IsScalar()) Fail(path, "expected a number, got " + Describe(node));
  const std::string& text = node.Scalar();
  double value = 0.0;
  // yaml-cpp's conversion also understands .inf / .nan; reject text that is
  // not a number at all (e.g. 'abc', '1.5kg').
  if (!YAML::convert<double>::decode(node, value)) {
    // yaml-cpp refuses a number beyond double range (1e400) like a word; tell them apart.
    char* end = nullptr;
    errno = 0;
    const double parsed = std::strtod(text.c_str(), &end);
    if (!text.empty() && end == text.c_str() + text.size() && errno == ERANGE && std::abs(parsed) > 1.0)
      Fail(path, "must be finite, got " + text + " (beyond the range of a double, about 1.8e308)");
    Fail(path, "expected a number, got '" + text + "'");
  }
  if (!std::isfinite(value)) Fail(path, "must be finite, got " + text);
  return value;
}

inline std::int64_t ReadInteger(const YAML::Node& node, const std::string& path) {
  if (!node.IsScalar()) Fail(path, "expected an integer, got " + Describe(node));
  const std::string& text = node.Scalar();
  std::int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec == std::errc::result_out_of_range && ptr == text.data() + text.size())
    Fail(path, "must be an integer in [" + Str(std::numeric_limits<std::int64_t>::min()) + ", " +
                   Str(std::numeric_limits<std::int64_t>::max()) + "], got " + text);
  if (ec != std::errc() || ptr != text.data() + text.size()) Fail(path, "expected an integer, got '" + text + "'");
  return value;
}

inline bool ReadBool(const YAML::Node& node, const std::string& path) {
  if (!node.IsScalar()) Fail(path, "expected true or false, got " + Describe(node));
  bool value = false;
  if (!YAML::convert<bool>::decode(node, value)) Fail(path, "expected true or false, got '" + node.Scalar() + "'");
  return value;
}

inline std::string ReadString(const YAML::Node& node, const std::string& path) {
  if (!node.IsScalar()) Fail(path, "expected a string, got " + Describe(node));
  return node.Scalar();
}

template <typename Enum>
Enum ReadEnum(const YAML::Node& node, const std::string& path,
              const std::vector<std::pair<std::string, Enum>>& values) {
  const std::string text = ReadString(node, path);
  std::vector<std::string> names;
  for (const auto& [name, value] : values) {
    if (name == text) return value;
    names.push_back(name);
  }
  Fail(path, "unknown value '" + text + "'; accepted: " + Join(names));
}

template <int N>
Eigen::Matrix<double, N, 1> ReadVector(const YAML::Node& node, const std::string& path) {
  if (!node.IsSequence()) Fail(path, "expected a list of " + std::to_string(N) + " numbers, got " + Describe(node));
  if (node.size() != static_cast<std::size_t>(N)) {
    Fail(path, "expected a list of " + std::to_string(N) + " numbers, got " + std::to_string(node.size()) +
                   (node.size() == 1 ? " element" : " elements"));
  }
  Eigen::Matrix<double, N, 1> out;
  for (int i = 0; i < N; ++i) out[i] = ReadNumber(node[i], Index(path, static_cast<std::size_t>(i)));
  return out;
}

// ---------------------------------------------------------------- maps

// A map node read against its block of the schema (schema.h). Construction
// checks the type, duplicate keys and unknown keys (the block's keys are the
// accepted ones), so a typo never falls back to a default. Asking for a key
// the block does not declare is a programming error (std::logic_error); a
// field with bounds or values is checked against them as it is read.
class MapReader {
 public:
  MapReader(const YAML::Node& node, std::string path, const schema::Block& block)
      : node_(node), path_(std::move(path)), block_(&block) {
    const std::vector<std::string> accepted = block.Keys();
    if (node_.IsNull()) return;  // `key:` with nothing, or `{}`: all defaults
    if (!node_.IsMap()) Fail(path_, "expected a map, got " + Describe(node_));
    std::set<std::string> seen;
    for (const auto& kv : node_) {
      if (!kv.first.IsScalar()) Fail(path_, "keys must be strings, got " + Describe(kv.first));
      const std::string key = kv.first.Scalar();
      if (!seen.insert(key).second) Fail(Child(path_, key), "duplicate key");
      if (std::find(accepted.begin(), accepted.end(), key) == accepted.end())
        Fail(Child(path_, key), "unknown key; accepted: " + Join(accepted));
    }
  }
  // The block of a node that may be absent (reads as all defaults).
  MapReader(const std::optional<YAML::Node>& node, std::string path, const schema::Block& block)
      : MapReader(node ? *node : YAML::Node(YAML::NodeType::Null), std::move(path), block) {}

  [[nodiscard]] bool Has(std::string_view key) const {
    (void)Declared(key);
    return node_.IsMap() && node_[std::string(key)].IsDefined();
  }
  [[nodiscard]] YAML::Node Get(std::string_view key) const { return node_[std::string(key)]; }
  // The value under `key`, or nullopt when absent.
  [[nodiscard]] std::optional<YAML::Node> Find(std::string_view key) const {
    if (!Has(key)) return std::nullopt;
    return Get(key);
  }
  [[nodiscard]] YAML::Node Require(std::string_view key) const {
    if (!Has(key)) Fail(Child(path_, key), "missing required field");
    return Get(key);
  }
  [[nodiscard]] std::string Path(std::string_view key) const { return Child(path_, key); }
  [[nodiscard]] const std::string& path() const { return path_; }

  // A required number, checked against the field's bounds.
  [[nodiscard]] double RequiredNumber(std::string_view key) const {
    const double value = ReadNumber(Require(key), Path(key));
    CheckBounds(key, Path(key), value);
    return value;
  }

  // Optional readers: leave `out` unchanged when the key is absent.
  bool Number(std::string_view key, double& out) const {
    if (!Has(key)) return false;
    out = ReadNumber(Get(key), Path(key));
    CheckBounds(key, Path(key), out);
    return true;
  }
  // Degrees in the YAML (bounds in degrees), radians in `out`.
  bool Degrees(std::string_view key, double& out_rad) const {
    double deg = 0.0;
    if (!Number(key, deg)) return false;
    out_rad = deg * kDegToRad;
    return true;
  }
  bool Integer(std::string_view key, int& out) const {
    if (!Has(key)) return false;
    const std::int64_t v = ReadInteger(Get(key), Path(key));
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
      Fail(Path(key), "must be an integer in [" + Str(std::numeric_limits<int>::min()) + ", " +
                          Str(std::numeric_limits<int>::max()) + "], got " + Str(v));
    CheckBounds(key, Path(key), static_cast<double>(v));
    out = static_cast<int>(v);
    return true;
  }
  bool Bool(std::string_view key, bool& out) const {
    if (!Has(key)) return false;
    out = ReadBool(Get(key), Path(key));
    return true;
  }
  bool String(std::string_view key, std::string& out) const {
    if (!Has(key)) return false;
    out = ReadString(Get(key), Path(key));
    return true;
  }
  // Each element checked against the field's bounds.
  template <int N, typename Vec>
  bool Vector(std::string_view key, Vec& out) const {
    if (!Has(key)) return false;
    const Eigen::Matrix<double, N, 1> v = ReadVector<N>(Get(key), Path(key));
    for (int i = 0; i < N; ++i) CheckBounds(key, Index(Path(key), static_cast<std::size_t>(i)), v[i]);
    out = v;
    return true;
  }
  // `values` maps the field's declared names (in their order) to the enum.
  template <typename Enum>
  bool EnumValue(std::string_view key, Enum& out, const std::vector<std::pair<std::string, Enum>>& values) const {
    const schema::Field& field = Declared(key);
    const bool same = field.values.size() == values.size() &&
                      std::equal(values.begin(), values.end(), field.values.begin(),
                                 [](const auto& pair, std::string_view name) { return pair.first == name; });
    if (!same) throw std::logic_error("schema: the values of " + std::string(block_->name) + "." + std::string(key) +
                                      " differ from its reader's");
    if (!Has(key)) return false;
    out = ReadEnum(Get(key), Path(key), values);
    return true;
  }

 private:
  const schema::Field& Declared(std::string_view key) const {
    const schema::Field* field = block_->Find(key);
    if (field == nullptr)
      throw std::logic_error("schema: key '" + std::string(key) + "' is not declared in block " +
                             std::string(block_->name));
    return *field;
  }
  void CheckBounds(std::string_view key, const std::string& path, double value) const {
    const schema::Field& field = Declared(key);
    if (!field.bounds || field.bounds->Contains(value)) return;
    const bool two_sided = std::isfinite(field.bounds->lo) && std::isfinite(field.bounds->hi);
    Fail(path, std::string("must be ") + (two_sided ? "in " : "") + field.bounds->Text() + ", got " + Str(value));
  }

  YAML::Node node_;
  std::string path_;
  const schema::Block* block_;
};

// Range checks for fields that exist only in the YAML (the structs' own
// fields are checked by their Validate()).
inline void RequirePositive(const std::string& path, double value) {
  if (!(value > 0.0)) Fail(path, "must be > 0, got " + Str(value));
}
inline void RequireNonNegative(const std::string& path, double value) {
  if (!(value >= 0.0)) Fail(path, "must be >= 0, got " + Str(value));
}
inline void RequireInRange(const std::string& path, double value, double lo, double hi) {
  if (!(value >= lo && value <= hi)) Fail(path, "must be in [" + Str(lo) + ", " + Str(hi) + "], got " + Str(value));
}
// ------------------------------------------------- Validate() translation

// Maps a struct's field name to the YAML spelling. `from` matches the field
// exactly or as a prefix ending at '.', '[' (or `from` itself ending in '.').
struct Rename {
  std::string_view from;
  std::string_view to;
  std::string_view note = {};  // appended, e.g. when the struct's unit differs from the YAML's
};

// msg is "field: reason, got value" (optionally starting with `strip`, e.g. "mpc.").
inline std::string Translate(const std::string& msg, std::string_view strip, const std::string& yaml_prefix,
                      std::initializer_list<Rename> renames = {}) {
  const std::size_t colon = msg.find(": ");
  std::string field = colon == std::string::npos ? std::string() : msg.substr(0, colon);
  std::string rest = colon == std::string::npos ? msg : msg.substr(colon + 2);
  if (!strip.empty() && field.starts_with(strip)) field.erase(0, strip.size());
  std::string note;
  for (const Rename& r : renames) {
    if (!field.starts_with(r.from)) continue;
    const bool boundary = field.size() == r.from.size() || r.from.back() == '.' || field[r.from.size()] == '.' ||
                          field[r.from.size()] == '[';
    if (!boundary) continue;
    field = std::string(r.to) + field.substr(r.from.size());
    note = r.note;
    break;
  }
  if (!field.empty() && field.front() == '.') field.erase(0, 1);
  std::string path = yaml_prefix;
  if (!field.empty()) path = path.empty() ? field : path + "." + field;
  return path + ": " + rest + note;
}

inline void Check(const Status& status, std::string_view strip, const std::string& yaml_prefix,
           std::initializer_list<Rename> renames = {}) {
  if (!status) throw ParseError(Translate(status.error().message, strip, yaml_prefix, renames));
}

// Unsigned 64-bit integer (seeds): the full range of std::uint64_t.
inline std::uint64_t ReadUnsigned(const YAML::Node& node, const std::string& path) {
  const std::string text = node.IsScalar() ? node.Scalar() : std::string();
  std::uint64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (!node.IsScalar() || text.empty() || ec != std::errc() || ptr != text.data() + text.size())
    Fail(path, "expected an integer in [0, 2^64 - 1], got " + Describe(node));
  return value;
}

// The value of a finite numeric scalar, else nullopt (for checks that must
// not throw: "is this a number?").
inline std::optional<double> AsNumber(const YAML::Node& node) {
  if (!node.IsScalar()) return std::nullopt;
  double value = 0.0;
  if (!YAML::convert<double>::decode(node, value) || !std::isfinite(value)) return std::nullopt;
  return value;
}

// Shortest text that reads back to exactly the same double (no "-0").
inline std::string NumberText(double value) {
  if (value == 0.0) value = 0.0;
  std::array<char, 64> buf{};
  const auto [ptr, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), value);
  return std::string(buf.data(), ptr);
}

}  // namespace servobench::server::yaml
