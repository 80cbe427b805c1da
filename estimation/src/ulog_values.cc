// ULog values as pyulog (Python) prints them: see ulog.h. The rules are
// Python's own: repr() of a float is the shortest string that reads back to
// the same double, printed positionally for exponents in [-4, 16) and with
// an exponent otherwise; repr() of str and bytes picks the quote that needs
// no escape and escapes the control characters.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <string_view>

#include "servobench/estimation/ulog.h"
#include "ulog_bytes.h"

namespace servobench::estimation {
namespace {

std::string PythonBytesRepr(std::string_view raw) {
  const bool has_single = raw.find('\'') != std::string_view::npos;
  const bool has_double = raw.find('"') != std::string_view::npos;
  const char quote = has_single && !has_double ? '"' : '\'';
  std::string out = "b";
  out += quote;
  char buf[8];
  for (unsigned char c : raw) {
    if (c == static_cast<unsigned char>(quote) || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c == '\t') {
      out += "\\t";
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c < 0x20 || c >= 0x7f) {
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  out += quote;
  return out;
}

// The next code point of `s` at *i (advanced past it), or U+FFFD for a byte
// that does not start a valid UTF-8 sequence (advanced by one byte).
char32_t NextCodePoint(std::string_view s, std::size_t* i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = byte(*i);
  int length = 0;
  char32_t cp = 0;
  if (c < 0x80) {
    length = 1;
    cp = c;
  } else if (c >= 0xc2 && c <= 0xdf) {
    length = 2;
    cp = c & 0x1fu;
  } else if (c >= 0xe0 && c <= 0xef) {
    length = 3;
    cp = c & 0x0fu;
  } else if (c >= 0xf0 && c <= 0xf4) {
    length = 4;
    cp = c & 0x07u;
  }
  if (length == 0 || *i + static_cast<std::size_t>(length) > s.size()) {
    ++*i;
    return 0xfffd;
  }
  for (int k = 1; k < length; ++k) {
    const unsigned char cc = byte(*i + static_cast<std::size_t>(k));
    if ((cc & 0xc0u) != 0x80u) {
      ++*i;
      return 0xfffd;
    }
    cp = (cp << 6) | (cc & 0x3fu);
  }
  const bool overlong = (length == 3 && cp < 0x800) || (length == 4 && cp < 0x10000);
  if (overlong || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) {
    ++*i;
    return 0xfffd;
  }
  *i += static_cast<std::size_t>(length);
  return cp;
}

// Python's str.isprintable() for the code points a log is likely to hold:
// controls, the non-breaking and other non-ASCII spaces, and the format
// characters (soft hyphen, zero-width and direction marks, BOM) are not.
bool IsPrintable(char32_t cp) {
  if (cp < 0x20 || (cp >= 0x7f && cp <= 0xa0) || cp == 0xad) return false;
  if (cp == 0x1680 || (cp >= 0x2000 && cp <= 0x200f) || (cp >= 0x2028 && cp <= 0x202f)) return false;
  if ((cp >= 0x205f && cp <= 0x2064) || cp == 0x3000 || cp == 0xfeff) return false;
  return true;
}

void AppendUtf8(char32_t cp, std::string* out) {
  if (cp < 0x80) {
    *out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    *out += static_cast<char>(0xc0 | (cp >> 6));
    *out += static_cast<char>(0x80 | (cp & 0x3f));
  } else if (cp < 0x10000) {
    *out += static_cast<char>(0xe0 | (cp >> 12));
    *out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    *out += static_cast<char>(0x80 | (cp & 0x3f));
  } else {
    *out += static_cast<char>(0xf0 | (cp >> 18));
    *out += static_cast<char>(0x80 | ((cp >> 12) & 0x3f));
    *out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    *out += static_cast<char>(0x80 | (cp & 0x3f));
  }
}

}  // namespace

std::string PythonStrRepr(std::string_view utf8) {
  const bool has_single = utf8.find('\'') != std::string_view::npos;
  const bool has_double = utf8.find('"') != std::string_view::npos;
  const char quote = has_single && !has_double ? '"' : '\'';
  std::string out(1, quote);
  char buf[16];
  for (std::size_t i = 0; i < utf8.size();) {
    const char32_t cp = NextCodePoint(utf8, &i);
    if (cp == static_cast<char32_t>(quote) || cp == '\\') {
      out += '\\';
      out += static_cast<char>(cp);
    } else if (cp == '\t') {
      out += "\\t";
    } else if (cp == '\n') {
      out += "\\n";
    } else if (cp == '\r') {
      out += "\\r";
    } else if (IsPrintable(cp)) {
      AppendUtf8(cp, &out);
    } else {
      std::snprintf(buf, sizeof buf, cp < 0x100 ? "\\x%02x" : "\\u%04x", static_cast<unsigned>(cp));
      out += buf;
    }
  }
  out += quote;
  return out;
}

std::optional<UlogParamValue> UlogParameterValue(std::string_view type, std::string_view raw) {
  if (raw.size() != 4 || (type != "int32_t" && type != "float")) return std::nullopt;
  const auto* p = reinterpret_cast<const std::uint8_t*>(raw.data());
  UlogParamValue v;
  v.is_float = type == "float";
  v.value = v.is_float ? static_cast<double>(Load<float>(p)) : static_cast<double>(Load<std::int32_t>(p));
  v.text = UlogValueToString(type, raw);
  return v;
}

std::string PythonFloatRepr(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buf[64];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::scientific);
  std::string s(buf, ptr);
  std::string sign;
  if (s[0] == '-') {
    sign = "-";
    s.erase(0, 1);
  }
  const std::size_t e = s.find('e');
  std::string digits = s.substr(0, e);
  digits.erase(std::remove(digits.begin(), digits.end(), '.'), digits.end());
  const int exponent = std::stoi(s.substr(e + 1));
  std::string out;
  if (exponent >= -4 && exponent < 16) {
    if (exponent >= 0) {
      const std::size_t int_digits = static_cast<std::size_t>(exponent) + 1;
      if (digits.size() <= int_digits) {
        out = digits + std::string(int_digits - digits.size(), '0') + ".0";
      } else {
        out = digits.substr(0, int_digits) + "." + digits.substr(int_digits);
      }
    } else {
      out = "0." + std::string(static_cast<std::size_t>(-exponent - 1), '0') + digits;
    }
  } else {
    out = digits.substr(0, 1);
    if (digits.size() > 1) out += "." + digits.substr(1);
    char exp_buf[16];
    std::snprintf(exp_buf, sizeof exp_buf, "e%c%02d", exponent < 0 ? '-' : '+', std::abs(exponent));
    out += exp_buf;
  }
  return sign + out;
}

std::optional<double> UlogScalarValue(std::string_view type, std::string_view raw) {
  auto prim = ParseUlogPrimitive(type);
  if (!prim || *prim == UlogType::kChar || raw.size() != static_cast<std::size_t>(UlogTypeSize(*prim))) {
    return std::nullopt;
  }
  UlogField field{"", *prim, 0, 1};
  UlogSample sample;
  sample.data = std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
  return sample.Value(field);
}

std::string UlogValueToString(std::string_view type, std::string_view raw) {
  if (type.rfind("char[", 0) == 0) return std::string(raw);
  auto prim = ParseUlogPrimitive(type);
  if (!prim || raw.size() != static_cast<std::size_t>(UlogTypeSize(*prim))) return PythonBytesRepr(raw);
  const auto* p = reinterpret_cast<const std::uint8_t*>(raw.data());
  switch (*prim) {
    case UlogType::kInt8: return std::to_string(Load<std::int8_t>(p));
    case UlogType::kUInt8: return std::to_string(Load<std::uint8_t>(p));
    case UlogType::kInt16: return std::to_string(Load<std::int16_t>(p));
    case UlogType::kUInt16: return std::to_string(Load<std::uint16_t>(p));
    case UlogType::kInt32: return std::to_string(Load<std::int32_t>(p));
    case UlogType::kUInt32: return std::to_string(Load<std::uint32_t>(p));
    case UlogType::kInt64: return std::to_string(Load<std::int64_t>(p));
    case UlogType::kUInt64: return std::to_string(Load<std::uint64_t>(p));
    case UlogType::kFloat: return PythonFloatRepr(static_cast<double>(Load<float>(p)));
    case UlogType::kDouble: return PythonFloatRepr(Load<double>(p));
    case UlogType::kBool: return Load<std::uint8_t>(p) != 0 ? "True" : "False";
    case UlogType::kChar: return PythonBytesRepr(raw);
    case UlogType::kNested: break;
  }
  return PythonBytesRepr(raw);
}

}  // namespace servobench::estimation
