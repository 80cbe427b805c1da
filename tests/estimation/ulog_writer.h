// Test-only: a small PX4 ULog writer, written from the format specification
// like the reader (estimation/ulog.h), to synthesise logs with known content:
// reference values for the reader and exporter tests, corrupt variants, a
// large log for the streaming-memory check, and seeds for fuzzing.
// Bytes go to a std::string (small logs) or are streamed to a std::ostream
// (large logs); `offsets()` records where every message starts.
#pragma once

#include <cstdint>
#include <cstring>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace servobench::testing {

class UlogWriter {
 public:
  // Writes into an internal buffer (bytes()).
  UlogWriter() = default;
  // Streams everything to `out` (bytes() stays empty).
  explicit UlogWriter(std::ostream* out) : out_(out) {}

  UlogWriter& Header(std::uint64_t start_timestamp_us, std::uint8_t version = 1) {
    const unsigned char magic[7] = {0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35};
    Put(std::string_view(reinterpret_cast<const char*>(magic), 7));
    Put(std::string_view(reinterpret_cast<const char*>(&version), 1));
    PutPod(start_timestamp_us);
    return *this;
  }
  UlogWriter& FlagBits(std::uint8_t compat0, std::uint8_t incompat0, std::uint64_t appended0 = 0,
                       std::uint8_t incompat_other = 0) {
    std::string p(40, '\0');
    p[0] = static_cast<char>(compat0);
    p[8] = static_cast<char>(incompat0);
    p[9] = static_cast<char>(incompat_other);
    std::memcpy(p.data() + 16, &appended0, 8);
    return Message('B', p);
  }
  UlogWriter& Format(std::string_view text) { return Message('F', text); }
  UlogWriter& Info(std::string_view type_and_key, std::string_view value) {
    return Message('I', KeyValue(type_and_key, value));
  }
  UlogWriter& InfoString(std::string_view key, std::string_view value) {
    return Info("char[" + std::to_string(value.size()) + "] " + std::string(key), value);
  }
  UlogWriter& InfoMultiple(bool continued, std::string_view type_and_key, std::string_view value) {
    std::string p(1, continued ? '\1' : '\0');
    return Message('M', p + KeyValue(type_and_key, value));
  }
  UlogWriter& ParamFloat(std::string_view name, float value) {
    return Message('P', KeyValue("float " + std::string(name), Pod(value)));
  }
  UlogWriter& ParamInt(std::string_view name, std::int32_t value) {
    return Message('P', KeyValue("int32_t " + std::string(name), Pod(value)));
  }
  UlogWriter& DefaultParamFloat(std::uint8_t default_types, std::string_view name, float value) {
    std::string p(1, static_cast<char>(default_types));
    return Message('Q', p + KeyValue("float " + std::string(name), Pod(value)));
  }
  UlogWriter& Subscribe(std::uint8_t multi_id, std::uint16_t msg_id, std::string_view name) {
    std::string p(1, static_cast<char>(multi_id));
    return Message('A', p + Pod(msg_id) + std::string(name));
  }
  UlogWriter& Unsubscribe(std::uint16_t msg_id) { return Message('R', Pod(msg_id)); }
  // `data` is the topic's bytes (timestamp first, as PX4 lays it out).
  UlogWriter& Data(std::uint16_t msg_id, std::string_view data) { return Message('D', Pod(msg_id) + std::string(data)); }
  UlogWriter& Logging(char level, std::uint64_t timestamp_us, std::string_view text) {
    return Message('L', std::string(1, level) + Pod(timestamp_us) + std::string(text));
  }
  UlogWriter& TaggedLogging(char level, std::uint16_t tag, std::uint64_t timestamp_us, std::string_view text) {
    return Message('C', std::string(1, level) + Pod(tag) + Pod(timestamp_us) + std::string(text));
  }
  UlogWriter& Dropout(std::uint16_t duration_ms) { return Message('O', Pod(duration_ms)); }
  UlogWriter& Sync() {
    const unsigned char magic[8] = {0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12};
    return Message('S', std::string_view(reinterpret_cast<const char*>(magic), 8));
  }
  // Any message, e.g. an unknown type or a deliberately malformed payload.
  UlogWriter& Message(char type, std::string_view payload) {
    offsets_.push_back(size_);
    const auto size = static_cast<std::uint16_t>(payload.size());
    PutPod(size);
    Put(std::string_view(&type, 1));
    Put(payload);
    return *this;
  }
  // Raw bytes (a cut message, garbage).
  UlogWriter& Raw(std::string_view bytes) {
    Put(bytes);
    return *this;
  }

  template <typename T>
  static std::string Pod(const T& value) {
    return std::string(reinterpret_cast<const char*>(&value), sizeof(T));
  }

  [[nodiscard]] const std::string& bytes() const { return bytes_; }
  [[nodiscard]] std::uint64_t size() const { return size_; }
  [[nodiscard]] const std::vector<std::uint64_t>& offsets() const { return offsets_; }

 private:
  static std::string KeyValue(std::string_view type_and_key, std::string_view value) {
    std::string p(1, static_cast<char>(type_and_key.size()));
    return p + std::string(type_and_key) + std::string(value);
  }
  template <typename T>
  void PutPod(const T& value) {
    Put(std::string_view(reinterpret_cast<const char*>(&value), sizeof(T)));
  }
  void Put(std::string_view bytes) {
    size_ += bytes.size();
    if (out_ != nullptr) {
      out_->write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    } else {
      bytes_.append(bytes);
    }
  }

  std::ostream* out_ = nullptr;
  std::string bytes_;
  std::uint64_t size_ = 0;
  std::vector<std::uint64_t> offsets_;
};

// The formats of PX4's estimator topics that `log export` reads by default,
// as a PX4 v1.14 log declares them: angular velocity, sensor_combined,
// attitude and local position.
inline void DeclarePx4EstimatorFormats(UlogWriter& w) {
  w.Format("vehicle_angular_velocity:uint64_t timestamp;uint64_t timestamp_sample;float[3] xyz;");
  w.Format("sensor_combined:uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;float[3] accelerometer_m_s2;"
           "uint8_t[4] _padding0;");
  w.Format("vehicle_attitude:uint64_t timestamp;float[4] q;");
  w.Format("vehicle_local_position:uint64_t timestamp;float x;float y;float z;float vx;float vy;float vz;");
}

}  // namespace servobench::testing
