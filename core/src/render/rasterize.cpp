// Stage 3: front-to-back alpha blending, one 16x16 tile per task. Each Gaussian of a tile's
// list is applied to the tile's rows within its extent, a row of 16 pixels at a time as plain
// branch-free loops (one AVX-512 vector); pixels that are done are masked out, and the tile
// stops when every pixel is. The projected Gaussians are packed one per cache line first.
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <memory>

#include "stages.hpp"

namespace drape::splat {
namespace {

constexpr int kPixels = kTile * kTile;
using Row = Eigen::Array<float, kTile, 1>;

struct alignas(64) Packed {
  float x, y, conic_a, conic_b, conic_c, opacity, depth, r, g, b;
  int extent_y;
};

// One tile's pixels, as plain arrays so that the blending loop vectorizes.
struct alignas(64) TileState {
  float px[kTile], py[kTile], occluder[kPixels], active[kPixels];
  float T[kPixels], r[kPixels], g[kPixels], b[kPixels], d[kPixels], median[kPixels];
  std::uint32_t end[kPixels];
};

// One tile, front to back. The occluder test and the trace for the backward pass are compiled
// in only where used: they cost the loop two loads and a store per pixel.
template <bool Occluded, bool Traced>
void blend_tile(std::size_t tile, const TileBins& bins, const Packed* packed, const PinholeCamera& cam,
                const RenderOptions& options, RenderImage& out, Trace* trace) {
  const int W = cam.width, H = cam.height;
  const float inf = std::numeric_limits<float>::infinity();
  const int x0 = int(tile % bins.tiles_x) * kTile, y0 = int(tile / bins.tiles_x) * kTile;
  TileState s;
  for (int k = 0; k < kTile; ++k) {
    s.px[k] = float(x0 + k) + 0.5f;
    s.py[k] = float(y0 + k) + 0.5f;
  }
  float live = 0;  // pixels not done
  for (int k = 0; k < kPixels; ++k) {
    const int x = x0 + k % kTile, y = y0 + k / kTile;
    const bool inside = x < W && y < H;
    s.active[k] = inside ? 1.0f : 0.0f;
    live += s.active[k];
    if constexpr (Occluded) s.occluder[k] = inside ? options.occluder_depth[std::size_t(y) * W + x] : inf;
    s.T[k] = 1.0f;
    s.r[k] = s.g[k] = s.b[k] = s.d[k] = 0.0f;
    s.median[k] = inf;
    if constexpr (Traced) s.end[k] = bins.offsets[tile];
  }
  alignas(64) float power[kTile], alpha[kTile];
  for (std::uint32_t j = bins.offsets[tile]; j < bins.offsets[tile + 1] && live > 0; ++j) {
    // The lists are in depth order, so their Gaussians lie scattered in memory: fetch ahead.
    if (j + 8 < bins.offsets[tile + 1]) __builtin_prefetch(&packed[bins.ids[j + 8]]);
    const Packed& q = packed[bins.ids[j]];
    // The rows within reach: pixel row y is sampled at y + 0.5.
    const int row0 = std::clamp(int(std::floor(q.y - q.extent_y - 0.5f)) - y0, 0, kTile);
    const int row1 = std::clamp(int(std::floor(q.y + q.extent_y - 0.5f)) + 1 - y0, 0, kTile);
    for (int row = row0; row < row1; ++row) {
      const float dy = s.py[row] - q.y;
      for (int k = 0; k < kTile; ++k) {
        const float dx = s.px[k] - q.x;
        power[k] = -0.5f * (q.conic_a * dx * dx + q.conic_c * dy * dy) - q.conic_b * dx * dy;
      }
      Eigen::Map<Row> alpha_row(alpha);
      alpha_row = (q.opacity * Eigen::Map<const Row>(power).min(0.0f).exp()).min(kMaxAlpha);
      float stopped = 0;
      for (int k = 0; k < kTile; ++k) {
        const int at = row * kTile + k;
        const float a = alpha[k], T = s.T[at];
        // Bitwise, not short-circuit, logic: no branches, so the loop vectorizes.
        bool valid = (s.active[at] > 0.0f) & (power[k] <= 0.0f) & (a >= kMinAlpha);
        if constexpr (Occluded) valid = valid & (s.occluder[at] >= q.depth);
        const float next = T * (1.0f - a);
        const bool stop = valid & (next < kMinTransmittance);
        const bool take = valid & !stop;
        const float w = take ? a * T : 0.0f;
        s.r[at] += w * q.r;
        s.g[at] += w * q.g;
        s.b[at] += w * q.b;
        s.d[at] += w * q.depth;
        s.median[at] = take & (T > 0.5f) & (next <= 0.5f) ? q.depth : s.median[at];
        s.T[at] = take ? next : T;
        if constexpr (Traced) s.end[at] = take ? j + 1 : s.end[at];
        s.active[at] = stop ? 0.0f : s.active[at];
        stopped += stop ? 1.0f : 0.0f;
      }
      live -= stopped;
    }
  }
  for (int k = 0; k < kPixels; ++k) {
    const int x = x0 + k % kTile, y = y0 + k / kTile;
    if (x >= W || y >= H) continue;
    const std::size_t at = std::size_t(y) * W + x;
    const float T = s.T[k];
    out.rgb[3 * at] = s.r[k] + T * options.background[0];
    out.rgb[3 * at + 1] = s.g[k] + T * options.background[1];
    out.rgb[3 * at + 2] = s.b[k] + T * options.background[2];
    out.alpha[at] = 1.0f - T;
    out.depth[at] = T < 1.0f ? s.d[k] / (1.0f - T) : 0.0f;
    out.median_depth[at] = s.median[k];
    if constexpr (Traced) {
      trace->transmittance[at] = T;
      trace->end[at] = s.end[k];
    }
  }
}

}  // namespace

void rasterize(const Projected& p, const TileBins& bins, const PinholeCamera& cam, const RenderOptions& options,
               int threads, RenderImage& out, Trace* trace) {
  const std::size_t tiles = std::size_t(bins.tiles_x) * bins.tiles_y, n = p.extent_x.size();
  const auto packed = std::make_unique_for_overwrite<Packed[]>(n);  // every entry written below
  constexpr std::size_t kChunk = 16384;
  parallel_for((n + kChunk - 1) / kChunk, threads, [&](std::size_t chunk, int) {
    for (std::size_t i = chunk * kChunk; i < std::min(n, (chunk + 1) * kChunk); ++i)
      packed[i] = {p.x[i], p.y[i], p.conic_a[i], p.conic_b[i], p.conic_c[i], p.opacity[i], p.depth[i],
                   p.rgb[3 * i], p.rgb[3 * i + 1], p.rgb[3 * i + 2], p.extent_y[i]};
  });
  const auto blend = options.occluder_depth.empty() ? (trace ? blend_tile<false, true> : blend_tile<false, false>)
                                                     : (trace ? blend_tile<true, true> : blend_tile<true, false>);
  parallel_for(tiles, threads,
               [&](std::size_t tile, int) { blend(tile, bins, packed.get(), cam, options, out, trace); });
}

}  // namespace drape::splat
