#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

// The kernels' vector helpers, built here for the tests' own target (the portable width, without
// FMA: the multiply-adds rounded twice, the worst case for the error).
#define DRAPE_KERNEL_NS kernel_test
#include "common/simd.hpp"

namespace simd = drape::kernel_test::simd;

// simd::exp against double precision over a sweep of the floats in [-87, 88] (every 97th bit
// pattern), within the 2 ulp its comment promises; NaN stays NaN.
TEST(Simd, ExpStaysWithinTwoUlp) {
  double worst = 0;
  float at = 0;
  for (int sign = 0; sign < 2; ++sign) {
    const float end = sign ? -87.0f : 88.0f;
    std::uint32_t last;
    std::memcpy(&last, &end, sizeof last);
    for (std::uint64_t bits = sign ? 0x80000000u : 0u; bits <= last; bits += 97 * simd::kLanes) {
      simd::F x;
      for (int k = 0; k < simd::kLanes; ++k) {
        const std::uint32_t b = std::uint32_t(std::min<std::uint64_t>(bits + k, last));
        std::memcpy(&x[k], &b, sizeof b);
      }
      const simd::F e = simd::exp(x);
      for (int k = 0; k < simd::kLanes; ++k) {
        const double exact = std::exp(double(x[k]));
        const float rounded = float(exact);
        const double ulp = double(std::nextafter(rounded, INFINITY)) - double(rounded);
        const double error = std::abs(double(e[k]) - exact) / ulp;
        if (error > worst) worst = error, at = x[k];
      }
    }
  }
  EXPECT_LE(worst, 2.0) << "at x = " << at;
  EXPECT_TRUE(std::isnan(simd::exp(simd::splat(std::nanf("")))[0]));
}
