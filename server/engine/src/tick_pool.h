// The episode runner's worker pool (episode.cc): persistent threads that
// run one function per worker index per call, physics::ParallelFor on
// them, and a tick's phases in one call (RunPhases).
#pragma once

#include <array>
#include <atomic>
#include <barrier>
#include <cstddef>
#include <functional>
#include <span>
#include <stdexcept>
#include <thread>
#include <vector>

namespace servobench::server {

// Persistent workers: Run(work) calls work(w) once on every worker index w
// and returns when all are done; the calling thread is worker 0.
class TickPool {
 public:
  // The tasks of a phase: count() is read once the previous phase is done
  // on every worker, then task(i) runs for every i in [0, count()).
  struct Phase {
    std::function<int()> count;
    std::function<void(int)> task;
  };
  static constexpr std::size_t kMaxPhases = 4;

  explicit TickPool(int workers) : workers_(workers), start_(workers), between_(workers), done_(workers) {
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

  // The phases in order, in one Run: the tasks of a phase are handed out
  // one at a time (an atomic counter) to whichever worker is free, and a
  // phase starts when the previous one is done on every worker (one barrier
  // between phases instead of a Run per phase, whose start and end are two).
  void RunPhases(std::span<const Phase> phases) {
    if (phases.size() > kMaxPhases) throw std::invalid_argument("TickPool::RunPhases: too many phases");
    for (auto& n : next_) n.store(0, std::memory_order_relaxed);  // published by Run's start barrier
    Run([&](int) {
      for (std::size_t p = 0; p < phases.size(); ++p) {
        if (p > 0 && workers_ > 1) between_.arrive_and_wait();
        const int count = phases[p].count();
        std::atomic<int>& next = next_[p];
        for (int i = next.fetch_add(1, std::memory_order_relaxed); i < count;
             i = next.fetch_add(1, std::memory_order_relaxed)) {
          phases[p].task(i);
        }
      }
    });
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
  std::barrier<> between_;
  std::barrier<> done_;
  std::array<std::atomic<int>, kMaxPhases> next_{};
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

}  // namespace servobench::server
