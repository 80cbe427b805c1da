// The Sobol' sequence, its digital shift and the normal quantile the
// Saltelli design samples through (scenario/sobol_sequence.h, inverse_normal.h).
#include "servobench/server/scenario/sobol_sequence.h"

#include <gtest/gtest.h>

#include <boost/random/sobol.hpp>

#include <cmath>
#include <cstdint>
#include <set>
#include <vector>

#include "servobench/server/scenario/inverse_normal.h"

namespace servobench::server {
namespace {

// A typo in one of the 255 transcribed rows of direction numbers would
// silently spoil the design's balance: every point of every dimension must
// equal Boost.Random's generator, built independently on the same Joe & Kuo
// data. Boost skips the point 0 and starts at point 1 (same Gray-code order).
TEST(SobolSequence, EqualsBoostsGeneratorInEveryDimension) {
  const Result<SobolSequence> sobol = SobolSequence::Create(kSobolMaxDimensions);
  ASSERT_TRUE(sobol) << sobol.error().message;
  boost::random::sobol_engine<std::uint32_t, 32> boost_sobol(kSobolMaxDimensions);
  for (std::uint32_t j = 1; j <= 2048; ++j) {
    for (int d = 0; d < kSobolMaxDimensions; ++d) {
      ASSERT_EQ(sobol->Coordinate(j, d), boost_sobol()) << "point " << j << ", dimension " << d;
    }
  }
  for (int d = 0; d < kSobolMaxDimensions; ++d) EXPECT_EQ(sobol->Coordinate(0, d), 0u);
  // Far into the sequence, computed directly from the index.
  boost_sobol.seed(999'999);  // the next output is point 1,000,000
  for (int d = 0; d < kSobolMaxDimensions; ++d) EXPECT_EQ(sobol->Coordinate(1'000'000, d), boost_sobol()) << d;
}

TEST(SobolSequence, RefusesDimensionsOutOfRange) {
  EXPECT_FALSE(SobolSequence::Create(0));
  const Result<SobolSequence> too_many = SobolSequence::Create(kSobolMaxDimensions + 1);
  ASSERT_FALSE(too_many);
  EXPECT_EQ(too_many.error().message, "Sobol' sequence: dimensions must be in [1, 256], got 257");
}

// The balance the estimators rely on: the first 2^m points put exactly one
// coordinate in each of the 2^m equal intervals, in every dimension, with
// or without the digital shift.
TEST(SobolSequence, ShiftedPointsStayStratified) {
  const Result<SobolSequence> sobol = SobolSequence::Create(kSobolMaxDimensions);
  ASSERT_TRUE(sobol);
  const std::vector<std::uint32_t> masks = DigitalShiftMasks(7, kSobolMaxDimensions);
  constexpr int kM = 10;
  for (int d = 0; d < kSobolMaxDimensions; ++d) {
    std::set<int> cells, shifted;
    for (std::uint32_t j = 0; j < (1u << kM); ++j) {
      cells.insert(static_cast<int>(sobol->Coordinate(j, d) >> (32 - kM)));
      const double u = ShiftedUnit(sobol->Coordinate(j, d), masks[static_cast<std::size_t>(d)]);
      ASSERT_GT(u, 0.0);
      ASSERT_LT(u, 1.0);
      shifted.insert(static_cast<int>(std::floor(u * (1 << kM))));
    }
    EXPECT_EQ(cells.size(), 1u << kM) << d;
    EXPECT_EQ(shifted.size(), 1u << kM) << d;
  }
  // The masks depend on the seed and are the same for the same seed.
  EXPECT_EQ(DigitalShiftMasks(7, 4), DigitalShiftMasks(7, 4));
  EXPECT_NE(DigitalShiftMasks(7, 4), DigitalShiftMasks(8, 4));
  EXPECT_DOUBLE_EQ(ShiftedUnit(0, 0), 0.5 * 0x1.0p-32);
  EXPECT_DOUBLE_EQ(ShiftedUnit(0, 0xFFFFFFFFu), 1.0 - 0.5 * 0x1.0p-32);
}

// A normal field of the Saltelli design is its quantile at the unit value:
// Phi(InverseStandardNormal(u)) must give u back, deep into both tails.
TEST(InverseStandardNormal, InvertsTheNormalDistribution) {
  auto phi = [](double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); };
  for (double u = 1e-300; u < 0.5; u *= 3.7) {
    const double x = InverseStandardNormal(u);
    // A relative error e in x is one of about x^2 e in Phi(x).
    EXPECT_NEAR(phi(x) / u, 1.0, 1e-15 * (2.0 + x * x)) << u;
  }
  // Symmetric where 1 - u is exact.
  for (int k = 1; k < 1024; ++k) EXPECT_EQ(InverseStandardNormal(1.0 - k / 1024.0), -InverseStandardNormal(k / 1024.0));
  for (double u = 0.01; u < 1.0; u += 0.01) EXPECT_NEAR(phi(InverseStandardNormal(u)), u, 3e-16) << u;
  EXPECT_NEAR(InverseStandardNormal(0.975), 1.959963984540054, 1e-15);
  EXPECT_EQ(InverseStandardNormal(0.5), 0.0);
  EXPECT_EQ(InverseStandardNormal(0.0), -INFINITY);
  EXPECT_EQ(InverseStandardNormal(1.0), INFINITY);
  EXPECT_TRUE(std::isnan(InverseStandardNormal(1.5)));
  EXPECT_TRUE(std::isnan(InverseStandardNormal(NAN)));
}

}  // namespace
}  // namespace servobench::server
