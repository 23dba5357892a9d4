#pragma once
// The renderer's stages (splat.hpp), each in its own file, and what passes between them.
#include <cstdint>
#include <vector>

#include "../common/parallel.hpp"
#include "blend_kernel.hpp"  // the tile size and the alpha thresholds
#include "project_kernel.hpp"  // CameraConstants, ProjectKernels
#include "drape/common/buffer_pool.hpp"
#include "drape/common/isa.hpp"
#include "drape/render/splat.hpp"

namespace drape::splat {

constexpr float kDilation = 0.3f;  // pixels^2 added to the projected covariance's diagonal

// One Gaussian on the image (project.cpp); an extent of 0 means culled.
struct Projected {
  PooledVector<float> x, y, depth;              // pixel-space mean, camera z
  PooledVector<float> conic_a, conic_b, conic_c;  // inverse 2D covariance [a b; b c]
  PooledVector<float> opacity;                  // after the anti-aliasing compensation
  PooledVector<float> rgb;                      // N x 3
  // Half-width and half-height (pixels, rounded up) of the box around the ellipse where alpha
  // reaches 1/255: beyond it no fragment counts.
  PooledVector<int> extent_x, extent_y;
  bool visible_at(std::size_t i) const { return extent_x[i] > 0; }
  std::size_t visible = 0;
  // The same, one cache line per visible Gaussian with its row spans' terms, for the tile lists
  // and the blending kernels (blend_span.hpp); indexed as the arrays are, written only where
  // visible.
  PooledVector<Packed> packed;
};

// The camera as project_one takes it.
CameraConstants camera_constants(const PinholeCamera& camera);

// The projection kernels of `isa` (or the best one built below it), and the path they were built for.
const ProjectKernels& project_kernels(Isa isa, Isa* built = nullptr);

// Checks each Gaussian's values as it goes, in the same pass: throws drape::Error naming the
// first bad one.
Projected project(const GaussianView& g, const PinholeCamera& camera, bool antialiased, int threads, Isa isa);

// Gaussians per tile, each tile's list front to back (tiles.cpp).
struct TileBins {
  int tiles_x = 0, tiles_y = 0;
  std::vector<std::uint32_t> offsets;  // tiles + 1: tile t holds ids[offsets[t], offsets[t + 1])
  PooledVector<std::uint32_t> ids;
  double sort_ms = 0;  // of the depth sort inside bin_tiles
};

// Counts the (Gaussian, tile) pairs first, so the working memory is known before it is taken.
TileBins bin_tiles(const Projected& p, int width, int height, std::size_t memory_left, int threads);

// The tile rectangle [x0, x1) x [y0, y1) a projected Gaussian touches.
struct TileRect {
  int x0, y0, x1, y1;
};
TileRect tile_rect(float x, float y, int extent_x, int extent_y, int tiles_x, int tiles_y);

// What the backward pass needs of the forward one, per pixel.
struct Trace {
  PooledVector<float> transmittance;  // final T
  PooledVector<std::uint32_t> end;    // one past the last fragment that contributed, in the tile's list
};

// The blending kernels of `isa` (or the best one built below it), and the path they were built for.
const BlendKernels& blend_kernels(Isa isa, Isa* built = nullptr);

// The kernels of `isa` blend (a kept state's backward pass takes the forward's, so that both
// round alike).
void rasterize(const Projected& p, const TileBins& bins, const PinholeCamera& camera, const RenderOptions& options,
               int threads, Isa isa, RenderImage& out, Trace* trace = nullptr);

PooledVector<float> rasterize_backward(const Projected& p, const TileBins& bins, const PinholeCamera& camera,
                                      const RenderOptions& options, int threads, Isa isa, const RenderImage& forward,
                                      const Trace& trace, const float* d_rgb, const float* d_alpha,
                                      const float* d_depth, std::size_t& memory_bytes);

// Chain rule through project_one (forward-mode dual numbers), into `out`.
void project_backward(const GaussianView& g, const PinholeCamera& camera, bool antialiased, const Projected& p,
                      const PooledVector<float>& projected_grads, int threads, Isa isa, GaussianGradients& out);

}  // namespace drape::splat
