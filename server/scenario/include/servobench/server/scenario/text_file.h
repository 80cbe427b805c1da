// Whole-file reads for the loaders and the commands (scenario, Monte Carlo
// and model files, submitted scenarios, token files).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>

#include "servobench/common/result.h"

namespace servobench::server {

// Files larger than this are refused rather than read into memory.
inline constexpr std::size_t kMaxTextFileBytes = std::size_t{64} << 20;

// The file's bytes, or an Error whose message is why, without the path (the
// caller names the file and its role): strerror's text ("No such file or
// directory"), "is a directory", or "larger than 64 MiB".
Result<std::string> ReadTextFile(const std::filesystem::path& path);

// The first line, without trailing '\r' and spaces (a token file); errors as
// ReadTextFile's.
Result<std::string> ReadFirstLine(const std::filesystem::path& path);

}  // namespace servobench::server
