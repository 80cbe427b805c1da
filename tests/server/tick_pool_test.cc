// The episode runner's worker pool (server/engine/src/tick_pool.h): RunOwned
// runs every task exactly once, each worker its own tasks front to back and
// then the others' from their backs.
#include "tick_pool.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace servobench::server {
namespace {

// What each worker ran, in order; a worker is told apart by its thread.
struct Log {
  std::mutex mutex;
  std::vector<std::thread::id> threads;
  std::vector<std::vector<int>> ran;

  void Record(int task) {
    const std::lock_guard<std::mutex> lock(mutex);
    const std::thread::id self = std::this_thread::get_id();
    auto it = std::find(threads.begin(), threads.end(), self);
    if (it == threads.end()) {
      threads.push_back(self);
      ran.emplace_back();
      it = threads.end() - 1;
    }
    ran[static_cast<std::size_t>(it - threads.begin())].push_back(task);
  }
};

// Which worker owns task i under bounds.
int Owner(const std::vector<int>& bounds, int i) {
  return static_cast<int>(std::upper_bound(bounds.begin(), bounds.end(), i) - bounds.begin()) - 1;
}

// Each thread's sequence is its own tasks from the front, in order, then
// tasks of others, each owner's taken from the back (descending).
void ExpectOwnedOrder(const std::vector<int>& bounds, const std::vector<int>& ran) {
  if (ran.empty()) return;
  const int own = Owner(bounds, ran.front());
  std::size_t k = 0;
  if (ran.front() == bounds[static_cast<std::size_t>(own)]) {  // it started on its own run
    for (; k < ran.size() && Owner(bounds, ran[k]) == own && ran[k] == bounds[static_cast<std::size_t>(own)] + static_cast<int>(k); ++k) {
    }
  }
  std::vector<int> last_taken(bounds.size(), INT32_MAX);
  for (; k < ran.size(); ++k) {
    const auto owner = static_cast<std::size_t>(Owner(bounds, ran[k]));
    EXPECT_LT(ran[k], last_taken[owner]) << "tasks of worker " << owner << " not taken from the back";
    last_taken[owner] = ran[k];
  }
}

TEST(TickPoolTest, RunOwnedRunsEveryTaskOnceInOwnedOrder) {
  std::mt19937 rng(7);
  for (const int workers : {1, 2, 3, 4}) {
    TickPool pool(workers);
    for (int call = 0; call < 200; ++call) {
      // Random runs, some empty, and tasks of random length so that workers steal.
      std::vector<int> bounds{0};
      for (int w = 0; w < workers; ++w) bounds.push_back(bounds.back() + static_cast<int>(rng() % 12) * (call % 5 == w ? 0 : 1));
      const int count = bounds.back();
      std::vector<int> spin(static_cast<std::size_t>(count));
      for (int& s : spin) s = static_cast<int>(rng() % 2000);
      std::vector<std::atomic<int>> runs(static_cast<std::size_t>(count));
      Log log;
      pool.RunOwned(bounds, [&](int i) {
        runs[static_cast<std::size_t>(i)].fetch_add(1);
        log.Record(i);
        volatile int sink = 0;
        for (int s = 0; s < spin[static_cast<std::size_t>(i)]; ++s) sink = sink + s;
      });
      for (int i = 0; i < count; ++i) ASSERT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << "task " << i;
      for (const auto& ran : log.ran) ExpectOwnedOrder(bounds, ran);
    }
  }
}

// A worker held up in its own tasks has the rest of its run taken from the
// back by the other, which owns none: the thief's first task is the
// owner's last, and the two meet without a task run twice or lost.
TEST(TickPoolTest, AnIdleWorkerTakesTheLastTasksOfABusyOne) {
  TickPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();  // worker 0, owner of all
  std::atomic<int> stolen{0};
  std::vector<int> owner;
  std::vector<int> thief;
  pool.RunOwned(std::vector<int>{0, 8, 8}, [&](int i) {
    if (std::this_thread::get_id() != caller) {
      thief.push_back(i);
      stolen.fetch_add(1);
      return;
    }
    owner.push_back(i);
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (stolen.load() == 0 && std::chrono::steady_clock::now() < give_up) std::this_thread::yield();
  });
  ASSERT_FALSE(thief.empty());
  for (std::size_t k = 0; k < thief.size(); ++k) EXPECT_EQ(thief[k], 7 - static_cast<int>(k));
  for (std::size_t k = 0; k < owner.size(); ++k) EXPECT_EQ(owner[k], static_cast<int>(k));
  EXPECT_EQ(owner.size() + thief.size(), 8u);
}

TEST(TickPoolTest, EvenSplitAndBadBounds) {
  TickPool pool(3);
  const std::span<const int> split = pool.EvenSplit(10);
  EXPECT_EQ(std::vector<int>(split.begin(), split.end()), (std::vector<int>{0, 3, 6, 10}));
  EXPECT_THROW(pool.RunOwned(std::vector<int>{0, 10}, [](int) {}), std::invalid_argument);
  std::atomic<int> done{0};
  pool.ParallelFor(5, [&](int) { done.fetch_add(1); });
  EXPECT_EQ(done.load(), 5);
}

}  // namespace
}  // namespace servobench::server
