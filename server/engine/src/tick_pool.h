// The episode runner's worker pool (episode.cc): persistent threads that
// run one function per worker index per call, and physics::ParallelFor on
// them.
#pragma once

#include <atomic>
#include <barrier>
#include <functional>
#include <thread>
#include <vector>

namespace servobench::server {

// Persistent workers: Run(work) calls work(w) once on every worker index w
// and returns when all are done; the calling thread is worker 0.
class TickPool {
 public:
  explicit TickPool(int workers) : workers_(workers), start_(workers), done_(workers) {
    for (int w = 1; w < workers_; ++w) {
      threads_.emplace_back([this, w] {
        for (;;) {
          start_.arrive_and_wait();
          if (stop_) return;
          (*work_)(w);
          done_.arrive_and_wait();
        }
      });
    }
  }
  ~TickPool() {
    stop_ = true;
    if (workers_ > 1) start_.arrive_and_wait();
    for (auto& t : threads_) t.join();
  }
  TickPool(const TickPool&) = delete;
  TickPool& operator=(const TickPool&) = delete;

  void Run(const std::function<void(int)>& work) {
    if (workers_ == 1) {
      work(0);
      return;
    }
    work_ = &work;  // published to the workers by the barrier
    start_.arrive_and_wait();
    work(0);
    done_.arrive_and_wait();
  }

  // physics::ParallelFor on the workers: tasks are handed out one at a time
  // (an atomic counter), so a slow cell does not hold up a whole stride.
  void ParallelFor(int count, const std::function<void(int)>& task) {
    std::atomic<int> next{0};
    Run([&](int) {
      for (int i = next.fetch_add(1, std::memory_order_relaxed); i < count;
           i = next.fetch_add(1, std::memory_order_relaxed)) {
        task(i);
      }
    });
  }

 private:
  int workers_;
  const std::function<void(int)>* work_ = nullptr;
  std::barrier<> start_;
  std::barrier<> done_;
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

}  // namespace servobench::server
