#include "nn.hpp"

#include <algorithm>
#include <cmath>

#include "../render/parallel.hpp"

namespace drape::nn {
namespace {

constexpr long kRowBlock = 64;  // rows of a matrix product one task takes

long blocks_of(long n, long block) { return (n + block - 1) / block; }

}  // namespace

Matrix linear(const Matrix& x, const LinearView& layer, int threads) {
  const long n = x.rows(), out = layer.weight.rows();
  Matrix y(n, out);
  const Eigen::Map<const Eigen::RowVectorXf> bias(layer.bias.data(), out);
  if (n >= kRowBlock * std::max(1, threads) / 2) {
    splat::parallel_for(std::size_t(blocks_of(n, kRowBlock)), threads, [&](std::size_t b, int) {
      const long r0 = long(b) * kRowBlock, rows = std::min(kRowBlock, n - r0);
      y.middleRows(r0, rows).noalias() = x.middleRows(r0, rows) * layer.weight.transpose();
      y.middleRows(r0, rows).rowwise() += bias;
    });
  } else {  // few rows (a single vector): split the outputs instead
    const long block = std::max(16L, (out + 4 * threads - 1) / std::max(1, 4 * threads));
    splat::parallel_for(std::size_t(blocks_of(out, block)), threads, [&](std::size_t b, int) {
      const long c0 = long(b) * block, cols = std::min(block, out - c0);
      y.middleCols(c0, cols).noalias() = x * layer.weight.middleRows(c0, cols).transpose();
      y.middleCols(c0, cols).rowwise() += bias.segment(c0, cols);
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
  const long m = q.rows(), dh = q.cols() / heads;
  const float scale = 1.0f / std::sqrt(float(dh));
  Matrix o(m, q.cols());
  const long row_blocks = blocks_of(m, kRowBlock);
  splat::parallel_for(std::size_t(heads * row_blocks), threads, [&](std::size_t task, int) {
    const long h = long(task) / row_blocks, r0 = long(task) % row_blocks * kRowBlock, rows = std::min(kRowBlock, m - r0);
    Matrix s = (q.block(r0, h * dh, rows, dh) * k.middleCols(h * dh, dh).transpose()) * scale;
    for (long r = 0; r < rows; ++r) {
      auto row = s.row(r);
      row = (row.array() - row.maxCoeff()).exp();
      row /= row.sum();
    }
    o.block(r0, h * dh, rows, dh).noalias() = s * v.middleCols(h * dh, dh);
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
    y.middleRows(y0 * width, rows * width).noalias() = patches * weight.transpose();
    y.middleRows(y0 * width, rows * width).rowwise() += bias;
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
