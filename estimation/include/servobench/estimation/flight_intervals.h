// Which parts of a flight log identification uses: the airborne ones. Real
// logs include time on the ground before take-off and after landing, where
// the ground carries the weight and the model of (6a)/(6c) does not hold;
// fitted across them, the specific-force model explains the log worse than
// its mean.
//
// Windows chosen by hand (`identify --window T0:T1`, repeatable, in t_s)
// are used as they are. Otherwise a row is on the ground when
//   - its summed actuator command is below `ground_command_fraction` of the
//     hover level, the median command over the rows above 30% of the
//     largest: idle or stopped rotors fall far below hover, a flight does
//     not stay there; or
//   - the log has a ground-contact column (PX4 vehicle_land_detected, written
//     by `log export`) and it is non-zero or unknown (NaN) there; or
//   - it follows a ground row before the command first reaches the hover
//     level (spin-up: until the thrust carries the weight, the ground carries
//     the rest; PX4's land detector reports take-off when the motors spin up).
// The airborne stretches between ground rows become the intervals, each
// trimmed by `margin_s` where it meets the ground (lift-off and touch-down),
// and dropped when shorter than `min_length_s`. A log without ground rows is
// one interval, the whole log.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "servobench/common/result.h"
#include "servobench/estimation/flight_log.h"

namespace servobench::estimation {

struct TimeInterval {
  double start_s = 0.0;
  double end_s = 0.0;
  [[nodiscard]] bool Contains(double t) const { return t >= start_s && t <= end_s; }
};

enum class IntervalSource { kWholeLog, kWindows, kGroundColumn, kCommandHeuristic };
// "whole log", "--window", "on_ground column", "command heuristic".
[[nodiscard]] std::string_view ToString(IntervalSource source);

struct IntervalOptions {
  std::vector<TimeInterval> windows;  // non-empty: exactly these (clipped to the log, overlaps merged)
  double margin_s = 0.5;
  double min_length_s = 1.0;
  double ground_command_fraction = 0.6;

  // ok when valid, else the Error "interval.<field>: reason, got value".
  [[nodiscard]] Status Validate() const;
};

struct FlightIntervals {
  IntervalSource source = IntervalSource::kWholeLog;
  std::vector<TimeInterval> intervals;  // sorted, disjoint, inside the log
  double excluded_s = 0.0;              // log time not in any interval
};

// `command_level[k]` is row k's summed actuator command (any unit: only its
// ratio to the median matters). An error when nothing airborne remains or a
// window is invalid or outside the log, naming it.
[[nodiscard]] Result<FlightIntervals> SelectFlightIntervals(const FlightLog& log,
                                                            const std::vector<double>& command_level,
                                                            const IntervalOptions& options);

}  // namespace servobench::estimation
