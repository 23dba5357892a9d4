#include "drape/dynamics/dense_kernel.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstring>

#include "activations.hpp"
#include "dense_amx.hpp"

#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace drape {

namespace {

constexpr int kPairWidth = 32;  // bf16 values per input pair of a panel: 16 columns x 2 inputs

#ifdef __AVX512F__
using V = __m512;
inline V zero() { return _mm512_setzero_ps(); }
inline V load(const float* p) { return _mm512_loadu_ps(p); }
inline void store(float* p, V v) { _mm512_storeu_ps(p, v); }
inline V add(V a, V b) { return _mm512_add_ps(a, b); }
inline V fma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
inline V broadcast(float x) { return _mm512_set1_ps(x); }
// One input pair of a panel: the 16 columns' weights for the even and for the odd input, as fp32.
inline void widen(const std::uint16_t* p, V& even, V& odd) {
  const __m512i w = _mm512_loadu_si512(p);
  even = _mm512_castsi512_ps(_mm512_slli_epi32(w, 16));
  odd = _mm512_castsi512_ps(_mm512_and_si512(w, _mm512_set1_epi32(int(0xFFFF0000u))));
}
// The line `pairs` input pairs after p, into L1. Near a buffer's end that address lies past it,
// so it is formed as an integer (a prefetch never faults).
inline void prefetch(const std::uint16_t* p, int pairs) {
  _mm_prefetch(reinterpret_cast<const char*>(reinterpret_cast<std::uintptr_t>(p) + 2 * kPairWidth * pairs), _MM_HINT_T0);
}
#else
struct V {
  float v[16];
};
inline V zero() { return V{}; }
inline V load(const float* p) {
  V r;
  std::memcpy(r.v, p, sizeof r.v);
  return r;
}
inline void store(float* p, V v) { std::memcpy(p, v.v, sizeof v.v); }
inline V add(V a, V b) {
  for (int i = 0; i < 16; ++i) a.v[i] += b.v[i];
  return a;
}
// Fused wherever the target has the instruction, as the AVX-512 path: left to the compiler,
// whether a * b + c is contracted could differ between the kernel's instantiations, and a row's
// numbers with the rows beside it. Without the instruction there is nothing to contract to.
inline V fma(V a, V b, V c) {
#ifdef FP_FAST_FMAF
  for (int i = 0; i < 16; ++i) c.v[i] = std::fma(a.v[i], b.v[i], c.v[i]);
#else
  for (int i = 0; i < 16; ++i) c.v[i] += a.v[i] * b.v[i];
#endif
  return c;
}
inline V broadcast(float x) {
  V r;
  std::fill(r.v, r.v + 16, x);
  return r;
}
inline void widen(const std::uint16_t* p, V& even, V& odd) {
  for (int i = 0; i < 16; ++i) even.v[i] = from_bf16(p[2 * i]), odd.v[i] = from_bf16(p[2 * i + 1]);
}
inline void prefetch(const std::uint16_t*, int) {}
#endif

// acc[r][0..1] += x[r][2p], x[r][2p+1] times input pair p of a panel (16 columns each).
template <int ROWS, int STRIDE>
inline void pair_fma(const float* x, int ldx, int p, const std::uint16_t* w, V* acc) {
  V even, odd;
  widen(w + std::size_t(p) * kPairWidth, even, odd);
  for (int r = 0; r < ROWS; ++r) {
    const float* xr = x + std::size_t(r) * ldx + 2 * p;
    acc[r * STRIDE] = fma(broadcast(xr[0]), even, acc[r * STRIDE]);
    acc[r * STRIDE + 1] = fma(broadcast(xr[1]), odd, acc[r * STRIDE + 1]);
  }
}

// ROWS batch rows through one panel (16 columns): y = start + x * W^T. The panel's input pairs are one
// linear stream. Each row sums into 2U accumulators, two pairs at a time, enough chains to hide
// the FMA latency at one row; the order is the same for any ROWS, so a row's numbers do not
// depend on the rows beside it.
template <int ROWS, bool LO>
void panel(const float* x, int ldx, int in, const std::uint16_t* hi, const std::uint16_t* lo, const float* start,
           int ld_start, float* y, int ldy) {
  constexpr int U = 2;
  constexpr int S = 2 * U;    // accumulators per row
  constexpr int kAhead = 16;  // pairs (cache lines) prefetched ahead of use
  V acc[ROWS * S];
  for (V& a : acc) a = zero();
  const int pairs = in / 2;
  int p = 0;
  for (; p + U <= pairs; p += U) {
    for (int u = 0; u < U; ++u) {
      prefetch(hi + std::size_t(p + u) * kPairWidth, kAhead);
      pair_fma<ROWS, S>(x, ldx, p + u, hi, acc + 2 * u);
      if constexpr (LO) {
        prefetch(lo + std::size_t(p + u) * kPairWidth, kAhead);
        pair_fma<ROWS, S>(x, ldx, p + u, lo, acc + 2 * u);
      }
    }
  }
  for (; p < pairs; ++p) {
    pair_fma<ROWS, S>(x, ldx, p, hi, acc);
    if constexpr (LO) pair_fma<ROWS, S>(x, ldx, p, lo, acc);
  }
  if (in % 2) {  // the last input alone: its pair's odd half is padding and x has no value there
    const auto last_input = [&](const std::uint16_t* w) {
      V even, odd;
      widen(w + std::size_t(pairs) * kPairWidth, even, odd);
      for (int r = 0; r < ROWS; ++r) acc[r * S] = fma(broadcast(x[std::size_t(r) * ldx + in - 1]), even, acc[r * S]);
    };
    last_input(hi);
    if constexpr (LO) last_input(lo);
  }
  for (int r = 0; r < ROWS; ++r) {
    V sum = load(start + std::size_t(r) * ld_start);
    for (int a = 0; a < S; ++a) sum = add(sum, acc[r * S + a]);
    store(y + std::size_t(r) * ldy, sum);
  }
}

using PanelFn = void (*)(const float*, int, int, const std::uint16_t*, const std::uint16_t*, const float*, int, float*,
                         int);

template <bool LO>
constexpr std::array<PanelFn, 4> panels_by_rows() {
  return {&panel<1, LO>, &panel<2, LO>, &panel<3, LO>, &panel<4, LO>};
}

constexpr std::array<std::array<PanelFn, 4>, 2> kPanels{panels_by_rows<false>(), panels_by_rows<true>()};

}  // namespace

PackedDense::PackedDense(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols, const Eigen::VectorXf& bias)
    : in_(int(cols)), out_(int(weight.rows())), padded_((int(weight.rows()) + 15) / 16 * 16), k_tiles_((int(cols) + 31) / 32) {
  const std::size_t panel_size = std::size_t(16) * k_tiles_ * kPairWidth;
  hi_.assign(panel_size * (padded_ / 16), 0);
  AlignedVector<std::uint16_t> lo(hi_.size(), 0);
  bool exact = true;
  for (int o = 0; o < out_; ++o)
    for (int i = 0; i < in_; ++i) {
      const float w = weight(o, col0 + i);
      const std::size_t at = std::size_t(o / 16) * panel_size + std::size_t(i / 2) * kPairWidth + (o % 16) * 2 + i % 2;
      hi_[at] = to_bf16(w);
      // The largest finite weights would round up to infinity: truncated instead.
      if (std::isinf(from_bf16(hi_[at]))) hi_[at] = std::uint16_t(std::bit_cast<std::uint32_t>(w) >> 16);
      lo[at] = to_bf16(w - from_bf16(hi_[at]));
      exact = exact && from_bf16(hi_[at]) == w;
    }
  if (!exact) lo_ = std::move(lo);
  bias_.assign(padded_, 0.0f);
  for (int o = 0; o < bias.size(); ++o) bias_[o] = bias[o];
}

void DenseInput::size(int rows, int in) {
  rows_ = rows, in_ = in, k_pad_ = (in + 31) / 32 * 32;
  split_ = rows >= PackedDense::kUniformRows && amx::available();
  if (!split_) return;
  hi_.resize(std::size_t((rows + 15) / 16 * 16) * k_pad_);
  lo_.resize(hi_.size());
}

void DenseInput::prepare(const float* x, int ldx, int rows, int in) {
  size(rows, in);
  holds_ = false, x_ = x, ldx_ = ldx;
  if (split_) amx::split(x, ldx, rows, in, k_pad_ / 32, hi_.data(), lo_.data());
}

void DenseInput::hold(int rows, int in) {
  size(rows, in);
  holds_ = true, x_ = nullptr;
  if (split_) return;
  ldx_ = (in + 15) / 16 * 16;
  held_.assign(std::size_t(rows) * ldx_, 0.0f);
}

std::string dense_layers_path() {
#ifdef __AVX512F__
  const std::string vector = "avx512 (compiled in)";
#else
  const std::string vector = std::string("generic loops, compiled for -march=") + DRAPE_BUILD_ARCH;
#endif
  return amx::available() ? "amx, else " + vector : vector;
}

void amx_release() {
  if (amx::available()) amx::release();
}

namespace {

void activate(Activation act, float* row, int n) {
  if (act == Activation::kGelu) activation::gelu(row, n);
  if (act == Activation::kSoftplus) activation::softplus(row, n);
}

}  // namespace

void PackedDense::apply(const float* x, int ldx, int rows, float* y, int ldy) const {
  thread_local DenseInput input;
  input.prepare(x, ldx, rows, in_);
  apply(input, bias_.data(), 0, Activation::kNone, y, ldy);
  if (input.split_) amx::release();
}

void PackedDense::apply(const DenseInput& x, const float* start, int ld_start, Activation act, DenseInput& next) const {
  assert(x.in_ == in_ && next.rows_ == x.rows_ && next.in_ == out_ && next.split_ == x.split_ && &x != &next);
  if (!x.split_) {
    apply(x, start, ld_start, act, next.held_.data(), next.ldx_);
    return;
  }
  amx::Output out;
  out.act = act;
  out.hi = next.hi_.data(), out.lo = next.lo_.data(), out.k_pad = next.k_pad_;
  amx::apply(hi_.data(), lo_.empty() ? nullptr : lo_.data(), k_tiles_, x.hi_.data(), x.lo_.data(), x.rows_,
             padded_ / 16, start, ld_start, out);
}

void PackedDense::apply(const DenseInput& x, const float* start, int ld_start, Activation act, float* y,
                        int ldy) const {
  assert(x.in_ == in_);
  const std::uint16_t* lo = lo_.empty() ? nullptr : lo_.data();
  if (x.split_) {
    amx::Output out;
    out.act = act;
    out.y = y, out.ldy = ldy;
    amx::apply(hi_.data(), lo, k_tiles_, x.hi_.data(), x.lo_.data(), x.rows_, padded_ / 16, start, ld_start, out);
    return;
  }
  const std::size_t panel_size = std::size_t(16) * k_tiles_ * kPairWidth;
  const auto& by_rows = kPanels[lo != nullptr];
  // Panels outside, rows inside: a panel's weights serve every row while they are in cache.
  for (int p = 0; p < padded_ / 16; ++p)
    for (int r0 = 0; r0 < x.rows_; r0 += 4)
      by_rows[std::min(4, x.rows_ - r0) - 1](x.rows_data() + std::size_t(r0) * x.ldx_, x.ldx_, in_,
                                             hi_.data() + p * panel_size, lo ? lo + p * panel_size : nullptr,
                                             start + std::size_t(r0) * ld_start + 16 * p, ld_start,
                                             y + std::size_t(r0) * ldy + 16 * p, ldy);
  if (act != Activation::kNone)
    for (int r = 0; r < x.rows_; ++r) activate(act, y + std::size_t(r) * ldy, padded_);
}

}  // namespace drape
