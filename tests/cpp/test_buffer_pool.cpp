#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "drape/common/buffer_pool.hpp"

using namespace drape;

// A freed large block serves the next request of its size class; small ones are not kept.
TEST(BufferPool, AFreedBlockServesTheNextOfItsSize) {
  const std::size_t bytes = std::size_t(3) << 20;
  void* first = buffer_pool::take(bytes);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(first) % 64, 0u);
  const std::size_t before = buffer_pool::cached_bytes();
  ASSERT_LE(before + bytes, buffer_pool::kKeptBytes);  // room without evicting anything
  buffer_pool::give(first, bytes);
  EXPECT_EQ(buffer_pool::cached_bytes(), before + bytes);
  void* again = buffer_pool::take(bytes - 1000);  // the same class (2 to 4 MiB in steps of 256 KiB)
  EXPECT_EQ(again, first);
  EXPECT_EQ(buffer_pool::cached_bytes(), before);
  buffer_pool::give(again, bytes - 1000);

  void* small = buffer_pool::take(1000);
  buffer_pool::give(small, 1000);
  EXPECT_EQ(buffer_pool::cached_bytes(), before + bytes);

  void* next = buffer_pool::take(bytes + 1000);  // the class above: a block of its own
  EXPECT_NE(next, first);
  buffer_pool::give(next, bytes + 1000);
}

// Freed blocks beyond the cap go back to the system, the least recently freed first.
TEST(BufferPool, TheCacheStaysUnderItsCap) {
  const std::size_t bytes = std::size_t(40) << 20;
  std::vector<void*> blocks;
  for (std::size_t k = 0; k < buffer_pool::kKeptBytes / bytes + 3; ++k) blocks.push_back(buffer_pool::take(bytes));
  for (void* b : blocks) buffer_pool::give(b, bytes);
  EXPECT_LE(buffer_pool::cached_bytes(), buffer_pool::kKeptBytes);
  EXPECT_GE(buffer_pool::cached_bytes(), buffer_pool::kKeptBytes - bytes);
  EXPECT_EQ(buffer_pool::take(bytes), blocks.back());  // the most recently freed is kept
  buffer_pool::give(blocks.back(), bytes);
}

// PooledVector's resize leaves elements as they were (no zeroing pass over a reused block); its
// fill constructors still fill.
TEST(BufferPool, PooledVectorsFillOnlyWhenAsked) {
  const std::size_t n = std::size_t(1) << 20;
  PooledVector<float> ones(n, 1.0f);
  EXPECT_EQ(ones[n - 1], 1.0f);
  PooledVector<float> copy(ones.begin(), ones.end());
  EXPECT_EQ(copy, ones);
  const float* block = ones.data();
  PooledVector<float>().swap(ones);  // its block back to the pool
  PooledVector<float> reused;
  reused.resize(n);
  ASSERT_EQ(reused.data(), block);
  EXPECT_EQ(reused[0], 1.0f);
  EXPECT_EQ(reused[n - 1], 1.0f);
}
