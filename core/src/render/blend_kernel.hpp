#pragma once
// Stage 3's inner kernels, front-to-back blending of one 16x16 tile and its backward pass, built once per instruction
// set (blend_kernel.cpp with DRAPE_KERNEL_NS and that set's flags) and chosen at run time
// (rasterize.cpp, rasterize_backward.cpp). Only plain data crosses this boundary, and this header includes nothing else: the per-ISA translation units include
// no Eigen and no standard-library templates, whose out-of-line copies compiled for a wider
// instruction set could otherwise be the ones the linker keeps for the whole library.
#include <cstddef>
#include <cstdint>

namespace drape::splat {

constexpr int kTile = 16;
constexpr float kMinAlpha = 1.0f / 255.0f;
constexpr float kMaxAlpha = 0.99f;
constexpr float kMinTransmittance = 1e-4f;

// A projected Gaussian, one cache line. slope, width2, narrowing and pad give the span of each
// row where it can still count (blend_span.hpp: set_span_terms, pixel_span).
struct alignas(64) Packed {
  float x, y, conic_a, conic_b, conic_c, opacity, depth, r, g, b;
  float slope, width2, narrowing, pad;
  int extent_y;
};

struct BlendArgs {
  int width, height, tiles_x;
  const std::uint32_t *offsets, *ids;  // the tile lists (TileBins)
  const Packed* packed;
  const float* occluder;  // width x height camera depths, or null
  float background[3];
  float *rgb, *alpha, *depth, *median_depth;  // the image (RenderImage)
  float* transmittance;                       // the trace for the backward pass, or null
  std::uint32_t* end;
};

using BlendTile = void (*)(std::size_t tile, const BlendArgs& args);

// The backward pass reads the forward's trace and the image's gradients (each may be null).
struct BlendBackwardArgs {
  int width, height, tiles_x;
  const std::uint32_t *offsets, *ids;
  const Packed* packed;
  const float* occluder;
  float background[3];
  const float* transmittance;  // per pixel, after its last fragment
  const std::uint32_t* end;    // per pixel, one past its last fragment in the tile's list
  const float* depth;          // the forward's expected depth
  const float *d_rgb, *d_alpha, *d_depth;
};

// Per Gaussian, dL/d(x, y, conic a, b, c, opacity, r, g, b, depth).
constexpr int kProjectedGrads = 10;

// Adds the gradients of one tile's fragments to `grads` (kProjectedGrads per Gaussian).
using BlendBackwardTile = void (*)(std::size_t tile, const BlendBackwardArgs& args, float* grads);

// Versions with and without the occluder test and the trace: each costs the loop loads and a
// store per pixel, so it is compiled in only where used.
struct BlendKernels {
  BlendTile plain, occluded, traced, occluded_traced;
  BlendBackwardTile backward, occluded_backward;
  BlendTile pick(bool occluded_, bool traced_) const {
    return occluded_ ? (traced_ ? occluded_traced : occluded) : (traced_ ? traced : plain);
  }
};


}  // namespace drape::splat
