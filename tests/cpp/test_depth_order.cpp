#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "drape/error.hpp"
#include "drape/render/depth_order.hpp"

using namespace drape;

namespace {
std::vector<std::uint32_t> plain(const PooledVector<std::uint32_t>& v) { return {v.begin(), v.end()}; }
}  // namespace

// The radix sort against std::stable_sort, negative keys, zeros of both signs and ties included.
TEST(DepthOrder, AscendingOrderIsAStableSort) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-50, 50);
  std::vector<float> keys(5000);
  for (float& k : keys) k = u(rng);
  for (int i = 0; i < 200; ++i) keys[std::size_t(rng() % keys.size())] = 7.0f;  // ties
  keys[10] = 0.0f;
  keys[11] = -0.0f;
  std::vector<std::uint32_t> expected(keys.size());
  std::iota(expected.begin(), expected.end(), 0u);
  std::stable_sort(expected.begin(), expected.end(), [&](std::uint32_t a, std::uint32_t b) {
    return keys[a] < keys[b] || (keys[a] == keys[b] && (std::signbit(keys[a]) > std::signbit(keys[b])));
  });
  EXPECT_EQ(plain(ascending_order(keys)), expected);
  const std::vector<std::uint32_t> subset{40, 3, 17, 2};
  std::vector<std::uint32_t> sorted = subset;
  std::stable_sort(sorted.begin(), sorted.end(), [&](std::uint32_t a, std::uint32_t b) { return keys[a] < keys[b]; });
  EXPECT_EQ(plain(ascending_order(keys, subset)), sorted);
}

TEST(DepthOrder, BackToFrontPutsTheFarthestFirst) {
  const std::vector<float> means{0, 0, 1, 0, 0, 5, 0, 0, -2, 3, 0, 2};
  EXPECT_EQ(plain(back_to_front(means, Eigen::Vector3f(0, 0, 1))), (std::vector<std::uint32_t>{1, 3, 0, 2}));
  EXPECT_EQ(plain(back_to_front(means, Eigen::Vector3f(0, 0, -1))), (std::vector<std::uint32_t>{2, 0, 3, 1}));
  std::vector<float> bad = means;
  bad[4] = std::nanf("");
  EXPECT_THROW(back_to_front(bad, Eigen::Vector3f(0, 0, 1)), Error);
  EXPECT_THROW(back_to_front(means, Eigen::Vector3f(0, 0, 2)), Error);
}
