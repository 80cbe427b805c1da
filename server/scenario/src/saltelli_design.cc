// The Saltelli design: trial number -> (base sample, role) -> unit point
// (scenario/saltelli_design.h).
#include "servobench/server/scenario/saltelli_design.h"

#include <stdexcept>
#include <string>

namespace servobench::server {

SaltelliCell SaltelliCellOf(std::int64_t trial, int k) {
  if (trial < 0 || k < 1) throw std::invalid_argument("SaltelliCellOf: trial >= 0 and k >= 1 required");
  const std::int64_t per = SaltelliTrialsPerSample(k);
  SaltelliCell cell;
  cell.base_sample = trial / per;
  const std::int64_t r = trial % per;
  if (r == 0) {
    cell.role = SaltelliRole::kA;
  } else if (r == per - 1) {
    cell.role = SaltelliRole::kB;
  } else {
    cell.role = SaltelliRole::kAB;
    cell.column = static_cast<int>(r - 1);
  }
  return cell;
}

std::uint64_t SaltelliSeed(std::uint64_t base_seed, std::int64_t trial, int k) {
  const SaltelliCell cell = SaltelliCellOf(trial, k);
  return base_seed + 2 * static_cast<std::uint64_t>(cell.base_sample) + (cell.role == SaltelliRole::kB ? 1 : 0);
}

Result<SaltelliDesign> SaltelliDesign::Create(int k, std::uint64_t base_seed) {
  if (k < 1 || k > kSobolMaxDimensions / 2) {
    return Error("Saltelli design: the number of sampled fields must be in [1, " +
                 std::to_string(kSobolMaxDimensions / 2) + "], got " + std::to_string(k));
  }
  Result<SobolSequence> sobol = SobolSequence::Create(2 * k);
  if (!sobol) return sobol.error();
  return SaltelliDesign(k, std::move(sobol).value(), DigitalShiftMasks(base_seed, 2 * k));
}

std::vector<double> SaltelliDesign::UnitPoint(std::int64_t trial) const {
  const SaltelliCell cell = SaltelliCellOf(trial, k_);
  if (cell.base_sample > static_cast<std::int64_t>(UINT32_MAX))
    throw std::invalid_argument("Saltelli design: base sample " + std::to_string(cell.base_sample) + " beyond 2^32 - 1");
  const auto j = static_cast<std::uint32_t>(cell.base_sample);
  auto unit = [&](int d) { return ShiftedUnit(sobol_.Coordinate(j, d), masks_[static_cast<std::size_t>(d)]); };
  std::vector<double> u(static_cast<std::size_t>(k_));
  for (int i = 0; i < k_; ++i) {
    const bool from_b = cell.role == SaltelliRole::kB || (cell.role == SaltelliRole::kAB && cell.column == i);
    u[static_cast<std::size_t>(i)] = unit(from_b ? k_ + i : i);
  }
  return u;
}

}  // namespace servobench::server
