// Built once per instruction set, DRAPE_KERNEL_NS naming it (CMakeLists.txt gives each build its
// flags). A tile row of 16 pixels is one to four of the build's vectors (simd.hpp). For each
// Gaussian the row spans it reaches (pixel_span) are found for a vector of rows at a time, and it
// is evaluated only on the vectors in them whose pixels still blend: one bit per (row, vector)
// in a mask. Nothing here calls a library function.
#include "blend_kernel.hpp"
#include "blend_span.hpp"
#include "../common/simd.hpp"

#ifndef DRAPE_KERNEL_NS
#error "blend_kernel.cpp is built once per instruction set, with DRAPE_KERNEL_NS set"
#endif

namespace drape::splat::DRAPE_KERNEL_NS {
namespace {

namespace simd = drape::DRAPE_KERNEL_NS::simd;
using simd::F;
using simd::I;
using simd::kLanes;
using simd::U;

constexpr int kPixels = kTile * kTile;
constexpr int kVectors = kTile / kLanes;  // per tile row
static_assert(kTile % kLanes == 0 && kTile * kVectors <= 64, "a tile's vectors are bits of one mask");
// Bit v * kTile + row: the row's v-th vector. Column-major, so that the rows of a vector of
// rows are adjacent bits, as one comparison's mask_bits gives them.
using Mask = std::uint64_t;
constexpr Mask each_field() {
  Mask m = 0;
  for (int v = 0; v < kVectors; ++v) m |= Mask(1) << (kTile * v);
  return m;
}
constexpr Mask kEachField = each_field();  // times a 16-bit set of rows: those rows of every vector

inline int clamp_int(int v, int lo, int hi) { return v < lo ? lo : v > hi ? hi : v; }
inline F select(I mask, F yes, F no) { return F((U(yes) & U(mask)) | (U(no) & ~U(mask))); }

// pixel_span on a vector of rows.
struct VectorSpanMath {
  using S = F;
  using Int = I;
  static F sqrt(F v) { return simd::sqrt(v); }
  static F abs(F v) { return simd::abs(v); }
  static F min(F a, F b) { return simd::min(a, b); }
  static F max(F a, F b) { return simd::max(a, b); }
  static I min_int(I a, I b) { return a < b ? a : b; }
  static I max_int(I a, I b) { return a > b ? a : b; }
  static I mask(I m) { return m; }
  static I floor_small(F v) { return __builtin_convertvector(v + 32.0f, I) - 32; }
};

// Per pixel of the tile, row after row.
struct alignas(64) TileState {
  float px[kTile], row_y[kTile + kLanes], occluder[kPixels];  // row_y padded for a vector from any row
  float T[kPixels], r[kPixels], g[kPixels], b[kPixels], d[kPixels], median[kPixels];
  std::int32_t active[kPixels];  // all ones while the pixel blends; 0 once it is done, or outside the image
  std::uint32_t end[kPixels];
};

// The vectors of rows [row0, row1) that the Gaussian's spans reach.
inline Mask reached(const Packed& q, const TileState& s, int x0, int row0, int row1) {
  Mask reach = 0;
  for (int base = row0; base < row1; base += kLanes) {
    I first, last;
    pixel_span<VectorSpanMath>(q, simd::load(s.row_y + base) - q.y, x0, first, last);
    const I some = first <= last;
    for (int v = 0; v < kVectors; ++v)
      reach |= Mask(simd::mask_bits(some & (first < (v + 1) * kLanes) & (last >= v * kLanes))) << (v * kTile + base);
  }
  return reach & ((Mask(1) << row1) - (Mask(1) << row0)) * kEachField;
}

template <bool Traced>
void write_background(int x0, int y0, int width, int height, std::uint32_t first, const BlendArgs& a) {
  for (int y = y0; y < y0 + height; ++y)
    for (int x = x0; x < x0 + width; ++x) {
      const std::size_t at = std::size_t(y) * a.width + x;
      for (int c = 0; c < 3; ++c) a.rgb[3 * at + c] = a.background[c];
      a.alpha[at] = 0.0f;
      a.depth[at] = 0.0f;
      a.median_depth[at] = __builtin_inff();
      if constexpr (Traced) {
        a.transmittance[at] = 1.0f;
        a.end[at] = first;
      }
    }
}

template <bool Occluded, bool Traced>
void blend_tile(std::size_t tile, const BlendArgs& a) {
  const int W = a.width;
  const int x0 = int(tile % std::size_t(a.tiles_x)) * kTile, y0 = int(tile / std::size_t(a.tiles_x)) * kTile;
  const int width = W - x0 < kTile ? W - x0 : kTile, height = a.height - y0 < kTile ? a.height - y0 : kTile;
  const std::uint32_t first = a.offsets[tile], last = a.offsets[tile + 1];
  if (first == last) return write_background<Traced>(x0, y0, width, height, first, a);
  TileState s;
  Mask live = 0;  // the vectors with a pixel still blending
  for (int k = 0; k < kTile; ++k) s.px[k] = float(x0 + k) + 0.5f;
  for (int k = 0; k < kTile + kLanes; ++k) s.row_y[k] = float(y0 + k) + 0.5f;
  for (int k = 0; k < kPixels; ++k) {
    const int row = k / kTile, column = k % kTile;
    const bool inside = column < width && row < height;
    s.active[k] = inside ? -1 : 0;
    if (inside) live |= Mask(1) << (column / kLanes * kTile + row);
    if constexpr (Occluded)
      s.occluder[k] = inside ? a.occluder[std::size_t(y0 + row) * W + x0 + column] : __builtin_inff();
    s.T[k] = 1.0f;
    s.r[k] = s.g[k] = s.b[k] = s.d[k] = 0.0f;
    s.median[k] = __builtin_inff();
    if constexpr (Traced) s.end[k] = first;
  }
  for (std::uint32_t j = first; j < last && live != 0; ++j) {
    // The lists are in depth order, so their Gaussians lie scattered in memory: fetch ahead.
    if (j + 8 < last) __builtin_prefetch(&a.packed[a.ids[j + 8]]);
    const Packed& q = a.packed[a.ids[j]];
    // The rows within reach: pixel row y is sampled at y + 0.5.
    const int row0 = clamp_int(int(__builtin_floorf(q.y - float(q.extent_y) - 0.5f)) - y0, 0, kTile);
    const int row1 = clamp_int(int(__builtin_floorf(q.y + float(q.extent_y) - 0.5f)) + 1 - y0, 0, kTile);
    for (Mask work = reached(q, s, x0, row0, row1) & live; work != 0; work &= work - 1) {
      const int bit = __builtin_ctzll(work), row = bit % kTile, column = bit / kTile * kLanes;
      const int at = row * kTile + column;
      const float dy = s.row_y[row] - q.y, c_dy2 = q.conic_c * dy * dy;
      const F dx = simd::load(s.px + column) - q.x;
      const F power = -0.5f * (q.conic_a * dx * dx + c_dy2) - q.conic_b * dx * dy;
      const F alpha = simd::min(q.opacity * simd::exp(simd::min(power, F{})), simd::splat(kMaxAlpha));
      const I active = simd::load_i32(s.active + at);
      I valid = active & (power <= 0.0f) & (alpha >= kMinAlpha);
      if constexpr (Occluded) valid &= simd::load(s.occluder + at) >= q.depth;
      if (simd::mask_bits(valid) == 0) continue;
      const F T = simd::load(s.T + at), next = T * (1.0f - alpha);
      const I stop = valid & (next < kMinTransmittance), take = valid & ~stop;
      const F w = select(take, alpha * T, F{});
      simd::store(s.r + at, simd::load(s.r + at) + w * q.r);
      simd::store(s.g + at, simd::load(s.g + at) + w * q.g);
      simd::store(s.b + at, simd::load(s.b + at) + w * q.b);
      simd::store(s.d + at, simd::load(s.d + at) + w * q.depth);
      const I median = take & (T > 0.5f) & (next <= 0.5f);
      simd::store(s.median + at, select(median, simd::splat(q.depth), simd::load(s.median + at)));
      simd::store(s.T + at, select(take, next, T));
      if constexpr (Traced) {
        const U end = simd::load_u32(s.end + at);
        simd::store_u32(s.end + at, (U(take) & (j + 1)) | (~U(take) & end));
      }
      if (simd::mask_bits(stop) == 0) continue;
      const I still = active & ~stop;
      simd::store_i32(s.active + at, still);
      if (simd::mask_bits(still) == 0) live &= ~(Mask(1) << bit);
    }
  }
  for (int row = 0; row < height; ++row)
    for (int column = 0; column < width; ++column) {
      const int k = row * kTile + column;
      const std::size_t at = std::size_t(y0 + row) * W + x0 + column;
      const float T = s.T[k];
      a.rgb[3 * at] = s.r[k] + T * a.background[0];
      a.rgb[3 * at + 1] = s.g[k] + T * a.background[1];
      a.rgb[3 * at + 2] = s.b[k] + T * a.background[2];
      a.alpha[at] = 1.0f - T;
      a.depth[at] = T < 1.0f ? s.d[k] / (1.0f - T) : 0.0f;
      a.median_depth[at] = s.median[k];
      if constexpr (Traced) {
        a.transmittance[at] = T;
        a.end[at] = s.end[k];
      }
    }
}

}  // namespace

extern const BlendKernels blend = {blend_tile<false, false>, blend_tile<true, false>, blend_tile<false, true>,
                                   blend_tile<true, true>};

}  // namespace drape::splat::DRAPE_KERNEL_NS
