// The Saltelli design of a Monte Carlo study with `design: sobol_saltelli`
// (Saltelli 2002; Saltelli et al. 2010): N base samples of k sampled
// fields, k + 2 trials each, from a digitally shifted Sobol' sequence in 2k
// dimensions (sobol_sequence.h, shift seeded with base_seed).
//
// Base sample j has two points in [0, 1)^k: A_j (coordinates 0..k-1 of
// Sobol' point j) and B_j (coordinates k..2k-1). Its trials, in SALib's
// order, are t = j (k + 2) + r:
//   r = 0          A_j
//   r = 1 + i      AB_j^(i): A_j with coordinate i taken from B_j (i = 0..k-1)
//   r = k + 1      B_j
// so any prefix of the trials holds whole base samples, and a trial is
// computed from its number alone (`servobench run --trial t` replays it).
//
// Noise seed (sensor and estimator noise): base_seed + 2j for the A side
// (A_j and every AB_j^(i)), base_seed + 2j + 1 for B_j. The noise is then
// one more input that the AB trials share with A: f(A_j) - f(AB_j^(i))
// changes only field i (the Jansen total index of i, noise held), and
// f(B_j) shares nothing but field i with f(AB_j^(i)) (the first-order
// estimator). What the noise itself explains stays in the variance no
// single field explains.
#pragma once

#include <cstdint>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/server/scenario/sobol_sequence.h"

namespace servobench::server {

enum class SaltelliRole { kA, kAB, kB };

struct SaltelliCell {
  std::int64_t base_sample = 0;  // j
  SaltelliRole role = SaltelliRole::kA;
  int column = -1;               // i for kAB, else -1
};

// Trials per base sample: k + 2.
[[nodiscard]] constexpr std::int64_t SaltelliTrialsPerSample(int k) { return static_cast<std::int64_t>(k) + 2; }

// The cell of trial t >= 0 for k >= 1 fields.
[[nodiscard]] SaltelliCell SaltelliCellOf(std::int64_t trial, int k);

// The noise seed of trial t (above).
[[nodiscard]] std::uint64_t SaltelliSeed(std::uint64_t base_seed, std::int64_t trial, int k);

class SaltelliDesign {
 public:
  // k in [1, kSobolMaxDimensions / 2].
  [[nodiscard]] static Result<SaltelliDesign> Create(int k, std::uint64_t base_seed);

  [[nodiscard]] int fields() const { return k_; }
  // The k unit values (each in (0, 1)) of trial t; t / (k + 2) must be below 2^32.
  [[nodiscard]] std::vector<double> UnitPoint(std::int64_t trial) const;

 private:
  SaltelliDesign(int k, SobolSequence sobol, std::vector<std::uint32_t> masks)
      : k_(k), sobol_(std::move(sobol)), masks_(std::move(masks)) {}
  int k_;
  SobolSequence sobol_;
  std::vector<std::uint32_t> masks_;
};

}  // namespace servobench::server
