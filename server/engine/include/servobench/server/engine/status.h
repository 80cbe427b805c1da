// How bad a vehicle or segment status is, for "the worst status wins"
// (a vehicle's status from its segments, the worst trials of a Monte Carlo):
// converged 0, not_converged 1, lost_target 2, diverged 3, crashed 4,
// numerical_error 5, controller_* (controller_error, controller_timeout,
// controller_disconnected; recording.h) and error 6. An unknown status
// counts as error.
#pragma once

#include <string_view>

namespace servobench::server {

[[nodiscard]] constexpr int StatusSeverity(std::string_view status) {
  if (status == "converged") return 0;
  if (status == "not_converged") return 1;
  if (status == "lost_target") return 2;
  if (status == "diverged") return 3;
  if (status == "crashed") return 4;
  if (status == "numerical_error") return 5;
  return 6;
}

}  // namespace servobench::server
