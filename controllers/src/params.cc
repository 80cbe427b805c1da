#include "servobench/controllers/params.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <sstream>

namespace servobench::controllers {
namespace {

std::string Str(double value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) out += (i > 0 ? ", " : "") + names[i];
  return out;
}

std::string ChildPath(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}

bool IsYamlSpecialFloat(const std::string& text) {
  static const std::set<std::string> kSpecial = {".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF", "-.inf",
                                                 "-.Inf", "-.INF", ".nan", ".NaN", ".NAN", "inf", "-inf",
                                                 "nan", "infinity", "-infinity"};
  return kSpecial.contains(text);
}

}  // namespace

Params Params::Scalar(std::string text) {
  Params p;
  p.kind_ = Kind::kScalar;
  p.scalar_ = std::move(text);
  return p;
}

Params Params::List(std::vector<Params> items) {
  Params p;
  p.kind_ = Kind::kList;
  p.items_ = std::move(items);
  return p;
}

Params Params::Map(std::vector<std::pair<std::string, Params>> entries) {
  Params p;
  p.kind_ = Kind::kMap;
  p.entries_ = std::move(entries);
  return p;
}

const Params* Params::Find(std::string_view key) const {
  for (const auto& [k, v] : entries_) {
    if (k == key) return &v;
  }
  return nullptr;
}

std::string Params::Describe() const {
  switch (kind_) {
    case Kind::kNull: return "null";
    case Kind::kList: return "a list";
    case Kind::kMap: return "a map";
    case Kind::kScalar: break;
  }
  return "'" + scalar_ + "'";
}

Result<double> ParseNumberText(const std::string& text, const std::string& path) {
  const std::string prefix = path.empty() ? std::string() : path + ": ";
  if (IsYamlSpecialFloat(text)) return Error(prefix + "must be finite, got " + text);
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || std::isspace(static_cast<unsigned char>(text.front())))
    return Error(prefix + "expected a number, got '" + text + "'");
  if (errno == ERANGE && std::abs(value) > 1.0)
    return Error(prefix + "must be finite, got " + text + " (beyond the range of a double, about 1.8e308)");
  if (!std::isfinite(value)) return Error(prefix + "must be finite, got " + text);
  return value;
}

ParamReader::ParamReader(const Params& params, std::vector<std::string> accepted, std::string path)
    : params_(params), path_(std::move(path)) {
  if (params_.is_null()) return;
  if (params_.kind() != Params::Kind::kMap) {
    Fail(path_, "expected a map, got " + params_.Describe());
    return;
  }
  std::set<std::string> seen;
  for (const auto& [key, value] : params_.entries()) {
    if (!seen.insert(key).second) {
      Fail(ChildPath(path_, key), "duplicate key");
      return;
    }
    if (std::find(accepted.begin(), accepted.end(), key) == accepted.end()) {
      Fail(ChildPath(path_, key), "unknown key; accepted: " + JoinNames(accepted));
      return;
    }
  }
}

void ParamReader::Fail(const std::string& path, const std::string& reason) {
  if (!status_.ok()) return;
  status_ = Error(path.empty() ? reason : path + ": " + reason);
}

const Params* ParamReader::Get(std::string_view key) const {
  if (!status_.ok() || params_.kind() != Params::Kind::kMap) return nullptr;
  const Params* p = params_.Find(key);
  return p != nullptr && !p->is_null() ? p : nullptr;
}

std::string ParamReader::Path(std::string_view key) const { return ChildPath(path_, key); }

const Params& ParamReader::Child(std::string_view key) const {
  static const Params kNull;
  const Params* p = Get(key);
  return p != nullptr ? *p : kNull;
}

bool ParamReader::Number(std::string_view key, double& out) {
  const Params* p = Get(key);
  if (p == nullptr) return false;
  if (p->kind() != Params::Kind::kScalar) {
    Fail(Path(key), "expected a number, got " + p->Describe());
    return false;
  }
  Result<double> value = ParseNumberText(p->scalar(), Path(key));
  if (!value) {
    status_ = value.error();
    return false;
  }
  out = *value;
  return true;
}

bool ParamReader::Integer(std::string_view key, int& out) {
  const Params* p = Get(key);
  if (p == nullptr) return false;
  const std::string& text = p->scalar();
  int value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (p->kind() != Params::Kind::kScalar || ec != std::errc() || ptr != text.data() + text.size()) {
    if (ec == std::errc::result_out_of_range) {
      Fail(Path(key), "must be an integer in [" + std::to_string(std::numeric_limits<int>::min()) + ", " +
                          std::to_string(std::numeric_limits<int>::max()) + "], got " + text);
    } else {
      Fail(Path(key), "expected an integer, got " + p->Describe());
    }
    return false;
  }
  out = value;
  return true;
}

bool ParamReader::Bool(std::string_view key, bool& out) {
  const Params* p = Get(key);
  if (p == nullptr) return false;
  const std::string& text = p->scalar();
  if (p->kind() == Params::Kind::kScalar && (text == "true" || text == "false")) {
    out = text == "true";
    return true;
  }
  Fail(Path(key), "expected true or false, got " + p->Describe());
  return false;
}

bool ParamReader::String(std::string_view key, std::string& out) {
  const Params* p = Get(key);
  if (p == nullptr) return false;
  if (p->kind() != Params::Kind::kScalar) {
    Fail(Path(key), "expected a string, got " + p->Describe());
    return false;
  }
  out = p->scalar();
  return true;
}

bool ParamReader::Text(std::string_view key, std::string& out, std::initializer_list<std::string_view> accepted) {
  std::string text;
  if (!String(key, text)) return false;
  std::vector<std::string> names;
  for (const std::string_view a : accepted) {
    if (a == text) {
      out = text;
      return true;
    }
    names.emplace_back(a);
  }
  Fail(Path(key), "unknown value '" + text + "'; accepted: " + JoinNames(names));
  return false;
}

bool ParamReader::NumberList(std::string_view key, int n, std::vector<double>& out) {
  const Params* p = Get(key);
  if (p == nullptr) return false;
  const std::string expected = "expected a list of " + std::to_string(n) + " numbers, got ";
  if (p->kind() != Params::Kind::kList) {
    Fail(Path(key), expected + p->Describe());
    return false;
  }
  if (p->items().size() != static_cast<std::size_t>(n)) {
    const std::size_t size = p->items().size();
    Fail(Path(key), expected + std::to_string(size) + (size == 1 ? " element" : " elements"));
    return false;
  }
  out.clear();
  for (std::size_t i = 0; i < p->items().size(); ++i) {
    const Params& item = p->items()[i];
    const std::string item_path = Path(key) + "[" + std::to_string(i) + "]";
    if (item.kind() != Params::Kind::kScalar) {
      Fail(item_path, "expected a number, got " + item.Describe());
      return false;
    }
    Result<double> value = ParseNumberText(item.scalar(), item_path);
    if (!value) {
      status_ = value.error();
      return false;
    }
    out.push_back(*value);
  }
  return true;
}

void ParamReader::Positive(std::string_view key, double value) {
  if (!(value > 0.0)) Fail(Path(key), "must be > 0, got " + Str(value));
}

void ParamReader::NonNegative(std::string_view key, double value) {
  if (!(value >= 0.0)) Fail(Path(key), "must be >= 0, got " + Str(value));
}

void ParamReader::InRange(std::string_view key, double value, double lo, double hi) {
  if (!(value >= lo && value <= hi)) Fail(Path(key), "must be in [" + Str(lo) + ", " + Str(hi) + "], got " + Str(value));
}

void ParamReader::Require(bool ok, std::string_view key, const std::string& reason) {
  if (!ok) Fail(Path(key), reason);
}

}  // namespace servobench::controllers
