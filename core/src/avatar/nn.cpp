#include "nn.hpp"

#include <cblas.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "../common/parallel.hpp"
#include "drape/avatar/decoder.hpp"
#include "drape/common/isa.hpp"
#include "drape/error.hpp"
#include "nn_kernels.hpp"

namespace drape::nn {

namespace kernel_portable { extern const Kernels kernels; }
#ifdef DRAPE_X86_KERNELS
namespace kernel_avx2 { extern const Kernels kernels; }
namespace kernel_avx512 { extern const Kernels kernels; }
#endif

namespace {

// The elementwise kernels of the process's instruction-set path (AMX's are AVX-512's), and the
// path they were built for. Asked on worker threads too, so a bad DRAPE_ISA reads as the
// portable path here.
const Kernels& kernels(Isa* built = nullptr) {
  return table_for<Kernels>(active_isa_or_portable(), kernel_portable::kernels, DRAPE_WIDER_KERNELS(, kernels), built);
}

constexpr long kRowBlock = 256;  // rows of an attention task
// Rows (or, for few rows, columns) of a linear layer's product per task: fixed, so the same
// products are computed whatever the thread count, and large, so packing the weights for
// each is a small part of its work.
constexpr long kLinearRows = 512, kLinearColumns = 256;

long blocks_of(long n, long block) { return (n + block - 1) / block; }

// C (m x n, row stride ldc) = A (m x k, stride lda) B^T, B being n x k (stride ldb), plus
// beta C. OpenBLAS (Debian's, which picks its kernels for the CPU it runs on) computes; the
// threads are ours, so it is told to use one of its own per call.
void gemm_nt(long m, long n, long k, const float* a, long lda, const float* b, long ldb, float* c, long ldc,
             float beta = 0.0f) {
  static std::once_flag single;
  std::call_once(single, [] { openblas_set_num_threads(1); });
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(m), int(n), int(k), 1.0f, a, int(lda), b, int(ldb), beta, c,
              int(ldc));
}

// C (m x n) = A (m x k) B, B being k x n (stride ldb).
void gemm_nn(long m, long n, long k, const float* a, long lda, const float* b, long ldb, float* c, long ldc) {
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, int(m), int(n), int(k), 1.0f, a, int(lda), b, int(ldb), 0.0f,
              c, int(ldc));
}

}  // namespace

Matrix linear(const Matrix& x, const LinearView& layer, int threads) {
  const long n = x.rows(), in = x.cols(), out = layer.weight.rows();
  Matrix y(n, out);
  const Eigen::Map<const Eigen::RowVectorXf> bias(layer.bias.data(), out);
  if (n >= 64) {
    const long share = n <= 2 * kLinearRows ? (n + 1) / 2 : kLinearRows;
    parallel_for(std::size_t(blocks_of(n, share)), threads, [&](std::size_t b, int) {
      const long r0 = long(b) * share, rows = std::min(share, n - r0);
      y.middleRows(r0, rows).rowwise() = bias;
      gemm_nt(rows, out, in, x.row(r0).data(), in, layer.weight.data(), in, y.row(r0).data(), out, 1.0f);
    });
  } else {  // few rows (a single vector): split the outputs instead
    const long block = kLinearColumns;
    parallel_for(std::size_t(blocks_of(out, block)), threads, [&](std::size_t b, int) {
      const long c0 = long(b) * block, cols = std::min(block, out - c0);
      y.middleCols(c0, cols).rowwise() = bias.segment(c0, cols);
      gemm_nt(n, cols, in, x.data(), in, layer.weight.row(c0).data(), in, y.data() + c0, out, 1.0f);
    });
  }
  return y;
}

Matrix layer_norm(const Matrix& x, std::span<const float> weight, std::span<const float> bias) {
  Matrix y(x.rows(), x.cols());
  const long n = x.cols();
  for (long r = 0; r < x.rows(); ++r) {
    double sum = 0, sq = 0;
    for (long c = 0; c < n; ++c) sum += x(r, c);
    const double mean = sum / n;
    for (long c = 0; c < n; ++c) sq += (x(r, c) - mean) * (x(r, c) - mean);
    const double inv = 1.0 / std::sqrt(sq / n + 1e-5);
    for (long c = 0; c < n; ++c) y(r, c) = float((x(r, c) - mean) * inv) * weight[c] + bias[c];
  }
  return y;
}

Matrix attention(const Matrix& q, const Matrix& k, const Matrix& v, int heads, int threads) {
  const long m = q.rows(), n = k.rows(), d = q.cols(), dh = d / heads;
  const float scale = 1.0f / std::sqrt(float(dh));
  Matrix o(m, d);
  const long row_blocks = blocks_of(m, kRowBlock);
  parallel_for(std::size_t(heads * row_blocks), threads, [&](std::size_t task, int) {
    const long h = long(task) / row_blocks, r0 = long(task) % row_blocks * kRowBlock, rows = std::min(kRowBlock, m - r0);
    Matrix s(rows, n);
    gemm_nt(rows, n, dh, q.data() + r0 * d + h * dh, d, k.data() + h * dh, d, s.data(), n);
    const Kernels& k = kernels();
    for (long r = 0; r < rows; ++r) k.softmax(s.row(r).data(), n, scale);
    gemm_nn(rows, dh, n, s.data(), n, v.data() + h * dh, d, o.data() + r0 * d + h * dh, d);
  });
  return o;
}

void gelu(Matrix& x) { kernels().gelu(x.data(), x.size()); }

void leaky_relu(std::span<float> x, float slope) {
  for (float& v : x) v = v < 0 ? v * slope : v;
}

Conv pack_conv(std::span<const float> weight, std::span<const float> bias, int in, int out, int kernel) {
  Conv c{in, out, kernel, Matrix(out, long(kernel) * kernel * in), bias, {}};
  const auto w = [&](int o, int i, int ky, int kx) {
    return weight[((std::size_t(o) * in + i) * kernel + ky) * kernel + kx];
  };
  for (int o = 0; o < out; ++o)
    for (int i = 0; i < in; ++i)
      for (int ky = 0; ky < kernel; ++ky)
        for (int kx = 0; kx < kernel; ++kx) c.weight(o, (long(ky) * kernel + kx) * in + i) = w(o, i, ky, kx);
  if (kernel == 3) {
    // U = G g G^T, G = [1 0 0; 1/2 1/2 1/2; 1/2 -1/2 1/2; 0 0 1]; tap (a, b) in block 4 a + b.
    static constexpr float G[4][3] = {{1, 0, 0}, {0.5f, 0.5f, 0.5f}, {0.5f, -0.5f, 0.5f}, {0, 0, 1}};
    c.winograd.resize(16L * out, in);
    for (int o = 0; o < out; ++o)
      for (int i = 0; i < in; ++i) {
        float gg[4][3];  // G g
        for (int a = 0; a < 4; ++a)
          for (int kx = 0; kx < 3; ++kx)
            gg[a][kx] = G[a][0] * w(o, i, 0, kx) + G[a][1] * w(o, i, 1, kx) + G[a][2] * w(o, i, 2, kx);
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b)
            c.winograd(long(4 * a + b) * out + o, i) = gg[a][0] * G[b][0] + gg[a][1] * G[b][1] + gg[a][2] * G[b][2];
      }
  }
  return c;
}

namespace {

Matrix conv_im2col(const Matrix& x, int height, int width, const Conv& c, int threads) {
  const long patch = c.weight.cols();
  Matrix y(long(height) * width, c.out);
  const Eigen::Map<const Eigen::RowVectorXf> bias(c.bias.data(), c.out);
  // Rows of the image in strips, each gathered into a patch matrix of bounded size.
  const long strip = std::clamp<long>((1L << 22) / std::max(1L, patch * width), 1, height);
  const int half = c.kernel / 2;
  parallel_for(std::size_t(blocks_of(height, strip)), threads, [&](std::size_t b, int) {
    const long y0 = long(b) * strip, rows = std::min<long>(strip, height - y0);
    Matrix patches = Matrix::Zero(rows * width, patch);
    for (long yy = 0; yy < rows; ++yy)
      for (long xx = 0; xx < width; ++xx) {
        float* dst = patches.row(yy * width + xx).data();
        for (int ky = 0; ky < c.kernel; ++ky) {
          const long sy = y0 + yy + ky - half;
          if (sy < 0 || sy >= height) continue;
          for (int kx = 0; kx < c.kernel; ++kx) {
            const long sx = xx + kx - half;
            if (sx < 0 || sx >= width) continue;
            std::copy_n(x.row(sy * width + sx).data(), c.in, dst + (long(ky) * c.kernel + kx) * c.in);
          }
        }
      }
    y.middleRows(y0 * width, rows * width).rowwise() = bias;
    gemm_nt(rows * width, c.out, patch, patches.data(), patch, c.weight.data(), patch, y.row(y0 * width).data(), c.out,
            1.0f);
  });
  return y;
}

// Winograd F(2x2, 3x3) (Lavin and Gray 2016): each 2 x 2 block of outputs from the 4 x 4 input
// tile around it, Y = A^T [U (.) (B^T d B)] A, with the 16 elementwise products over channels
// done as 16 matrix products per chunk of tiles. Chunks have a fixed size, so the products,
// and the results, are the same for any thread count.
Matrix conv_winograd(const Matrix& x, int height, int width, const Conv& c, int threads) {
  const long in = c.in, out = c.out, tiles_x = (width + 1) / 2, tiles_y = (height + 1) / 2, total = tiles_x * tiles_y;
  // Tiles per chunk: its transformed tiles (16 x tiles x channels) about 16 MB at most, so they
  // stay in the last-level cache between the three passes, and at least 128 for the products.
  const long chunk = std::min(total, std::clamp<long>((1L << 18) / std::max(in, out), 128, 4096));
  constexpr long kTilesPerTask = 32;
  // Scratch kept by the calling thread from call to call: fresh buffers of this size cost page
  // faults that took as long as the transforms.
  thread_local std::vector<float> scratch;
  scratch.resize(std::max(scratch.size(), std::size_t(16 * chunk * (in + out))));
  Eigen::Map<Matrix> v(scratch.data(), 16 * chunk, in), m(scratch.data() + 16 * chunk * in, 16 * chunk, out);
  Matrix y(long(height) * width, out);
  const std::vector<float> zeros(std::size_t(in), 0.0f);
  const Kernels& k = kernels();
  for (long first = 0; first < total; first += chunk) {
    const long tiles = std::min(chunk, total - first);
    // V = B^T d B per tile and channel, B^T = [1 0 -1 0; 0 1 1 0; 0 -1 1 0; 0 1 0 -1].
    parallel_for(std::size_t(blocks_of(tiles, kTilesPerTask)), threads, [&](std::size_t task, int) {
      const long t0 = long(task) * kTilesPerTask;
      for (long t = t0; t < std::min(tiles, t0 + kTilesPerTask); ++t) {
        const long ty = (first + t) / tiles_x, tx = (first + t) % tiles_x;
        const float* d[16];
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b) {
            const long sy = 2 * ty - 1 + a, sx = 2 * tx - 1 + b;
            d[4 * a + b] = sy >= 0 && sy < height && sx >= 0 && sx < width ? x.row(sy * width + sx).data() : zeros.data();
          }
        float* dst[16];
        for (int j = 0; j < 16; ++j) dst[j] = v.row(j * chunk + t).data();
        k.input_transform(d, dst, in);
      }
    });
    parallel_for(16, threads, [&](std::size_t k, int) {
      gemm_nt(tiles, out, in, v.row(long(k) * chunk).data(), in, c.winograd.row(long(k) * out).data(), in,
              m.row(long(k) * chunk).data(), out);
    });
    // Y = A^T M A + bias, A^T = [1 1 1 0; 0 1 -1 -1]; outputs past the map's edge are dropped.
    parallel_for(std::size_t(blocks_of(tiles, kTilesPerTask)), threads, [&](std::size_t task, int) {
      const long t0 = long(task) * kTilesPerTask;
      for (long t = t0; t < std::min(tiles, t0 + kTilesPerTask); ++t) {
        const long py = 2 * ((first + t) / tiles_x), px = 2 * ((first + t) % tiles_x);
        const float* s[16];
        for (int j = 0; j < 16; ++j) s[j] = m.row(j * chunk + t).data();
        float* dst[4];
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b)
            dst[2 * a + b] = py + a < height && px + b < width ? y.row((py + a) * width + px + b).data() : nullptr;
        k.output_transform(s, dst, c.bias.data(), out);
      }
    });
  }
  return y;
}

}  // namespace

Matrix conv(const Matrix& x, int height, int width, const Conv& c, int threads, ConvAlgorithm algorithm) {
  if (c.kernel == 1) return linear(x, {ConstMap(c.weight.data(), c.weight.rows(), c.weight.cols()), c.bias}, threads);
  if (algorithm == ConvAlgorithm::automatic)
    algorithm = c.kernel == 3 ? ConvAlgorithm::winograd : ConvAlgorithm::im2col;
  if (algorithm == ConvAlgorithm::winograd) {
    if (c.kernel != 3) throw std::invalid_argument("Winograd convolution needs a 3 x 3 kernel");
    return conv_winograd(x, height, width, c, threads);
  }
  return conv_im2col(x, height, width, c, threads);
}

Matrix upsample2x(const Matrix& x, int height, int width, int threads) {
  const long channels = x.cols();
  Matrix y(4L * height * width, channels);
  // Output o samples the input at (o + 0.5) / 2 - 0.5, clamped below at 0 as torch does.
  const auto source = [](long o, int size, long& i0, long& i1, float& t) {
    const float s = std::max(0.0f, (float(o) + 0.5f) * 0.5f - 0.5f);
    i0 = std::min<long>(long(s), size - 1);
    i1 = std::min<long>(i0 + 1, size - 1);
    t = s - float(i0);
  };
  const Kernels& k = kernels();
  parallel_for(std::size_t(2L * height), threads, [&](std::size_t row, int) {
    const long oy = long(row);
    long y0, y1;
    float ty;
    source(oy, height, y0, y1, ty);
    for (long ox = 0; ox < 2L * width; ++ox) {
      long x0, x1;
      float tx;
      source(ox, width, x0, x1, tx);
      const float w[4] = {(1 - ty) * (1 - tx), (1 - ty) * tx, ty * (1 - tx), ty * tx};
      k.blend4(x.row(y0 * width + x0).data(), x.row(y0 * width + x1).data(), x.row(y1 * width + x0).data(),
               x.row(y1 * width + x1).data(), w, y.row(oy * 2 * width + ox).data(), channels);
    }
  });
  return y;
}

}  // namespace drape::nn

namespace drape {

const char* decoder_loops_path() {
  Isa built;
  nn::kernels(&built);
  return isa_name(built);
}

}  // namespace drape
