// Stage 2: which 16x16 tiles each Gaussian touches, with every tile's list sorted front to back.
// Gaussians are sorted by depth once (radix) and then dealt into their tiles in that order (a
// counting sort by tile), which leaves each tile's list in depth order without sorting
// (tile, depth) keys.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>

#include "drape/error.hpp"
#include "drape/render/depth_order.hpp"
#include "stages.hpp"

namespace drape::splat {

TileRect tile_rect(float x, float y, int extent_x, int extent_y, int tiles_x, int tiles_y) {
  // Pixel i is sampled at i + 0.5: it is in reach when |i + 0.5 - x| <= extent_x.
  const auto lo = [](float c, int r, int n) { return std::clamp(int(std::floor((c - r - 0.5f) / kTile)), 0, n); };
  const auto hi = [](float c, int r, int n) { return std::clamp(int(std::floor((c + r - 0.5f) / kTile)) + 1, 0, n); };
  return {lo(x, extent_x, tiles_x), lo(y, extent_y, tiles_y), hi(x, extent_x, tiles_x), hi(y, extent_y, tiles_y)};
}

namespace {

// Visible Gaussians front to back (ties by index).
PooledVector<std::uint32_t> depth_order(const Projected& p) {
  PooledVector<std::uint32_t> visible;
  visible.reserve(p.visible);
  for (std::size_t i = 0; i < p.extent_x.size(); ++i)
    if (p.visible_at(i)) visible.push_back(std::uint32_t(i));
  return visible.empty() ? visible : ascending_order(p.depth, visible);  // an empty subset would mean all
}

}  // namespace

TileBins bin_tiles(const Projected& p, int width, int height, std::size_t memory_left, int threads) {
  TileBins bins;
  bins.tiles_x = (width + kTile - 1) / kTile;
  bins.tiles_y = (height + kTile - 1) / kTile;
  const std::size_t tiles = std::size_t(bins.tiles_x) * bins.tiles_y;
  const auto sort_start = std::chrono::steady_clock::now();
  const PooledVector<std::uint32_t> order = depth_order(p);
  bins.sort_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - sort_start).count();
  const std::size_t m = order.size(), n = p.extent_x.size();
  // Each Gaussian's tiles, in index order (the projection's arrays read in sequence): the
  // passes below, in depth order, then read one rectangle where they would read four arrays.
  PooledVector<TileRect> rects(n);  // each visible one's written below
  constexpr std::size_t kChunk = 16384;
  parallel_for((n + kChunk - 1) / kChunk, threads, [&](std::size_t chunk, int) {
    for (std::size_t i = chunk * kChunk; i < std::min(n, (chunk + 1) * kChunk); ++i)
      if (p.visible_at(i)) rects[i] = tile_rect(p.x[i], p.y[i], p.extent_x[i], p.extent_y[i], bins.tiles_x, bins.tiles_y);
  });
  // The depth-ordered list cut into one run per thread: each counts and then deals its run, and
  // a tile's slots for run k follow those for run k - 1, so every list stays in depth order.
  const std::size_t parts = std::size_t(std::max(1, threads));
  std::vector<std::vector<std::uint32_t>> counts(parts, std::vector<std::uint32_t>(tiles, 0));
  const auto run = [&](std::size_t part) { return std::pair(part * m / parts, (part + 1) * m / parts); };
  PooledVector<TileRect> ordered(m);  // the rectangles in depth order, for the second pass to read in sequence
  parallel_for(parts, threads, [&](std::size_t part, int) {
    std::uint32_t* count = counts[part].data();
    for (std::size_t k = run(part).first; k < run(part).second; ++k) {
      const TileRect& r = ordered[k] = rects[order[k]];
      for (int ty = r.y0; ty < r.y1; ++ty)
        for (int tx = r.x0; tx < r.x1; ++tx) ++count[std::size_t(ty) * bins.tiles_x + tx];
    }
  });
  std::size_t total = 0;
  for (const auto& c : counts) total = std::accumulate(c.begin(), c.end(), total);
  if (total > 0xFFFFFFFFu)
    throw Error("the Gaussians cover " + std::to_string(total) + " tile slots, more than 2^32; render fewer or "
                "smaller Gaussians, or a smaller image");
  if (total * sizeof(std::uint32_t) > memory_left)
    throw Error("the Gaussians cover " + std::to_string(total) + " tile slots (" +
                std::to_string((total * sizeof(std::uint32_t)) >> 20) + " MiB), more than the " +
                std::to_string(memory_left >> 20) + " MiB left under the working-memory limit; raise it, or render "
                "fewer or smaller Gaussians");
  bins.offsets.assign(tiles + 1, 0);
  std::vector<std::vector<std::uint32_t>> cursors(parts, std::vector<std::uint32_t>(tiles));
  for (std::size_t t = 0; t < tiles; ++t) {
    std::uint32_t at = bins.offsets[t];
    for (std::size_t part = 0; part < parts; ++part) {
      cursors[part][t] = at;
      at += counts[part][t];
    }
    bins.offsets[t + 1] = at;
  }
  bins.ids.resize(total);  // every slot dealt below
  parallel_for(parts, threads, [&](std::size_t part, int) {
    std::uint32_t* cursor = cursors[part].data();
    for (std::size_t k = run(part).first; k < run(part).second; ++k) {
      const TileRect& r = ordered[k];
      for (int ty = r.y0; ty < r.y1; ++ty)
        for (int tx = r.x0; tx < r.x1; ++tx) bins.ids[cursor[std::size_t(ty) * bins.tiles_x + tx]++] = order[k];
    }
  });
  return bins;
}

}  // namespace drape::splat
