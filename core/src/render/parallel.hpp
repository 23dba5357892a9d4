#pragma once
#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "drape/error.hpp"

namespace drape::splat {

// fn(i, worker): worker in [0, threads) says which thread runs it (for per-thread buffers).
template <class Fn>
void parallel_for(std::size_t count, int threads, Fn&& fn) {
  const int workers = int(std::clamp<std::size_t>(count, 1, std::size_t(std::max(1, threads))));
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex lock;
  const auto work = [&](int worker) {
    try {
      for (std::size_t i; (i = next.fetch_add(1, std::memory_order_relaxed)) < count;) fn(i, worker);
    } catch (...) {
      const std::lock_guard<std::mutex> guard(lock);
      if (!failure) failure = std::current_exception();
      next.store(count);
    }
  };
  std::vector<std::thread> pool;
  try {
    for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
  } catch (...) {  // the system refused a thread: stop the ones started, then report it
    next.store(count);
    for (auto& t : pool) t.join();
    throw Error("the renderer could not start its worker threads");
  }
  work(0);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace drape::splat
