#include "servobench/server/scenario/text_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace servobench::server {
namespace {

namespace fs = std::filesystem;

fs::path Dir() {
  const fs::path d = fs::temp_directory_path() / ("servobench_text_file_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(TextFileTest, ReadsBytesExactly) {
  const fs::path f = Dir() / "a.yaml";
  std::string content = "name: x\r\n";
  content.push_back('\0');
  content += std::string(200000, 'y');  // more than one read buffer
  std::ofstream(f, std::ios::binary) << content;
  std::string reason;
  const auto text = ReadTextFile(f, &reason);
  ASSERT_TRUE(text) << reason;
  EXPECT_EQ(*text, content);
  const auto line = ReadFirstLine(f);
  ASSERT_TRUE(line);
  EXPECT_EQ(*line, "name: x");
  fs::remove_all(Dir());
}

TEST(TextFileTest, SaysWhyItCannotRead) {
  std::string reason;
  EXPECT_FALSE(ReadTextFile("/nonexistent/servobench/x.yaml", &reason));
  EXPECT_EQ(reason, "No such file or directory");
  EXPECT_FALSE(ReadTextFile(Dir(), &reason));
  EXPECT_EQ(reason, "is a directory");
  const fs::path big = Dir() / "big.yaml";
  { std::ofstream(big, std::ios::binary) << "x"; }
  fs::resize_file(big, kMaxTextFileBytes + 1);  // sparse: cheap to make
  EXPECT_FALSE(ReadTextFile(big, &reason));
  EXPECT_EQ(reason, "larger than 64 MiB");
  EXPECT_FALSE(ReadFirstLine("/nonexistent/servobench/token", &reason));
  fs::remove_all(Dir());
}

}  // namespace
}  // namespace servobench::server
