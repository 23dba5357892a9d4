#pragma once
// The force networks' activations on a kernel build's vectors (simd.hpp): the dense kernels
// apply them to each output as they write it.
#include "../common/simd.hpp"
#include "drape/dynamics/activation.hpp"

namespace drape::DRAPE_KERNEL_NS::activation {

using simd::F;
using simd::fma;
using simd::splat;

// Exact (erf) GELU, 0.5 x (1 + erf(x / sqrt 2)). erf is the 13/8-degree rational interpolant
// Eigen uses for float (accurate to a few ulp on [-4, 4], +-1 beyond), with its coefficients.
inline F gelu(F a) {
  const F x = simd::max(simd::min(a * float(0.70710678118654752440), splat(4.0f)), splat(-4.0f));
  const F x2 = x * x;
  F p = fma(x2, splat(-2.72614225801306e-10f), splat(2.77068142495902e-08f));
  p = fma(x2, p, splat(-2.10102402082508e-06f));
  p = fma(x2, p, splat(-5.69250639462346e-05f));
  p = fma(x2, p, splat(-7.34990630326855e-04f));
  p = fma(x2, p, splat(-2.95459980854025e-03f));
  p = fma(x2, p, splat(-1.60960333262415e-02f));
  p = x * p;
  F q = fma(x2, splat(-1.45660718464996e-05f), splat(-2.13374055278905e-04f));
  q = fma(x2, q, splat(-1.68282697438203e-03f));
  q = fma(x2, q, splat(-7.37332916720468e-03f));
  q = fma(x2, q, splat(-1.42647390514189e-02f));
  const F half_a = a * 0.5f;
  return fma(half_a, p / q, half_a);
}

// torch's softplus (log1p(exp(x)), x itself above 20). As max(x, 0) + log1p(exp(-|x|)) it never
// overflows; log1p(u) = log(w) u / (w - 1) with w = 1 + u keeps full precision for tiny u
// (Goldberg's identity), which masses near zero need. Below about -87 exp stops at e^-87 where
// torch returns a subnormal; a mass that small overflows the step either way, and the rollout
// reports it.
inline F softplus(F x) {
  const F u = simd::exp(-simd::abs(x));
  const F w = u + 1.0f;
  const F ratio = simd::log(w) * u / (w - 1.0f);
  const F log1p_u = w == 1.0f ? u : ratio;
  const F small = simd::max(x, splat(0.0f)) + log1p_u;
  return (x > 20.0f) | (x != x) ? x : small;  // NaN stays NaN, so the rollout's check sees it
}

inline F apply(Activation act, F v) {
  if (act == Activation::kGelu) return gelu(v);
  if (act == Activation::kSoftplus) return softplus(v);
  return v;
}

}  // namespace drape::DRAPE_KERNEL_NS::activation
