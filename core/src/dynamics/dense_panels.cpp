// Built once per instruction set, DRAPE_KERNEL_NS naming it (core/CMakeLists.txt gives each build
// its flags). The products are blocked into R rows x C panels of accumulators, as many as the
// build's registers hold beside the widened weights: one row (a rollout of one sequence) still
// keeps several independent sums in flight, and four rows share each widened weight. Every
// output column sums its input pairs in the same order whatever the blocking, so a row's numbers
// do not depend on how many rows come with it.
#include "dense_panels.hpp"

#include "../common/simd.hpp"
#include "dense_activations.hpp"

namespace drape::dense::DRAPE_KERNEL_NS {
namespace {

namespace simd = drape::DRAPE_KERNEL_NS::simd;
namespace activation = drape::DRAPE_KERNEL_NS::activation;
using simd::F;
using simd::U;
using simd::kLanes;

constexpr int kVectors = 16 / kLanes;  // vectors per panel row of 16 columns
// Accumulators the blocking may use: AVX-512 has 32 registers, the others 16, and each build
// keeps a panel's widened weights (2 kVectors) and two broadcast inputs beside them.
constexpr int kAccumulators = kLanes == 16 ? 16 : kLanes == 8 ? 8 : 4;
constexpr int kMaxRows = kAccumulators / kVectors > 4 ? 4 : kAccumulators / kVectors;
constexpr int kMaxPanels = kAccumulators / kVectors < 8 ? kAccumulators / kVectors : 8;
constexpr int kAhead = 16;  // pairs (cache lines) prefetched ahead of use

// The 16 columns' weights of one input pair, as fp32: even[j], odd[j] for the j-th vector of
// columns. In a 32-bit lane of the pair's line the even input's bf16 value is the low half.
struct Pair {
  F even[kVectors], odd[kVectors];
};
inline Pair widen(const std::uint16_t* line) {
  Pair w;
  for (int j = 0; j < kVectors; ++j) {
    const U u = simd::load_u32(line + 2 * kLanes * j);
    w.even[j] = F(u << 16);
    w.odd[j] = F(u & 0xFFFF0000u);
  }
  return w;
}

// A prefetch never faults, so the address may lie past the buffer; it is formed as an integer.
inline void prefetch(const std::uint16_t* p, int lines) {
  __builtin_prefetch(reinterpret_cast<const void*>(reinterpret_cast<std::uintptr_t>(p) + 64 * std::uintptr_t(lines)));
}

// Rows [r0, r0 + R) through panels [p0, p0 + C).
template <int R, int C, bool LO>
void block(const PanelCall& c, int r0, int p0) {
  F acc[R][C][kVectors];
  for (auto& row : acc)
    for (auto& panel : row)
      for (F& a : panel) a = F{};
  const float* x = c.x + std::size_t(r0) * c.ldx;
  const std::uint16_t* hi = c.hi + std::size_t(p0) * c.panel_size;
  const std::uint16_t* lo = LO ? c.lo + std::size_t(p0) * c.panel_size : nullptr;
  const int pairs = c.in / 2;
  // Pair p's inputs x[2p], x[2p+1] (the last input alone when `in` is odd: its pair's odd
  // weights are zero padding, and x has no value there).
  const auto pair = [&](int p, bool both) {
    for (int k = 0; k < C; ++k) {
      const std::size_t at = std::size_t(k) * c.panel_size + std::size_t(p) * kPairWidth;
      prefetch(hi + at, kAhead);
      const Pair w = widen(hi + at);
      Pair wl;
      if constexpr (LO) {
        prefetch(lo + at, kAhead);
        wl = widen(lo + at);
      }
      for (int r = 0; r < R; ++r) {
        const F xe = simd::splat(x[std::size_t(r) * c.ldx + 2 * p]);
        const F xo = both ? simd::splat(x[std::size_t(r) * c.ldx + 2 * p + 1]) : F{};
        for (int j = 0; j < kVectors; ++j) {
          F a = simd::fma(xe, w.even[j], acc[r][k][j]);
          if (both) a = simd::fma(xo, w.odd[j], a);
          if constexpr (LO) {
            a = simd::fma(xe, wl.even[j], a);
            if (both) a = simd::fma(xo, wl.odd[j], a);
          }
          acc[r][k][j] = a;
        }
      }
    }
  };
  for (int p = 0; p < pairs; ++p) pair(p, true);
  if (c.in % 2) pair(pairs, false);
  for (int r = 0; r < R; ++r)
    for (int k = 0; k < C; ++k)
      for (int j = 0; j < kVectors; ++j) {
        const int col = 16 * (p0 + k) + kLanes * j;
        const F sum = simd::load(c.start + std::size_t(r0 + r) * c.ld_start + col) + acc[r][k][j];
        simd::store(c.y + std::size_t(r0 + r) * c.ldy + col, activation::apply(c.act, sum));
      }
}

using Block = void (*)(const PanelCall&, int, int);

template <int R, int C, bool LO>
constexpr Block pick(int panels) {
  if constexpr (C == 1) {
    return &block<R, 1, LO>;
  } else {
    return panels >= C ? &block<R, C, LO> : pick<R, C - 1, LO>(panels);
  }
}

// The widest block of R rows that fits the accumulators, narrowed to the panels left.
template <bool LO>
Block pick(int rows, int panels) {
  constexpr int c1 = kMaxPanels, c2 = kAccumulators / (2 * kVectors) > 0 ? kAccumulators / (2 * kVectors) : 1;
  constexpr int c3 = kAccumulators / (3 * kVectors) > 0 ? kAccumulators / (3 * kVectors) : 1;
  constexpr int c4 = kAccumulators / (4 * kVectors) > 0 ? kAccumulators / (4 * kVectors) : 1;
  switch (rows) {
    case 1: return pick<1, c1, LO>(panels);
    case 2: return pick<2, c2, LO>(panels);
    case 3: return pick<3, c3, LO>(panels);
    default: return pick<4, c4, LO>(panels);
  }
}

constexpr int panels_per_block(int rows) {
  const int c = kAccumulators / (rows * kVectors);
  return c < 1 ? 1 : c > kMaxPanels ? kMaxPanels : c;
}

void apply(const PanelCall& c) {
  // Panels outside, rows inside: a group of panels' weights serves every row while in cache.
  constexpr int kGroup = kMaxPanels;
  for (int g = 0; g < c.panels; g += kGroup) {
    const int group_end = g + kGroup < c.panels ? g + kGroup : c.panels;
    for (int r0 = 0; r0 < c.rows; r0 += kMaxRows) {
      const int rows = c.rows - r0 < kMaxRows ? c.rows - r0 : kMaxRows;
      for (int p = g; p < group_end;) {
        const int left = group_end - p;
        const int step = panels_per_block(rows) < left ? panels_per_block(rows) : left;
        (c.lo ? pick<true>(rows, step) : pick<false>(rows, step))(c, r0, p);
        p += step;
      }
    }
  }
}

void activate(Activation act, float* data, std::size_t n) {
  for (std::size_t i = 0; i < n; i += kLanes) simd::store(data + i, activation::apply(act, simd::load(data + i)));
}

}  // namespace

extern const Kernels kernels{&apply, &activate};

}  // namespace drape::dense::DRAPE_KERNEL_NS
