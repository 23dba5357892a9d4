#pragma once
// 3D Gaussian splatting (paper Sec. 3.1, after 3DGS and gsplat): a pipeline of small stages,
// project (EWA) -> bin into 16x16 tiles sorted by depth -> rasterize front to back.
// Conventions (docs/ARCHITECTURE.md, "Splat renderer"):
// - Camera: OpenCV pinhole, x right, y down, z forward; world_to_camera maps world points into
//   it. Image coordinates put (0, 0) at the top-left corner of the top-left pixel, so pixel
//   (i, j) is sampled at its centre (i + 0.5, j + 0.5).
// - Rotations are unit quaternions (w, x, y, z); others are normalized, a zero one is an error.
//   Scales are standard deviations along the rotated axes, > 0. Opacities lie in [0, 1].
// - Colour: real spherical harmonics of degree 0-3 (3DGS's basis and signs), evaluated at the
//   direction from the camera centre to the mean, plus 0.5, clamped at 0.
// - Blending: alpha = min(0.99, opacity * exp(-d^T conic d / 2)); fragments with alpha < 1/255
//   are skipped; a pixel stops before the fragment that would take its transmittance below 1e-4.
#include <Eigen/Core>
#include <cstddef>
#include <span>
#include <memory>
#include <vector>

#include "drape/common/buffer_pool.hpp"

namespace drape {

// The Gaussians as read-only views of the caller's arrays (the bindings pass numpy's memory
// without copying it); GaussianCloud below owns its arrays and converts.
struct GaussianView {
  int sh_degree = 0;
  std::span<const float> means, rotations, scales, opacities, sh;  // laid out as in GaussianCloud

  std::size_t size() const { return opacities.size(); }
  int coefficients() const { return (sh_degree + 1) * (sh_degree + 1); }
};

struct GaussianCloud {
  int sh_degree = 0;              // 0..3: (sh_degree + 1)^2 coefficients per colour channel
  std::vector<float> means;       // N x 3, world
  std::vector<float> rotations;   // N x 4, (w, x, y, z)
  std::vector<float> scales;      // N x 3
  std::vector<float> opacities;   // N
  std::vector<float> sh;          // N x coefficients x 3 (RGB innermost)

  std::size_t size() const { return opacities.size(); }
  int coefficients() const { return (sh_degree + 1) * (sh_degree + 1); }
  GaussianView view() const { return {sh_degree, means, rotations, scales, opacities, sh}; }
};

struct PinholeCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Matrix4d world_to_camera = Eigen::Matrix4d::Identity();
  int width = 0, height = 0;
  double near = 0.01;  // metres; Gaussians whose centre is nearer are culled
};

// Throws drape::Error for a camera no image can come from: a size outside 1 to 16384, focal
// lengths, principal point or near plane that are not finite (or not positive), a
// world_to_camera that is not rigid.
void check_camera(const PinholeCamera& camera);

struct RenderOptions {
  Eigen::Vector3f background = Eigen::Vector3f::Zero();
  // 3DGS's 0.3-pixel dilation alone, or (antialiased) with the opacity scaled by
  // sqrt(det(cov) / det(cov + 0.3 I)) so that small Gaussians do not grow brighter (Mip-Splatting).
  bool antialiased = false;
  // Per-pixel depth (z in camera space, metres; row-major height x width) of scene meshes, or
  // empty: fragments behind it are hidden.
  std::vector<float> occluder_depth;
  int threads = 0;  // 0: all hardware threads
  std::size_t memory_limit = std::size_t(8) << 30;  // bytes of working memory; beyond it, an error
};

struct RenderImage {
  int width = 0, height = 0;
  // Pooled (drape/common/buffer_pool.hpp): a render the size of an earlier one reuses its pages.
  PooledVector<float> rgb;           // height x width x 3
  PooledVector<float> alpha;         // height x width: 1 - final transmittance
  PooledVector<float> depth;         // expected depth: sum(w z) / sum(w) where alpha > 0, else 0
  PooledVector<float> median_depth;  // z of the fragment where transmittance falls past 0.5, else +inf
  std::size_t visible = 0;          // Gaussians that reached the image
  std::size_t intersections = 0;    // (Gaussian, tile) pairs rasterized
  std::size_t memory_bytes = 0;     // working memory the render used
  // Wall time of each stage in milliseconds: projection (and SH colour), the depth sort, the
  // tile lists, blending.
  struct StageTimes {
    double project = 0, sort = 0, bin = 0, blend = 0;
  } stage_ms;
};

// The instruction-set paths the projection and blending kernels take in this process
// (drape/common/isa.hpp).
const char* project_path();
const char* blend_path();

// Throws drape::Error naming the first bad input (non-finite values, non-positive scales, zero
// quaternions, opacities outside [0, 1], wrong sizes, a camera or image that makes no sense,
// more working memory than options.memory_limit).
RenderImage render_gaussians(const GaussianView& gaussians, const PinholeCamera& camera,
                             const RenderOptions& options = {});
inline RenderImage render_gaussians(const GaussianCloud& gaussians, const PinholeCamera& camera,
                                    const RenderOptions& options = {}) {
  return render_gaussians(gaussians.view(), camera, options);
}

// What a forward render keeps for the backward pass of the same inputs: the projection, the tile
// lists and each pixel's trace, so that render_gaussians_backward need not compute them again
// (training renders every view forward and then backward).
class RenderState {
 public:
  RenderState();
  ~RenderState();
  RenderState(RenderState&&) noexcept;
  RenderState& operator=(RenderState&&) noexcept;
  struct Data;

 private:
  friend RenderImage render_gaussians(const GaussianView&, const PinholeCamera&, const RenderOptions&, RenderState*);
  friend struct RenderStateAccess;
  std::unique_ptr<Data> data_;
};

// As above, keeping the state in `keep` (null: nothing kept).
RenderImage render_gaussians(const GaussianView& gaussians, const PinholeCamera& camera, const RenderOptions& options,
                             RenderState* keep);

struct GaussianGradients {
  PooledVector<float> means, rotations, scales, opacities, sh;  // shaped as GaussianCloud's
  std::size_t memory_bytes = 0;  // working memory of the backward pass (per-thread buffers included)
};

// Gradients of a scalar loss through render_gaussians, from dL/d(rgb, alpha, expected depth)
// (height x width x 3, height x width, height x width; an empty one counts as zero). The
// median depth is piecewise constant and passes no gradient; nor do clamped alphas (0.99) or
// colour channels (at 0). Rotations get the gradient of the quaternion as given (its norm
// included). The forward pass is recomputed unless `forward` holds the state of a forward render
// of these same inputs (a state of another render, by count, size or options, is an Error).
GaussianGradients render_gaussians_backward(const GaussianView& gaussians, const PinholeCamera& camera,
                                            const RenderOptions& options, std::span<const float> d_rgb,
                                            std::span<const float> d_alpha, std::span<const float> d_depth,
                                            const RenderState* forward = nullptr);
inline GaussianGradients render_gaussians_backward(const GaussianCloud& gaussians, const PinholeCamera& camera,
                                                   const RenderOptions& options, std::span<const float> d_rgb,
                                                   std::span<const float> d_alpha, std::span<const float> d_depth) {
  return render_gaussians_backward(gaussians.view(), camera, options, d_rgb, d_alpha, d_depth);
}

}  // namespace drape
