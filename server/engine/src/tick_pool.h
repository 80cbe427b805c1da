// The episode runner's worker pool (episode.cc): persistent threads that
// run one function per worker index per call, and tasks split into one
// run per worker that the workers keep from call to call (RunOwned).
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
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
  explicit TickPool(int workers)
      : workers_(workers),
        start_(workers),
        done_(workers),
        waits_(static_cast<std::size_t>(workers)),
        owned_(static_cast<std::size_t>(workers)) {
    for (int w = 1; w < workers_; ++w) {
      threads_.emplace_back([this, w] {
        for (;;) {
          start_.ArriveAndWait();
          if (stop_.load(std::memory_order_relaxed)) return;
          (*work_)(w);
          WaitDone(w);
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

  [[nodiscard]] int workers() const { return workers_; }

  void Run(const std::function<void(int)>& work) {
    if (workers_ == 1) {
      work(0);
      return;
    }
    work_ = &work;  // published to the workers by the barrier
    start_.ArriveAndWait();
    work(0);
    WaitDone(0);
  }

  // task(i) for every i in [0, bounds[workers()]), in one Run. Worker w owns
  // the tasks [bounds[w], bounds[w + 1]): it does them front to back, then
  // takes the other workers' remaining tasks from their backs, one at a
  // time, until none is left. So a task runs on the same worker from one
  // call to the next unless it is taken at the end of a call, and the data
  // it writes stays in that worker's caches: handing every task to
  // whichever worker is free (one shared counter) moved each vehicle's data
  // between the two cores' caches at random, tick after tick.
  void RunOwned(std::span<const int> bounds, const std::function<void(int)>& task) {
    if (bounds.size() != static_cast<std::size_t>(workers_) + 1 || bounds.front() != 0) {
      throw std::invalid_argument("TickPool::RunOwned: bounds must be workers() + 1 values from 0");
    }
    for (std::size_t w = 0; w < owned_.size(); ++w) {
      // Published to the other workers by Run's start barrier.
      owned_[w].front_back.store(Pack(bounds[w], bounds[w + 1]), std::memory_order_relaxed);
    }
    Run([&](int w) {
      int i = 0;
      while (Take(owned_[static_cast<std::size_t>(w)], /*front=*/true, i)) task(i);
      for (int d = 1; d < workers_; ++d) {
        Tasks& other = owned_[static_cast<std::size_t>((w + d) % workers_)];
        while (Take(other, /*front=*/false, i)) task(i);
      }
    });
  }

  // physics::ParallelFor on the workers: RunOwned over an even split.
  void ParallelFor(int count, const std::function<void(int)>& task) { RunOwned(EvenSplit(count), task); }

  // [0, count) in workers() runs of nearly equal length: bounds for RunOwned
  // (valid until the next call).
  std::span<const int> EvenSplit(int count) {
    split_.resize(static_cast<std::size_t>(workers_) + 1);
    for (int w = 0; w <= workers_; ++w) {
      split_[static_cast<std::size_t>(w)] =
          static_cast<int>(static_cast<std::int64_t>(count) * w / workers_);
    }
    return split_;
  }

  // Time the workers spent waiting at the end of a Run for the others,
  // summed over the workers (a measurement of the machine, like a wall
  // time; call between Runs).
  [[nodiscard]] double wait_s() const {
    double total = 0.0;
    for (const WorkerWait& w : waits_) total += w.s.load(std::memory_order_relaxed);
    return total;
  }

 private:
  // Each worker adds to its own slot, after it has passed the barrier, so
  // the caller of wait_s() may read them while a worker still adds the last
  // barrier's wait: atomics (relaxed; such a read may miss that last wait,
  // which only a measurement sees).
  struct alignas(64) WorkerWait {
    std::atomic<double> s{0.0};
  };
  // A worker's tasks not yet taken, [front, back), in one word: the owner
  // takes the front and the others the back, and the compare-exchange keeps
  // two takers from getting the same task. One cache line per worker, so
  // the owner's takes stay in its cache until someone steals.
  struct alignas(64) Tasks {
    std::atomic<std::uint64_t> front_back{0};
  };

  static std::uint64_t Pack(int front, int back) {
    return std::uint64_t{static_cast<std::uint32_t>(back)} << 32 | static_cast<std::uint32_t>(front);
  }
  // The next task from the front or the back; false when none is left (and
  // none comes back: front only grows, back only shrinks).
  static bool Take(Tasks& tasks, bool front, int& task) {
    std::uint64_t word = tasks.front_back.load(std::memory_order_relaxed);
    for (;;) {
      const auto f = static_cast<int>(static_cast<std::uint32_t>(word));
      const auto b = static_cast<int>(static_cast<std::uint32_t>(word >> 32));
      if (f >= b) return false;
      const std::uint64_t taken = front ? Pack(f + 1, b) : Pack(f, b - 1);
      if (tasks.front_back.compare_exchange_weak(word, taken, std::memory_order_relaxed)) {
        task = front ? f : b - 1;
        return true;
      }
    }
  }

  void WaitDone(int worker) {
    const auto start = std::chrono::steady_clock::now();
    done_.ArriveAndWait();
    std::atomic<double>& slot = waits_[static_cast<std::size_t>(worker)].s;
    slot.store(slot.load(std::memory_order_relaxed) +
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
               std::memory_order_relaxed);
  }

  int workers_;
  const std::function<void(int)>* work_ = nullptr;
  SpinBarrier start_;
  SpinBarrier done_;
  std::vector<WorkerWait> waits_;
  std::vector<Tasks> owned_;
  std::vector<int> split_;  // EvenSplit's
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

}  // namespace servobench::server
