// Built for AVX-512 with AMX-BF16 on every x86-64 build (core/CMakeLists.txt), DRAPE_KERNEL_NS
// naming it, and run only where the process uses the AMX path.
#include "dense_amx.hpp"

#include <immintrin.h>

#include "../common/simd.hpp"
#include "dense_activations.hpp"

#if !defined(__AMX_BF16__) || !defined(__AMX_TILE__) || !defined(__AVX512BF16__)
#error "dense_amx.cpp is built for AMX-BF16"
#endif

namespace drape::amx {
namespace {

namespace simd = DRAPE_KERNEL_NS::simd;

// As to_bf16 and from_bf16 (dense_kernel.hpp), which this build must not share.
inline std::uint16_t bf16(float x) {
  std::uint32_t u = __builtin_bit_cast(std::uint32_t, x);
  u += 0x7FFF + ((u >> 16) & 1);
  return std::uint16_t(u >> 16);
}
inline float widen(std::uint16_t h) { return __builtin_bit_cast(float, std::uint32_t(h) << 16); }

struct TileConfig {
  std::uint8_t palette = 1, start_row = 0, reserved[14] = {};
  std::uint16_t colsb[16] = {};
  std::uint8_t rows[16] = {};
};

// 16 values as bf16 high and low parts, v ~ hi + lo to about 16 significant bits.
inline void store_split(__m512 v, std::uint16_t* hi, std::uint16_t* lo) {
  const __m256bh vh = _mm512_cvtneps_pbh(v);
  const __m512 back = _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32((__m256i)vh), 16));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(hi), (__m256i)vh);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(lo), (__m256i)_mm512_cvtneps_pbh(_mm512_sub_ps(v, back)));
}

// Products for two 16-column blocks of y at a time, in the 2 x 2 pattern that keeps four
// independent tile products in flight (products into one accumulator run one after another):
// tmm0, tmm1 = start + x_hi W^T and tmm2, tmm3 = x_lo W^T (+ x_hi W_lo^T) for the two blocks;
// tmm4, tmm5: x high, low (m x 32 bf16); tmm6, tmm7: the blocks' W^T (high, then low parts).
template <int BLOCKS>
void products(const std::uint16_t* hi, const std::uint16_t* lo, int k_tiles, int nt0, const std::uint16_t* a_hi,
              const std::uint16_t* a_lo, int k_pad, const float* start, int ld_start) {
  constexpr std::size_t kTile = 16 * 16 * 2;
  const auto b = [&](int block, int kt) { return (std::size_t(nt0 + block) * k_tiles + kt) * kTile; };
  _tile_loadd(0, start, ld_start * 4);
  _tile_zero(2);
  if constexpr (BLOCKS == 2) {
    _tile_loadd(1, start + 16, ld_start * 4);
    _tile_zero(3);
  }
  for (int kt = 0; kt < k_tiles; ++kt) {
    _tile_loadd(4, a_hi + 32 * kt, k_pad * 2);
    _tile_loadd(5, a_lo + 32 * kt, k_pad * 2);
    _tile_loadd(6, hi + b(0, kt), 64);
    if constexpr (BLOCKS == 2) _tile_loadd(7, hi + b(1, kt), 64);
    _tile_dpbf16ps(0, 4, 6);
    _tile_dpbf16ps(2, 5, 6);
    if constexpr (BLOCKS == 2) {
      _tile_dpbf16ps(1, 4, 7);
      _tile_dpbf16ps(3, 5, 7);
    }
    if (lo) {  // x_hi W_lo, into the low sums
      _tile_loadd(6, lo + b(0, kt), 64);
      if constexpr (BLOCKS == 2) _tile_loadd(7, lo + b(1, kt), 64);
      _tile_dpbf16ps(2, 4, 6);
      if constexpr (BLOCKS == 2) _tile_dpbf16ps(3, 4, 7);
    }
  }
}

// Up to 16 rows x 32 columns of sums as the tiles leave them.
struct alignas(64) Staged {
  float sum[16 * 32], low[16 * 32];
};

template <int BLOCKS>
void stage(Staged& st) {
  _tile_stored(0, st.sum, 32 * 4);
  _tile_stored(2, st.low, 32 * 4);
  if constexpr (BLOCKS == 2) {
    _tile_stored(1, st.sum + 16, 32 * 4);
    _tile_stored(3, st.low + 16, 32 * 4);
  }
}

__m512 activate(Activation act, __m512 v) { return (__m512)DRAPE_KERNEL_NS::activation::apply(act, (simd::F)v); }

// The staged rows [r0, r0 + m) of columns [col0, col0 + cols): both sums added, the activation
// applied, written as fp32 and/or as the bf16 parts of the next layer's input (whose inputs past
// a last 16-column block are padding, kept zero).
void finish(const Staged& st, int r0, int m, int col0, int cols, const Output& out) {
  for (int r = 0; r < m; ++r) {
    const std::size_t row = std::size_t(r0 + r);
    for (int j = 0; j < cols; j += 16) {
      const __m512 sum = _mm512_add_ps(_mm512_load_ps(st.sum + 32 * r + j), _mm512_load_ps(st.low + 32 * r + j));
      const __m512 v = activate(out.act, sum);
      if (out.y) _mm512_storeu_ps(out.y + row * out.ldy + col0 + j, v);
      if (out.hi) store_split(v, out.hi + row * out.k_pad + col0 + j, out.lo + row * out.k_pad + col0 + j);
    }
    if (out.hi && cols == 16 && col0 + 32 <= out.k_pad) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out.hi + row * out.k_pad + col0 + 16), _mm256_setzero_si256());
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out.lo + row * out.k_pad + col0 + 16), _mm256_setzero_si256());
    }
  }
}

// Loads the configuration for m-row products unless it is the one loaded (reading it back is
// cheap, and another library in this thread may have loaded its own).
void configure(int m) {
  TileConfig cfg;
  for (int t = 0; t < 6; ++t) cfg.rows[t] = std::uint8_t(m), cfg.colsb[t] = 64;
  for (int t = 6; t < 8; ++t) cfg.rows[t] = 16, cfg.colsb[t] = 64;
  TileConfig loaded;
  _tile_storeconfig(&loaded);
  if (__builtin_memcmp(&loaded, &cfg, sizeof cfg) != 0) _tile_loadconfig(&cfg);
}

}  // namespace

void split(const float* x, int ldx, int rows, int in, int k_tiles, std::uint16_t* hi, std::uint16_t* lo) {
  const int k_pad = 32 * k_tiles;
  for (int r = 0; r < (rows + 15) / 16 * 16; ++r) {
    std::uint16_t* h = hi + std::size_t(r) * k_pad;
    std::uint16_t* l = lo + std::size_t(r) * k_pad;
    int k = 0;
    if (r < rows) {
      const float* row = x + std::size_t(r) * ldx;
      for (; k + 16 <= in; k += 16) store_split(_mm512_loadu_ps(row + k), h + k, l + k);
      for (; k < in; ++k) {
        h[k] = bf16(row[k]);
        l[k] = bf16(row[k] - widen(h[k]));
      }
    }
    for (; k < k_pad; ++k) h[k] = l[k] = 0;
  }
}

void apply(const std::uint16_t* w_hi, const std::uint16_t* w_lo, int k_tiles, const std::uint16_t* x_hi,
           const std::uint16_t* x_lo, int rows, int n_tiles, const float* start, int ld_start, const Output& out) {
  const int k_pad = 32 * k_tiles;
  Staged staged;
  for (int r0 = 0; r0 < rows; r0 += 16) {
    const int m = rows - r0 < 16 ? rows - r0 : 16;
    configure(m);
    const std::uint16_t* a_hi = x_hi + std::size_t(r0) * k_pad;
    const std::uint16_t* a_lo = x_lo + std::size_t(r0) * k_pad;
    const float* s = start + std::size_t(r0) * ld_start;
    // Each pair of blocks is finished before the next one starts: issuing the finishing vector
    // work behind the next pair's tile products, for the two to overlap, gained nothing here.
    for (int nt = 0; nt < n_tiles; nt += 2) {
      if (nt + 1 < n_tiles) {
        products<2>(w_hi, w_lo, k_tiles, nt, a_hi, a_lo, k_pad, s + 16 * nt, ld_start);
        stage<2>(staged);
        finish(staged, r0, m, 16 * nt, 32, out);
      } else {
        products<1>(w_hi, w_lo, k_tiles, nt, a_hi, a_lo, k_pad, s + 16 * nt, ld_start);
        stage<1>(staged);
        finish(staged, r0, m, 16 * nt, 16, out);
      }
    }
  }
}

void release() { _tile_release(); }

}  // namespace drape::amx
