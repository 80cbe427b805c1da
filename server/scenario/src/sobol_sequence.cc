// The Sobol' sequence and its digital shift (scenario/sobol_sequence.h).
#include "servobench/server/scenario/sobol_sequence.h"

#include <algorithm>
#include <iterator>
#include <random>
#include <string>

namespace servobench::server {
namespace {

struct DirectionRow {
  int d;                    // dimension, 1-based as in the file
  int s;                    // degree of the primitive polynomial
  std::uint32_t a;          // its inner coefficients, c_1 most significant
  std::array<std::uint32_t, 16> m;  // m_1 .. m_s
};

constexpr DirectionRow kRows[] = {
#include "sobol_directions.inc"
};
static_assert(std::size(kRows) == kSobolMaxDimensions - 1);

// v[b] for b = 0..31 of one dimension (Bratley & Fox 1988, with 32 bits).
std::array<std::uint32_t, 32> Directions(const DirectionRow& row) {
  std::array<std::uint32_t, 32> v{};
  const int s = row.s;
  for (int b = 0; b < s && b < 32; ++b) v[b] = row.m[static_cast<std::size_t>(b)] << (31 - b);
  for (int b = s; b < 32; ++b) {
    std::uint32_t x = v[b - s] ^ (v[b - s] >> s);
    for (int k = 1; k < s; ++k) {
      if ((row.a >> (s - 1 - k)) & 1u) x ^= v[b - k];
    }
    v[b] = x;
  }
  return v;
}

}  // namespace

Result<SobolSequence> SobolSequence::Create(int dimensions) {
  if (dimensions < 1 || dimensions > kSobolMaxDimensions) {
    return Error("Sobol' sequence: dimensions must be in [1, " + std::to_string(kSobolMaxDimensions) + "], got " +
                 std::to_string(dimensions));
  }
  std::vector<std::array<std::uint32_t, 32>> directions(static_cast<std::size_t>(dimensions));
  for (int b = 0; b < 32; ++b) directions[0][static_cast<std::size_t>(b)] = 1u << (31 - b);  // van der Corput
  for (int d = 1; d < dimensions; ++d) directions[static_cast<std::size_t>(d)] = Directions(kRows[d - 1]);
  return SobolSequence(std::move(directions));
}

std::uint32_t SobolSequence::Coordinate(std::uint32_t index, int d) const {
  const std::array<std::uint32_t, 32>& v = directions_[static_cast<std::size_t>(d)];
  std::uint32_t gray = index ^ (index >> 1);
  std::uint32_t x = 0;
  for (int b = 0; gray != 0; ++b, gray >>= 1) {
    if (gray & 1u) x ^= v[static_cast<std::size_t>(b)];
  }
  return x;
}

std::vector<std::uint32_t> DigitalShiftMasks(std::uint64_t seed, int dimensions) {
  std::mt19937_64 rng(seed);
  std::vector<std::uint32_t> masks(static_cast<std::size_t>(std::max(dimensions, 0)));
  for (std::uint32_t& m : masks) m = static_cast<std::uint32_t>(rng() >> 32);
  return masks;
}

double ShiftedUnit(std::uint32_t x, std::uint32_t mask) {
  return (static_cast<double>(x ^ mask) + 0.5) * 0x1.0p-32;
}

}  // namespace servobench::server
