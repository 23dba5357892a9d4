#pragma once
// The dense layers' inner kernel, built once per instruction set (dense_panels.cpp with
// DRAPE_KERNEL_NS and that set's flags) and chosen at run time (dense_kernel.cpp). Only plain
// data crosses this boundary, as with the splat blending kernel.
#include <cstddef>
#include <cstdint>

#include "drape/dynamics/activation.hpp"

namespace drape::dense {

// bf16 values per input pair of a panel: 16 output columns x 2 inputs, one 64-byte line.
constexpr int kPairWidth = 32;

// y = act(start + x W^T) for `rows` rows (stride ldx) of `in` inputs, W in panels of 16 output
// columns (panel_size values apart), each a run of input pairs [in/2][16 columns][2]; lo, when
// not null, holds the weights' low bf16 parts in the same layout. Row r starts from
// start + r ld_start (ld_start 0: every row from the same values).
struct PanelCall {
  const float* x;
  int ldx, rows, in;
  const std::uint16_t *hi, *lo;
  std::size_t panel_size;
  int panels;
  const float* start;
  int ld_start;
  float* y;
  int ldy;
  Activation act;
};

struct Kernels {
  void (*apply)(const PanelCall& call);
  // act in place over n floats, n a multiple of 16.
  void (*activate)(Activation act, float* data, std::size_t n);
};

}  // namespace drape::dense
