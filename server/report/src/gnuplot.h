// Internal to report/: the one gnuplot runner (plots.cc, mc_plots.cc) and the
// helpers both write their scripts with.
#pragma once

#include <filesystem>
#include <string>

#include "servobench/common/result.h"

namespace servobench::server::internal {

// True when an executable `gnuplot` is on PATH.
[[nodiscard]] bool GnuplotOnPath();

// gnuplot single-quoted string: no escapes, '' is a quote.
[[nodiscard]] std::string GpQuote(const std::string& s);

// Plot data: 7 significant digits are plenty for a picture; a non-finite
// value is written NaN, which breaks a line.
void GpNum(std::string& out, double x);

// An empty frame with a message, for a plot without data (gnuplot refuses to
// autoscale an empty range).
void NoData(std::string& s, const std::string& message);

// Runs `gnuplot script_file` with stdin and stdout on /dev/null and stderr
// captured in a temporary file beside the script; deletes both files.
// Succeeds when gnuplot exits 0, else fails with a message starting
// "plots: " with the exit status and gnuplot's own error lines (echoed
// commands and caret lines dropped, at most 600 characters), and "install
// gnuplot-nox" when it cannot be started.
[[nodiscard]] Status RunGnuplotScript(const std::filesystem::path& script_file);

}  // namespace servobench::server::internal
