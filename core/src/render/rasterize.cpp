// Stage 3: front-to-back alpha blending, one 16x16 tile per task. Each Gaussian of a tile's
// list is applied to all 256 pixels at once as array operations (AVX-512 lanes), pixels that
// are done masked out; the tile stops when every pixel is.
#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "stages.hpp"

namespace drape::splat {
namespace {

constexpr int kPixels = kTile * kTile;
using Lanes = Eigen::Array<float, kPixels, 1>;
using Mask = Eigen::Array<bool, kPixels, 1>;

}  // namespace

void rasterize(const Projected& p, const TileBins& bins, const PinholeCamera& cam, const RenderOptions& options,
               int threads, RenderImage& out, Trace* trace) {
  const int W = cam.width, H = cam.height;
  const bool occluded = !options.occluder_depth.empty();
  const std::size_t tiles = std::size_t(bins.tiles_x) * bins.tiles_y;
  parallel_for(tiles, threads, [&](std::size_t tile, int) {
    const int x0 = int(tile % bins.tiles_x) * kTile, y0 = int(tile / bins.tiles_x) * kTile;
    Lanes px, py, T = Lanes::Ones(), r = Lanes::Zero(), g = Lanes::Zero(), b = Lanes::Zero(), d = Lanes::Zero();
    Lanes median = Lanes::Constant(std::numeric_limits<float>::infinity());
    Lanes occluder = Lanes::Constant(std::numeric_limits<float>::infinity());
    Eigen::Array<std::uint32_t, kPixels, 1> end = Eigen::Array<std::uint32_t, kPixels, 1>::Constant(bins.offsets[tile]);
    Mask active;
    for (int k = 0; k < kPixels; ++k) {
      const int x = x0 + k % kTile, y = y0 + k / kTile;
      px[k] = float(x) + 0.5f;
      py[k] = float(y) + 0.5f;
      active[k] = x < W && y < H;
      if (occluded && active[k]) occluder[k] = options.occluder_depth[std::size_t(y) * W + x];
    }
    for (std::uint32_t j = bins.offsets[tile]; j < bins.offsets[tile + 1]; ++j) {
      const std::uint32_t i = bins.ids[j];
      const Lanes dx = px - p.x[i], dy = py - p.y[i];
      const Lanes power = -0.5f * (p.conic_a[i] * dx.square() + p.conic_c[i] * dy.square()) - p.conic_b[i] * dx * dy;
      const Lanes alpha = (p.opacity[i] * power.min(0.0f).exp()).min(kMaxAlpha);
      Mask valid = active && (power <= 0.0f) && (alpha >= kMinAlpha);
      if (occluded) valid = valid && (occluder >= p.depth[i]);
      const Lanes next = T * (1.0f - alpha);
      const Mask stop = valid && (next < kMinTransmittance);
      const Mask take = valid && !stop;
      const Lanes w = take.select(alpha * T, 0.0f);
      r += w * p.rgb[3 * i];
      g += w * p.rgb[3 * i + 1];
      b += w * p.rgb[3 * i + 2];
      d += w * p.depth[i];
      median = (take && (T > 0.5f) && (next <= 0.5f)).select(p.depth[i], median);
      T = take.select(next, T);
      end = take.select(j + 1, end);
      active = active && !stop;
      if ((j & 15) == 15 && !active.any()) break;
    }
    for (int k = 0; k < kPixels; ++k) {
      const int x = x0 + k % kTile, y = y0 + k / kTile;
      if (x >= W || y >= H) continue;
      const std::size_t at = std::size_t(y) * W + x;
      out.rgb[3 * at] = r[k] + T[k] * options.background[0];
      out.rgb[3 * at + 1] = g[k] + T[k] * options.background[1];
      out.rgb[3 * at + 2] = b[k] + T[k] * options.background[2];
      out.alpha[at] = 1.0f - T[k];
      out.depth[at] = T[k] < 1.0f ? d[k] / (1.0f - T[k]) : 0.0f;
      out.median_depth[at] = median[k];
      if (trace) {
        trace->transmittance[at] = T[k];
        trace->end[at] = end[k];
      }
    }
  });
}

}  // namespace drape::splat
