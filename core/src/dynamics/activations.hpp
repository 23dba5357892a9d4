#pragma once
// The force networks' activations: per AVX-512 vector (the AMX epilogue applies them as the
// tiles leave their sums) and in place over whole blocks of 16 floats (the rollout's rows are
// padded to the dense kernel's 16-column panels). Both need a quotient; with AVX-512 it is
// taken as a product with a refined reciprocal (rcp14, then one Newton step: within 2 ulp of
// the division) rather than a division, whose throughput held a batch-16 step back.
#include <Eigen/Core>
#include <cassert>
#include <cmath>
#include <unsupported/Eigen/SpecialFunctions>
#include <cstddef>

#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace drape::activation {

#ifdef __AVX512F__
using V = __m512;
inline V splat(float x) { return _mm512_set1_ps(x); }
inline V quotient(V p, V q) {
  const V r = _mm512_rcp14_ps(q);
  return _mm512_mul_ps(p, _mm512_fmadd_ps(r, _mm512_fnmadd_ps(q, r, splat(1.0f)), r));
}
#endif

// Exact (erf) GELU, 0.5 x (1 + erf(x / sqrt 2)). erf is the 13/8-degree rational interpolant
// Eigen uses for float (accurate to a few ulp on [-4, 4], +-1 beyond), with its coefficients.
#ifdef __AVX512F__
inline V gelu(V a) {
  const V x = _mm512_max_ps(_mm512_min_ps(_mm512_mul_ps(a, splat(float(M_SQRT1_2))), splat(4.0f)), splat(-4.0f));
  const V x2 = _mm512_mul_ps(x, x);
  V p = _mm512_fmadd_ps(x2, splat(-2.72614225801306e-10f), splat(2.77068142495902e-08f));
  p = _mm512_fmadd_ps(x2, p, splat(-2.10102402082508e-06f));
  p = _mm512_fmadd_ps(x2, p, splat(-5.69250639462346e-05f));
  p = _mm512_fmadd_ps(x2, p, splat(-7.34990630326855e-04f));
  p = _mm512_fmadd_ps(x2, p, splat(-2.95459980854025e-03f));
  p = _mm512_fmadd_ps(x2, p, splat(-1.60960333262415e-02f));
  p = _mm512_mul_ps(x, p);
  V q = _mm512_fmadd_ps(x2, splat(-1.45660718464996e-05f), splat(-2.13374055278905e-04f));
  q = _mm512_fmadd_ps(x2, q, splat(-1.68282697438203e-03f));
  q = _mm512_fmadd_ps(x2, q, splat(-7.37332916720468e-03f));
  q = _mm512_fmadd_ps(x2, q, splat(-1.42647390514189e-02f));
  const V half_a = _mm512_mul_ps(a, splat(0.5f));
  return _mm512_fmadd_ps(half_a, quotient(p, q), half_a);
}
#endif

inline void gelu(float* data, std::size_t n) {
  assert(n % 16 == 0);
#ifdef __AVX512F__
  for (std::size_t i = 0; i < n; i += 16) _mm512_storeu_ps(data + i, gelu(_mm512_loadu_ps(data + i)));
#else
  for (std::size_t i = 0; i < n; i += 16) {
    Eigen::Map<Eigen::Array<float, 16, 1>> x(data + i);
    x = 0.5f * x * (1.0f + (x * float(M_SQRT1_2)).erf());
  }
#endif
}

// torch's softplus (log1p(exp(x)), x itself above 20), vectorized: Eigen's log1p is scalar. As
// max(x, 0) + log1p(exp(-|x|)) it never overflows; log1p(u) = log(w) u / (w - 1) with w = 1 + u
// keeps full precision for tiny u (Goldberg's identity), which masses near zero need. Below
// about -87 the vector exp flushes to 0 where torch returns a subnormal; a mass that small
// overflows the step either way, and the rollout reports it.
#ifdef __AVX512F__
inline V softplus(V x) {
  using Eigen::internal::pexp, Eigen::internal::plog;
  const V u = pexp(_mm512_sub_ps(splat(0.0f), _mm512_abs_ps(x)));
  const V w = _mm512_add_ps(splat(1.0f), u);
  const V ratio = quotient(_mm512_mul_ps(plog(w), u), _mm512_sub_ps(w, splat(1.0f)));
  const V log1p_u = _mm512_mask_blend_ps(_mm512_cmp_ps_mask(w, splat(1.0f), _CMP_EQ_OQ), ratio, u);
  const V small = _mm512_add_ps(_mm512_max_ps(x, splat(0.0f)), log1p_u);
  return _mm512_mask_blend_ps(_mm512_cmp_ps_mask(x, splat(20.0f), _CMP_GT_OQ), small, x);
}
#endif

inline void softplus(float* data, std::size_t n) {
  assert(n % 16 == 0);
#ifdef __AVX512F__
  for (std::size_t i = 0; i < n; i += 16) _mm512_storeu_ps(data + i, softplus(_mm512_loadu_ps(data + i)));
#else
  using Block = Eigen::Array<float, 16, 1>;
  for (std::size_t i = 0; i < n; i += 16) {
    Eigen::Map<Block> x(data + i);
    // Each step is evaluated on its own: inside select() Eigen would fall back to scalar log.
    const Block u = (-x.abs()).exp();
    const Block w = 1.0f + u;
    const Block ratio = w.log() * u / (w - 1.0f);
    const Block log1p_u = (w == 1.0f).select(u, ratio);
    const Block small = x.max(0.0f) + log1p_u;
    x = (x > 20.0f).select(x, small);
  }
#endif
}

}  // namespace drape::activation
