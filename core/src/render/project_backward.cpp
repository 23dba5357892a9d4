// Stage 1, backward: the projected gradients of rasterize_backward pulled back to the means,
// rotations, scales, opacities and SH coefficients through the same project_one as the
// forward pass, evaluated on dual numbers carrying the 11 partial derivatives, by the kernel
// of the instruction set in use (project_kernel.cpp).
#include "project_kernel.hpp"
#include "stages.hpp"

namespace drape::splat {

void project_backward(const GaussianView& g, const PinholeCamera& camera, bool antialiased, const Projected& p,
                      const PooledVector<float>& grads, int threads, Isa isa, GaussianGradients& out) {
  const std::size_t n = g.size();
  const CameraConstants cam = camera_constants(camera);
  out.means.resize(3 * n);
  out.rotations.resize(4 * n);
  out.scales.resize(3 * n);
  out.opacities.resize(n);
  out.sh.resize(g.sh.size());
  const ProjectBackwardArgs args{g.means.data(), g.rotations.data(), g.scales.data(), g.opacities.data(),
                                 g.sh.data(), g.sh_degree, &cam, kDilation, antialiased, p.extent_x.data(),
                                 grads.data(), out.means.data(), out.rotations.data(), out.scales.data(),
                                 out.opacities.data(), out.sh.data()};
  const ProjectBackwardRange backward = project_kernels(isa).backward;
  constexpr std::size_t kChunk = 1024;
  parallel_for((n + kChunk - 1) / kChunk, threads, [&](std::size_t chunk, int) {
    backward(args, chunk * kChunk, std::min(n, (chunk + 1) * kChunk));
  });
}

}  // namespace drape::splat
