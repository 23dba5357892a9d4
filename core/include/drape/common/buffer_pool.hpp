#pragma once
// Large working buffers (image channels, per-Gaussian arrays, tile lists) from a process-wide
// cache of freed blocks. Each page of a fresh block costs the kernel a fault and a zeroed page
// at first touch: about 4 us a page on a 2-core VM, 15 ms or more of a 1334 x 1152 render,
// which a render the size of an earlier one no longer pays. Elements are left uninitialized
// (resize does not zero them): whoever fills a PooledVector writes every element it reads.
#include <cstddef>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace drape {
namespace buffer_pool {

// Blocks below this come from operator new directly (the allocator keeps those itself).
inline constexpr std::size_t kSmallest = std::size_t(256) << 10;
// At most this much is kept: beyond it the least recently freed blocks go back to the system.
inline constexpr std::size_t kKeptBytes = std::size_t(512) << 20;

// 64-byte aligned, `bytes` rounded up to one of 8 sizes per power of two so that blocks of
// nearly the same size are shared.
void* take(std::size_t bytes);
void give(void* block, std::size_t bytes) noexcept;
// Bytes held by the cache, not in use.
std::size_t cached_bytes();

}  // namespace buffer_pool

template <class T>
struct PooledAllocator {
  using value_type = T;
  static_assert(alignof(T) <= 64);
  PooledAllocator() = default;
  template <class U>
  PooledAllocator(const PooledAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) { return static_cast<T*>(buffer_pool::take(n * sizeof(T))); }
  void deallocate(T* p, std::size_t n) noexcept { buffer_pool::give(p, n * sizeof(T)); }
  template <class U>
    requires std::is_trivially_default_constructible_v<U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;  // left as the block holds it: no zeroing pass over the pages
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  friend bool operator==(PooledAllocator, PooledAllocator) noexcept { return true; }
};

template <class T>
using PooledVector = std::vector<T, PooledAllocator<T>>;

}  // namespace drape
