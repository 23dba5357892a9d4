// Turning SH colour with its Gaussian (core/src/render/sh_rotation.cpp): the turned coefficients
// seen from R d give the colour the original gave from d, for every degree the renderer has.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "drape/error.hpp"
#include "drape/render/sh_rotation.hpp"
#include "render/sh.hpp"

namespace drape {
namespace {

// Colour channel `ch` of rows 1.. (degree >= 1) seen from unit direction d.
double colour(int degree, const std::vector<float>& rows, const Eigen::Vector3d& d, int ch) {
  double basis[16];
  splat::sh_basis(degree, d.data(), basis);
  double sum = 0;
  for (int k = 1; k < (degree + 1) * (degree + 1); ++k) sum += basis[k] * rows[std::size_t(3 * (k - 1) + ch)];
  return sum;
}

TEST(ShRotation, TurnedColourSeenFromTheTurnedDirectionIsUnchanged) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n;
  for (int degree = 1; degree <= 3; ++degree)
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Matrix3d R = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
      std::vector<float> rows(std::size_t(3 * ((degree + 1) * (degree + 1) - 1)));
      for (float& v : rows) v = float(n(rng));
      std::vector<float> turned = rows;
      rotate_sh(degree, R, turned.data());
      for (int probe = 0; probe < 5; ++probe) {
        const Eigen::Vector3d d = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
        for (int ch = 0; ch < 3; ++ch)
          EXPECT_NEAR(colour(degree, turned, R * d, ch), colour(degree, rows, d, ch), 1e-5) << "degree " << degree;
      }
    }
}

TEST(ShRotation, IsIdentityUnturnedAndComposes) {
  const Eigen::Matrix3d a = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix3d b = Eigen::AngleAxisd(-1.9, Eigen::Vector3d(0, 1, -1).normalized()).toRotationMatrix();
  EXPECT_TRUE(sh_rotation(3, Eigen::Matrix3d::Identity()).isIdentity(1e-12));
  EXPECT_TRUE(sh_rotation(3, a * b).isApprox(sh_rotation(3, a) * sh_rotation(3, b), 1e-10));
  EXPECT_EQ(sh_rotation(0, a).size(), 0);
  EXPECT_THROW(sh_rotation(4, a), Error);
}

}  // namespace
}  // namespace drape
