#include "dense_amx.hpp"

#include <algorithm>
#include <vector>

#include "drape/dynamics/dense_kernel.hpp"

#if defined(__AMX_BF16__) && defined(__AMX_TILE__) && defined(__AVX512BF16__)
#define DRAPE_HAVE_AMX 1
#include <immintrin.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace drape::amx {

#ifdef DRAPE_HAVE_AMX
namespace {

constexpr long kArchReqXcompPerm = 0x1023;
constexpr long kXfeatureXtiledata = 18;

struct TileConfig {
  std::uint8_t palette = 1, start_row = 0, reserved[14] = {};
  std::uint16_t colsb[16] = {};
  std::uint8_t rows[16] = {};
};

// x rows (up to 16) as bf16 high and low parts, [row][k], zero-padded to 32 * k_tiles.
void split_rows(const float* x, int ldx, int rows, int in, int k_pad, std::uint16_t* hi, std::uint16_t* lo) {
  for (int r = 0; r < 16; ++r) {
    std::uint16_t* h = hi + std::size_t(r) * k_pad;
    std::uint16_t* l = lo + std::size_t(r) * k_pad;
    int k = 0;
    if (r < rows) {
      const float* row = x + std::size_t(r) * ldx;
      for (; k + 16 <= in; k += 16) {
        const __m512 v = _mm512_loadu_ps(row + k);
        const __m256bh vh = _mm512_cvtneps_pbh(v);
        const __m512 back = _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32((__m256i)vh), 16));
        const __m256bh vl = _mm512_cvtneps_pbh(_mm512_sub_ps(v, back));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(h + k), (__m256i)vh);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(l + k), (__m256i)vl);
      }
      for (; k < in; ++k) {
        h[k] = to_bf16(row[k]);
        l[k] = to_bf16(row[k] - from_bf16(h[k]));
      }
    }
    for (; k < k_pad; ++k) h[k] = l[k] = 0;
  }
}

}  // namespace

bool available() {
  static const bool ok = syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) == 0;
  return ok;
}

// Two 16-column blocks of y at a time, in the 2 x 2 pattern that keeps four independent tile
// products in flight (products into one accumulator run one after another): tmm0, tmm1 +=
// x_hi W^T and tmm2, tmm3 += x_lo W^T for the two blocks; tmm4, tmm5: x high, low (m x 32
// bf16); tmm6, tmm7: the blocks' W^T (high, then low parts).
template <int BLOCKS>
void blocks(const std::uint16_t* hi, const std::uint16_t* lo, int k_tiles, int nt0, const std::uint16_t* a_hi,
            const std::uint16_t* a_lo, int k_pad, const float* start, int ld_start, float* c, int ldy,
            float* low_sum) {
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
  _tile_stored(0, c, ldy * 4);
  _tile_stored(2, low_sum, 32 * 4);
  if constexpr (BLOCKS == 2) {
    _tile_stored(1, c + 16, ldy * 4);
    _tile_stored(3, low_sum + 16, 32 * 4);
  }
}

void apply(const std::uint16_t* hi, const std::uint16_t* lo, int k_tiles, int n_tiles, const float* x, int ldx,
           int rows, int in, const float* start, int ld_start, float* y, int ldy) {
  const int k_pad = 32 * k_tiles;
  thread_local AlignedVector<std::uint16_t> a_hi, a_lo;
  a_hi.resize(std::size_t(16) * k_pad);
  a_lo.resize(a_hi.size());
  alignas(64) float low_sum[16 * 32];
  for (int r0 = 0; r0 < rows; r0 += 16) {
    const int m = std::min(16, rows - r0);
    split_rows(x + std::size_t(r0) * ldx, ldx, m, in, k_pad, a_hi.data(), a_lo.data());
    TileConfig cfg;
    for (int t = 0; t < 6; ++t) cfg.rows[t] = std::uint8_t(m), cfg.colsb[t] = 64;
    for (int t : {6, 7}) cfg.rows[t] = 16, cfg.colsb[t] = 64;
    _tile_loadconfig(&cfg);
    float* c = y + std::size_t(r0) * ldy;
    const float* s = start + std::size_t(r0) * ld_start;
    for (int nt = 0; nt < n_tiles; nt += 2) {
      const int width = std::min(2, n_tiles - nt);
      if (width == 2) {
        blocks<2>(hi, lo, k_tiles, nt, a_hi.data(), a_lo.data(), k_pad, s + 16 * nt, ld_start, c + 16 * nt, ldy, low_sum);
      } else {
        blocks<1>(hi, lo, k_tiles, nt, a_hi.data(), a_lo.data(), k_pad, s + 16 * nt, ld_start, c + 16 * nt, ldy, low_sum);
      }
      for (int r = 0; r < m; ++r) {
        float* row = c + std::size_t(r) * ldy + 16 * nt;
        for (int j = 0; j < 16 * width; j += 16)
          _mm512_storeu_ps(row + j, _mm512_add_ps(_mm512_loadu_ps(row + j), _mm512_load_ps(low_sum + 32 * r + j)));
      }
    }
    _tile_release();
  }
}

#else

bool available() { return false; }
void apply(const std::uint16_t*, const std::uint16_t*, int, int, const float*, int, int, int, const float*, int, float*,
           int) {}

#endif

}  // namespace drape::amx
