// Scratch directories and whole-file reads for tests.
//
// Every scratch directory of a test process lives under one root,
// <::testing::TempDir()>/servobench_test_<pid> (the pid keeps the processes
// of `ctest -j` apart), and that root is removed after the last test of the
// binary (a gtest global environment, registered by this header). A test
// that cleans up after itself may still remove its own directory.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace servobench::testing {

// This process's scratch root (not created here; FreshDir creates it).
inline std::filesystem::path ScratchRoot() {
  // Built in steps: GCC 12 warns falsely (-Wrestrict) on "literal" + std::to_string(...).
  std::string leaf = "servobench_test_";
  leaf += std::to_string(::getpid());
  return std::filesystem::path(::testing::TempDir()) / leaf;
}

// ScratchRoot() / name, emptied: whatever was there (a directory or a file)
// is removed. The root is created, so the caller can put a file or a
// directory at the returned path; the path itself is created only when
// `create` is true (a data dir left absent tests that the code creates it).
inline std::filesystem::path FreshDir(const std::string& name, bool create = false) {
  const std::filesystem::path dir = ScratchRoot() / name;
  std::filesystem::create_directories(dir.parent_path());
  std::filesystem::remove_all(dir);
  if (create) std::filesystem::create_directories(dir);
  return dir;
}

// Removes ScratchRoot() after the last test; errors (nothing there) are ignored.
class RemoveScratchRoot : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(ScratchRoot(), ec);
  }
};
// One registration per test binary (an inline variable has one instance per program).
inline ::testing::Environment* const kRemoveScratchRoot = ::testing::AddGlobalTestEnvironment(new RemoveScratchRoot);

// The whole file, byte for byte (binary mode); "" when it cannot be read.
inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// The file's lines, without their '\n'; empty when it cannot be read.
inline std::vector<std::string> ReadLines(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// The numbers of a CSV file after its header line, one vector per row
// (strtod of each cell); empty when the file cannot be read or a row does
// not have `columns` cells.
inline std::vector<std::vector<double>> ReadNumericCsv(const std::filesystem::path& path, std::size_t columns) {
  std::vector<std::string> lines = ReadLines(path);
  std::vector<std::vector<double>> rows;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::istringstream fields(lines[i]);
    std::vector<double> v;
    for (std::string cell; std::getline(fields, cell, ',');) v.push_back(std::strtod(cell.c_str(), nullptr));
    if (v.size() != columns) return {};
    rows.push_back(std::move(v));
  }
  return rows;
}

}  // namespace servobench::testing
