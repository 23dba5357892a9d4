#include "nn.hpp"

#include <cblas.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "../render/parallel.hpp"

namespace drape::nn {
namespace {

constexpr long kRowBlock = 64;  // rows of an attention task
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
    splat::parallel_for(std::size_t(blocks_of(n, share)), threads, [&](std::size_t b, int) {
      const long r0 = long(b) * share, rows = std::min(share, n - r0);
      y.middleRows(r0, rows).rowwise() = bias;
      gemm_nt(rows, out, in, x.row(r0).data(), in, layer.weight.data(), in, y.row(r0).data(), out, 1.0f);
    });
  } else {  // few rows (a single vector): split the outputs instead
    const long block = kLinearColumns;
    splat::parallel_for(std::size_t(blocks_of(out, block)), threads, [&](std::size_t b, int) {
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
  splat::parallel_for(std::size_t(heads * row_blocks), threads, [&](std::size_t task, int) {
    const long h = long(task) / row_blocks, r0 = long(task) % row_blocks * kRowBlock, rows = std::min(kRowBlock, m - r0);
    Matrix s(rows, n);
    gemm_nt(rows, n, dh, q.data() + r0 * d + h * dh, d, k.data() + h * dh, d, s.data(), n);
    for (long r = 0; r < rows; ++r) {
      auto row = s.row(r);
      row = ((row.array() - row.maxCoeff()) * scale).exp();
      row /= row.sum();
    }
    gemm_nn(rows, dh, n, s.data(), n, v.data() + h * dh, d, o.data() + r0 * d + h * dh, d);
  });
  return o;
}

void gelu(Matrix& x) {
  float* p = x.data();
  for (long i = 0; i < x.size(); ++i) p[i] = 0.5f * p[i] * (1.0f + std::erf(p[i] * 0.70710678118654752f));
}

void leaky_relu(std::span<float> x, float slope) {
  for (float& v : x) v = v < 0 ? v * slope : v;
}

Conv pack_conv(std::span<const float> weight, std::span<const float> bias, int in, int out, int kernel) {
  Conv c{in, out, kernel, Matrix(out, long(kernel) * kernel * in), bias};
  for (int o = 0; o < out; ++o)
    for (int i = 0; i < in; ++i)
      for (int ky = 0; ky < kernel; ++ky)
        for (int kx = 0; kx < kernel; ++kx)
          c.weight(o, (long(ky) * kernel + kx) * in + i) = weight[((std::size_t(o) * in + i) * kernel + ky) * kernel + kx];
  return c;
}

Matrix conv(const Matrix& x, int height, int width, const Conv& c, int threads) {
  const long pixels = long(height) * width, patch = c.weight.cols();
  const ConstMap weight(c.weight.data(), c.weight.rows(), c.weight.cols());
  if (c.kernel == 1) return linear(x, {weight, c.bias}, threads);
  Matrix y(pixels, c.out);
  const Eigen::Map<const Eigen::RowVectorXf> bias(c.bias.data(), c.out);
  // Rows of the image in strips, each gathered into a patch matrix of bounded size.
  const long strip = std::clamp<long>((1L << 22) / std::max(1L, patch * width), 1, height);
  const int half = c.kernel / 2;
  splat::parallel_for(std::size_t(blocks_of(height, strip)), threads, [&](std::size_t b, int) {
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

Matrix upsample2x(const Matrix& x, int height, int width) {
  const long channels = x.cols();
  Matrix y(4L * height * width, channels);
  // Output o samples the input at (o + 0.5) / 2 - 0.5, clamped below at 0 as torch does.
  const auto source = [](long o, int size, long& i0, long& i1, float& t) {
    const float s = std::max(0.0f, (float(o) + 0.5f) * 0.5f - 0.5f);
    i0 = std::min<long>(long(s), size - 1);
    i1 = std::min<long>(i0 + 1, size - 1);
    t = s - float(i0);
  };
  for (long oy = 0; oy < 2L * height; ++oy) {
    long y0, y1;
    float ty;
    source(oy, height, y0, y1, ty);
    for (long ox = 0; ox < 2L * width; ++ox) {
      long x0, x1;
      float tx;
      source(ox, width, x0, x1, tx);
      y.row(oy * 2 * width + ox) = (1 - ty) * ((1 - tx) * x.row(y0 * width + x0) + tx * x.row(y0 * width + x1)) +
                                   ty * ((1 - tx) * x.row(y1 * width + x0) + tx * x.row(y1 * width + x1));
    }
  }
  return y;
}

}  // namespace drape::nn
