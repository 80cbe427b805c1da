// Internal to server/: runs gnuplot on a script file (plots.cc, mc_stats.cc).
#pragma once

#include <filesystem>
#include <string>

namespace servobench::server::internal {

// Runs `gnuplot script_file` with stdin and stdout on /dev/null and stderr
// captured in a temporary file beside the script; deletes both files.
// Returns "" when gnuplot exits 0, else a message starting "plots: " with
// the exit status and gnuplot's own error lines (echoed commands and caret
// lines dropped, at most 600 characters), and "install gnuplot-nox" when it
// cannot be started.
[[nodiscard]] std::string RunGnuplotScript(const std::filesystem::path& script_file);

}  // namespace servobench::server::internal
