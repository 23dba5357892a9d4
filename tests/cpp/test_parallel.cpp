// parallel_for on the persistent pool (core/src/common/parallel.*).
#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

#include "common/parallel.hpp"

namespace drape {
namespace {

TEST(Parallel, EveryIndexRunsOnceOnAWorkerInRange) {
  for (int threads : {1, 2, 5}) {
    for (int round = 0; round < 50; ++round) {  // back-to-back calls reuse the pool's threads
      std::vector<std::atomic<int>> hits(97);
      std::atomic<bool> worker_in_range{true};
      parallel_for(hits.size(), threads, [&](std::size_t i, int worker) {
        if (worker < 0 || worker >= threads) worker_in_range = false;
        ++hits[i];
      });
      for (const auto& h : hits) ASSERT_EQ(h.load(), 1) << threads << " threads";
      EXPECT_TRUE(worker_in_range);
    }
  }
}

TEST(Parallel, AnExceptionReachesTheCaller) {
  EXPECT_THROW(parallel_for(1000, 3,
                            [&](std::size_t i, int) {
                              if (i == 10) throw std::runtime_error("task 10");
                            }),
               std::runtime_error);
  std::atomic<int> after{0};  // the pool still works afterwards
  parallel_for(64, 3, [&](std::size_t, int) { ++after; });
  EXPECT_EQ(after.load(), 64);
}

TEST(Parallel, NestedAndConcurrentCallsAllComplete) {
  std::atomic<long> total{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c)  // callers racing for the pool: the ones left out run on their own
    callers.emplace_back([&] {
      for (int round = 0; round < 20; ++round)
        parallel_for(8, 2, [&](std::size_t, int) { parallel_for(16, 2, [&](std::size_t, int) { ++total; }); });
    });
  for (auto& t : callers) t.join();
  EXPECT_EQ(total.load(), 4L * 20 * 8 * 16);
}

}  // namespace
}  // namespace drape
