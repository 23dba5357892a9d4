#pragma once
// Which pixels of a tile row a Gaussian can reach: shared by every instruction-set build of the
// blending kernels (forward and backward), the packing in project.cpp and the tests. Its functions
// have internal linkage (an unnamed namespace) on purpose: each build compiles its own copy for
// its own instruction set, and no copy can stand in for another at link time.
#include "blend_kernel.hpp"

namespace drape::splat {
namespace {

// ln(255 opacity), where opacity * e^-form falls to 1/255, padded by a part in 1,000, at least
// 1e-4: the quadratic form's bound where a fragment can still count.
inline float reach_of(float opacity) {
  const float r = opacity * 255.0f > 1.0f ? __builtin_logf(opacity * 255.0f) * 1.001f : 0.0f;
  return r > 1e-4f ? r : 1e-4f;
}

// The span terms of a Packed Gaussian, from its conic [a b; b c], in double: a thin, long
// Gaussian's determinant ac - b^2 cancels in float. The form 1/2 (a dx^2 + c dy^2) + b dx dy
// is a/2 (dx - slope dy)^2 + det/(2a) dy^2, so on the row dy it stays within reach for
// (dx - slope dy)^2 <= width2 - narrowing dy^2.
inline void set_span_terms(Packed& q, float reach) {
  const double a = q.conic_a, b = q.conic_b, c = q.conic_c;
  q.slope = float(-b / a);
  q.width2 = float(2.0 * reach / a);
  q.narrowing = float((a * c - b * b) / (a * a));
  q.pad = 1e-3f * __builtin_sqrtf(q.width2) + 0.05f;
}

// The pixels [first, last] of a tile row starting at pixel x0, sampled at x0 + k + 0.5, where
// the Gaussian may count on the row dy (= pixel centre y - q.y); first > last when none. The
// span is widened far past the float rounding of the blend's own evaluation and of its own
// terms (thin, long Gaussians make both ill-conditioned): only pixels that surely miss are left
// out. Written once for one row (ScalarSpanMath, below) and for a vector of rows (the blending
// kernel's own Math, on its simd types): Math gives the value types S and Int, and sqrt, abs,
// min, max, min_int, max_int, mask (all ones where a comparison holds) and floor_small (the
// floor of a value in [-32, 32], or one more where rounding takes it up: the span only widens).
template <class Math>
inline void pixel_span(const Packed& q, typename Math::S dy, int x0, typename Math::Int& first,
                       typename Math::Int& last) {
  using S = typename Math::S;
  // The blend's float form at the span's ends is off by a few ulp of its terms' magnitudes,
  // a dy^2 (3 slope^2 + c/a), with c/a = narrowing + slope^2. 1e-4 of them (in half2's
  // units), some thousand times that rounding, widens the span, most near a needle's tips.
  const S zero{}, dy2 = dy * dy, narrowed = q.narrowing * dy2;
  const S slack = 1e-4f * (q.width2 + dy2 * (4.0f * q.slope * q.slope + q.narrowing));
  const S half2 = q.width2 - narrowed + slack;
  const S half = Math::sqrt(Math::max(half2, zero)), centre = q.slope * dy;
  const S lo = centre - half, hi = centre + half;
  const S pad = 1e-3f * (Math::abs(lo) + Math::abs(hi) + Math::abs(dy)) + q.pad;
  // In the row's own pixel units, clamped so that no value leaves floor_small's range.
  const float offset = q.x - float(x0) - 0.5f;
  const auto clamp = [&](S v) { return Math::min(Math::max(v, zero - 1.0f), zero + float(kTile)); };
  const typename Math::Int none = Math::mask(half2 < zero);
  first = -Math::floor_small(-clamp(offset + lo - pad));
  last = Math::floor_small(clamp(offset + hi + pad));
  first = Math::max_int(first, none & kTile);  // first 16 > last: no pixel
  last = Math::min_int(last, typename Math::Int{} + (kTile - 1));
  first = Math::max_int(first, typename Math::Int{});
}

struct ScalarSpanMath {
  using S = float;
  using Int = int;
  static float sqrt(float v) { return __builtin_sqrtf(v); }
  static float abs(float v) { return v < 0 ? -v : v; }
  static float min(float a, float b) { return a < b ? a : b; }
  static float max(float a, float b) { return a > b ? a : b; }
  static int min_int(int a, int b) { return a < b ? a : b; }
  static int max_int(int a, int b) { return a > b ? a : b; }
  static int mask(bool b) { return b ? -1 : 0; }
  static int floor_small(float v) { return int(v + 32.0f) - 32; }
};

// One row's span.
struct PixelSpan {
  int first, last;
};
inline PixelSpan pixel_span(const Packed& q, float dy, int x0) {
  PixelSpan span;
  pixel_span<ScalarSpanMath>(q, dy, x0, span.first, span.last);
  return span;
}

}  // namespace
}  // namespace drape::splat
