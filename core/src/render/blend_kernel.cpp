// Built once per instruction set, DRAPE_KERNEL_NS naming it (CMakeLists.txt gives each build its
// flags). For each Gaussian the row spans it reaches (pixel_span) are found for a vector of rows
// at a time, and it is evaluated only on the vectors those spans reach whose pixels still blend:
// one bit per vector of the tile in a mask. The forward pass's vectors are blocks of two rows
// (one on the portable path), the backward pass's runs of one row (simd.hpp's width: a 16-pixel
// row is one to four of them). Both evaluate each fragment alike (power_at). Nothing here calls
// a library function.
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

// The forward pass's vectors are blocks of two rows (4 x 2 pixels with AVX2, 8 x 2 with
// AVX-512; single rows of 4 on the portable path): a narrow span then wastes fewer lanes than
// in a run of kLanes pixels of one row (about 30 % fewer lanes evaluated for 4-pixel Gaussians).
// Bit cb * kRowBlocks + rb is the block in column block cb and row block rb; its pixels lie at
// kLanes * bit in the tile state, lane (row within the block) * kBlockWidth + column within it.
constexpr int kBlockHeight = kLanes == 4 ? 1 : 2, kBlockWidth = kLanes / kBlockHeight;
constexpr int kBlockShift = kBlockWidth == 4 ? 2 : 3;  // log2 kBlockWidth
constexpr int kColumnBlocks = kTile / kBlockWidth, kRowBlocks = kTile / kBlockHeight;
static_assert(kColumnBlocks * kRowBlocks <= 64, "a tile's blocks are bits of one mask");
static_assert(kBlockWidth == 1 << kBlockShift, "block_bits knows these widths");
constexpr Mask each_block_field() {
  Mask m = 0;
  for (int cb = 0; cb < kColumnBlocks; ++cb) m |= Mask(1) << (kRowBlocks * cb);
  return m;
}
constexpr Mask kEachBlockField = each_block_field();  // times a set of row blocks: those of every column block

// Lane k ^ 1, for folding a block's two rows together.
alignas(64) constexpr std::int32_t kSwapOne[16] = {1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14};

// For a vector of rows (whole row blocks) whose spans are [first, last] (first > last: none),
// per column block cb one bit per row block: each row's column blocks as bits, OR-ed over the
// rows of its block, bit cb of them moved to the sign and collected.
inline void block_bits(I first, I last, unsigned (&out)[kColumnBlocks]) {
  I bits = (((I{} + 2) << (last >> kBlockShift)) - ((I{} + 1) << (first >> kBlockShift))) & (first <= last);
  if constexpr (kBlockHeight == 2) bits |= __builtin_shuffle(bits, simd::load_i32(kSwapOne));
  for (int cb = 0; cb < kColumnBlocks; ++cb) {
    const I sign = bits << (31 - cb);
    out[cb] = kBlockHeight == 1 ? simd::mask_bits(sign) : simd::mask_bits_of_pairs(sign);
  }
}

// The exponent of a fragment, as both blending passes evaluate it (so that the same ones count).
inline F power_at(const Packed& q, F dx, F dy) {
  return -0.5f * (q.conic_a * dx * dx + q.conic_c * dy * dy) - q.conic_b * dx * dy;
}

inline int clamp_int(int v, int lo, int hi) { return v < lo ? lo : v > hi ? hi : v; }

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

// Per pixel of the tile, block after block (kEachBlockField); px and py per lane of each column
// and row block; row_y per row, padded for a vector of rows from any row.
struct alignas(64) TileState {
  float px[kColumnBlocks * kLanes], py[kRowBlocks * kLanes], row_y[kTile + kLanes], occluder[kPixels];
  float T[kPixels], r[kPixels], g[kPixels], b[kPixels], d[kPixels], median[kPixels];
  std::int32_t active[kPixels];  // all ones while the pixel blends; 0 once it is done, or outside the image
  std::uint32_t end[kPixels];
};

// The tile's rows [first, end) within the Gaussian's box (pixel row y is sampled at y + 0.5).
struct RowRange {
  int first, end;
};
inline RowRange box_rows(const Packed& q, int y0) {
  return {clamp_int(int(__builtin_floorf(q.y - float(q.extent_y) - 0.5f)) - y0, 0, kTile),
          clamp_int(int(__builtin_floorf(q.y + float(q.extent_y) - 0.5f)) + 1 - y0, 0, kTile)};
}

// The vectors of the tile whose rows the Gaussian's spans reach; row_y holds each row's pixel
// centre y (and a vector's worth past the last row).
inline Mask reached(const Packed& q, const float* row_y, int x0, int y0) {
  const auto [row0, row1] = box_rows(q, y0);
  Mask reach = 0;
  for (int base = row0; base < row1; base += kLanes) {
    I first, last;
    pixel_span<VectorSpanMath>(q, simd::load(row_y + base) - q.y, x0, first, last);
    const I some = first <= last;
    for (int v = 0; v < kVectors; ++v)
      reach |= Mask(simd::mask_bits(some & (first < (v + 1) * kLanes) & (last >= v * kLanes))) << (v * kTile + base);
  }
  return reach & ((Mask(1) << row1) - (Mask(1) << row0)) * kEachField;
}

// The same for the forward pass's blocks: those with a row whose span reaches their columns.
inline Mask reached_blocks(const Packed& q, const float* row_y, int x0, int y0) {
  const auto [row0, row1] = box_rows(q, y0);
  const int block0 = row0 / kBlockHeight, block1 = (row1 + kBlockHeight - 1) / kBlockHeight;
  Mask reach = 0;
  for (int base = block0 * kBlockHeight; base < row1; base += kLanes) {  // whole blocks of rows
    I first, last;
    pixel_span<VectorSpanMath>(q, simd::load(row_y + base) - q.y, x0, first, last);
    // Rows outside the box may be among them: they only widen the reach (and those past the
    // tile, carried into the next column block's bits, fall below block0 there).
    unsigned bits[kColumnBlocks];
    block_bits(first, last, bits);
    for (int cb = 0; cb < kColumnBlocks; ++cb) reach |= Mask(bits[cb]) << (cb * kRowBlocks + base / kBlockHeight);
  }
  return reach & ((Mask(1) << block1) - (Mask(1) << block0)) * kEachBlockField;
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
  Mask live = 0;  // the blocks with a pixel still blending
  for (int k = 0; k < kColumnBlocks * kLanes; ++k)
    s.px[k] = float(x0 + k / kLanes * kBlockWidth + k % kBlockWidth) + 0.5f;
  for (int k = 0; k < kRowBlocks * kLanes; ++k)
    s.py[k] = float(y0 + k / kLanes * kBlockHeight + k % kLanes / kBlockWidth) + 0.5f;
  for (int k = 0; k < kTile + kLanes; ++k) s.row_y[k] = float(y0 + k) + 0.5f;
  for (int k = 0; k < kPixels; ++k) {
    const int block = k / kLanes, lane = k % kLanes;
    const int row = block % kRowBlocks * kBlockHeight + lane / kBlockWidth;
    const int column = block / kRowBlocks * kBlockWidth + lane % kBlockWidth;
    const bool inside = column < width && row < height;
    s.active[k] = inside ? -1 : 0;
    if (inside) live |= Mask(1) << block;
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
    for (Mask work = reached_blocks(q, s.row_y, x0, y0) & live; work != 0; work &= work - 1) {
      const int bit = __builtin_ctzll(work), at = bit * kLanes;
      const F dx = simd::load(s.px + bit / kRowBlocks * kLanes) - q.x;
      const F dy = simd::load(s.py + bit % kRowBlocks * kLanes) - q.y;
      const F power = power_at(q, dx, dy);
      const F alpha = simd::min(q.opacity * simd::exp(simd::min(power, F{})), simd::splat(kMaxAlpha));
      const I active = simd::load_i32(s.active + at);
      I valid = active & (power <= 0.0f) & (alpha >= kMinAlpha);
      if constexpr (Occluded) valid &= simd::load(s.occluder + at) >= q.depth;
      // No branch where no lane counts: it would wait on the exp (it cost 3 of 43 ms here).
      const F T = simd::load(s.T + at), next = T * (1.0f - alpha);
      const I stop = valid & (next < kMinTransmittance), take = valid & ~stop;
      const F w = simd::select(take, alpha * T, F{});
      simd::store(s.r + at, simd::load(s.r + at) + w * q.r);
      simd::store(s.g + at, simd::load(s.g + at) + w * q.g);
      simd::store(s.b + at, simd::load(s.b + at) + w * q.b);
      simd::store(s.d + at, simd::load(s.d + at) + w * q.depth);
      const I median = take & (T > 0.5f) & (next <= 0.5f);
      simd::store(s.median + at, simd::select(median, simd::splat(q.depth), simd::load(s.median + at)));
      simd::store(s.T + at, simd::select(take, next, T));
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
      const int block = column / kBlockWidth * kRowBlocks + row / kBlockHeight;
      const int k = block * kLanes + row % kBlockHeight * kBlockWidth + column % kBlockWidth;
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

// The backward pass's running values per pixel, back to front (3DGS's recurrence), and what it
// is given per pixel.
struct alignas(64) BackwardState {
  float px[kTile], row_y[kTile + kLanes], occluder[kPixels];
  float T[kPixels], behind_r[kPixels], behind_g[kPixels], behind_b[kPixels], behind_depth[kPixels];
  float d_r[kPixels], d_g[kPixels], d_b[kPixels];
  float d_sum[kPixels];       // dL/d(sum of w z): the expected depth's numerator
  float d_final[kPixels];     // dL/dA times the final transmittance, A = 1 - prod(1 - alpha)
  std::uint32_t end[kPixels];  // the first fragment past the pixel's last: the tile's first where none
};

inline float sum(F v) {
  float total = 0.0f;
  for (int k = 0; k < kLanes; ++k) total += v[k];
  return total;
}

template <bool Occluded>
void blend_backward_tile(std::size_t tile, const BlendBackwardArgs& a, float* grads) {
  const int W = a.width;
  const int x0 = int(tile % std::size_t(a.tiles_x)) * kTile, y0 = int(tile / std::size_t(a.tiles_x)) * kTile;
  const int width = W - x0 < kTile ? W - x0 : kTile, height = a.height - y0 < kTile ? a.height - y0 : kTile;
  const std::uint32_t first = a.offsets[tile];
  if (first == a.offsets[tile + 1]) return;
  BackwardState s;
  std::uint32_t vector_end[kTile * kVectors] = {};  // per mask bit: the latest end of its pixels
  for (int k = 0; k < kTile; ++k) s.px[k] = float(x0 + k) + 0.5f;
  for (int k = 0; k < kTile + kLanes; ++k) s.row_y[k] = float(y0 + k) + 0.5f;
  for (int k = 0; k < kPixels; ++k) {
    const int row = k / kTile, column = k % kTile;
    const bool inside = column < width && row < height;
    const std::size_t at = inside ? std::size_t(y0 + row) * W + x0 + column : 0;
    const float T = inside ? a.transmittance[at] : 1.0f, A = 1.0f - T;
    s.T[k] = T;
    s.behind_r[k] = T * a.background[0], s.behind_g[k] = T * a.background[1], s.behind_b[k] = T * a.background[2];
    s.behind_depth[k] = 0.0f;
    s.d_r[k] = inside && a.d_rgb ? a.d_rgb[3 * at] : 0.0f;
    s.d_g[k] = inside && a.d_rgb ? a.d_rgb[3 * at + 1] : 0.0f;
    s.d_b[k] = inside && a.d_rgb ? a.d_rgb[3 * at + 2] : 0.0f;
    // The expected depth D = sum / A: dD/dsum = 1 / A, and A's own term.
    const float d_alpha = inside && a.d_alpha ? a.d_alpha[at] : 0.0f;
    const float d_depth = inside && a.d_depth && A > 0 ? a.d_depth[at] : 0.0f;
    s.d_sum[k] = A > 0 ? d_depth / A : 0.0f;
    s.d_final[k] = (d_alpha - (A > 0 ? d_depth * a.depth[at] / A : 0.0f)) * T;
    if constexpr (Occluded) s.occluder[k] = inside ? a.occluder[at] : __builtin_inff();
    s.end[k] = inside ? a.end[at] : first;
    std::uint32_t& latest = vector_end[column / kLanes * kTile + row];
    latest = latest > s.end[k] ? latest : s.end[k];
  }
  // The vectors by their latest end, latest first: one takes part once j is below it.
  int order[kTile * kVectors], vectors = 0;
  for (int bit = 0; bit < kTile * kVectors; ++bit) {
    if (vector_end[bit] <= first) continue;
    int k = vectors++;
    for (; k > 0 && vector_end[order[k - 1]] < vector_end[bit]; --k) order[k] = order[k - 1];
    order[k] = bit;
  }
  if (vectors == 0) return;
  Mask started = 0;
  for (std::uint32_t j = vector_end[order[0]], joined = 0; j-- > first;) {
    while (int(joined) < vectors && vector_end[order[joined]] > j) started |= Mask(1) << order[joined++];
    if (j >= first + 8) __builtin_prefetch(&a.packed[a.ids[j - 8]]);
    const std::uint32_t id = a.ids[j];
    const Packed& q = a.packed[id];
    Mask work = reached(q, s.row_y, x0, y0) & started;
    if (work == 0) continue;
    F d_x{}, d_y{}, d_conic_a{}, d_conic_b{}, d_conic_c{}, d_opacity{}, d_red{}, d_green{}, d_blue{}, d_depth{};
    bool contributed = false;
    for (; work != 0; work &= work - 1) {
      const int bit = __builtin_ctzll(work), row = bit % kTile, column = bit / kTile * kLanes;
      const int at = row * kTile + column;
      // As the forward pass evaluates it, so that the same fragments count.
      const F dx = simd::load(s.px + column) - q.x, dy = simd::splat(s.row_y[row]) - q.y;
      const F power = power_at(q, dx, dy);
      const F G = simd::exp(simd::min(power, F{})), raw = q.opacity * G;
      const F alpha = simd::min(raw, simd::splat(kMaxAlpha));
      I valid = (simd::load_u32(s.end + at) > j) & (power <= 0.0f) & (alpha >= kMinAlpha);
      if constexpr (Occluded) valid &= simd::load(s.occluder + at) >= q.depth;
      if (simd::mask_bits(valid) == 0) continue;
      contributed = true;
      const F keep = 1.0f / (1.0f - alpha);  // the transmittance in front is T / (1 - alpha)
      const F T = simd::load(s.T + at), T_front = T * keep, w = alpha * T_front;
      const F br = simd::load(s.behind_r + at), bg = simd::load(s.behind_g + at), bb = simd::load(s.behind_b + at);
      const F bz = simd::load(s.behind_depth + at);
      const F gr = simd::load(s.d_r + at), gg = simd::load(s.d_g + at), gb = simd::load(s.d_b + at);
      const F gz = simd::load(s.d_sum + at);
      F g_alpha = gr * (q.r * T_front - br * keep) + gg * (q.g * T_front - bg * keep) +
                  gb * (q.b * T_front - bb * keep) + gz * (q.depth * T_front - bz * keep) +
                  simd::load(s.d_final + at) * keep;
      const F w_valid = simd::select(valid, w, F{});
      d_red += gr * w_valid, d_green += gg * w_valid, d_blue += gb * w_valid, d_depth += gz * w_valid;
      simd::store(s.behind_r + at, br + q.r * w_valid);
      simd::store(s.behind_g + at, bg + q.g * w_valid);
      simd::store(s.behind_b + at, bb + q.b * w_valid);
      simd::store(s.behind_depth + at, bz + q.depth * w_valid);
      simd::store(s.T + at, simd::select(valid, T_front, T));
      // A clamped alpha passes no gradient to the opacity or the shape.
      g_alpha = simd::select(valid & (raw < kMaxAlpha), g_alpha, F{});
      d_opacity += g_alpha * G;
      const F g_power = g_alpha * alpha;
      d_x += g_power * (q.conic_a * dx + q.conic_b * dy);
      d_y += g_power * (q.conic_b * dx + q.conic_c * dy);
      d_conic_a += g_power * (-0.5f * dx * dx);
      d_conic_b += g_power * (-dx * dy);
      d_conic_c += g_power * (-0.5f * dy * dy);
    }
    if (!contributed) continue;
    float* g = grads + std::size_t(id) * kProjectedGrads;
    const F all[kProjectedGrads] = {d_x, d_y, d_conic_a, d_conic_b, d_conic_c, d_opacity, d_red, d_green, d_blue, d_depth};
    for (int k = 0; k < kProjectedGrads; ++k) g[k] += sum(all[k]);
  }
}

}  // namespace

extern const BlendKernels blend = {blend_tile<false, false>, blend_tile<true, false>, blend_tile<false, true>,
                                   blend_tile<true, true>, blend_backward_tile<false>, blend_backward_tile<true>};

}  // namespace drape::splat::DRAPE_KERNEL_NS
