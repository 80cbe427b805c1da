// PX4 ULog reader, written from the format specification (PX4 user guide,
// "ULog File Format"). Streaming: the file is read in fixed-size chunks and
// every message is handed to a visitor as it is parsed, so memory does not
// grow with the file (only what the visitor keeps, plus the definitions:
// formats and subscriptions). No Python, no PX4 code.
//
// File layout (all little endian):
//   header       16 bytes: magic 55 4c 6f 67 01 12 35, version (1 B), start timestamp (uint64, us)
//   messages     uint16 msg_size (payload bytes, header excluded), uint8 msg_type, payload
//     definitions section: 'B' flag bits (first message if present: compat[8], incompat[8],
//                          appended_offsets uint64[3]), 'F' format, 'I' info, 'M' info multiple
//                          (is_continued), 'P' parameter, 'Q' default parameter
//     data section (starts at the first 'A', 'L' or 'C', as pyulog does): 'A' add logged message
//                          (multi_id, msg_id, topic name), 'R' remove, 'D' data (msg_id + topic
//                          bytes), 'L' logging, 'C' tagged logging, 'S' sync, 'O' dropout, and
//                          'I' / 'M' / 'P' / 'Q' again.
// Formats: "name:type field;type[n] field;...". Types are the C primitives
// (int8_t .. uint64_t, float, double, bool, char) or another format's name
// (nested types, any depth, arrays of them too). Fields named `_padding*` at
// the end of a topic are not written to the log, so a data message may be
// shorter than the format by that trailing padding (never by more).
// Appended data (incompat flag 0 bit 0): data is read up to each appended
// offset (a message that would cross it was cut when the log stopped and is
// dropped), then continues at the offset.
//
// Errors: a truncated file, a wrong magic, a message length past the end, a
// malformed or unknown format, a recursive or oversized format (> 65533
// bytes: no data message can carry it; array lengths are checked before any
// size is computed, nothing is allocated from a length field), a
// subscription to an undefined format, a data message for an unknown msg_id
// or of the wrong size, an unknown incompatible flag: each is an error that
// names the file offset of the offending message and what was expected. The
// parser never reads outside the input and never throws. Unknown message
// types are skipped (the specification asks readers to ignore them) and
// counted. A file cut inside its last message is an error by default;
// `UlogParseOptions::allow_truncated_end` keeps everything before the cut
// instead (real logs end that way when the power goes).
//
// Departures from pyulog (the reference for `log info`): pyulog warns and
// continues on a data message for an unknown msg_id or of the wrong size and
// on a misplaced flag-bits message; this reader stops with an error, because
// identification must not silently run on a corrupt log.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace servobench::estimation {

enum class UlogType : std::uint8_t {
  kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kInt64, kUInt64, kFloat, kDouble, kBool, kChar,
  kNested,  // another format
};
// "int8_t", ..., "char"; "nested" for kNested.
[[nodiscard]] std::string_view ToString(UlogType type);
// Size in bytes of a primitive (0 for kNested).
[[nodiscard]] int UlogTypeSize(UlogType type);
// The primitive named `name` ("float", "uint8_t", ...), nullopt otherwise.
[[nodiscard]] std::optional<UlogType> ParseUlogPrimitive(std::string_view name);

struct UlogFileHeader {
  std::uint8_t version = 0;
  std::uint64_t start_timestamp_us = 0;
};

struct UlogFlagBits {
  std::array<std::uint8_t, 8> compat_flags{};
  std::array<std::uint8_t, 8> incompat_flags{};
  std::vector<std::uint64_t> appended_offsets;  // the non-zero ones, increasing
  [[nodiscard]] bool data_appended() const { return (incompat_flags[0] & 1u) != 0; }
  [[nodiscard]] bool has_default_parameters() const { return (compat_flags[0] & 1u) != 0; }
};

// One field of an 'F' format, as written.
struct UlogFormatField {
  std::string type_name;       // "float", "vehicle_attitude_s"-style nested names, ...
  UlogType type = UlogType::kNested;
  std::uint32_t array_size = 1;  // 1 for a scalar
  bool is_array = false;       // written with brackets
  std::string name;
};

struct UlogFormat {
  std::string name;
  std::vector<UlogFormatField> fields;
};

// A primitive field of a topic, flattened: nested fields get "outer.inner",
// arrays of nested types "outer[i].inner" (pyulog's names); a primitive array
// stays one entry with `count` elements ("control", count 8; "control[3]" in
// FindField selects one element).
struct UlogField {
  std::string name;
  UlogType type = UlogType::kUInt8;
  std::uint32_t offset = 0;  // bytes from the start of the topic data (after msg_id)
  std::uint32_t count = 1;
};

// The resolved layout of one format (shared by its multi instances).
struct UlogTopicLayout {
  std::string format_name;
  std::vector<UlogField> fields;     // in message order, padding included
  std::uint32_t size_bytes = 0;      // the whole format
  std::uint32_t min_size_bytes = 0;  // without the trailing `_padding*` fields (pyulog's "message size")
  std::uint32_t timestamp_offset = 0;  // of the top-level uint64_t `timestamp`

  // Looks a field up by its flattened name, or one element of a primitive
  // array by "name[i]". Returns the field and sets *element (0 for scalars).
  [[nodiscard]] const UlogField* FindField(std::string_view name, std::uint32_t* element = nullptr) const;
};

struct UlogSubscription {
  std::uint16_t msg_id = 0;
  std::uint8_t multi_id = 0;
  std::string name;
  std::shared_ptr<const UlogTopicLayout> layout;
  std::uint64_t file_offset = 0;  // of its 'A' message
};

// One 'D' message of a subscription the visitor asked for.
struct UlogSample {
  const UlogSubscription* subscription = nullptr;
  std::uint64_t timestamp_us = 0;
  std::span<const std::uint8_t> data;  // topic bytes, min_size_bytes <= size <= size_bytes
  std::uint64_t file_offset = 0;

  // Element `element` of `field` as a double (integers and bools converted);
  // NaN when the field lies in trailing padding that was not written.
  [[nodiscard]] double Value(const UlogField& field, std::uint32_t element = 0) const;
};

// 'I' and 'M' messages. The value is kept raw; UlogValueToString formats it.
struct UlogInfo {
  bool multiple = false;   // 'M'
  bool continued = false;  // 'M': continues the previous value of the same key
  std::string type;        // "char[19]", "int32_t", "uint8_t[16]", ...
  std::string key;
  std::string value;       // raw bytes
  bool in_data_section = false;
  std::uint64_t file_offset = 0;
};

// 'P' (default_types = 0) and 'Q' (default_types: bit 0 system default,
// bit 1 current-setup default) messages.
struct UlogParameter {
  bool is_default = false;
  std::uint8_t default_types = 0;
  std::string type;  // "int32_t" or "float"
  std::string name;
  std::string value;  // raw bytes
  bool in_data_section = false;
  std::uint64_t last_timestamp_us = 0;  // newest data timestamp seen before it (when it changed)
  std::uint64_t file_offset = 0;
};

// 'L' and 'C' messages.
struct UlogLogging {
  bool tagged = false;
  std::uint16_t tag = 0;
  std::uint8_t log_level = 0;  // ASCII '0' (emergency) .. '7' (debug)
  std::uint64_t timestamp_us = 0;
  std::string message;
  std::uint64_t file_offset = 0;
};
// "EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO", "DEBUG" or "UNKNOWN".
[[nodiscard]] std::string_view UlogLogLevelName(std::uint8_t log_level);

struct UlogDropout {
  std::uint16_t duration_ms = 0;
  std::uint64_t last_timestamp_us = 0;  // newest data timestamp before it
  std::uint64_t file_offset = 0;
};

// Callbacks in file order. Only OnSubscription decides anything: return true
// to receive that subscription's samples through OnData.
class UlogVisitor {
 public:
  virtual ~UlogVisitor() = default;
  virtual void OnHeader(const UlogFileHeader& /*header*/) {}
  virtual void OnFlagBits(const UlogFlagBits& /*flags*/) {}
  virtual void OnFormat(const UlogFormat& /*format*/) {}
  virtual void OnInfo(const UlogInfo& /*info*/) {}
  virtual void OnParameter(const UlogParameter& /*parameter*/) {}
  virtual bool OnSubscription(const UlogSubscription& /*subscription*/) { return false; }
  virtual void OnUnsubscription(const UlogSubscription& /*subscription*/) {}
  virtual void OnData(const UlogSample& /*sample*/) {}
  virtual void OnLogging(const UlogLogging& /*logging*/) {}
  virtual void OnDropout(const UlogDropout& /*dropout*/) {}
  virtual void OnSync(std::uint64_t /*file_offset*/) {}
};

struct UlogParseOptions {
  // A file that ends inside a message header or payload: false = error,
  // true = status kTruncated with everything before the cut delivered.
  bool allow_truncated_end = false;
  // Called about every progress_interval_bytes with (bytes done, total bytes).
  std::function<void(std::uint64_t, std::uint64_t)> progress;
  std::uint64_t progress_interval_bytes = 8u << 20;
};

enum class UlogParseStatus {
  kOk,
  kTruncated,  // allow_truncated_end and the file was cut; `error` says where
  kError,
};

struct UlogParseResult {
  UlogParseStatus status = UlogParseStatus::kOk;
  std::string error;             // "offset 1234: 'D' message: ..." when status != kOk
  std::uint64_t error_offset = 0;
  std::uint64_t bytes = 0;       // size of the input
  std::uint64_t messages = 0;    // messages parsed (header excluded)
  std::uint64_t data_messages = 0;
  std::uint64_t unknown_messages = 0;  // of an unknown type, skipped
  std::uint64_t appended_jumps = 0;    // appended-data offsets followed
  [[nodiscard]] bool ok() const { return status != UlogParseStatus::kError; }
};

// Parses a whole ULog held in memory (the fuzz entry point: any bytes are
// safe input).
[[nodiscard]] UlogParseResult ParseUlog(std::span<const std::uint8_t> bytes, UlogVisitor& visitor,
                                        const UlogParseOptions& options = {});
// Parses a file in 1 MiB chunks; an unreadable file is an error naming it.
[[nodiscard]] UlogParseResult ParseUlogFile(const std::filesystem::path& path, UlogVisitor& visitor,
                                            const UlogParseOptions& options = {});

// One value of an info-multiple ('M') message: `text` for a char array (a
// Python str in pyulog), otherwise formatted by UlogValueToString.
struct UlogInfoValue {
  bool text = false;
  std::string value;
};

// A parameter value as pyulog holds it: int32_t as an int, float as a float.
struct UlogParamValue {
  bool is_float = false;
  double value = 0.0;  // exact for both types
  std::string text;    // as Python's str() prints it ("5", "0.10000000149011612")
};

// A 'P' message in the data section: a parameter changed in flight.
struct UlogParameterChange {
  std::uint64_t timestamp_us = 0;  // newest data timestamp before it (pyulog's)
  std::string name;
  UlogParamValue value;
};

// A value of an info or parameter message as pyulog prints it: strings as
// they are, integers in decimal, float/double as Python's repr, bool as
// True/False, other arrays as a Python bytes literal (b'\x01...').
[[nodiscard]] std::string UlogValueToString(std::string_view type, std::string_view raw);
// A numeric scalar value (int*, uint*, float, double, bool), nullopt otherwise.
[[nodiscard]] std::optional<double> UlogScalarValue(std::string_view type, std::string_view raw);
// Python's repr of a str given as UTF-8 ('abc', "it's", 'a\n'): the quote
// Python picks, backslash escapes for \t \n \r and other control characters
// (\xNN), non-ASCII text kept; a byte that is not valid UTF-8 becomes U+FFFD
// (pyulog's --ignore decoding).
[[nodiscard]] std::string PythonStrRepr(std::string_view utf8);
// A numeric 'P'/'Q' value (int32_t or float) as pyulog holds it; nullopt for another type.
[[nodiscard]] std::optional<UlogParamValue> UlogParameterValue(std::string_view type, std::string_view raw);
// Python's repr of a double ("0.1", "1e-05", "1.0", "inf").
[[nodiscard]] std::string PythonFloatRepr(double value);

// ---------------------------------------------------------------------------
// What `servobench log info` shows (pyulog's ulog_info), gathered in one pass.
struct UlogTopicSummary {
  std::string name;
  std::uint8_t multi_id = 0;
  std::uint16_t msg_id = 0;
  std::uint32_t message_size_bytes = 0;  // pyulog's: the format without trailing padding
  std::uint64_t data_points = 0;
  std::uint64_t first_timestamp_us = 0;
  std::uint64_t last_timestamp_us = 0;
};

struct UlogSummary {
  UlogFileHeader header;
  UlogFlagBits flags;
  std::uint64_t last_timestamp_us = 0;  // newest data timestamp (the header's when there is none)
  std::vector<std::uint16_t> dropouts_ms;
  std::map<std::string, std::string> info;                     // key -> formatted value (the last one wins)
  // key -> messages -> values: a continued message ('M' with is_continued)
  // adds to the previous message of its key, as pyulog does.
  std::map<std::string, std::vector<std::vector<UlogInfoValue>>> info_multiple;
  std::map<std::string, UlogParamValue> initial_parameters;  // 'P' in the definitions section (the last wins)
  std::vector<UlogParameterChange> changed_parameters;       // 'P' in the data section, in file order
  // 'Q' messages: [0] the system defaults (default_types bit 0), [1] the
  // current setup's (bit 1); a message with both bits set goes to both.
  std::array<std::map<std::string, UlogParamValue>, 2> default_parameters;
  std::vector<UlogTopicSummary> topics;  // pyulog's order: sorted by name + multi id as text; topics without data omitted
  std::vector<UlogLogging> logged_messages;
  std::uint64_t formats = 0;
  UlogParseResult parse;
};

// Parses `path` (or bytes) and gathers the summary; parse.status says
// whether it succeeded (the summary holds what was read before an error).
[[nodiscard]] UlogSummary SummarizeUlogFile(const std::filesystem::path& path, const UlogParseOptions& options = {});
[[nodiscard]] UlogSummary SummarizeUlog(std::span<const std::uint8_t> bytes, const UlogParseOptions& options = {});

}  // namespace servobench::estimation
