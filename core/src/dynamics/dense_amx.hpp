#pragma once
// Dense layers on AMX tiles, for calls of PackedDense::kUniformRows rows or more. The fp32 inputs
// are split into bf16 high and low parts, and x*w ~ x_hi w_hi + x_lo w_hi (+ x_hi w_lo for
// weights with a low part) is accumulated in fp32 by the tile unit: about 16 significant bits of
// each input, within 1e-5 of fp32 per product, at several times the AVX-512 rate. Built on
// every x86-64 for AMX-BF16 (core/CMakeLists.txt), so only plain data crosses this boundary;
// called only when the process uses the AMX path.
#include <cstdint>

#include "drape/dynamics/activation.hpp"

namespace drape::amx {

// x (rows x in, row stride ldx) as bf16 high and low parts, each [rows padded to 16][32 k_tiles],
// zero-padded.
void split(const float* x, int ldx, int rows, int in, int k_tiles, std::uint16_t* hi, std::uint16_t* lo);

// Where a layer's outputs go, after the activation: fp32 rows (y, row stride ldy) and/or the bf16
// parts of the next layer's input, as split() leaves them (hi, lo, row stride k_pad).
struct Output {
  Activation act = Activation::kNone;
  float* y = nullptr;
  int ldy = 0;
  std::uint16_t *hi = nullptr, *lo = nullptr;
  int k_pad = 0;
};

// act(start + x W^T), 16 n_tiles columns, into out, for start rows of stride ld_start (0: one row
// for all), x split as above and W^T in PackedDense's layout (tiles of 16 input pairs x 16
// columns); w_lo may be null. Configures the tiles unless they are configured for these rows
// (the configuration stays for the next call: loading it costs as much as a few tile products).
void apply(const std::uint16_t* w_hi, const std::uint16_t* w_lo, int k_tiles, const std::uint16_t* x_hi,
           const std::uint16_t* x_lo, int rows, int n_tiles, const float* start, int ld_start, const Output& out);

// Gives the tile registers back to the OS's init state; a thread calls it when done with apply.
void release();

}  // namespace drape::amx
