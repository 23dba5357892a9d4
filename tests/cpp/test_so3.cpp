#include <gtest/gtest.h>

#include <random>

#include "drape/math/so3.hpp"

using namespace drape;

namespace {
Quat about(const Vec3& axis, double angle) { return Quat(Eigen::AngleAxisd(angle, axis.normalized())); }
}  // namespace

TEST(So3Log, IdentityIsZero) { EXPECT_EQ(so3_log(Quat::Identity()).norm(), 0.0); }

TEST(So3Log, RoundTripsRandomRotations) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 1000; ++i) {
    Vec3 w(u(rng), u(rng), u(rng));
    w *= 3.1 * std::abs(u(rng)) / w.norm();
    EXPECT_LT((so3_log(so3_exp(w)) - w).norm(), 1e-12) << w.transpose();
  }
}

TEST(So3Log, TinyAnglesKeepRelativePrecision) {
  for (double angle : {1e-15, 1e-12, 1e-9, 1e-7, 1e-6, 1.1e-6, 1e-4}) {
    const Vec3 axis = Vec3(1, 2, 3).normalized();
    const Vec3 w = so3_log(about(axis, angle));
    EXPECT_NEAR(w.norm() / angle, 1.0, 1e-12) << angle;
    EXPECT_LT((w.normalized() - axis).norm(), 1e-9);
  }
}

TEST(So3Log, NearPiStaysOnTheAxisWithAngleAtMostPi) {
  const Vec3 axis = Vec3(-0.3, 0.5, 0.8).normalized();
  for (double eps : {0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3}) {
    const Vec3 w = so3_log(about(axis, M_PI - eps));
    EXPECT_NEAR(w.norm(), M_PI - eps, 1e-9) << eps;
    EXPECT_NEAR(std::abs(w.normalized().dot(axis)), 1.0, 1e-9);
    EXPECT_LE(w.norm(), M_PI + 1e-12);
  }
  // Just past pi the log wraps to the shorter rotation about the opposite axis.
  const Vec3 w = so3_log(about(axis, M_PI + 1e-3));
  EXPECT_NEAR(w.norm(), M_PI - 1e-3, 1e-9);
  EXPECT_NEAR(w.normalized().dot(axis), -1.0, 1e-9);
}

TEST(So3Log, SignOfQuaternionDoesNotMatter) {
  const Quat q = about(Vec3(0, 1, 1), 2.0);
  Quat neg = q;
  neg.coeffs() = -q.coeffs();
  EXPECT_LT((so3_log(q) - so3_log(neg)).norm(), 1e-14);
}

TEST(So3Log, NormalizesItsInput) {
  Quat q = about(Vec3(1, 0, 0), 0.5);
  q.coeffs() *= 3.0;
  EXPECT_NEAR(so3_log(q).x(), 0.5, 1e-14);
}

TEST(Twist, RemovingHeadingIgnoresAWorldYaw) {
  const Vec3 up = Vec3::UnitY();
  const Quat tilt = about(Vec3(1, 0, 0.3), 0.4) * about(up, 0.7);
  for (double yaw : {0.0, 0.5, -2.0, 3.1}) {
    const Quat turned = about(up, yaw) * tilt;
    EXPECT_LT((remove_twist(turned, up).coeffs() - remove_twist(tilt, up).coeffs()).norm(), 1e-12) << yaw;
  }
}

TEST(Twist, DegenerateHalfTurnGivesIdentityTwist) {
  const Quat q = about(Vec3::UnitX(), M_PI);  // no component about Y at all
  EXPECT_TRUE(twist_about(q, Vec3::UnitY()).isApprox(Quat::Identity()));
}
