// A servobench-server *process* for end-to-end tests that need what only the
// executable does (its command line, --plugin-dir): started by the
// constructor on 127.0.0.1 with a free port (`--listen 127.0.0.1:0`) and the
// given extra arguments; the constructor reads its stdout up to the
// "listening on" line (at most 60 s) and keeps every line before it
// (start-up messages such as the plugins it loaded). The destructor sends
// SIGTERM and waits for the process. When the server exits before listening
// (bad arguments), started() is false and exit_code() and the captured
// stdout and stderr say why.
//
// Loopback tests that can run the service in-process use running_service.h.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "test_paths.h"

namespace servobench::testing {

class ServerProcess {
 public:
  explicit ServerProcess(const std::vector<std::string>& args) {
    int out[2], err[2];
    if (::pipe(out) != 0 || ::pipe(err) != 0) return;
    std::vector<std::string> argv_text = {BuiltExecutable("server/apps/servobench-server"), "--listen",
                                          "127.0.0.1:0"};
    argv_text.insert(argv_text.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : argv_text) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(out[1], STDOUT_FILENO);
      ::dup2(err[1], STDERR_FILENO);
      ::close(out[0]);
      ::close(err[0]);
      ::close(out[1]);
      ::close(err[1]);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(out[1]);
    ::close(err[1]);
    out_ = out[0];
    err_ = err[0];
    ::fcntl(err_, F_SETFL, ::fcntl(err_, F_GETFL) | O_NONBLOCK);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < deadline) {
      const std::size_t nl = stdout_.find('\n');
      if (nl != std::string::npos) {
        const std::string line = stdout_.substr(0, nl);
        stdout_.erase(0, nl + 1);
        const std::string marker = "listening on 127.0.0.1:";
        if (const std::size_t at = line.find(marker); at != std::string::npos) {
          port_ = static_cast<std::uint16_t>(std::atoi(line.c_str() + at + marker.size()));
          break;
        }
        lines_.push_back(line);
        continue;
      }
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      char buffer[4096];
      const ssize_t n = ::read(out_, buffer, sizeof buffer);
      if (n <= 0) break;  // the server exited
      stdout_.append(buffer, static_cast<std::size_t>(n));
    }
    if (port_ == 0) Wait();
  }
  ~ServerProcess() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGTERM);
      Wait();
    }
    if (out_ >= 0) ::close(out_);
    if (err_ >= 0) ::close(err_);
  }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  bool started() const { return port_ != 0; }
  std::uint16_t port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  // stdout lines before "listening on" (or all of them when it did not start).
  const std::vector<std::string>& startup_lines() const { return lines_; }
  // What it wrote on stderr so far.
  std::string stderr_text() {
    char buffer[4096];
    for (ssize_t n; (n = ::read(err_, buffer, sizeof buffer)) > 0;) stderr_.append(buffer, static_cast<std::size_t>(n));
    return stderr_;
  }
  // Its exit code once it exited (-1 while running or when killed by a signal).
  int exit_code() const { return exit_code_; }
  // Sends `signal` (SIGKILL: a crash; SIGTERM: a shutdown) and waits for the process to end.
  void Kill(int signal) {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, signal);
      Wait();
    }
  }

 private:
  void Wait() {
    if (pid_ <= 0 || exited_) return;
    int status = 0;
    if (::waitpid(pid_, &status, 0) == pid_) {
      exited_ = true;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    // Whatever it printed before it exited.
    if (!stdout_.empty()) {
      for (std::size_t nl; (nl = stdout_.find('\n')) != std::string::npos; stdout_.erase(0, nl + 1))
        lines_.push_back(stdout_.substr(0, nl));
    }
  }

  pid_t pid_ = -1;
  int out_ = -1;
  int err_ = -1;
  bool exited_ = false;
  int exit_code_ = -1;
  std::uint16_t port_ = 0;
  std::string stdout_;
  std::string stderr_;
  std::vector<std::string> lines_;
};

}  // namespace servobench::testing
