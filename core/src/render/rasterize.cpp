// Stage 3: front-to-back alpha blending, one 16x16 tile per task, each by the kernel of the
// instruction set in use (blend_kernel.cpp, built once per set), over the projection's packed
// copy. Its backward pass is rasterize_backward.cpp.
#include <algorithm>

#include "blend_kernel.hpp"
#include "drape/common/isa.hpp"
#include "stages.hpp"

namespace drape::splat {

namespace kernel_portable { extern const BlendKernels blend; }
namespace kernel_avx2 { extern const BlendKernels blend; }
namespace kernel_avx512 { extern const BlendKernels blend; }

const BlendKernels& blend_kernels(Isa isa, Isa* built) {
  return table_for<BlendKernels>(isa, kernel_portable::blend, DRAPE_WIDER_KERNELS(, blend), built);
}

}  // namespace drape::splat

namespace drape {

const char* blend_path() { return path_chosen(splat::blend_kernels); }

}  // namespace drape

namespace drape::splat {

void rasterize(const Projected& p, const TileBins& bins, const PinholeCamera& cam, const RenderOptions& options,
               int threads, Isa isa, RenderImage& out, Trace* trace) {
  const std::size_t tiles = std::size_t(bins.tiles_x) * bins.tiles_y;
  const BlendArgs args{cam.width, cam.height, bins.tiles_x, bins.offsets.data(), bins.ids.data(), p.packed.data(),
                       options.occluder_depth.empty() ? nullptr : options.occluder_depth.data(),
                       {options.background[0], options.background[1], options.background[2]},
                       out.rgb.data(), out.alpha.data(), out.depth.data(), out.median_depth.data(),
                       trace ? trace->transmittance.data() : nullptr, trace ? trace->end.data() : nullptr};
  const BlendTile blend = blend_kernels(isa).pick(args.occluder != nullptr, trace != nullptr);
  parallel_for(tiles, threads, [&](std::size_t tile, int) { blend(tile, args); });
}

}  // namespace drape::splat
