// Stage 3, backward: per pixel, back to front over the fragments that contributed, the
// gradients of its colour, alpha and expected depth with respect to each fragment's projected
// parameters (3DGS's recurrence), accumulated in per-thread buffers and then summed. Each tile's
// fragments are gathered once into a contiguous list that its pixels walk.
#include <cmath>

#include "blend_span.hpp"
#include "stages.hpp"

namespace drape::splat {
namespace {

// What the backward pass reads of a fragment's Gaussian.
struct Fragment {
  float x, y, conic_a, conic_b, conic_c, opacity, min_power, depth, rgb[3];
  std::uint32_t id;
};

}  // namespace

std::vector<float> rasterize_backward(const Projected& p, const TileBins& bins, const PinholeCamera& cam,
                                      const RenderOptions& options, int threads, const RenderImage& forward,
                                      const Trace& trace, const float* d_rgb, const float* d_alpha,
                                      const float* d_depth, std::size_t& memory_bytes) {
  const int W = cam.width, H = cam.height;
  const std::size_t n = p.extent_x.size(), tiles = std::size_t(bins.tiles_x) * bins.tiles_y;
  const bool occluded = !options.occluder_depth.empty();
  const int workers = std::max(1, std::min<int>(threads, int(tiles)));
  std::vector<std::vector<float>> per_thread(std::size_t(workers), std::vector<float>(n * kProjectedGrads, 0.0f));
  // Per Gaussian, the power below which its alpha surely stays under 1/255 (the blend's padded
  // reach): most of a tile's fragments at a pixel are skipped by it before their exp.
  std::vector<float> min_power(n, 0.0f);
  parallel_for((n + 4095) / 4096, workers, [&](std::size_t chunk, int) {
    for (std::size_t i = chunk * 4096; i < std::min(n, (chunk + 1) * 4096); ++i) min_power[i] = -reach_of(p.opacity[i]);
  });
  memory_bytes = (std::size_t(workers) * kProjectedGrads + 1) * n * sizeof(float);
  std::vector<std::vector<Fragment>> gathered{std::size_t(workers)};  // per worker, for this call only
  parallel_for(tiles, workers, [&](std::size_t tile, int worker) {
    float* grads = per_thread[std::size_t(worker)].data();
    const int x0 = int(tile % bins.tiles_x) * kTile, y0 = int(tile / bins.tiles_x) * kTile;
    // The tile's fragments gathered in list order: every pixel walks the list, and reading the
    // Gaussians' fields where they lie (scattered over the whole scene) cost most of the time.
    const std::uint32_t first = bins.offsets[tile], count = bins.offsets[tile + 1] - first;
    std::vector<Fragment>& local = gathered[std::size_t(worker)];
    local.resize(count);
    for (std::uint32_t k = 0; k < count; ++k) {
      const std::uint32_t i = bins.ids[first + k];
      local[k] = {p.x[i], p.y[i], p.conic_a[i], p.conic_b[i], p.conic_c[i], p.opacity[i], min_power[i], p.depth[i],
                  {p.rgb[3 * i], p.rgb[3 * i + 1], p.rgb[3 * i + 2]}, i};
    }
    for (int y = y0; y < std::min(H, y0 + kTile); ++y)
      for (int x = x0; x < std::min(W, x0 + kTile); ++x) {
        const std::size_t at = std::size_t(y) * W + x;
        const float T_final = trace.transmittance[at], A = 1.0f - T_final;
        const float gr[3] = {d_rgb ? d_rgb[3 * at] : 0.0f, d_rgb ? d_rgb[3 * at + 1] : 0.0f,
                             d_rgb ? d_rgb[3 * at + 2] : 0.0f};
        const float ga = d_alpha ? d_alpha[at] : 0.0f;
        // Expected depth D = Dn / A: dD/dDn = 1 / A, and A's own term below.
        const float gd = d_depth && A > 0 ? d_depth[at] : 0.0f;
        const float D = forward.depth[at];
        const float gDn = A > 0 ? gd / A : 0.0f, gA = ga - (A > 0 ? gd * D / A : 0.0f);
        const float px = float(x) + 0.5f, py = float(y) + 0.5f;
        const float occ = occluded ? options.occluder_depth[at] : INFINITY;
        float T = T_final;
        float behind[3] = {T_final * options.background[0], T_final * options.background[1],
                           T_final * options.background[2]};
        float behind_depth = 0;  // sum of w z of the fragments behind
        for (std::uint32_t j = trace.end[at] - first; j-- > 0;) {
          const Fragment& f = local[j];
          const std::uint32_t i = f.id;
          const float dx = px - f.x, dy = py - f.y;
          const float power = -0.5f * (f.conic_a * dx * dx + f.conic_c * dy * dy) - f.conic_b * dx * dy;
          if (!(power <= 0) || power < f.min_power) continue;  // as the forward pass: NaN is skipped too
          const float G = std::exp(power), raw = f.opacity * G, alpha = std::min(kMaxAlpha, raw);
          if (alpha < kMinAlpha || (occluded && f.depth > occ)) continue;
          const float T_i = T / (1.0f - alpha);  // transmittance in front of this fragment
          const float w = alpha * T_i;
          float* g = grads + std::size_t(i) * kProjectedGrads;
          float g_alpha = 0;
          for (int c = 0; c < 3; ++c) {
            const float colour = f.rgb[c];
            g[6 + c] += gr[c] * w;
            g_alpha += gr[c] * (colour * T_i - behind[c] / (1.0f - alpha));
            behind[c] += colour * w;
          }
          g[9] += gDn * w;
          g_alpha += gDn * (f.depth * T_i - behind_depth / (1.0f - alpha));
          behind_depth += f.depth * w;
          g_alpha += gA * T_final / (1.0f - alpha);  // A = 1 - prod(1 - alpha)
          T = T_i;
          if (raw >= kMaxAlpha) continue;  // clamped: no gradient to opacity or shape
          g[5] += g_alpha * G;
          const float g_power = g_alpha * alpha;
          g[0] += g_power * (f.conic_a * dx + f.conic_b * dy);  // d power / d mean_x
          g[1] += g_power * (f.conic_b * dx + f.conic_c * dy);
          g[2] += g_power * -0.5f * dx * dx;
          g[3] += g_power * -dx * dy;
          g[4] += g_power * -0.5f * dy * dy;
        }
      }
  });
  for (const auto& g : gathered) memory_bytes += g.capacity() * sizeof(Fragment);
  for (std::size_t t = 1; t < per_thread.size(); ++t)
    for (std::size_t k = 0; k < per_thread[0].size(); ++k) per_thread[0][k] += per_thread[t][k];
  return std::move(per_thread[0]);
}

}  // namespace drape::splat
