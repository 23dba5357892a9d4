#include "dense_amx.hpp"

#include <cstring>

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

std::uint16_t to_bf16(float f) {  // round to nearest even, as vcvtneps2bf16
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  u += 0x7FFF + ((u >> 16) & 1);
  return std::uint16_t(u >> 16);
}

float from_bf16(std::uint16_t h) {
  const std::uint32_t u = std::uint32_t(h) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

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

PackedWeights pack(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols) {
  PackedWeights p;
  const int in = int(cols), out = int(weight.rows());
  p.k_tiles = (in + 31) / 32;
  p.n_tiles = (out + 15) / 16;
  const std::size_t tile = 16 * 16 * 2;
  p.hi.assign(tile * p.k_tiles * p.n_tiles, 0);
  p.lo.assign(p.hi.size(), 0);
  for (int n = 0; n < out; ++n)
    for (int k = 0; k < in; ++k) {
      const float w = weight(n, col0 + k);
      const std::size_t at = (std::size_t(n / 16) * p.k_tiles + k / 32) * tile + std::size_t((k % 32) / 2) * 32 +
                             std::size_t(n % 16) * 2 + k % 2;
      p.hi[at] = to_bf16(w);
      p.lo[at] = to_bf16(w - from_bf16(p.hi[at]));
    }
  return p;
}

void apply(const PackedWeights& w, const float* x, int ldx, int rows, int in, float* y, int ldy) {
  const int k_pad = 32 * w.k_tiles;
  thread_local std::vector<std::uint16_t> a_hi, a_lo;
  a_hi.resize(std::size_t(16) * k_pad);
  a_lo.resize(a_hi.size());
  const std::size_t tile = 16 * 16 * 2;
  for (int r0 = 0; r0 < rows; r0 += 16) {
    const int m = std::min(16, rows - r0);
    split_rows(x + std::size_t(r0) * ldx, ldx, m, in, k_pad, a_hi.data(), a_lo.data());
    TileConfig cfg;
    // tmm0: C (m x 16 fp32); tmm1, tmm2: A high, low (m x 32 bf16); tmm3, tmm4: B high, low.
    for (int t : {0, 1, 2}) cfg.rows[t] = std::uint8_t(m), cfg.colsb[t] = 64;
    for (int t : {3, 4}) cfg.rows[t] = 16, cfg.colsb[t] = 64;
    _tile_loadconfig(&cfg);
    for (int nt = 0; nt < w.n_tiles; ++nt) {
      float* c = y + std::size_t(r0) * ldy + 16 * nt;
      _tile_loadd(0, c, ldy * 4);
      for (int kt = 0; kt < w.k_tiles; ++kt) {
        const std::size_t b = (std::size_t(nt) * w.k_tiles + kt) * tile;
        _tile_loadd(1, a_hi.data() + 32 * kt, k_pad * 2);
        _tile_loadd(2, a_lo.data() + 32 * kt, k_pad * 2);
        _tile_loadd(3, w.hi.data() + b, 64);
        _tile_loadd(4, w.lo.data() + b, 64);
        _tile_dpbf16ps(0, 1, 3);
        _tile_dpbf16ps(0, 1, 4);
        _tile_dpbf16ps(0, 2, 3);
      }
      _tile_stored(0, c, ldy * 4);
    }
    _tile_release();
  }
}

#else

bool available() { return false; }
PackedWeights pack(const MatrixRM&, Eigen::Index, Eigen::Index) { return {}; }
void apply(const PackedWeights&, const float*, int, int, int, float*, int) {}

#endif

}  // namespace drape::amx
