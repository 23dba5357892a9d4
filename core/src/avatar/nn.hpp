#pragma once
// The decoder's layers on row-major float matrices (tokens x features) and HWC feature maps
// (pixel-major, channels innermost, so a convolution is a matrix product over pixels). Each
// splits its work over `threads` threads; the results do not depend on the thread count.
#include <Eigen/Core>
#include <span>

namespace drape::nn {

using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstMap = Eigen::Map<const Matrix>;

// A Linear layer as torch stores it: weight out x in, bias out.
struct LinearView {
  ConstMap weight;
  std::span<const float> bias;
};

// y = x W^T + b (x: n x in).
Matrix linear(const Matrix& x, const LinearView& layer, int threads);
// Per row: (x - mean) / sqrt(var + 1e-5) * weight + bias (torch.nn.LayerNorm).
Matrix layer_norm(const Matrix& x, std::span<const float> weight, std::span<const float> bias);
// Per head h of width d / heads: softmax(Q_h K_h^T / sqrt(d / heads)) V_h, heads side by side.
Matrix attention(const Matrix& q, const Matrix& k, const Matrix& v, int heads, int threads);

void gelu(Matrix& x);  // exact (erf)
void leaky_relu(std::span<float> x, float slope);

// How a 3 x 3 convolution is computed: im2col (one product over gathered patches) or Winograd
// F(2x2, 3x3) (16 products over transformed 4 x 4 tiles, 2.25x fewer multiplies). `automatic`
// takes Winograd for 3 x 3 kernels (1.4-3x faster at every decoder size measured,
// benchmarks/decoder_ops.cpp); im2col stays as the plain path the tests hold it to.
enum class ConvAlgorithm { automatic, im2col, winograd };

// A convolution's weight repacked as out x (ky, kx, in), the order patches are gathered in; for
// 3 x 3 kernels also the Winograd-transformed weight, 16 blocks of out x in (G g G^T per tap).
struct Conv {
  int in = 0, out = 0, kernel = 1;
  Matrix weight;
  std::span<const float> bias;
  Matrix winograd;
};
// weight: torch's out x in x k x k.
Conv pack_conv(std::span<const float> weight, std::span<const float> bias, int in, int out, int kernel);

// HWC maps of `height` x `width` pixels. Zero padding keeps the size.
Matrix conv(const Matrix& x, int height, int width, const Conv& conv, int threads,
            ConvAlgorithm algorithm = ConvAlgorithm::automatic);
// Bilinear x2 with half-pixel centres and clamped edges (torch's align_corners=False).
Matrix upsample2x(const Matrix& x, int height, int width, int threads);

}  // namespace drape::nn
