#include "drape/render/depth_order.hpp"

#include <cmath>
#include <cstring>
#include <string>

#include "drape/error.hpp"

namespace drape {

PooledVector<std::uint32_t> ascending_order(std::span<const float> keys, std::span<const std::uint32_t> subset) {
  const std::size_t n = subset.empty() ? keys.size() : subset.size();
  PooledVector<std::uint64_t> items(n), swap(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t i = subset.empty() ? std::uint32_t(k) : subset[k];
    std::uint32_t bits;
    std::memcpy(&bits, &keys[i], sizeof bits);
    bits ^= (bits >> 31) ? 0xFFFFFFFFu : 0x80000000u;  // negative floats reverse, positive ones go above them
    items[k] = std::uint64_t(bits) << 32 | i;
  }
  // The four digits' histograms in one pass; a digit all keys share (a scene's depths often
  // share the top byte) needs no pass of its own.
  std::vector<std::size_t> counts(4 * 257, 0);
  for (std::uint64_t k : items)
    for (int digit = 0; digit < 4; ++digit) ++counts[257 * digit + ((k >> (32 + 8 * digit)) & 0xFF) + 1];
  for (int digit = 0; digit < 4; ++digit) {
    std::size_t* count = &counts[257 * digit];
    const int shift = 32 + 8 * digit;
    if (n == 0 || count[((items[0] >> shift) & 0xFF) + 1] == n) continue;
    for (int b = 0; b < 256; ++b) count[b + 1] += count[b];
    for (std::uint64_t k : items) swap[count[(k >> shift) & 0xFF]++] = k;
    items.swap(swap);
  }
  PooledVector<std::uint32_t> order(n);
  for (std::size_t k = 0; k < n; ++k) order[k] = std::uint32_t(items[k]);
  return order;
}

PooledVector<std::uint32_t> back_to_front(std::span<const float> means, const Eigen::Vector3f& forward) {
  if (means.size() % 3) throw Error("means must be an n x 3 array");
  if (!forward.allFinite() || std::abs(forward.norm() - 1) > 1e-3f) throw Error("the view direction must be a unit vector");
  const std::size_t n = means.size() / 3;
  if (n > (std::size_t(1) << 32) - 1) throw Error("more than 2^32 Gaussians");
  PooledVector<float> keys(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float d = -(forward.x() * means[3 * i] + forward.y() * means[3 * i + 1] + forward.z() * means[3 * i + 2]);
    if (!std::isfinite(d)) throw Error("Gaussian " + std::to_string(i) + " has a mean that is not finite");
    keys[i] = d;  // the farthest has the smallest key
  }
  return ascending_order(keys);
}

}  // namespace drape
