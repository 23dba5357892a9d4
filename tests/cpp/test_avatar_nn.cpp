// The decoder's layers (core/src/avatar/nn.*) against plain loops in double precision.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "avatar/nn.hpp"
#include "isa_paths.hpp"

namespace drape::nn {
namespace {

using drape::Isa;

Matrix random_matrix(long rows, long cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  Matrix m(rows, cols);
  for (long i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

std::vector<float> random_values(std::size_t n, unsigned seed) {
  const Matrix m = random_matrix(1, long(n), seed);
  return {m.data(), m.data() + n};
}

TEST(AvatarNn, LinearEqualsLoopsForOneRowAndMany) {
  for (long rows : {1L, 7L, 300L}) {
    const Matrix x = random_matrix(rows, 40, 1), w = random_matrix(70, 40, 2);
    const std::vector<float> b = random_values(70, 3);
    for (int threads : {1, 2}) {
      const Matrix y = linear(x, {ConstMap(w.data(), 70, 40), b}, threads);
      for (long r = 0; r < rows; ++r)
        for (long o = 0; o < 70; ++o) {
          double want = b[o];
          for (long i = 0; i < 40; ++i) want += double(x(r, i)) * w(o, i);
          EXPECT_NEAR(y(r, o), want, 1e-4) << rows << " rows, threads " << threads;
        }
    }
  }
}

TEST(AvatarNn, LayerNormHasZeroMeanUnitVarianceBeforeTheAffine) {
  const Matrix x = random_matrix(3, 50, 4) * 3.0f + Matrix::Constant(3, 50, 5.0f);
  const std::vector<float> ones(50, 1.0f), zeros(50, 0.0f), w = random_values(50, 5), b = random_values(50, 6);
  const Matrix y = layer_norm(x, ones, zeros);
  for (long r = 0; r < 3; ++r) {
    EXPECT_NEAR(y.row(r).mean(), 0.0, 1e-5);
    EXPECT_NEAR(y.row(r).squaredNorm() / 50, 1.0, 1e-3);  // var / (var + 1e-5)
  }
  const Matrix affine = layer_norm(x, w, b);
  EXPECT_NEAR(affine(1, 7), y(1, 7) * w[7] + b[7], 1e-5);
}

// More rows than one task takes (256): several row blocks, the last one partial.
TEST(AvatarNn, AttentionEqualsPerHeadSoftmax) {
  test::for_each_isa([&](Isa) {
    const long m = 300, n = 1100, d = 12, heads = 3, dh = d / heads;
    const Matrix q = random_matrix(m, d, 7), k = random_matrix(n, d, 8), v = random_matrix(n, d, 9);
    const Matrix o = attention(q, k, v, int(heads), 2);
    for (long h = 0; h < heads; ++h)
      for (long r : {0L, 33L, 270L, 299L}) {
        std::vector<double> s(std::size_t(n), 0.0);
        double top = -1e300, sum = 0;
        for (long j = 0; j < n; ++j) {
          for (long c = 0; c < dh; ++c) s[j] += double(q(r, h * dh + c)) * k(j, h * dh + c);
          s[j] /= std::sqrt(double(dh));
          top = std::max(top, s[j]);
        }
        for (double& e : s) sum += (e = std::exp(e - top));
        for (long c = 0; c < dh; ++c) {
          double want = 0;
          for (long j = 0; j < n; ++j) want += s[j] / sum * v(j, h * dh + c);
          EXPECT_NEAR(o(r, h * dh + c), want, 1e-5) << "head " << h << " row " << r;
        }
      }
  });
}

// Odd sizes: the last Winograd tiles hang over the map's edge.
TEST(AvatarNn, ConvolutionEqualsDirectLoopsWithZeroPaddingForEachAlgorithm) {
  test::for_each_isa([&](Isa) {
    const int H = 9, W = 11, in = 5, out = 4;
    const Matrix x = random_matrix(long(H) * W, in, 10);
    const std::vector<float> weight = random_values(std::size_t(out) * in * 9, 11), bias = random_values(out, 12);
    const Conv c = pack_conv(weight, bias, in, out, 3);
    for (const auto [algorithm, threads] : {std::pair{ConvAlgorithm::im2col, 1}, std::pair{ConvAlgorithm::im2col, 2},
                                            std::pair{ConvAlgorithm::winograd, 1}, std::pair{ConvAlgorithm::winograd, 2}}) {
      SCOPED_TRACE(algorithm == ConvAlgorithm::winograd ? "winograd" : "im2col");
      const Matrix y = conv(x, H, W, c, threads, algorithm);
      for (int py = 0; py < H; ++py)
        for (int px = 0; px < W; ++px)
          for (int o = 0; o < out; ++o) {
            double want = bias[o];
            for (int i = 0; i < in; ++i)
              for (int ky = 0; ky < 3; ++ky)
                for (int kx = 0; kx < 3; ++kx) {
                  const int sy = py + ky - 1, sx = px + kx - 1;
                  if (sy < 0 || sy >= H || sx < 0 || sx >= W) continue;
                  want += double(weight[((std::size_t(o) * in + i) * 3 + ky) * 3 + kx]) * x(long(sy) * W + sx, i);
                }
            EXPECT_NEAR(y(long(py) * W + px, o), want, 1e-4);
          }
    }
  });
}

// Many channels and several chunks of tiles: the two algorithms agree to float rounding, and
// Winograd's results do not depend on the thread count.
TEST(AvatarNn, WinogradMatchesIm2colOnWideMapsAndIsThreadCountIndependent) {
  test::for_each_isa([&](Isa) {
    const int H = 48, W = 47, in = 512, out = 72;  // 576 tiles, 512 a chunk
    const Matrix x = random_matrix(long(H) * W, in, 13);
    const std::vector<float> weight = random_values(std::size_t(out) * in * 9, 14), bias = random_values(out, 15);
    const Conv c = pack_conv(weight, bias, in, out, 3);
    const Matrix reference = conv(x, H, W, c, 1, ConvAlgorithm::im2col);
    const Matrix one = conv(x, H, W, c, 1, ConvAlgorithm::winograd), three = conv(x, H, W, c, 3, ConvAlgorithm::winograd);
    EXPECT_LT((one - reference).cwiseAbs().maxCoeff(), 1e-5f * reference.cwiseAbs().maxCoeff());
    EXPECT_TRUE(one == three);
    EXPECT_TRUE(conv(x, H, W, c, 2) == one) << "automatic picks Winograd for 3 x 3";
  });
}

TEST(AvatarNn, BilinearUpsamplingUsesHalfPixelCentresAndClampedEdges) {
  test::for_each_isa([&](Isa) {
    // One channel, 2 x 3: values 0..5 row-major.
    Matrix x(6, 1);
    for (int i = 0; i < 6; ++i) x(i, 0) = float(i);
    const Matrix y = upsample2x(x, 2, 3, 2);
    ASSERT_EQ(y.rows(), 24);
    // Output (0, 0) samples (-0.25, -0.25), clamped to the corner; output (1, 1) samples (0.25, 0.25).
    EXPECT_FLOAT_EQ(y(0, 0), 0.0f);
    EXPECT_FLOAT_EQ(y(1 * 6 + 1, 0), 0.75f * 0.75f * 0 + 0.75f * 0.25f * 1 + 0.25f * 0.75f * 3 + 0.25f * 0.25f * 4);
    EXPECT_FLOAT_EQ(y(3 * 6 + 5, 0), 5.0f);  // the far corner stays the far corner
    EXPECT_FLOAT_EQ(y(0 * 6 + 2, 0), 0.75f * 1 + 0.25f * 0);  // x: (2 + 0.5) / 2 - 0.5 = 0.75
    // Many channels (vectors and a tail): output (1, 1) of a 2 x 3 map, as above, per channel.
    const Matrix wide = random_matrix(6, 37, 16);
    const Matrix up = upsample2x(wide, 2, 3, 2);
    for (int c = 0; c < 37; ++c)
      EXPECT_NEAR(up(1 * 6 + 1, c), 0.5625f * wide(0, c) + 0.1875f * wide(1, c) + 0.1875f * wide(3, c) + 0.0625f * wide(4, c),
                  1e-6f) << c;
  });
}

TEST(AvatarNn, ActivationsMatchTheirFormulas) {
  test::for_each_isa([&](Isa) {
    Matrix x(1, 3);
    x << -1.0f, 0.0f, 2.0f;
    gelu(x);
    EXPECT_NEAR(x(0, 0), -0.15865525f, 1e-6);
    EXPECT_NEAR(x(0, 2), 1.9544997f, 1e-6);
    Matrix many = random_matrix(3, 37, 17) * 3.0f;
    const Matrix before = many;
    gelu(many);
    for (long i = 0; i < many.size(); ++i) {
      const double a = before.data()[i];
      EXPECT_NEAR(many.data()[i], 0.5 * a * (1 + std::erf(a / std::sqrt(2.0))), 2e-6 * std::max(1.0, std::abs(a))) << a;
    }
    std::vector<float> v{-2.0f, 3.0f};
    leaky_relu(v, 0.2f);
    EXPECT_FLOAT_EQ(v[0], -0.4f);
    EXPECT_FLOAT_EQ(v[1], 3.0f);
  });
}

}  // namespace
}  // namespace drape::nn
