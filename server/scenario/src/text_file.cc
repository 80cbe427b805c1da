#include "servobench/server/scenario/text_file.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <system_error>

namespace servobench::server {

Result<std::string> ReadTextFile(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return Error("is a directory");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return Error(std::strerror(errno));
  std::string text;
  char buf[1 << 16];
  bool ok = true;
  for (;;) {
    const std::size_t n = std::fread(buf, 1, sizeof buf, f);
    text.append(buf, n);
    if (text.size() > kMaxTextFileBytes) {
      std::fclose(f);
      return Error("larger than 64 MiB");
    }
    if (n < sizeof buf) {
      ok = std::ferror(f) == 0;
      break;
    }
  }
  const int read_errno = errno;
  std::fclose(f);
  if (!ok) return Error(std::strerror(read_errno));
  return text;
}

Result<std::string> ReadFirstLine(const std::filesystem::path& path) {
  Result<std::string> text = ReadTextFile(path);
  if (!text) return text.error();
  std::string line = text->substr(0, text->find('\n'));
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  return line;
}

}  // namespace servobench::server
