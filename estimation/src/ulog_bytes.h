// Internal to the ULog reader: little-endian loads from a byte buffer.
#pragma once

#include <cstdint>
#include <cstring>

namespace servobench::estimation {

template <typename T>
T Load(const std::uint8_t* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

}  // namespace servobench::estimation
