// Built once per instruction set, DRAPE_KERNEL_NS naming it (CMakeLists.txt gives each build its
// flags and -fno-trapping-math, without which GCC will not vectorize the masked blend loop). The
// loops are plain and branch-free, 16 pixels a row, so that each build vectorizes them for its
// own registers; nothing here calls a library function.
#include "blend_kernel.hpp"
#include "blend_span.hpp"

#ifndef DRAPE_KERNEL_NS
#error "blend_kernel.cpp is built once per instruction set, with DRAPE_KERNEL_NS set"
#endif

namespace drape::splat::DRAPE_KERNEL_NS {
namespace {

constexpr int kPixels = kTile * kTile;

inline int clamp_int(int v, int lo, int hi) { return v < lo ? lo : v > hi ? hi : v; }

// e^x for x <= 0, within 2 ulp: x = n ln 2 + r with |r| <= ln 2 / 2 (Cody-Waite), a degree-7
// polynomial for e^r (Cephes' expf coefficients), 2^n put in the exponent bits. Below -87 the
// result is 0 to within any alpha that counts.
inline float exp_nonpositive(float x) {
  x = x < -87.0f ? -87.0f : x;
  const float n = __builtin_floorf(x * 1.44269504088896341f + 0.5f);
  const float r = (x - n * 0.693359375f) + n * 2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  return p * __builtin_bit_cast(float, (int(n) + 127) << 23);
}

struct alignas(64) TileState {
  float px[kTile], py[kTile], occluder[kPixels], active[kPixels];
  float T[kPixels], r[kPixels], g[kPixels], b[kPixels], d[kPixels], median[kPixels];
  std::uint32_t end[kPixels];
};

template <bool Occluded, bool Traced>
void blend_tile(std::size_t tile, const BlendArgs& a) {
  const int W = a.width, H = a.height;
  const float inf = __builtin_inff();
  const int x0 = int(tile % std::size_t(a.tiles_x)) * kTile, y0 = int(tile / std::size_t(a.tiles_x)) * kTile;
  const std::uint32_t first = a.offsets[tile], last = a.offsets[tile + 1];
  TileState s;
  for (int k = 0; k < kTile; ++k) {
    s.px[k] = float(x0 + k) + 0.5f;
    s.py[k] = float(y0 + k) + 0.5f;
  }
  float live = 0;  // pixels not done
  float row_live[kTile] = {};  // the same per row: a row whose pixels are all done is skipped
  for (int k = 0; k < kPixels; ++k) {
    const int x = x0 + k % kTile, y = y0 + k / kTile;
    const bool inside = x < W && y < H;
    s.active[k] = inside ? 1.0f : 0.0f;
    live += s.active[k];
    row_live[k / kTile] += s.active[k];
    if constexpr (Occluded) s.occluder[k] = inside ? a.occluder[std::size_t(y) * W + x] : inf;
    s.T[k] = 1.0f;
    s.r[k] = s.g[k] = s.b[k] = s.d[k] = 0.0f;
    s.median[k] = inf;
    if constexpr (Traced) s.end[k] = first;
  }
  alignas(64) float power[kTile], alpha[kTile];
  for (std::uint32_t j = first; j < last && live > 0; ++j) {
    // The lists are in depth order, so their Gaussians lie scattered in memory: fetch ahead.
    if (j + 8 < last) __builtin_prefetch(&a.packed[a.ids[j + 8]]);
    const Packed& q = a.packed[a.ids[j]];
    // The rows within reach: pixel row y is sampled at y + 0.5.
    const int row0 = clamp_int(int(__builtin_floorf(q.y - float(q.extent_y) - 0.5f)) - y0, 0, kTile);
    const int row1 = clamp_int(int(__builtin_floorf(q.y + float(q.extent_y) - 0.5f)) + 1 - y0, 0, kTile);
    for (int row = row0; row < row1; ++row) {
      if (row_live[row] == 0.0f) continue;
      const float dy = s.py[row] - q.y;
      if (!row_may_count(q, dy, s.px[0] - q.x, s.px[kTile - 1] - q.x)) continue;
      for (int k = 0; k < kTile; ++k) {
        const float dx = s.px[k] - q.x;
        power[k] = -0.5f * (q.conic_a * dx * dx + q.conic_c * dy * dy) - q.conic_b * dx * dy;
        const float e = q.opacity * exp_nonpositive(power[k] < 0.0f ? power[k] : 0.0f);
        alpha[k] = e < kMaxAlpha ? e : kMaxAlpha;
      }
      float stopped = 0;
      for (int k = 0; k < kTile; ++k) {
        const int at = row * kTile + k;
        const float al = alpha[k], T = s.T[at];
        // Bitwise, not short-circuit, logic: no branches, so the loop vectorizes.
        bool valid = (s.active[at] > 0.0f) & (power[k] <= 0.0f) & (al >= kMinAlpha);
        if constexpr (Occluded) valid = valid & (s.occluder[at] >= q.depth);
        const float next = T * (1.0f - al);
        const bool stop = valid & (next < kMinTransmittance);
        const bool take = valid & !stop;
        const float w = take ? al * T : 0.0f;
        s.r[at] += w * q.r;
        s.g[at] += w * q.g;
        s.b[at] += w * q.b;
        s.d[at] += w * q.depth;
        s.median[at] = take & (T > 0.5f) & (next <= 0.5f) ? q.depth : s.median[at];
        s.T[at] = take ? next : T;
        if constexpr (Traced) s.end[at] = take ? j + 1 : s.end[at];
        s.active[at] = stop ? 0.0f : s.active[at];
        stopped += stop ? 1.0f : 0.0f;
      }
      live -= stopped;
      row_live[row] -= stopped;
    }
  }
  for (int k = 0; k < kPixels; ++k) {
    const int x = x0 + k % kTile, y = y0 + k / kTile;
    if (x >= W || y >= H) continue;
    const std::size_t at = std::size_t(y) * W + x;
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
