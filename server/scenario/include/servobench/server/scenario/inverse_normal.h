// The standard normal quantile Phi^-1(u): Wichura's algorithm AS 241
// (PPND16, Applied Statistics 37 (1988) 477-484), relative error about
// 1e-16 over (0, 1). The Saltelli design draws normal and log-normal
// fields through it (one unit value per field); -inf / +inf at 0 / 1, NaN
// outside [0, 1].
#pragma once

namespace servobench::server {

[[nodiscard]] double InverseStandardNormal(double u);

}  // namespace servobench::server
