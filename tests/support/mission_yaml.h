// Scenario text of a chosen flight length, for tests and benchmarks that
// need a job to run for a while (or only briefly). No GoogleTest: the
// benchmarks use it too.
#pragma once

#include <fstream>
#include <sstream>
#include <string>

#include "test_paths.h"

namespace servobench::testing {

// `yaml` with every mission segment's duration set to `segment_s`; the
// segments are flow maps that go on after it (`{..., duration_s: X, ...}`),
// as in the shipped scenarios.
inline std::string WithSegmentDuration(const std::string& yaml, double segment_s) {
  std::istringstream in(yaml);
  std::string out;
  for (std::string line; std::getline(in, line);) {
    const auto pos = line.find("duration_s: ");
    if (pos != std::string::npos) {
      line = line.substr(0, pos) + "duration_s: " + std::to_string(segment_s) + line.substr(line.find(',', pos));
    }
    out += line + "\n";
  }
  return out;
}

// The shipped scenarios/paper_sim.yaml, every segment `segment_s` long.
inline std::string PaperSimWithSegments(double segment_s) {
  std::ifstream in(SourceDir() / "scenarios" / "paper_sim.yaml");
  std::ostringstream text;
  text << in.rdbuf();
  return WithSegmentDuration(text.str(), segment_s);
}

}  // namespace servobench::testing
