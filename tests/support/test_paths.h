// Where a test finds the source tree (scenarios/, tests/data/, ...) and the
// executables of the build it belongs to, found at run time from the test
// executable's own path: the build tree is the nearest ancestor directory
// holding CMakeCache.txt, and the source tree is the one that cache names.
//
// Nothing is compiled in, so a test object file is the same in every clone
// of the repository (a compiler cache shared between clones hits), and a
// moved build tree still finds its sources.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

namespace servobench::testing {

// The build tree the running test executable lives in. Throws
// std::runtime_error when no ancestor holds CMakeCache.txt.
inline std::filesystem::path BuildDir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path p = std::filesystem::read_symlink("/proc/self/exe").parent_path();
    for (; !p.empty() && p != p.root_path(); p = p.parent_path()) {
      if (std::filesystem::exists(p / "CMakeCache.txt")) return p;
    }
    throw std::runtime_error("test_paths.h: no CMakeCache.txt above the test executable");
  }();
  return dir;
}

// The value of `KEY:TYPE=value` in the build tree's CMakeCache.txt, or "".
inline std::string CMakeCacheValue(const std::string& key) {
  std::ifstream in(BuildDir() / "CMakeCache.txt");
  const std::string prefix = key + ":";
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(prefix, 0) != 0) continue;
    const std::size_t eq = line.find('=');
    if (eq != std::string::npos) return line.substr(eq + 1);
  }
  return "";
}

// The source tree (the repository root).
inline std::filesystem::path SourceDir() {
  static const std::filesystem::path dir = [] {
    const std::string home = CMakeCacheValue("CMAKE_HOME_DIRECTORY");
    if (home.empty()) throw std::runtime_error("test_paths.h: CMakeCache.txt names no CMAKE_HOME_DIRECTORY");
    return std::filesystem::path(home);
  }();
  return dir;
}

// A built executable by its path inside the build tree, e.g. "client/servobench".
inline std::string BuiltExecutable(const std::string& relative) { return (BuildDir() / relative).string(); }

}  // namespace servobench::testing
