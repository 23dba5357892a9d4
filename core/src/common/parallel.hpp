#pragma once
// parallel_for over the process's persistent worker threads: the decoder and the renderer call
// it dozens of times a frame, and starting threads for each call cost more than small calls do.
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>

namespace drape {
namespace detail {
// Calls work(context, w) once for each w in [0, workers), w = 0 on the calling thread, the rest
// on pool threads (at most 4 per hardware thread), and returns when all have returned. `work`
// must not throw. Runs everything on the caller (w = 0 only) when nested in another call, while
// another caller holds the pool, or in a forked child.
void run_on_workers(int workers, void (*work)(void*, int), void* context);
}  // namespace detail

// The threads a call asking for `asked` gets: all the hardware has for 0 (or less), else at most
// 4 per hardware thread (the pool's own cap).
int thread_count(int asked);

// Runs fn(i, worker) for i in [0, count) on up to `threads` threads (dynamic scheduling);
// worker in [0, threads) names the thread (for per-thread buffers). Rethrows the first
// exception once every thread has stopped.
template <class Fn>
void parallel_for(std::size_t count, int threads, Fn&& fn) {
  const int workers = int(std::clamp<std::size_t>(count, 1, std::size_t(std::max(1, threads))));
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex lock;
  auto work = [&](int worker) noexcept {
    try {
      for (std::size_t i; (i = next.fetch_add(1, std::memory_order_relaxed)) < count;) fn(i, worker);
    } catch (...) {
      const std::lock_guard<std::mutex> guard(lock);
      if (!failure) failure = std::current_exception();
      next.store(count);
    }
  };
  if (workers == 1)
    work(0);
  else
    detail::run_on_workers(workers, [](void* w, int worker) { (*static_cast<decltype(work)*>(w))(worker); }, &work);
  if (failure) std::rethrow_exception(failure);
}

}  // namespace drape
