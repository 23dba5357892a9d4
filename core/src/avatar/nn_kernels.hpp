#pragma once
// The decoder's elementwise inner loops (its matrix products run on OpenBLAS), built once per
// instruction set (nn_kernels.cpp with DRAPE_KERNEL_NS and that set's flags) and chosen at run
// time (nn.cpp). Only plain data crosses this boundary.

namespace drape::nn {

struct Kernels {
  // Winograd F(2x2, 3x3)'s V = B^T d B over n channels: d the 4 x 4 tile's input rows (row-major),
  // dst the 16 rows of V, B^T = [1 0 -1 0; 0 1 1 0; 0 -1 1 0; 0 1 0 -1].
  void (*input_transform)(const float* const* d, float* const* dst, long n);
  // Y = A^T M A + bias over n outputs: s the 16 rows of M, dst the 2 x 2 outputs (row-major; a
  // null one, past the map's edge, is dropped), A^T = [1 1 1 0; 0 1 -1 -1].
  void (*output_transform)(const float* const* s, float* const* dst, const float* bias, long n);
  // Exact (erf) GELU in place.
  void (*gelu)(float* x, long n);
  // In place: e^(scale (x - max x)) / its sum (a softmax of scale x).
  void (*softmax)(float* x, long n, float scale);
  // y = w[0] a + w[1] b + w[2] c + w[3] d (bilinear sampling, one output pixel's channels).
  void (*blend4)(const float* a, const float* b, const float* c, const float* d, const float* w, float* y, long n);
};

}  // namespace drape::nn
