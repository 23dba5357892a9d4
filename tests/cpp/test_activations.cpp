#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "drape/error.hpp"

#include "drape/dynamics/dense_kernel.hpp"
#include "isa_paths.hpp"

namespace {

// Points spread over [lo, hi], plus the exact edges, padded to whole blocks of 16.
std::vector<float> points(float lo, float hi, int n) {
  std::vector<float> x;
  for (int i = 0; i < n; ++i) x.push_back(lo + (hi - lo) * float(i) / float(n - 1));
  for (float v : {0.0f, -0.0f, 1e-30f, -1e-30f, 20.0f, 20.0001f, 19.9999f}) x.push_back(v);
  while (x.size() % 16) x.push_back(0.5f);
  return x;
}

using drape::Activation;

TEST(Activations, GeluMatchesTheErfFormulaInDoublePrecision) {
  drape::test::for_each_isa([](drape::Isa) {
    std::vector<float> x = points(-12.0f, 12.0f, 4001), y = x;
    drape::activate(Activation::kGelu, y.data(), y.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double exact = 0.5 * x[i] * (1.0 + std::erf(double(x[i]) / std::sqrt(2.0)));
      ASSERT_NEAR(y[i], exact, 1e-6 * std::max(1.0, std::abs(exact)) + 1e-37) << x[i];
    }
  });
}

TEST(Activations, SoftplusMatchesLog1pExpInDoublePrecision) {
  drape::test::for_each_isa([](drape::Isa) {
    std::vector<float> x = points(-60.0f, 60.0f, 4001), y = x;
    drape::activate(Activation::kSoftplus, y.data(), y.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double exact = x[i] > 20.0f ? double(x[i]) : std::log1p(std::exp(double(x[i])));
      ASSERT_NEAR(y[i], exact, 1e-6 * exact) << x[i];  // relative: masses near zero must stay precise
    }
  });
}

// A NaN from a broken network stays NaN, so the rollout's finiteness check sees it (a clamp
// written with comparisons would turn it into a tiny mass).
TEST(Activations, NaNStaysNaN) {
  drape::test::for_each_isa([](drape::Isa) {
    for (Activation act : {Activation::kGelu, Activation::kSoftplus}) {
      std::vector<float> x(32, std::nanf(""));
      x[1] = 1.0f;
      drape::activate(act, x.data(), x.size());
      EXPECT_TRUE(std::isnan(x[0]) && std::isnan(x[31]) && std::isfinite(x[1])) << int(act);
    }
  });
}

TEST(Activations, NoneLeavesTheValuesAndOddLengthsAreRefused) {
  std::vector<float> x = points(-3.0f, 3.0f, 41), y = x;
  drape::activate(Activation::kNone, y.data(), y.size());
  EXPECT_EQ(x, y);
  EXPECT_THROW(drape::activate(Activation::kGelu, y.data(), 15), drape::Error);
}

}  // namespace
