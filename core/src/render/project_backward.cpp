// Stage 1, backward: the projected gradients of rasterize_backward pulled back to the means,
// rotations, scales, opacities and SH coefficients through the same project_one as the
// forward pass, evaluated on dual numbers carrying the 11 partial derivatives.
#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "project_one.hpp"
#include "stages.hpp"

namespace drape::splat {
namespace {

using Partials = Eigen::Matrix<float, 11, 1>;  // mean (3), rotation (4), scale (3), opacity
using Dual = Eigen::AutoDiffScalar<Partials>;

}  // namespace

void project_backward(const GaussianView& g, const PinholeCamera& camera, bool antialiased, const Projected& p,
                      const std::vector<float>& grads, int threads, GaussianGradients& out) {
  const std::size_t n = g.size(), coeffs = std::size_t(g.coefficients());
  const CameraConstants cam(camera);
  out.means.assign(3 * n, 0.0f);
  out.rotations.assign(4 * n, 0.0f);
  out.scales.assign(3 * n, 0.0f);
  out.opacities.assign(n, 0.0f);
  out.sh.assign(g.sh.size(), 0.0f);
  constexpr std::size_t kChunk = 1024;
  parallel_for((n + kChunk - 1) / kChunk, threads, [&](std::size_t chunk, int) {
    for (std::size_t i = chunk * kChunk; i < std::min(n, (chunk + 1) * kChunk); ++i) {
      if (!p.visible_at(i)) continue;  // culled: it reached no pixel
      const float* gi = &grads[i * kProjectedGrads];
      Dual mean[3], quat[4], scale[3];
      for (int k = 0; k < 3; ++k) mean[k] = Dual(g.means[3 * i + k], 11, k);
      for (int k = 0; k < 4; ++k) quat[k] = Dual(g.rotations[4 * i + k], 11, 3 + k);
      for (int k = 0; k < 3; ++k) scale[k] = Dual(g.scales[3 * i + k], 11, 7 + k);
      const Dual opacity(g.opacities[i], 11, 10);
      const ProjectedOne<Dual> d = project_one(mean, quat, scale, opacity, &g.sh[coeffs * 3 * i], g.sh_degree, cam,
                                               kDilation, antialiased);
      // rasterize_backward's order: x, y, conic a, b, c, opacity, r, g, b, depth.
      Partials total = gi[0] * d.x.derivatives() + gi[1] * d.y.derivatives() + gi[2] * d.conic_a.derivatives() +
                       gi[3] * d.conic_b.derivatives() + gi[4] * d.conic_c.derivatives() +
                       gi[5] * d.opacity.derivatives() + gi[9] * d.depth.derivatives();
      for (int c = 0; c < 3; ++c)
        if (!d.clamped[c]) total += gi[6 + c] * d.rgb[c].derivatives();
      for (int k = 0; k < 3; ++k) out.means[3 * i + k] = total[k];
      for (int k = 0; k < 4; ++k) out.rotations[4 * i + k] = total[3 + k];
      for (int k = 0; k < 3; ++k) out.scales[3 * i + k] = total[7 + k];
      out.opacities[i] = total[10];
      // The colour is linear in the coefficients: d rgb_c / d sh_kc = basis_k (unless clamped).
      float dir[3], basis[16];
      for (int k = 0; k < 3; ++k) dir[k] = g.means[3 * i + k] - cam.centre[k];
      const float norm = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
      for (float& e : dir) e /= norm;
      sh_basis(g.sh_degree, dir, basis);
      for (std::size_t k = 0; k < coeffs; ++k)
        for (int c = 0; c < 3; ++c)
          if (!d.clamped[c]) out.sh[(coeffs * i + k) * 3 + c] = gi[6 + c] * basis[k];
    }
  });
}

}  // namespace drape::splat
