#pragma once
// Which rows of a tile a Gaussian can reach: shared by every instruction-set build of the
// blending kernel, the packing in rasterize.cpp and the tests. Its functions have internal
// linkage (an unnamed namespace) on purpose: each build compiles its own copy for its own
// instruction set, and no copy can stand in for another at link time.
#include "blend_kernel.hpp"

namespace drape::splat {
namespace {

// The Packed::reach of an opacity: ln(255 opacity), where opacity * e^-form falls to 1/255,
// padded by a part in 1,000 (row_may_count pads again), at least 1e-4.
inline float reach_of(float opacity) {
  const float r = opacity * 255.0f > 1.0f ? __builtin_logf(opacity * 255.0f) * 1.001f : 0.0f;
  return r > 1e-4f ? r : 1e-4f;
}

// Whether pixels dx in [dx0, dx1] of the row dy may hold a fragment that counts: the roots in dx
// of 1/2 (a dx^2 + c dy^2) + b dx dy = reach, in double and in the form that does not cancel,
// the span then widened far past the float rounding of the blend's own evaluation (thin, long
// Gaussians make both ill-conditioned). Only a row that surely misses is skipped.
inline bool row_may_count(const Packed& q, float dy, float dx0, float dx1) {
  const double a = q.conic_a, h = double(q.conic_b) * dy, c = double(q.conic_c) * dy * dy - 2.0 * q.reach;
  const double disc = h * h - a * c, scale = h * h + (a * c < 0 ? -a * c : a * c);
  if (disc < -1e-3 * scale) return false;
  const double root = __builtin_sqrt(disc > 0 ? disc : 0.0);
  const double qq = h > 0 ? -(h + root) : -(h - root);  // -(h + sign(h) root): no cancellation
  double lo = qq / a, hi = qq != 0 ? c / qq : lo;
  if (lo > hi) {
    const double t = lo;
    lo = hi, hi = t;
  }
  const double pad = 1e-3 * ((lo < 0 ? -lo : lo) + (hi < 0 ? -hi : hi) + (dy < 0 ? -dy : dy)) + 0.05;
  return hi + pad >= dx0 && lo - pad <= dx1;
}

}  // namespace
}  // namespace drape::splat
