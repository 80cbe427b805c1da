// A gate for the service's test hooks (ServiceOptions::before_check,
// before_job): the thread that calls Pass() counts itself in and waits until
// the test opens the gate, so a test holds a check or a job at a known point
// instead of guessing how long it takes. OpenOnExit, declared after the
// service it gates, opens the gate when the test leaves (also through a
// failed ASSERT), before the service's destructor joins the held thread.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>

namespace servobench::testing {

class Gate {
 public:
  // Blocks the calling thread until Open().
  void Pass() {
    std::unique_lock<std::mutex> lock(mutex_);
    ++arrived_;
    cv_.notify_all();
    cv_.wait(lock, [this] { return open_; });
  }
  void Open() {
    const std::lock_guard<std::mutex> lock(mutex_);
    open_ = true;
    cv_.notify_all();
  }
  // Whether `count` threads reached Pass() within `timeout_s`.
  bool WaitForArrivals(int count, double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return arrived_ >= count; });
  }
  [[nodiscard]] int arrived() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return arrived_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  int arrived_ = 0;
  bool open_ = false;
};

struct OpenOnExit {
  Gate& gate;
  ~OpenOnExit() { gate.Open(); }
};

}  // namespace servobench::testing
