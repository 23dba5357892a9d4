#include "parallel.hpp"

#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <thread>
#include <vector>

namespace drape::detail {
namespace {

thread_local bool on_pool_thread = false;
thread_local bool holding_pool = false;  // this thread is running a call on the pool (its own part)
// More threads than this gain nothing and would stay for the process's life.
const int kMaxThreads = 4 * int(std::max(1u, std::thread::hardware_concurrency()));

// Waits for `done()`, spinning first when `spin` (the next call usually comes within
// microseconds), then sleeping on `cv` under `m`.
template <class Done>
void await(Done done, std::mutex& m, std::condition_variable& cv, bool spin = true) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(spin ? 50 : 0);
  for (int i = 0; !done(); ++i) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
    if (i % 64 == 63 && std::chrono::steady_clock::now() > until) {
      std::unique_lock<std::mutex> guard(m);
      cv.wait(guard, done);
      return;
    }
  }
}

class Pool {
 public:
  bool try_run(int workers, void (*work)(void*, int), void* context) {
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock() || getpid() != owner_) return false;
    while (int(threads_.size()) < std::min(workers, kMaxThreads) - 1) {
      try {
        threads_.emplace_back([this, index = int(threads_.size())] { loop(index); });
      } catch (...) {  // the system refused a thread: use the ones there are
        break;
      }
    }
    const int helpers = std::min(workers - 1, int(threads_.size()));
    {
      const std::lock_guard<std::mutex> guard(m_);
      work_ = work;
      context_ = context;
      helpers_ = helpers;
      remaining_.store(helpers, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
    }
    start_.notify_all();
    work(context, 0);
    await([this] { return remaining_.load(std::memory_order_acquire) == 0; }, m_, finished_);
    return true;
  }

 private:
  void loop(int index) {
    on_pool_thread = true;
    std::uint64_t seen = 0;
    bool helped = false;  // a thread the last call did not need sleeps at once instead of spinning
    for (;;) {
      await([&] { return generation_.load(std::memory_order_acquire) != seen; }, m_, start_, helped);
      void (*work)(void*, int);
      void* context;
      int helpers;
      {  // one call's fields together, whichever call is the newest now
        const std::lock_guard<std::mutex> guard(m_);
        seen = generation_.load(std::memory_order_relaxed);
        work = work_, context = context_, helpers = helpers_;
      }
      helped = index < helpers;
      if (!helped) continue;
      work(context, index + 1);
      if (remaining_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        const std::lock_guard<std::mutex> guard(m_);
        finished_.notify_all();
      }
    }
  }

  const pid_t owner_ = getpid();  // a forked child has none of these threads
  std::mutex busy_, m_;
  std::condition_variable start_, finished_;
  std::vector<std::thread> threads_;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> remaining_{0};
  void (*work_)(void*, int) = nullptr;
  void* context_ = nullptr;
  int helpers_ = 0;
};

}  // namespace

void run_on_workers(int workers, void (*work)(void*, int), void* context) {
  // Never destroyed: its threads wait until the process ends.
  static Pool* const pool = new Pool;
  if (on_pool_thread || holding_pool) {  // a nested call: its thread already works for the pool
    work(context, 0);
    return;
  }
  holding_pool = true;
  const bool ran = pool->try_run(workers, work, context);  // work must not throw, so this returns
  holding_pool = false;
  if (!ran) work(context, 0);
}

}  // namespace drape::detail

namespace drape {

int thread_count(int asked) {
  const int hardware = int(std::max(1u, std::thread::hardware_concurrency()));
  return asked > 0 ? std::min(asked, 4 * hardware) : hardware;
}

}  // namespace drape
