#include "drape/dynamics/dense_kernel.hpp"

#include "dense_amx.hpp"

#include <algorithm>
#include <array>
#include <cstring>

#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace drape {
namespace {

#ifdef __AVX512F__
using V = __m512;
inline V load(const float* p) { return _mm512_loadu_ps(p); }
inline void store(float* p, V v) { _mm512_storeu_ps(p, v); }
inline V fma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
inline V broadcast(float x) { return _mm512_set1_ps(x); }
#else
struct V {
  float v[16];
};
inline V load(const float* p) {
  V r;
  std::memcpy(r.v, p, sizeof r.v);
  return r;
}
inline void store(float* p, V v) { std::memcpy(p, v.v, sizeof v.v); }
inline V fma(V a, V b, V c) {
  for (int i = 0; i < 16; ++i) c.v[i] += a.v[i] * b.v[i];
  return c;
}
inline V broadcast(float x) {
  V r;
  std::fill(r.v, r.v + 16, x);
  return r;
}
#endif

// ROWS batch rows x COLS groups of 16 columns; `block` holds row i of the COLS groups at
// block + i * 16 * COLS, one linear stream for the prefetchers.
template <int ROWS, int COLS>
void tile(const float* x, int ldx, int in, const float* block, float* y, int ldy) {
  V acc[ROWS][COLS];
  for (int r = 0; r < ROWS; ++r)
    for (int c = 0; c < COLS; ++c) acc[r][c] = load(y + r * ldy + 16 * c);
  for (int i = 0; i < in; ++i) {
    const float* row = block + std::size_t(i) * 16 * COLS;
#ifdef __AVX512F__
    _mm_prefetch(reinterpret_cast<const char*>(row + 32 * 16 * COLS), _MM_HINT_T0);
#endif
    V w[COLS];
    for (int c = 0; c < COLS; ++c) w[c] = load(row + 16 * c);
    for (int r = 0; r < ROWS; ++r) {
      const V xi = broadcast(x[r * ldx + i]);
      for (int c = 0; c < COLS; ++c) acc[r][c] = fma(xi, w[c], acc[r][c]);
    }
  }
  for (int r = 0; r < ROWS; ++r)
    for (int c = 0; c < COLS; ++c) store(y + r * ldy + 16 * c, acc[r][c]);
}

using TileFn = void (*)(const float*, int, int, const float*, float*, int);

template <int R>
constexpr std::array<TileFn, 4> row_of_tiles() {
  return {&tile<R, 1>, &tile<R, 2>, &tile<R, 3>, &tile<R, 4>};
}

constexpr std::array<std::array<TileFn, 4>, 4> kTiles{row_of_tiles<1>(), row_of_tiles<2>(), row_of_tiles<3>(),
                                                       row_of_tiles<4>()};

}  // namespace

PackedDense::PackedDense(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols, const Eigen::VectorXf& bias)
    : in_(int(cols)), out_(int(weight.rows())), padded_((int(weight.rows()) + 15) / 16 * 16) {
  panels_.assign(std::size_t(padded_) * in_, 0.0f);
  // Blocks of 64 columns (the last may be narrower), each stored row by row.
  for (int o = 0; o < out_; ++o) {
    const int block = o / 64, width = std::min(64, padded_ - 64 * block);
    for (int i = 0; i < in_; ++i)
      panels_[std::size_t(block) * 64 * in_ + std::size_t(i) * width + o % 64] = weight(o, col0 + i);
  }
  bias_.assign(padded_, 0.0f);
  for (int o = 0; o < bias.size(); ++o) bias_[o] = bias[o];
  if (amx::available()) amx_ = std::make_shared<const amx::PackedWeights>(amx::pack(weight, col0, cols));
}

void PackedDense::apply(const float* x, int ldx, int rows, float* y, int ldy, bool accumulate) const {
  if (!accumulate)
    for (int r = 0; r < rows; ++r) std::memcpy(y + std::size_t(r) * ldy, bias_.data(), sizeof(float) * padded_);
  if (amx_ && rows >= amx::kMinRows) {
    amx::apply(*amx_, x, ldx, rows, in_, y, ldy);
    return;
  }
  const int panels = padded_ / 16;
  // Column blocks outside, rows inside: one block of weights (in x 64) serves every row while
  // it is in cache.
  for (int p0 = 0; p0 < panels; p0 += 4) {
    const int np = std::min(4, panels - p0);
    for (int r0 = 0; r0 < rows; r0 += 4) {
      const int nr = std::min(4, rows - r0);
      kTiles[nr - 1][np - 1](x + std::size_t(r0) * ldx, ldx, in_, panels_.data() + std::size_t(p0) * 16 * in_,
                             y + std::size_t(r0) * ldy + 16 * p0, ldy);
    }
  }
}

}  // namespace drape
