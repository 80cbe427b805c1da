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
  const auto text = ReadTextFile(f);
  ASSERT_TRUE(text) << text.error().message;
  EXPECT_EQ(*text, content);
  const auto line = ReadFirstLine(f);
  ASSERT_TRUE(line);
  EXPECT_EQ(*line, "name: x");
  fs::remove_all(Dir());
}

TEST(TextFileTest, SaysWhyItCannotRead) {
  const auto missing = ReadTextFile("/nonexistent/servobench/x.yaml");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().message, "No such file or directory");
  const auto directory = ReadTextFile(Dir());
  ASSERT_FALSE(directory);
  EXPECT_EQ(directory.error().message, "is a directory");
  const fs::path big = Dir() / "big.yaml";
  { std::ofstream(big, std::ios::binary) << "x"; }
  fs::resize_file(big, kMaxTextFileBytes + 1);  // sparse: cheap to make
  const auto too_big = ReadTextFile(big);
  ASSERT_FALSE(too_big);
  EXPECT_EQ(too_big.error().message, "larger than 64 MiB");
  const auto no_token = ReadFirstLine("/nonexistent/servobench/token");
  ASSERT_FALSE(no_token);
  EXPECT_EQ(no_token.error().message, "No such file or directory");
  fs::remove_all(Dir());
}

}  // namespace
}  // namespace servobench::server
