// What the client's long-running commands share on the terminal: Ctrl-C as
// a request to cancel instead of the end of the process, and a progress line
// on stderr.
#pragma once

#include <atomic>
#include <csignal>
#include <cstdint>
#include <string>

namespace servobench::client {

// While alive, Ctrl-C sets raised() (cleared at construction) instead of
// ending the process; the previous handler comes back at destruction. One
// flag for the process: at most one SigintFlag may be alive at a time.
class SigintFlag {
 public:
  SigintFlag();
  ~SigintFlag();
  SigintFlag(const SigintFlag&) = delete;
  SigintFlag& operator=(const SigintFlag&) = delete;

  bool raised() const { return flag().load(); }
  void Clear() { flag() = false; }
  // For code that polls a flag it is given (RemoteOptions::interrupt).
  static std::atomic<bool>& flag();

 private:
  struct sigaction previous_ {};
};

// Progress of long work on stderr: on a terminal one line rewritten in
// place ("  LABEL[#####.....]  42%"), else a line per 10 % ("  progress: 40%")
// so that a log stays short. Finish() clears the terminal line.
class ProgressLine {
 public:
  explicit ProgressLine(bool tty, std::string label = "") : tty_(tty), label_(std::move(label)) {}
  void Update(std::int64_t done, std::int64_t total);
  void Finish() const;

 private:
  bool tty_;
  std::string label_;
  int last_decile_ = 0;
};

}  // namespace servobench::client
