// Airborne intervals of a flight log: see flight_intervals.h.
#include "servobench/estimation/flight_intervals.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace servobench::estimation {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

double Span(const std::vector<TimeInterval>& intervals) {
  double s = 0.0;
  for (const TimeInterval& i : intervals) s += i.end_s - i.start_s;
  return s;
}

// The hand-chosen windows clipped to [t_first, t_last], sorted and merged.
Result<std::vector<TimeInterval>> ClipWindows(const std::vector<TimeInterval>& windows, double t_first,
                                              double t_last) {
  std::vector<TimeInterval> out;
  for (const TimeInterval& w : windows) {
    const std::string name = "--window " + Num(w.start_s) + ":" + Num(w.end_s);
    if (w.end_s < t_first || w.start_s > t_last) {
      return Error(name + ": outside the log's [" + Num(t_first) + ", " + Num(t_last) + "] s");
    }
    out.push_back({std::max(w.start_s, t_first), std::min(w.end_s, t_last)});
  }
  std::sort(out.begin(), out.end(), [](const TimeInterval& a, const TimeInterval& b) { return a.start_s < b.start_s; });
  std::vector<TimeInterval> merged;
  for (const TimeInterval& w : out) {
    if (!merged.empty() && w.start_s <= merged.back().end_s) {
      merged.back().end_s = std::max(merged.back().end_s, w.end_s);
    } else {
      merged.push_back(w);
    }
  }
  return merged;
}

// The median summed command over the rows above 30% of the largest: the
// flight's hover level (idle rotors on the ground stay below; a flight's
// largest command is rarely above twice hover). 0 when nothing is commanded.
double MedianActiveCommand(const std::vector<double>& level) {
  const double max_level = *std::max_element(level.begin(), level.end());
  std::vector<double> active;
  for (double c : level) {
    if (c > 0.3 * max_level) active.push_back(c);
  }
  if (active.empty()) return 0.0;
  std::nth_element(active.begin(), active.begin() + static_cast<std::ptrdiff_t>(active.size() / 2), active.end());
  return active[active.size() / 2];
}

// Spin-up: after a ground row the vehicle stays on the ground until the
// command first reaches the hover level (its thrust carries the weight).
void ExtendGroundThroughSpinUp(const std::vector<double>& level, double hover, std::vector<bool>* ground) {
  std::vector<bool>& g = *ground;
  for (std::size_t k = 1; k < g.size(); ++k) {
    if (g[k - 1] && !g[k] && level[k] < hover) g[k] = true;
  }
}

// The airborne runs between ground rows, trimmed next to the ground, the short ones dropped.
std::vector<TimeInterval> AirborneRuns(const FlightLog& log, const std::vector<bool>& ground,
                                       const IntervalOptions& options) {
  const auto& s = log.samples;
  std::vector<TimeInterval> out;
  std::size_t k = 0;
  while (k < s.size()) {
    if (ground[k]) {
      ++k;
      continue;
    }
    std::size_t end = k;
    while (end + 1 < s.size() && !ground[end + 1]) ++end;
    TimeInterval run{s[k].t_s, s[end].t_s};
    if (k > 0) run.start_s += options.margin_s;
    if (end + 1 < s.size()) run.end_s -= options.margin_s;
    if (run.end_s - run.start_s >= options.min_length_s) out.push_back(run);
    k = end + 1;
  }
  return out;
}

}  // namespace

std::string_view ToString(IntervalSource source) {
  switch (source) {
    case IntervalSource::kWholeLog: return "whole log";
    case IntervalSource::kWindows: return "--window";
    case IntervalSource::kGroundColumn: return "on_ground column";
    case IntervalSource::kCommandHeuristic: return "command heuristic";
  }
  return "whole log";
}

Status IntervalOptions::Validate() const {
  for (const TimeInterval& w : windows) {
    if (!std::isfinite(w.start_s) || !std::isfinite(w.end_s) || !(w.end_s > w.start_s)) {
      return Error("interval.windows: each window needs finite T0 < T1, got " + Num(w.start_s) + ":" + Num(w.end_s));
    }
  }
  if (!(margin_s >= 0.0) || !std::isfinite(margin_s)) return Error("interval.margin_s: must be >= 0, got " + Num(margin_s));
  if (!(min_length_s > 0.0) || !std::isfinite(min_length_s))
    return Error("interval.min_length_s: must be > 0, got " + Num(min_length_s));
  if (!(ground_command_fraction > 0.0 && ground_command_fraction < 1.0))
    return Error("interval.ground_command_fraction: must be in (0, 1), got " + Num(ground_command_fraction));
  return {};
}

Result<FlightIntervals> SelectFlightIntervals(const FlightLog& log, const std::vector<double>& command_level,
                                              const IntervalOptions& options) {
  if (Status err = options.Validate(); !err) return err.error();
  const auto& s = log.samples;
  if (s.size() < 2 || command_level.size() != s.size()) return Error("flight log: too few rows to choose intervals");
  const double t_first = s.front().t_s, t_last = s.back().t_s;
  FlightIntervals out;
  if (!options.windows.empty()) {
    Result<std::vector<TimeInterval>> windows = ClipWindows(options.windows, t_first, t_last);
    if (!windows) return windows.error();
    out.source = IntervalSource::kWindows;
    out.intervals = std::move(*windows);
  } else {
    const double hover = MedianActiveCommand(command_level);
    std::vector<bool> ground(s.size());
    out.source = log.columns.on_ground ? IntervalSource::kGroundColumn : IntervalSource::kCommandHeuristic;
    for (std::size_t k = 0; k < s.size(); ++k) {
      const bool idle = !(command_level[k] >= options.ground_command_fraction * hover) || hover == 0.0;
      ground[k] = idle || (log.columns.on_ground && !(s[k].on_ground == 0.0));
    }
    ExtendGroundThroughSpinUp(command_level, hover, &ground);
    if (std::none_of(ground.begin(), ground.end(), [](bool g) { return g; })) {
      out.source = IntervalSource::kWholeLog;
      out.intervals = {{t_first, t_last}};
    } else {
      out.intervals = AirborneRuns(log, ground, options);
    }
    if (out.intervals.empty()) {
      return Error("flight log: no airborne part of at least " + Num(options.min_length_s) + " s (by the " +
                   std::string(ToString(out.source)) + "); choose the intervals with --window T0:T1");
    }
  }
  out.excluded_s = (t_last - t_first) - Span(out.intervals);
  return out;
}

}  // namespace servobench::estimation
