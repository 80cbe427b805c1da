// The one gnuplot runner of report/ and the script helpers both plot writers use.
#include "gnuplot.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string_view>
#include <system_error>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

namespace servobench::server::internal {
namespace {

namespace fs = std::filesystem;

bool IsExecutable(const fs::path& p) { return ::access(p.c_str(), X_OK) == 0 && !fs::is_directory(p); }

}  // namespace

bool GnuplotOnPath() {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return false;
  std::string_view rest(path);
  while (true) {
    const std::size_t colon = rest.find(':');
    const std::string_view dir = rest.substr(0, colon);
    if (!dir.empty() && IsExecutable(fs::path(std::string(dir)) / "gnuplot")) return true;
    if (colon == std::string_view::npos) return false;
    rest.remove_prefix(colon + 1);
  }
}

std::string GpQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += '\'';
    out += c;
  }
  return out + "'";
}

void GpNum(std::string& out, double x) {
  if (!std::isfinite(x)) {
    out += "NaN";
    return;
  }
  char tmp[32];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, x, std::chars_format::general, 7);
  out.append(tmp, r.ptr);
}

void NoData(std::string& s, const std::string& message) {
  s += "set xrange [0:1]\nset yrange [0:1]\nset label 99 " + GpQuote(message) +
       " at graph 0.5, graph 0.5 center\nplot NaN notitle\nunset label 99\n";
}


Status RunGnuplotScript(const fs::path& script_file) {
  fs::path err_file = script_file;
  err_file.replace_extension(".err");
  std::error_code ec;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::string arg0 = "gnuplot", arg1 = script_file.string();
  char* argv[] = {arg0.data(), arg1.data(), nullptr};
  pid_t pid = -1;
  const int spawn_rc = ::posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  int status = -1;
  if (spawn_rc == 0) {
    while (::waitpid(pid, &status, 0) == -1 && errno == EINTR) {
    }
  }
  std::string err_text;
  {
    std::ifstream in(err_file);
    std::ostringstream ss;
    ss << in.rdbuf();
    err_text = ss.str();
  }
  fs::remove(err_file, ec);
  fs::remove(script_file, ec);
  if (spawn_rc != 0) {
    return Error("plots: cannot run gnuplot: " + std::string(std::strerror(spawn_rc)) + "; install gnuplot-nox");
  }
  const bool exited_ok = status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (exited_ok) return {};
  // gnuplot echoes the failing command and a caret line; keep the messages.
  {
    std::istringstream lines(err_text);
    std::string kept;
    for (std::string l; std::getline(lines, l);) {
      const std::size_t b = l.find_first_not_of(" \t^");
      if (b == std::string::npos || l.compare(b, 8, "gnuplot>") == 0) continue;
      if (!kept.empty()) kept += "; ";
      kept += l.substr(b);
    }
    err_text = kept.size() > 600 ? kept.substr(0, 600) + "..." : kept;
  }
  std::string msg = "plots: gnuplot failed";
  if (status != -1 && WIFEXITED(status)) msg += " (exit " + std::to_string(WEXITSTATUS(status)) + ")";
  if (status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 127) msg += "; install gnuplot-nox";
  if (!err_text.empty()) msg += ": " + err_text;
  return Error(msg);
}


}  // namespace servobench::server::internal
