#include "console.h"

#include <cstdio>
#include <string>

namespace servobench::client {
namespace {

extern "C" void OnSigint(int) { SigintFlag::flag() = true; }

}  // namespace

std::atomic<bool>& SigintFlag::flag() {
  static std::atomic<bool> raised{false};
  return raised;
}

SigintFlag::SigintFlag() {
  Clear();
  struct sigaction sa {};
  sa.sa_handler = OnSigint;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &previous_);
}

SigintFlag::~SigintFlag() { sigaction(SIGINT, &previous_, nullptr); }

void ProgressLine::Update(std::int64_t done, std::int64_t total) {
  const double f = total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 0.0;
  if (tty_) {
    const int width = 30;
    const int filled = static_cast<int>(f * width);
    std::fprintf(stderr, "\r  %s[%s%s] %3.0f%%", label_.c_str(), std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - filled), '.').c_str(), 100.0 * f);
    std::fflush(stderr);
  } else if (static_cast<int>(f * 10) > last_decile_) {
    last_decile_ = static_cast<int>(f * 10);
    std::fprintf(stderr, "  progress: %.0f%%\n", 100.0 * f);
  }
}

void ProgressLine::Finish() const {
  if (tty_) std::fprintf(stderr, "\r\033[K");
}

}  // namespace servobench::client
