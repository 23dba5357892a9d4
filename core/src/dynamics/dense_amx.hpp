#pragma once
// Dense layers on AMX tiles for batches of 8 rows or more. fp32 operands are split into bf16
// high and low parts, and a*b ~ a_hi b_hi + a_hi b_lo + a_lo b_hi is accumulated in fp32 by the
// tile unit: about 16 mantissa bits, within 1e-5 of fp32 per product, at several times the
// AVX-512 rate. Only built where the compiler targets AMX-BF16; used when the OS allows it.
#include <cstdint>
#include <vector>

#include "drape/dynamics/model.hpp"

namespace drape::amx {

constexpr int kMinRows = 8;  // below this a tile is mostly empty; the AVX-512 kernel is faster

// True when AMX is compiled in and this process may use it (asked of the OS once).
bool available();

// W^T (in x out) in bf16 VNNI tiles, high and low parts.
struct PackedWeights {
  int k_tiles = 0, n_tiles = 0;
  std::vector<std::uint16_t> hi, lo;  // [n_tile][k_tile][16 k-pairs][16 columns][2]
  bool empty() const { return hi.empty(); }
};

PackedWeights pack(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols);

// y (rows x 16 n_tiles, row stride ldy) += x (rows x in, row stride ldx) * W^T.
void apply(const PackedWeights& w, const float* x, int ldx, int rows, int in, float* y, int ldy);

}  // namespace drape::amx
