#include "drape/common/buffer_pool.hpp"

#include <array>
#include <bit>
#include <mutex>

namespace drape::buffer_pool {
namespace {

constexpr std::align_val_t kAlign{64};

std::size_t size_class(std::size_t bytes) {
  if (bytes < kSmallest) return bytes;
  const std::size_t step = std::bit_ceil(bytes) >> 3;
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

// Never destroyed: buffers of static objects may be given back during exit.
Cache& cache() {
  static Cache* c = new Cache;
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
  std::array<Block, 8> evicted;  // freed outside the lock
  std::size_t freed = 0;
  {
    const std::lock_guard<std::mutex> guard(c.lock);
    while (freed < evicted.size() && c.count > 0 && (c.bytes + size > kKeptBytes || c.count == c.blocks.size())) {
      evicted[freed++] = c.blocks[0];
      c.remove(0);
    }
    if (c.bytes + size <= kKeptBytes && c.count < c.blocks.size()) {
      c.blocks[c.count++] = {size, data};
      c.bytes += size;
      data = nullptr;
    }
  }
  for (std::size_t k = 0; k < freed; ++k) ::operator delete(evicted[k].data, evicted[k].size, kAlign);
  if (data) ::operator delete(data, size, kAlign);
}

std::size_t cached_bytes() {
  Cache& c = cache();
  const std::lock_guard<std::mutex> guard(c.lock);
  return c.bytes;
}

}  // namespace drape::buffer_pool
