// The episode runner's worker pool (episode.cc): persistent threads that
// run one function per worker index per call, physics::ParallelFor on
// them, and a tick's phases in one call (RunPhases).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <thread>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace servobench::server {

// A barrier for a fixed number of threads that spins before it sleeps. A
// tick of a swarm is a few hundred microseconds between barriers, and a
// sleeping barrier (std::barrier, a futex) costs a wake-up of tens of
// microseconds on this VM at each of them; spinning for up to kSpinFor
// catches the other workers in the common case, and the futex wait
// (std::atomic::wait) bounds what a waiter burns when the others are late
// (a loaded machine, the end of the episode).
class SpinBarrier {
 public:
  static constexpr std::chrono::microseconds kSpinFor{50};

  explicit SpinBarrier(int threads) : threads_(threads) {}

  void ArriveAndWait() {
    const std::uint32_t generation = generation_.load(std::memory_order_acquire);
    // acq_rel: the last arrival reads every other arrival's writes (a
    // release sequence on arrived_) and publishes them with generation_.
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == threads_) {
      arrived_.store(0, std::memory_order_relaxed);
      generation_.store(generation + 1, std::memory_order_release);
      generation_.notify_all();
      return;
    }
    const auto spin_until = std::chrono::steady_clock::now() + kSpinFor;
    for (int i = 0; generation_.load(std::memory_order_acquire) == generation; ++i) {
      Pause();
      if ((i & 63) == 63 && std::chrono::steady_clock::now() > spin_until) {
        while (generation_.load(std::memory_order_acquire) == generation) {
          generation_.wait(generation, std::memory_order_acquire);
        }
        return;
      }
    }
  }

 private:
  static void Pause() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#else
    std::this_thread::yield();
#endif
  }

  const int threads_;
  alignas(64) std::atomic<int> arrived_{0};
  alignas(64) std::atomic<std::uint32_t> generation_{0};
};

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

  // Time the workers spent waiting, summed over the workers (a measurement
  // of the machine, like a wall time): after_phase[p] at the barrier that
  // ends phase p of RunPhases (the last phase's is the end of the Run).
  struct WaitTimes {
    std::array<double, kMaxPhases> after_phase_s{};
  };

  explicit TickPool(int workers)
      : workers_(workers), start_(workers), between_(workers), done_(workers), waits_(static_cast<std::size_t>(workers)) {
    for (int w = 1; w < workers_; ++w) {
      threads_.emplace_back([this, w] {
        for (;;) {
          start_.ArriveAndWait();
          if (stop_.load(std::memory_order_relaxed)) return;
          (*work_)(w);
          Wait(done_, w, last_phase_);
        }
      });
    }
  }
  ~TickPool() {
    stop_ = true;
    if (workers_ > 1) start_.ArriveAndWait();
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
    start_.ArriveAndWait();
    work(0);
    Wait(done_, 0, last_phase_);
  }

  // The phases in order, in one Run: the tasks of a phase are handed out
  // one at a time (an atomic counter) to whichever worker is free, and a
  // phase starts when the previous one is done on every worker (one barrier
  // between phases instead of a Run per phase, whose start and end are two).
  void RunPhases(std::span<const Phase> phases) {
    if (phases.size() > kMaxPhases) throw std::invalid_argument("TickPool::RunPhases: too many phases");
    for (auto& n : next_) n.store(0, std::memory_order_relaxed);  // published by Run's start barrier
    last_phase_ = phases.empty() ? 0 : phases.size() - 1;
    Run([&](int w) {
      for (std::size_t p = 0; p < phases.size(); ++p) {
        if (p > 0 && workers_ > 1) Wait(between_, w, p - 1);
        const int count = phases[p].count();
        std::atomic<int>& next = next_[p];
        for (int i = next.fetch_add(1, std::memory_order_relaxed); i < count;
             i = next.fetch_add(1, std::memory_order_relaxed)) {
          phases[p].task(i);
        }
      }
    });
    last_phase_ = 0;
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

  // The waits so far (call between Runs).
  [[nodiscard]] WaitTimes wait_times() const {
    WaitTimes total;
    for (const WorkerWaits& w : waits_) {
      for (std::size_t p = 0; p < kMaxPhases; ++p) total.after_phase_s[p] += w.after_phase_s[p].load(std::memory_order_relaxed);
    }
    return total;
  }

 private:
  // Each worker adds to its own slots, after it has passed the barrier, so
  // the caller of wait_times() may read them while a worker still adds the
  // last barrier's wait: atomics (relaxed; such a read may miss that last
  // wait, which only a measurement sees).
  struct alignas(64) WorkerWaits {
    std::array<std::atomic<double>, kMaxPhases> after_phase_s{};
  };

  void Wait(SpinBarrier& barrier, int worker, std::size_t phase) {
    const auto start = std::chrono::steady_clock::now();
    barrier.ArriveAndWait();
    std::atomic<double>& slot = waits_[static_cast<std::size_t>(worker)].after_phase_s[phase];
    slot.store(slot.load(std::memory_order_relaxed) +
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
               std::memory_order_relaxed);
  }

  int workers_;
  const std::function<void(int)>* work_ = nullptr;
  std::size_t last_phase_ = 0;  // written by worker 0 between Runs, published by the start barrier
  SpinBarrier start_;
  SpinBarrier between_;
  SpinBarrier done_;
  std::vector<WorkerWaits> waits_;
  std::array<std::atomic<int>, kMaxPhases> next_{};
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

}  // namespace servobench::server
