#pragma once
// Vectors of floats for the kernels built once per instruction set (DRAPE_KERNEL_NS names the
// build): as wide as that build's registers, 16 lanes with AVX-512, 8 with AVX2, 4 otherwise
// (SSE4.2 on the portable x86-64 build, NEON on arm64). GCC's vector extensions give the
// arithmetic on any target; intrinsics only where they say something the extensions cannot
// (fused multiply-add). Everything here is in the build's own namespace, so no out-of-line copy
// compiled for a wider set can stand in for a narrower build's.
#include <cstdint>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#ifndef DRAPE_KERNEL_NS
#error "simd.hpp is for the kernels built once per instruction set, with DRAPE_KERNEL_NS set"
#endif

namespace drape::DRAPE_KERNEL_NS::simd {

#if defined(__AVX512F__)
constexpr int kLanes = 16;
#elif defined(__AVX__)
constexpr int kLanes = 8;
#else
constexpr int kLanes = 4;
#endif

using F = float __attribute__((vector_size(4 * kLanes)));
using I = std::int32_t __attribute__((vector_size(4 * kLanes)));
using U = std::uint32_t __attribute__((vector_size(4 * kLanes)));

inline F load(const float* p) {
  F v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline U load_u32(const void* p) {
  U v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline I load_i32(const std::int32_t* p) {
  I v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline void store(float* p, F v) { __builtin_memcpy(p, &v, sizeof v); }
inline void store_i32(std::int32_t* p, I v) { __builtin_memcpy(p, &v, sizeof v); }
inline void store_u32(std::uint32_t* p, U v) { __builtin_memcpy(p, &v, sizeof v); }
// x - 0 is x for every x (x + 0 is not, for -0), so the subtraction folds to a broadcast.
inline F splat(float x) { return x - F{}; }

// a * b + c, rounded once where the build has the instruction. Without it (x86-64-v2) it is
// rounded twice; on arm64, where GCC contracts a * b + c by default, once.
inline F fma(F a, F b, F c) {
#if defined(__AVX512F__)
  return _mm512_fmadd_ps(a, b, c);
#elif defined(__FMA__)
  return _mm256_fmadd_ps(a, b, c);
#else
  return a * b + c;
#endif
}
// The lanes set in a comparison's result (each lane all ones or zero), one bit per lane.
inline unsigned mask_bits(I m) {
#if defined(__AVX512F__)
  return _mm512_movepi32_mask(__m512i(m));
#elif defined(__AVX__)
  return unsigned(_mm256_movemask_ps(__m256(m)));
#elif defined(__SSE2__)
  return unsigned(_mm_movemask_ps(__m128(m)));
#else
  unsigned bits = 0;
  for (int k = 0; k < kLanes; ++k) bits |= unsigned(m[k] < 0) << k;
  return bits;
#endif
}
// One bit per pair of lanes: the sign of its upper lane (where both lanes hold the same).
inline unsigned mask_bits_of_pairs(I m) {
#if defined(__AVX512F__)
  return _mm512_movepi64_mask(__m512i(m));
#elif defined(__AVX__)
  return unsigned(_mm256_movemask_pd(__m256d(m)));
#elif defined(__SSE2__)
  return unsigned(_mm_movemask_pd(__m128d(m)));
#else
  unsigned bits = 0;
  for (int k = 0; k < kLanes / 2; ++k) bits |= unsigned(m[2 * k + 1] < 0) << k;
  return bits;
#endif
}
// yes where mask (a comparison's result) is set, else no.
inline F select(I mask, F yes, F no) { return F((U(yes) & U(mask)) | (U(no) & ~U(mask))); }
inline F min(F a, F b) { return a < b ? a : b; }
inline F max(F a, F b) { return a > b ? a : b; }
inline F sqrt(F a) {
#if defined(__AVX512F__)
  return _mm512_mask_sqrt_ps(a, 0xFFFF, a);  // _mm512_sqrt_ps trips GCC 12 on its own undefined operand
#elif defined(__AVX__)
  return _mm256_sqrt_ps(a);
#elif defined(__SSE2__)
  return _mm_sqrt_ps(a);
#else
  for (int k = 0; k < kLanes; ++k) a[k] = __builtin_sqrtf(a[k]);
  return a;
#endif
}
inline F abs(F a) { return F(U(a) & 0x7FFFFFFFu); }
// e^x within 2 ulp for x in [-87, 88] (clamped to it; NaN stays NaN): x = n ln 2 + r,
// |r| <= ln 2 / 2 (Cody-Waite), Cephes' degree-7 polynomial for e^r, 2^n put in the exponent.
// The polynomial is evaluated in Estrin's scheme, three multiply-adds deep instead of Horner's
// seven: the blending kernels' chain from a fragment's exponent to its alpha is that much shorter.
inline F exp(F given) {
  const F x = min(max(given, splat(-87.0f)), splat(88.0f));  // NaN compares false: clamped here
  // 1.5 * 2^23 + n, n = round(x / ln 2): n's bits are the low ones of its mantissa.
  const F t = fma(x, splat(1.44269504088896341f), splat(12582912.0f));
  const F n = t - 12582912.0f;
  const F r = fma(n, splat(2.12194440e-4f), fma(n, splat(-0.693359375f), x));
  const F r2 = r * r, r4 = r2 * r2;
  const F low = fma(splat(1.6666665459e-1f), r, splat(5.0000001201e-1f));
  const F mid = fma(splat(8.3334519073e-3f), r, splat(4.1665795894e-2f));
  const F high = fma(splat(1.9875691500e-4f), r, splat(1.3981999507e-3f));
  const F p = fma(fma(r4, high, fma(r2, mid, low)), r2, r) + 1.0f;
  const F e = p * F((I(t) + 127) << 23);  // 2^n: n + 127 into the exponent field (the rest shifts out)
  return given != given ? given : e;
}

// ln x for positive normal x within 2 ulp (callers keep to those): x = m 2^e with m in [sqrt(1/2), sqrt 2), Cephes'
// polynomial for ln(1 + f), f = m - 1.
inline F log(F x) {
  const I bits = I(x);
  I e = ((bits >> 23) & 0xFF) - 127;
  F m = F((bits & 0x007FFFFF) | 0x3F800000);  // in [1, 2)
  const I big = m > 1.41421356f;
  m = big ? m * 0.5f : m;
  e = e - big;  // big is -1 where true
  const F f = m - 1.0f;
  const F f2 = f * f;
  F p = splat(7.0376836292e-2f);
  p = fma(p, f, splat(-1.1514610310e-1f));
  p = fma(p, f, splat(1.1676998740e-1f));
  p = fma(p, f, splat(-1.2420140846e-1f));
  p = fma(p, f, splat(1.4249322787e-1f));
  p = fma(p, f, splat(-1.6668057665e-1f));
  p = fma(p, f, splat(2.0000714765e-1f));
  p = fma(p, f, splat(-2.4999993993e-1f));
  p = fma(p, f, splat(3.3333331174e-1f));
  const F ef = __builtin_convertvector(e, F);
  F y = p * f * f2;
  y = fma(ef, splat(-2.12194440e-4f), y);
  y = fma(f2, splat(-0.5f), y);
  return fma(ef, splat(0.693359375f), f + y);
}

}  // namespace drape::DRAPE_KERNEL_NS::simd
