#pragma once
// Orders by depth: the renderer's tiles take Gaussians front to back, the viewport's blended
// quads back to front.
#include <Eigen/Core>
#include <cstdint>
#include <span>

#include "drape/common/buffer_pool.hpp"

namespace drape {

// The indices in `subset` (every index of `keys` when empty) in ascending order of their keys,
// ties by index: a stable LSD radix sort on the keys' bits, mapped so that their unsigned order
// is the floats' order, negative ones included. Keys must not be NaN.
PooledVector<std::uint32_t> ascending_order(std::span<const float> keys, std::span<const std::uint32_t> subset = {});

// Gaussians (means n x 3) from the farthest to the nearest along `forward` (a unit view
// direction), the order in which back-to-front blending draws them. Throws drape::Error for
// non-finite means.
PooledVector<std::uint32_t> back_to_front(std::span<const float> means, const Eigen::Vector3f& forward);

}  // namespace drape
