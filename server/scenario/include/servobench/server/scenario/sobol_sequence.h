// The Sobol' low-discrepancy sequence (Sobol' 1967), base 2, 32 bits, in up
// to kSobolMaxDimensions dimensions, with a random digital shift.
//
// Direction numbers: Joe & Kuo (2008), new-joe-kuo-6.21201, rows 2..256
// (src/sobol_directions.inc says where they come from). Dimension d's
// direction integers v_d[b] (b = 0..31) follow Bratley & Fox (1988):
// v_d[b] = m_(b+1) 2^(31-b) for b < s, then the recurrence of the
// primitive polynomial. Point j is x_d(j) = XOR of v_d[b] over the set bits
// b of gray(j) = j ^ (j >> 1): the Gray-code order of Antonov & Saleev
// (1979), whose first 2^m points are the same set as in the natural order.
// Computed directly from j, so any trial can be expanded alone.
//
// Scrambling: a random digital shift. Each dimension d has a 32-bit mask
// (the high 32 bits of the d-th output of std::mt19937_64(seed)) that is
// XORed into every coordinate; the unit value is (x ^ mask + 1/2) 2^-32.
// Why this one: it keeps every block of 2^m consecutive points a (t, m, s)
// net (the balance the Saltelli estimators rely on), it moves the point at
// the origin (u = 0 has no normal quantile) and the +1/2 keeps every u in
// (0, 1); a different seed gives an independent replicate of the design.
// Owen's nested scrambling would improve the convergence rate for smooth
// integrands, but a closed-loop flight through clamps, rounded latencies
// and sensor noise is not smooth, and the shift is one XOR to replay.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::server {

inline constexpr int kSobolMaxDimensions = 256;

class SobolSequence {
 public:
  // dimensions in [1, kSobolMaxDimensions].
  [[nodiscard]] static Result<SobolSequence> Create(int dimensions);

  [[nodiscard]] int dimensions() const { return static_cast<int>(directions_.size()); }
  // Coordinate d (0-based) of point `index`, unshifted, as a 32-bit integer (x / 2^32 in [0, 1)).
  [[nodiscard]] std::uint32_t Coordinate(std::uint32_t index, int d) const;

 private:
  explicit SobolSequence(std::vector<std::array<std::uint32_t, 32>> directions)
      : directions_(std::move(directions)) {}
  std::vector<std::array<std::uint32_t, 32>> directions_;  // v_d[b]
};

// The digital-shift masks of the first `dimensions` dimensions for `seed`.
[[nodiscard]] std::vector<std::uint32_t> DigitalShiftMasks(std::uint64_t seed, int dimensions);

// (x ^ mask + 1/2) 2^-32: in (0, 1).
[[nodiscard]] double ShiftedUnit(std::uint32_t x, std::uint32_t mask);

}  // namespace servobench::server
