// PX4 ULog reader: see ulog.h.
#include "servobench/estimation/ulog.h"

#include "servobench/common/result.h"
#include "ulog_bytes.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <unordered_map>
#include <utility>

namespace servobench::estimation {

static_assert(std::endian::native == std::endian::little, "the ULog reader assumes a little-endian host");

namespace {

constexpr std::array<std::uint8_t, 7> kMagic = {0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35};
constexpr std::array<std::uint8_t, 8> kSyncMagic = {0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12};
constexpr std::size_t kHeaderBytes = 16;
constexpr std::size_t kMessageHeaderBytes = 3;
constexpr std::size_t kFlagBitsBytes = 8 + 8 + 3 * 8;
// The largest topic a 'D' message can carry: a uint16 payload minus the msg_id.
constexpr std::uint32_t kMaxTopicBytes = 65535 - 2;
constexpr std::uint32_t kMaxArraySize = 65535;
constexpr std::size_t kFileChunkBytes = 1u << 20;

std::string Hex(std::span<const std::uint8_t> bytes) {
  std::string out;
  char buf[4];
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%02x", i == 0 ? "" : " ", bytes[i]);
    out += buf;
  }
  return out;
}

std::string TypeChar(std::uint8_t type) {
  if (type >= 0x20 && type < 0x7f) {
    std::string s = "'";
    s += static_cast<char>(type);
    s += "'";
    return s;
  }
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%02x", type);
  return buf;
}

// --- input sources -----------------------------------------------------------

class Source {
 public:
  virtual ~Source() = default;
  [[nodiscard]] virtual std::uint64_t size() const = 0;
  // Bytes [pos, pos + n), fewer only at the end of the input; valid until
  // the next call. An I/O error is an error.
  virtual Result<std::span<const std::uint8_t>> Read(std::uint64_t pos, std::size_t n) = 0;
};

class SpanSource final : public Source {
 public:
  explicit SpanSource(std::span<const std::uint8_t> bytes) : bytes_(bytes) {}
  [[nodiscard]] std::uint64_t size() const override { return bytes_.size(); }
  Result<std::span<const std::uint8_t>> Read(std::uint64_t pos, std::size_t n) override {
    if (pos >= bytes_.size()) return std::span<const std::uint8_t>();
    return bytes_.subspan(static_cast<std::size_t>(pos), std::min<std::uint64_t>(n, bytes_.size() - pos));
  }

 private:
  std::span<const std::uint8_t> bytes_;
};

// A window of kFileChunkBytes over the file, moved forward as the parser
// reads: memory is one chunk whatever the file size.
class FileSource final : public Source {
 public:
  FileSource(std::FILE* file, std::uint64_t size) : file_(file), size_(size), buffer_(kFileChunkBytes) {}
  [[nodiscard]] std::uint64_t size() const override { return size_; }
  Result<std::span<const std::uint8_t>> Read(std::uint64_t pos, std::size_t n) override {
    if (pos >= size_) return std::span<const std::uint8_t>();
    const std::uint64_t want = std::min<std::uint64_t>(n, size_ - pos);
    if (pos < window_start_ || pos + want > window_start_ + window_size_) {
      if (fseeko(file_, static_cast<off_t>(pos), SEEK_SET) != 0) {
        return Error("cannot seek to offset " + std::to_string(pos));
      }
      window_start_ = pos;
      window_size_ = std::fread(buffer_.data(), 1, buffer_.size(), file_);
      if (window_size_ < std::min<std::uint64_t>(buffer_.size(), size_ - pos)) {
        window_size_ = 0;
        return Error("read error at offset " + std::to_string(pos) + " (the file changed or the device failed)");
      }
    }
    return std::span<const std::uint8_t>(buffer_.data() + (pos - window_start_), static_cast<std::size_t>(want));
  }

 private:
  std::FILE* file_;
  std::uint64_t size_;
  std::vector<std::uint8_t> buffer_;
  std::uint64_t window_start_ = 0;
  std::size_t window_size_ = 0;
};

// --- formats -----------------------------------------------------------------

// Parses "name:type field;type[n] field;..." (the trailing ';' optional).
Status ParseFormat(std::string_view text, UlogFormat* out) {
  const std::size_t colon = text.find(':');
  if (colon == std::string_view::npos) return Error("no ':' between the format name and its fields");
  out->name = std::string(text.substr(0, colon));
  if (out->name.empty()) return Error("empty format name before ':'");
  std::string_view rest = text.substr(colon + 1);
  while (!rest.empty()) {
    const std::size_t semi = rest.find(';');
    std::string_view item = rest.substr(0, semi);
    rest = semi == std::string_view::npos ? std::string_view{} : rest.substr(semi + 1);
    if (item.empty()) continue;
    const std::size_t space = item.find(' ');
    if (space == std::string_view::npos || space == 0 || space + 1 >= item.size()) {
      return Error("field '" + std::string(item) + "' of format '" + out->name + "' is not 'type name'");
    }
    UlogFormatField field;
    std::string_view type = item.substr(0, space);
    field.name = std::string(item.substr(space + 1));
    const std::size_t bracket = type.find('[');
    if (bracket != std::string_view::npos) {
      if (type.back() != ']' || bracket == 0) {
        return Error("field '" + field.name + "' of format '" + out->name + "': malformed array type '" +
                     std::string(type) + "' (expected type[n])");
      }
      std::string_view digits = type.substr(bracket + 1, type.size() - bracket - 2);
      std::uint64_t n = 0;
      auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), n);
      if (digits.empty() || ec != std::errc() || ptr != digits.data() + digits.size()) {
        return Error("field '" + field.name + "' of format '" + out->name + "': array length '" +
                     std::string(digits) + "' is not a number");
      }
      if (n == 0 || n > kMaxArraySize) {
        return Error("field '" + field.name + "' of format '" + out->name + "': array length " +
                     std::string(digits) + " outside [1, " + std::to_string(kMaxArraySize) + "]");
      }
      field.array_size = static_cast<std::uint32_t>(n);
      field.is_array = true;
      type = type.substr(0, bracket);
    }
    field.type_name = std::string(type);
    field.type = ParseUlogPrimitive(type).value_or(UlogType::kNested);
    out->fields.push_back(std::move(field));
  }
  return {};
}

class FormatTable {
 public:
  void Add(UlogFormat format) {
    layouts_.clear();  // a redefinition changes what the names resolve to
    sizes_.clear();
    std::string name = format.name;
    formats_[name] = std::move(format);
  }

  // The layout of `name`, built once and shared by all its instances.
  Result<std::shared_ptr<const UlogTopicLayout>> Layout(const std::string& name) {
    if (auto it = layouts_.find(name); it != layouts_.end()) return it->second;
    const Result<std::uint32_t> sized = Size(name, 0);
    if (!sized) return sized.error();
    const std::uint32_t size = *sized;
    auto layout = std::make_shared<UlogTopicLayout>();
    layout->format_name = name;
    layout->size_bytes = size;
    std::uint32_t offset = 0;
    Flatten(name, "", &offset, &layout->fields);
    // pyulog's message size: without the trailing `_padding*` fields.
    std::size_t end = layout->fields.size();
    while (end > 0 && layout->fields[end - 1].name.rfind("_padding", 0) == 0) --end;
    layout->min_size_bytes = end == layout->fields.size() ? size : layout->fields[end].offset;
    const UlogField* ts = nullptr;
    for (const UlogField& f : layout->fields) {
      if (f.name == "timestamp") {
        ts = &f;
        break;
      }
    }
    if (ts == nullptr || ts->type != UlogType::kUInt64 || ts->count != 1) {
      return Error("format '" + name + "' has no 'uint64_t timestamp' field (every logged topic needs one)");
    }
    if (ts->offset + 8 > layout->min_size_bytes) {
      return Error("format '" + name + "': its timestamp lies in the trailing padding");
    }
    layout->timestamp_offset = ts->offset;
    layouts_[name] = layout;
    return std::shared_ptr<const UlogTopicLayout>(layout);
  }

 private:
  // Size of a format in bytes, with cycle detection and the 65533-byte cap
  // checked before every multiplication can overflow.
  Result<std::uint32_t> Size(const std::string& name, int depth) {
    if (auto it = sizes_.find(name); it != sizes_.end()) {
      if (it->second < 0) return Error("format '" + name + "' contains itself (recursive nested type)");
      return static_cast<std::uint32_t>(it->second);
    }
    auto fit = formats_.find(name);
    if (fit == formats_.end()) return Error("no format definition ('F' message) named '" + name + "'");
    if (depth > 64) return Error("format '" + name + "': nested deeper than 64 levels");
    sizes_[name] = -1;
    std::uint64_t total = 0;
    for (const UlogFormatField& f : fit->second.fields) {
      std::uint32_t element = 0;
      if (f.type == UlogType::kNested) {
        const Result<std::uint32_t> sub = Size(f.type_name, depth + 1);
        if (!sub) return Error("format '" + name + "', field '" + f.name + "': " + sub.error().message);
        element = *sub;
      } else {
        element = static_cast<std::uint32_t>(UlogTypeSize(f.type));
      }
      total += static_cast<std::uint64_t>(element) * f.array_size;
      if (total > kMaxTopicBytes) {
        return Error("format '" + name + "' is larger than " + std::to_string(kMaxTopicBytes) + " bytes (at field '" +
                     f.name + "'); no data message can carry it");
      }
    }
    sizes_[name] = static_cast<std::int64_t>(total);
    return static_cast<std::uint32_t>(total);
  }

  // Sizes are known (and bounded) here; zero-size nested types produce no
  // field and are skipped, so the work is bounded by the size.
  void Flatten(const std::string& name, const std::string& prefix, std::uint32_t* offset,
               std::vector<UlogField>* out) {
    const UlogFormat& format = formats_.at(name);
    for (const UlogFormatField& f : format.fields) {
      if (f.type != UlogType::kNested) {
        out->push_back({prefix + f.name, f.type, *offset, f.array_size});
        *offset += static_cast<std::uint32_t>(UlogTypeSize(f.type)) * f.array_size;
        continue;
      }
      const std::int64_t element = sizes_.at(f.type_name);
      if (element == 0) continue;
      if (!f.is_array) {
        Flatten(f.type_name, prefix + f.name + ".", offset, out);
        continue;
      }
      for (std::uint32_t i = 0; i < f.array_size; ++i) {
        std::string p = prefix;
        p += f.name;
        p += '[';
        p += std::to_string(i);
        p += "].";
        Flatten(f.type_name, p, offset, out);
      }
    }
  }

  std::unordered_map<std::string, UlogFormat> formats_;
  std::unordered_map<std::string, std::int64_t> sizes_;  // -1 while being computed
  std::unordered_map<std::string, std::shared_ptr<const UlogTopicLayout>> layouts_;
};

// Splits an info/parameter payload "key_len key value" with key "type name".
Status SplitKeyValue(std::span<const std::uint8_t> p, std::string* type, std::string* key, std::string* value) {
  if (p.empty()) return Error("empty payload, expected key_len (1 byte), key and value");
  const std::size_t key_len = p[0];
  if (1 + key_len > p.size()) {
    return Error("key_len " + std::to_string(key_len) + " runs past the message (" + std::to_string(p.size() - 1) +
                 " bytes left)");
  }
  std::string_view k(reinterpret_cast<const char*>(p.data() + 1), key_len);
  const std::size_t space = k.find(' ');
  if (space == std::string_view::npos || space == 0 || space + 1 >= k.size()) {
    return Error("key '" + std::string(k) + "' is not 'type name'");
  }
  *type = std::string(k.substr(0, space));
  *key = std::string(k.substr(space + 1));
  value->assign(reinterpret_cast<const char*>(p.data() + 1 + key_len), p.size() - 1 - key_len);
  if (auto prim = ParseUlogPrimitive(*type); prim && value->size() != static_cast<std::size_t>(UlogTypeSize(*prim))) {
    return Error("value of '" + *key + "' has " + std::to_string(value->size()) + " bytes, type " + *type +
                 " needs " + std::to_string(UlogTypeSize(*prim)));
  }
  return {};
}

// --- the parser --------------------------------------------------------------

class Parser {
 public:
  Parser(Source& source, UlogVisitor& visitor, const UlogParseOptions& options)
      : src_(source), visitor_(visitor), options_(options) {}

  UlogParseResult Run() {
    result_.bytes = src_.size();
    if (!ReadFileHeader()) return result_;
    std::uint64_t pos = kHeaderBytes;
    std::uint64_t next_progress = options_.progress_interval_bytes;
    while (pos < src_.size()) {
      if (options_.progress && pos >= next_progress) {
        options_.progress(pos, src_.size());
        next_progress = pos + std::max<std::uint64_t>(options_.progress_interval_bytes, 1);
      }
      const auto read_mh = src_.Read(pos, kMessageHeaderBytes);
      if (!read_mh) return Fail(pos, read_mh.error().message);
      const std::span<const std::uint8_t> mh = *read_mh;
      if (mh.size() < kMessageHeaderBytes) {
        if (JumpToAppended(pos, &pos)) continue;
        return Truncated(pos, "message header: 3 bytes expected, the file ends after " + std::to_string(mh.size()));
      }
      const std::uint16_t msg_size = Load<std::uint16_t>(mh.data());
      const std::uint8_t msg_type = mh[2];
      const std::uint64_t end = pos + kMessageHeaderBytes + msg_size;
      if (next_appended_ < appended_.size() && end > appended_[next_appended_]) {
        // Cut where the appended data begins: drop it, continue there.
        pos = appended_[next_appended_++];
        ++result_.appended_jumps;
        continue;
      }
      if (end > src_.size()) {
        return Truncated(pos, TypeChar(msg_type) + " message: declares " + std::to_string(msg_size) +
                                  " payload bytes, the file ends after " +
                                  std::to_string(src_.size() - pos - kMessageHeaderBytes));
      }
      const auto read_whole = src_.Read(pos, kMessageHeaderBytes + msg_size);
      if (!read_whole) return Fail(pos, read_whole.error().message);
      const std::span<const std::uint8_t> whole = *read_whole;
      if (whole.size() != kMessageHeaderBytes + msg_size) return Fail(pos, "short read");
      if (!Dispatch(pos, msg_type, whole.subspan(kMessageHeaderBytes))) return result_;
      ++result_.messages;
      pos = end;
      if (next_appended_ < appended_.size() && pos == appended_[next_appended_]) {
        ++next_appended_;
        ++result_.appended_jumps;
      }
    }
    if (options_.progress) options_.progress(src_.size(), src_.size());
    return result_;
  }

 private:
  // The 16-byte file header (magic, version, start time); false with result_
  // set when the file is not a ULog or too short.
  bool ReadFileHeader() {
    const auto read_header = src_.Read(0, kHeaderBytes);
    if (!read_header) {
      Fail(0, read_header.error().message);
      return false;
    }
    const std::span<const std::uint8_t> header = *read_header;
    if (header.size() < kMagic.size() ||
        !std::equal(kMagic.begin(), kMagic.end(), header.begin())) {
      Fail(0, "not a ULog file: the first bytes are '" + Hex(header.first(std::min<std::size_t>(header.size(), 7))) +
                  "', expected the magic '" + Hex(kMagic) + "'");
      return false;
    }
    if (header.size() < kHeaderBytes) {
      Truncated(0, "file header: 16 bytes expected, the file has " + std::to_string(header.size()));
      return false;
    }
    UlogFileHeader h;
    h.version = header[7];
    h.start_timestamp_us = Load<std::uint64_t>(header.data() + 8);
    visitor_.OnHeader(h);
    return true;
  }

  // A file cut before an appended offset continues there.
  bool JumpToAppended(std::uint64_t pos, std::uint64_t* next) {
    if (next_appended_ < appended_.size() && appended_[next_appended_] > pos) {
      *next = appended_[next_appended_++];
      ++result_.appended_jumps;
      return true;
    }
    return false;
  }

  UlogParseResult Fail(std::uint64_t offset, const std::string& what) {
    result_.status = UlogParseStatus::kError;
    result_.error_offset = offset;
    result_.error = "offset " + std::to_string(offset) + ": " + what;
    return result_;
  }
  UlogParseResult Truncated(std::uint64_t offset, const std::string& what) {
    Fail(offset, "truncated file: " + what);
    if (options_.allow_truncated_end) result_.status = UlogParseStatus::kTruncated;
    return result_;
  }
  bool Error(std::uint64_t offset, std::uint8_t type, const std::string& what) {
    Fail(offset, TypeChar(type) + " message: " + what);
    return false;
  }
  bool NeedSize(std::uint64_t offset, std::uint8_t type, std::size_t have, std::size_t need, const char* layout) {
    if (have >= need) return true;
    return Error(offset, type,
                 std::to_string(have) + " payload bytes, at least " + std::to_string(need) + " expected (" + layout + ")");
  }

  // One message; false (with result_ set) on an error.
  bool Dispatch(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    const bool first = first_message_;
    first_message_ = false;
    switch (type) {
      case 'B': return FlagBits(offset, type, p, first);
      case 'F': return FormatMessage(offset, type, p);
      case 'I':
      case 'M': return InfoMessage(offset, type, p);
      case 'P':
      case 'Q': return ParameterMessage(offset, type, p);
      case 'A': return Subscribe(offset, type, p);
      case 'R': return Unsubscribe(offset, type, p);
      case 'D': return DataMessage(offset, type, p);
      case 'L':
      case 'C': return LoggingMessage(offset, type, p);
      case 'S': return SyncMessage(offset, type, p);
      case 'O': return DropoutMessage(offset, type, p);
      default:
        ++result_.unknown_messages;
        return true;
    }
  }

  bool FormatMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    UlogFormat format;
    std::string_view text(reinterpret_cast<const char*>(p.data()), p.size());
    if (Status parsed = ParseFormat(text, &format); !parsed) return Error(offset, type, parsed.error().message);
    visitor_.OnFormat(format);
    formats_.Add(std::move(format));
    return true;
  }

  // 'I' (info) and 'M' (info multiple).
  bool InfoMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    UlogInfo info;
    info.multiple = type == 'M';
    info.in_data_section = in_data_;
    info.file_offset = offset;
    std::span<const std::uint8_t> kv = p;
    if (info.multiple) {
      if (!NeedSize(offset, type, p.size(), 2, "is_continued, key_len, key, value")) return false;
      info.continued = p[0] != 0;
      kv = p.subspan(1);
    }
    if (Status split = SplitKeyValue(kv, &info.type, &info.key, &info.value); !split) {
      return Error(offset, type, split.error().message);
    }
    visitor_.OnInfo(info);
    return true;
  }

  // 'P' (parameter) and 'Q' (default parameter).
  bool ParameterMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    UlogParameter param;
    param.is_default = type == 'Q';
    param.in_data_section = in_data_;
    param.last_timestamp_us = last_timestamp_us_;
    param.file_offset = offset;
    std::span<const std::uint8_t> kv = p;
    if (param.is_default) {
      if (!NeedSize(offset, type, p.size(), 2, "default_types, key_len, key, value")) return false;
      param.default_types = p[0];
      kv = p.subspan(1);
    }
    if (Status split = SplitKeyValue(kv, &param.type, &param.name, &param.value); !split) {
      return Error(offset, type, split.error().message);
    }
    visitor_.OnParameter(param);
    return true;
  }

  bool Subscribe(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    in_data_ = true;
    if (!NeedSize(offset, type, p.size(), 4, "multi_id, msg_id, message_name")) return false;
    UlogSubscription sub;
    sub.multi_id = p[0];
    sub.msg_id = Load<std::uint16_t>(p.data() + 1);
    sub.name.assign(reinterpret_cast<const char*>(p.data() + 3), p.size() - 3);
    sub.file_offset = offset;
    const auto layout = formats_.Layout(sub.name);
    if (!layout) {
      return Error(offset, type, "subscription to '" + sub.name + "' (msg_id " + std::to_string(sub.msg_id) +
                                     "): " + layout.error().message);
    }
    sub.layout = *layout;
    auto& slot = subscriptions_[sub.msg_id];
    slot.sub = std::move(sub);
    slot.wanted = visitor_.OnSubscription(slot.sub);
    return true;
  }

  bool Unsubscribe(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    in_data_ = true;
    if (!NeedSize(offset, type, p.size(), 2, "msg_id")) return false;
    const std::uint16_t id = Load<std::uint16_t>(p.data());
    auto it = subscriptions_.find(id);
    if (it == subscriptions_.end()) {
      return Error(offset, type, "removes msg_id " + std::to_string(id) + ", which has no subscription");
    }
    visitor_.OnUnsubscription(it->second.sub);
    subscriptions_.erase(it);
    return true;
  }

  bool DataMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    in_data_ = true;
    if (!NeedSize(offset, type, p.size(), 2, "msg_id, data")) return false;
    const std::uint16_t id = Load<std::uint16_t>(p.data());
    auto it = subscriptions_.find(id);
    if (it == subscriptions_.end()) {
      return Error(offset, type, "data for msg_id " + std::to_string(id) +
                                     ", which has no subscription (no 'A' message before it)");
    }
    const UlogTopicLayout& layout = *it->second.sub.layout;
    const std::size_t n = p.size() - 2;
    if (n < layout.min_size_bytes || n > layout.size_bytes) {
      return Error(offset, type,
                   "data for '" + it->second.sub.name + "' (msg_id " + std::to_string(id) + ") has " +
                       std::to_string(n) + " bytes, its format needs " +
                       (layout.min_size_bytes == layout.size_bytes
                            ? std::to_string(layout.size_bytes)
                            : "between " + std::to_string(layout.min_size_bytes) + " and " +
                                  std::to_string(layout.size_bytes)));
    }
    ++result_.data_messages;
    UlogSample sample;
    sample.subscription = &it->second.sub;
    sample.data = p.subspan(2);
    sample.timestamp_us = Load<std::uint64_t>(sample.data.data() + layout.timestamp_offset);
    sample.file_offset = offset;
    last_timestamp_us_ = std::max(last_timestamp_us_, sample.timestamp_us);
    if (it->second.wanted) visitor_.OnData(sample);
    return true;
  }

  // 'L' (logged string) and 'C' (tagged logged string).
  bool LoggingMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    in_data_ = true;
    UlogLogging log;
    log.tagged = type == 'C';
    log.file_offset = offset;
    const std::size_t head = log.tagged ? 11 : 9;
    if (!NeedSize(offset, type, p.size(), head,
                  log.tagged ? "log_level, tag, timestamp, message" : "log_level, timestamp, message")) {
      return false;
    }
    log.log_level = p[0];
    if (log.tagged) log.tag = Load<std::uint16_t>(p.data() + 1);
    log.timestamp_us = Load<std::uint64_t>(p.data() + (log.tagged ? 3 : 1));
    log.message.assign(reinterpret_cast<const char*>(p.data() + head), p.size() - head);
    visitor_.OnLogging(log);
    return true;
  }

  bool SyncMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    in_data_ = true;
    if (!NeedSize(offset, type, p.size(), kSyncMagic.size(), "sync_magic[8]")) return false;
    if (!std::equal(kSyncMagic.begin(), kSyncMagic.end(), p.begin())) {
      return Error(offset, type, "sync magic is '" + Hex(p.first(8)) + "', expected '" + Hex(kSyncMagic) + "'");
    }
    visitor_.OnSync(offset);
    return true;
  }

  bool DropoutMessage(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p) {
    in_data_ = true;
    if (!NeedSize(offset, type, p.size(), 2, "duration (uint16, ms)")) return false;
    UlogDropout d;
    d.duration_ms = Load<std::uint16_t>(p.data());
    d.last_timestamp_us = last_timestamp_us_;
    d.file_offset = offset;
    visitor_.OnDropout(d);
    return true;
  }

  bool FlagBits(std::uint64_t offset, std::uint8_t type, std::span<const std::uint8_t> p, bool first) {
    if (!first) {
      return Error(offset, type, "flag bits must be the first message (offset " + std::to_string(kHeaderBytes) + ")");
    }
    if (!NeedSize(offset, type, p.size(), kFlagBitsBytes, "compat_flags[8], incompat_flags[8], appended_offsets[3]")) {
      return false;
    }
    UlogFlagBits flags;
    std::copy_n(p.begin(), 8, flags.compat_flags.begin());
    std::copy_n(p.begin() + 8, 8, flags.incompat_flags.begin());
    if ((flags.incompat_flags[0] & ~1u) != 0) {
      return Error(offset, type, "unknown incompatible flag in incompat_flags[0] = " +
                                     std::to_string(flags.incompat_flags[0]) +
                                     " (only bit 0, data appended, is defined): the log cannot be read");
    }
    for (int i = 1; i < 8; ++i) {
      if (flags.incompat_flags[i] != 0) {
        return Error(offset, type, "unknown incompatible flag in incompat_flags[" + std::to_string(i) + "] = " +
                                       std::to_string(flags.incompat_flags[i]) + ": the log cannot be read");
      }
    }
    std::array<std::uint64_t, 3> offsets{};
    for (int i = 0; i < 3; ++i) offsets[i] = Load<std::uint64_t>(p.data() + 16 + 8 * i);
    int count = 3;
    while (count > 0 && offsets[count - 1] == 0) --count;
    const std::uint64_t after = offset + kMessageHeaderBytes + p.size();
    for (int i = 0; i < count; ++i) {
      const std::uint64_t prev = i == 0 ? after : offsets[i - 1] + 1;
      if (offsets[i] < prev || offsets[i] > src_.size()) {
        return Error(offset, type,
                     "appended_offsets[" + std::to_string(i) + "] = " + std::to_string(offsets[i]) +
                         " outside [" + std::to_string(prev) + ", " + std::to_string(src_.size()) +
                         "] (offsets must increase and lie in the file, after this message)");
      }
      flags.appended_offsets.push_back(offsets[i]);
    }
    if (flags.data_appended()) appended_ = flags.appended_offsets;
    visitor_.OnFlagBits(flags);
    return true;
  }

  struct Slot {
    UlogSubscription sub;
    bool wanted = false;
  };

  Source& src_;
  UlogVisitor& visitor_;
  const UlogParseOptions& options_;
  UlogParseResult result_;
  FormatTable formats_;
  std::unordered_map<std::uint16_t, Slot> subscriptions_;
  std::vector<std::uint64_t> appended_;
  std::size_t next_appended_ = 0;
  bool first_message_ = true;
  bool in_data_ = false;
  std::uint64_t last_timestamp_us_ = 0;
};

// Visitor behind SummarizeUlog*.
class SummaryVisitor final : public UlogVisitor {
 public:
  explicit SummaryVisitor(UlogSummary* s) : s_(s) {}
  void OnHeader(const UlogFileHeader& h) override {
    s_->header = h;
    s_->last_timestamp_us = h.start_timestamp_us;
  }
  void OnFlagBits(const UlogFlagBits& f) override { s_->flags = f; }
  void OnFormat(const UlogFormat&) override { ++s_->formats; }
  void OnInfo(const UlogInfo& info) override {
    std::string value = UlogValueToString(info.type, info.value);
    if (!info.multiple) {
      s_->info[info.key] = std::move(value);
      return;
    }
    UlogInfoValue v{info.type.rfind("char[", 0) == 0, std::move(value)};
    auto [it, inserted] = s_->info_multiple.try_emplace(info.key);
    if (!inserted && info.continued && !it->second.empty()) {
      it->second.back().push_back(std::move(v));
    } else {
      it->second.push_back({std::move(v)});
    }
  }
  // pyulog: 'P' before the data section -> initial, after -> changed (with
  // the newest data timestamp); 'Q' -> one map per default_types bit.
  void OnParameter(const UlogParameter& p) override {
    std::optional<UlogParamValue> v = UlogParameterValue(p.type, p.value);
    if (!v) return;
    if (p.is_default) {
      for (std::size_t bit = 0; bit < s_->default_parameters.size(); ++bit) {
        if ((p.default_types >> bit) & 1u) s_->default_parameters[bit][p.name] = *v;
      }
    } else if (p.in_data_section) {
      s_->changed_parameters.push_back({p.last_timestamp_us, p.name, std::move(*v)});
    } else {
      s_->initial_parameters[p.name] = std::move(*v);
    }
  }
  bool OnSubscription(const UlogSubscription& sub) override {
    index_[sub.msg_id] = s_->topics.size();
    UlogTopicSummary t;
    t.name = sub.name;
    t.multi_id = sub.multi_id;
    t.msg_id = sub.msg_id;
    t.message_size_bytes = sub.layout->min_size_bytes;
    s_->topics.push_back(std::move(t));
    return true;
  }
  void OnData(const UlogSample& sample) override {
    UlogTopicSummary& t = s_->topics[index_[sample.subscription->msg_id]];
    if (t.data_points == 0) t.first_timestamp_us = sample.timestamp_us;
    t.last_timestamp_us = sample.timestamp_us;
    ++t.data_points;
    s_->last_timestamp_us = std::max(s_->last_timestamp_us, sample.timestamp_us);
  }
  void OnLogging(const UlogLogging& log) override { s_->logged_messages.push_back(log); }
  void OnDropout(const UlogDropout& d) override { s_->dropouts_ms.push_back(d.duration_ms); }

  void Finish() {
    std::erase_if(s_->topics, [](const UlogTopicSummary& t) { return t.data_points == 0; });
    // pyulog's order: name + multi id as text; ties (a re-subscribed topic) keep the file order.
    std::vector<std::pair<std::string, std::size_t>> keys;
    for (std::size_t i = 0; i < s_->topics.size(); ++i) {
      keys.emplace_back(s_->topics[i].name + std::to_string(s_->topics[i].multi_id), i);
    }
    std::sort(keys.begin(), keys.end());
    std::vector<UlogTopicSummary> sorted;
    sorted.reserve(keys.size());
    for (const auto& key : keys) sorted.push_back(std::move(s_->topics[key.second]));
    s_->topics = std::move(sorted);
  }

 private:
  UlogSummary* s_;
  std::unordered_map<std::uint16_t, std::size_t> index_;
};

}  // namespace

std::string_view ToString(UlogType type) {
  switch (type) {
    case UlogType::kInt8: return "int8_t";
    case UlogType::kUInt8: return "uint8_t";
    case UlogType::kInt16: return "int16_t";
    case UlogType::kUInt16: return "uint16_t";
    case UlogType::kInt32: return "int32_t";
    case UlogType::kUInt32: return "uint32_t";
    case UlogType::kInt64: return "int64_t";
    case UlogType::kUInt64: return "uint64_t";
    case UlogType::kFloat: return "float";
    case UlogType::kDouble: return "double";
    case UlogType::kBool: return "bool";
    case UlogType::kChar: return "char";
    case UlogType::kNested: return "nested";
  }
  return "nested";
}

int UlogTypeSize(UlogType type) {
  switch (type) {
    case UlogType::kInt8:
    case UlogType::kUInt8:
    case UlogType::kBool:
    case UlogType::kChar: return 1;
    case UlogType::kInt16:
    case UlogType::kUInt16: return 2;
    case UlogType::kInt32:
    case UlogType::kUInt32:
    case UlogType::kFloat: return 4;
    case UlogType::kInt64:
    case UlogType::kUInt64:
    case UlogType::kDouble: return 8;
    case UlogType::kNested: return 0;
  }
  return 0;
}

std::optional<UlogType> ParseUlogPrimitive(std::string_view name) {
  static constexpr std::array<UlogType, 12> kAll = {
      UlogType::kInt8,  UlogType::kUInt8,  UlogType::kInt16, UlogType::kUInt16, UlogType::kInt32, UlogType::kUInt32,
      UlogType::kInt64, UlogType::kUInt64, UlogType::kFloat, UlogType::kDouble, UlogType::kBool,  UlogType::kChar};
  for (UlogType t : kAll) {
    if (ToString(t) == name) return t;
  }
  return std::nullopt;
}

const UlogField* UlogTopicLayout::FindField(std::string_view name, std::uint32_t* element) const {
  if (element) *element = 0;
  for (const UlogField& f : fields) {
    if (f.name == name) return &f;
  }
  // "name[i]" selects one element of a primitive array.
  if (name.empty() || name.back() != ']') return nullptr;
  const std::size_t bracket = name.rfind('[');
  if (bracket == std::string_view::npos || bracket == 0) return nullptr;
  std::string_view digits = name.substr(bracket + 1, name.size() - bracket - 2);
  std::uint32_t index = 0;
  auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), index);
  if (digits.empty() || ec != std::errc() || ptr != digits.data() + digits.size()) return nullptr;
  std::string_view base = name.substr(0, bracket);
  for (const UlogField& f : fields) {
    if (f.name == base && index < f.count) {
      if (element) *element = index;
      return &f;
    }
  }
  return nullptr;
}

double UlogSample::Value(const UlogField& field, std::uint32_t element) const {
  const std::size_t size = static_cast<std::size_t>(UlogTypeSize(field.type));
  const std::size_t at = static_cast<std::size_t>(field.offset) + static_cast<std::size_t>(element) * size;
  if (element >= field.count || size == 0 || at + size > data.size()) return std::numeric_limits<double>::quiet_NaN();
  const std::uint8_t* p = data.data() + at;
  switch (field.type) {
    case UlogType::kInt8: return Load<std::int8_t>(p);
    case UlogType::kUInt8:
    case UlogType::kChar: return Load<std::uint8_t>(p);
    case UlogType::kBool: return Load<std::uint8_t>(p) != 0 ? 1.0 : 0.0;
    case UlogType::kInt16: return Load<std::int16_t>(p);
    case UlogType::kUInt16: return Load<std::uint16_t>(p);
    case UlogType::kInt32: return Load<std::int32_t>(p);
    case UlogType::kUInt32: return Load<std::uint32_t>(p);
    case UlogType::kInt64: return static_cast<double>(Load<std::int64_t>(p));
    case UlogType::kUInt64: return static_cast<double>(Load<std::uint64_t>(p));
    case UlogType::kFloat: return Load<float>(p);
    case UlogType::kDouble: return Load<double>(p);
    case UlogType::kNested: break;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

std::string_view UlogLogLevelName(std::uint8_t log_level) {
  static constexpr std::array<std::string_view, 8> kNames = {"EMERGENCY", "ALERT",  "CRITICAL", "ERROR",
                                                             "WARNING",   "NOTICE", "INFO",     "DEBUG"};
  if (log_level >= '0' && log_level <= '7') return kNames[log_level - '0'];
  return "UNKNOWN";
}

UlogParseResult ParseUlog(std::span<const std::uint8_t> bytes, UlogVisitor& visitor, const UlogParseOptions& options) {
  SpanSource source(bytes);
  return Parser(source, visitor, options).Run();
}

UlogParseResult ParseUlogFile(const std::filesystem::path& path, UlogVisitor& visitor,
                              const UlogParseOptions& options) {
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(path, ec);
  UlogParseResult fail;
  fail.status = UlogParseStatus::kError;
  if (ec) {
    fail.error = path.string() + ": cannot read (" + ec.message() + ")";
    return fail;
  }
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) {
    fail.error = path.string() + ": cannot open for reading";
    return fail;
  }
  FileSource source(file, size);
  UlogParseResult result = Parser(source, visitor, options).Run();
  std::fclose(file);
  if (!result.error.empty()) result.error = path.string() + ": " + result.error;
  return result;
}

UlogSummary SummarizeUlogFile(const std::filesystem::path& path, const UlogParseOptions& options) {
  UlogSummary summary;
  SummaryVisitor visitor(&summary);
  summary.parse = ParseUlogFile(path, visitor, options);
  visitor.Finish();
  return summary;
}

UlogSummary SummarizeUlog(std::span<const std::uint8_t> bytes, const UlogParseOptions& options) {
  UlogSummary summary;
  SummaryVisitor visitor(&summary);
  summary.parse = ParseUlog(bytes, visitor, options);
  visitor.Finish();
  return summary;
}

}  // namespace servobench::estimation
