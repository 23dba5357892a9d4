#pragma once
// Dense layers on AMX tiles, for calls of PackedDense::kUniformRows rows or more. The fp32 inputs are split into bf16
// high and low parts, and x*w ~ x_hi w_hi + x_lo w_hi (+ x_hi w_lo for weights with a low part)
// is accumulated in fp32 by the tile unit: about 16 significant bits of each input, within 1e-5
// of fp32 per product, at several times the AVX-512 rate. Only built where the compiler targets
// AMX-BF16; used when the OS allows it.
#include <cstdint>

namespace drape::amx {

// True when AMX is compiled in and this process may use it (asked of the OS once).
bool available();

// y (rows x 16 n_tiles, row stride ldy) = start (row stride ld_start, 0 for one row for all)
// + x (rows x in, row stride ldx) * W^T, with W^T in PackedDense's layout (tiles of 16 input
// pairs x 16 columns); lo may be null.
void apply(const std::uint16_t* hi, const std::uint16_t* lo, int k_tiles, int n_tiles, const float* x, int ldx,
           int rows, int in, const float* start, int ld_start, float* y, int ldy);

}  // namespace drape::amx
