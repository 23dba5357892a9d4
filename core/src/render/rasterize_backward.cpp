// Stage 3, backward: per pixel, back to front over the fragments that contributed, the
// gradients of its colour, alpha and expected depth with respect to each fragment's projected
// parameters (3DGS's recurrence). Each tile is one task for the backward kernel of the
// instruction set in use (blend_kernel.cpp); the gradients gather in per-thread buffers, summed
// at the end.
#include "blend_kernel.hpp"
#include "stages.hpp"

namespace drape::splat {

PooledVector<float> rasterize_backward(const Projected& p, const TileBins& bins, const PinholeCamera& cam,
                                      const RenderOptions& options, int threads, Isa isa, const RenderImage& forward,
                                      const Trace& trace, const float* d_rgb, const float* d_alpha,
                                      const float* d_depth, std::size_t& memory_bytes) {
  const std::size_t n = p.extent_x.size(), tiles = std::size_t(bins.tiles_x) * bins.tiles_y;
  const int workers = std::max(1, std::min<int>(threads, int(tiles)));
  std::vector<PooledVector<float>> per_thread(std::size_t(workers), PooledVector<float>(n * kProjectedGrads, 0.0f));
  memory_bytes = std::size_t(workers) * kProjectedGrads * n * sizeof(float);
  const BlendBackwardArgs args{cam.width, cam.height, bins.tiles_x, bins.offsets.data(), bins.ids.data(), p.packed.data(),
                               options.occluder_depth.empty() ? nullptr : options.occluder_depth.data(),
                               {options.background[0], options.background[1], options.background[2]},
                               trace.transmittance.data(), trace.end.data(), forward.depth.data(),
                               d_rgb, d_alpha, d_depth};
  const BlendKernels& kernels = blend_kernels(isa);
  const BlendBackwardTile backward = args.occluder ? kernels.occluded_backward : kernels.backward;
  parallel_for(tiles, workers, [&](std::size_t tile, int worker) {
    backward(tile, args, per_thread[std::size_t(worker)].data());
  });
  for (std::size_t t = 1; t < per_thread.size(); ++t)
    for (std::size_t k = 0; k < per_thread[0].size(); ++k) per_thread[0][k] += per_thread[t][k];
  return std::move(per_thread[0]);
}

}  // namespace drape::splat
