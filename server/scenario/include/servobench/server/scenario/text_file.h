// Whole-file reads for the loaders and the commands (scenario, Monte Carlo
// and model files, submitted scenarios, token files).
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>

namespace servobench::server {

// Files larger than this are refused rather than read into memory.
inline constexpr std::size_t kMaxTextFileBytes = std::size_t{64} << 20;

// The file's bytes, or nullopt with `*reason` (when given) set to why:
// strerror's text ("No such file or directory"), "is a directory", or
// "larger than 64 MiB".
[[nodiscard]] std::optional<std::string> ReadTextFile(const std::filesystem::path& path,
                                                      std::string* reason = nullptr);

// The first line, without trailing '\r' and spaces (a token file).
[[nodiscard]] std::optional<std::string> ReadFirstLine(const std::filesystem::path& path,
                                                       std::string* reason = nullptr);

}  // namespace servobench::server
