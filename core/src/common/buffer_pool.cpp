#include "drape/common/buffer_pool.hpp"

#include <pthread.h>

#include <array>
#include <bit>
#include <mutex>

namespace drape::buffer_pool {
namespace {

constexpr std::align_val_t kAlign{64};

std::size_t size_class(std::size_t bytes) {
  if (bytes < kSmallest) return bytes;
  const std::size_t step = std::bit_floor(bytes) >> 3;  // 8 classes from each power of two to the next
  return (bytes + step - 1) / step * step;
}

struct Block {
  std::size_t size;
  void* data;
};

struct Cache {
  std::mutex lock;
  // Least recently freed first; every block is at least kSmallest, so kKeptBytes bounds the count.
  std::array<Block, kKeptBytes / kSmallest> blocks;
  std::size_t count = 0, bytes = 0;
  void remove(std::size_t at) {
    bytes -= blocks[at].size;
    for (std::size_t k = at + 1; k < count; ++k) blocks[k - 1] = blocks[k];
    --count;
  }
};

// Never destroyed: buffers of static objects may be given back during exit. A fork holds the
// lock across itself, so that a child forked while another thread renders does not inherit it
// taken.
Cache& cache() {
  static Cache* c = [] {
    auto* made = new Cache;
    pthread_atfork([] { cache().lock.lock(); }, [] { cache().lock.unlock(); }, [] { cache().lock.unlock(); });
    return made;
  }();
  return *c;
}

}  // namespace

void* take(std::size_t bytes) {
  const std::size_t size = size_class(bytes);
  if (size >= kSmallest) {
    Cache& c = cache();
    const std::lock_guard<std::mutex> guard(c.lock);
    for (std::size_t k = c.count; k-- > 0;)
      if (c.blocks[k].size == size) {
        void* data = c.blocks[k].data;
        c.remove(k);
        return data;
      }
  }
  return ::operator new(size, kAlign);
}

void give(void* data, std::size_t bytes) noexcept {
  if (!data) return;
  const std::size_t size = size_class(bytes);
  if (size < kSmallest || size > kKeptBytes) return ::operator delete(data, size, kAlign);
  Cache& c = cache();
  const std::lock_guard<std::mutex> guard(c.lock);
  while (c.bytes + size > kKeptBytes || c.count == c.blocks.size()) {  // room, the least recently freed first
    ::operator delete(c.blocks[0].data, c.blocks[0].size, kAlign);
    c.remove(0);
  }
  c.blocks[c.count++] = {size, data};
  c.bytes += size;
}

std::size_t cached_bytes() {
  Cache& c = cache();
  const std::lock_guard<std::mutex> guard(c.lock);
  return c.bytes;
}

}  // namespace drape::buffer_pool
