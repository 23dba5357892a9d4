// Stage 1: EWA projection of each Gaussian, its opacity-aware radius and its view-dependent colour.
#include <Eigen/Dense>
#include <atomic>
#include <cmath>

#include "sh.hpp"
#include "stages.hpp"

namespace drape::splat {

Projected project(const GaussianCloud& g, const PinholeCamera& cam, bool antialiased, int threads) {
  const std::size_t n = g.size();
  Projected p;
  for (auto* v : {&p.x, &p.y, &p.depth, &p.conic_a, &p.conic_b, &p.conic_c, &p.opacity}) v->assign(n, 0.0f);
  p.rgb.assign(3 * n, 0.0f);
  p.radius.assign(n, 0);
  const Eigen::Matrix3f W = cam.world_to_camera.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f T = cam.world_to_camera.topRightCorner<3, 1>().cast<float>();
  const Eigen::Vector3f centre = -(W.transpose() * T);
  const float fx = float(cam.fx), fy = float(cam.fy), cx = float(cam.cx), cy = float(cam.cy);
  // Gaussians far outside the view would get absurd Jacobians; as 3DGS, the projection clamps
  // the direction to 30 % of the image beyond its edges.
  const float lim_x0 = -(cx + 0.3f * cam.width) / fx, lim_x1 = (cam.width - cx + 0.3f * cam.width) / fx;
  const float lim_y0 = -(cy + 0.3f * cam.height) / fy, lim_y1 = (cam.height - cy + 0.3f * cam.height) / fy;
  const int coeffs = g.coefficients();
  constexpr std::size_t kChunk = 4096;
  std::atomic<std::size_t> visible{0};
  parallel_for((n + kChunk - 1) / kChunk, threads, [&](std::size_t chunk) {
    std::size_t seen = 0;
    for (std::size_t i = chunk * kChunk; i < std::min(n, (chunk + 1) * kChunk); ++i) {
      const Eigen::Vector3f mean = Eigen::Map<const Eigen::Vector3f>(&g.means[3 * i]);
      const Eigen::Vector3f t = W * mean + T;
      if (!(t.z() >= float(cam.near))) continue;
      const Eigen::Quaternionf q(g.rotations[4 * i], g.rotations[4 * i + 1], g.rotations[4 * i + 2],
                                 g.rotations[4 * i + 3]);
      const Eigen::Matrix3f M = q.normalized().toRotationMatrix() *
                                Eigen::Map<const Eigen::Vector3f>(&g.scales[3 * i]).asDiagonal();
      const float u = std::clamp(t.x() / t.z(), lim_x0, lim_x1) * t.z();
      const float v = std::clamp(t.y() / t.z(), lim_y0, lim_y1) * t.z();
      Eigen::Matrix<float, 2, 3> J;
      J << fx / t.z(), 0, -fx * u / (t.z() * t.z()), 0, fy / t.z(), -fy * v / (t.z() * t.z());
      const Eigen::Matrix<float, 2, 3> JWM = J * W * M;
      Eigen::Matrix2f cov = JWM * JWM.transpose();
      const float det_raw = cov.determinant();
      cov.diagonal().array() += kDilation;
      const float det = cov.determinant();
      if (!(det > 0)) continue;
      float opacity = g.opacities[i];
      if (antialiased) opacity *= std::sqrt(std::max(0.0f, det_raw / det));
      if (opacity < kMinAlpha) continue;
      // Where opacity * exp(-r^2 / (2 lambda_max)) falls to 1/255.
      const float mid = 0.5f * (cov(0, 0) + cov(1, 1));
      const float lambda = mid + std::sqrt(std::max(0.1f, mid * mid - det));
      const float extent = std::sqrt(2.0f * std::log(opacity / kMinAlpha) * lambda);
      const float px = fx * t.x() / t.z() + cx, py = fy * t.y() / t.z() + cy;
      // Bounded by the image's diagonal: a camera inside a Gaussian covers the image, no more.
      const float limit = std::hypot(float(cam.width), float(cam.height));
      const int radius = int(std::ceil(std::min(extent, limit)));
      if (radius <= 0 || px + radius < 0 || px - radius > cam.width || py + radius < 0 || py - radius > cam.height)
        continue;
      p.x[i] = px;
      p.y[i] = py;
      p.depth[i] = t.z();
      p.conic_a[i] = cov(1, 1) / det;
      p.conic_b[i] = -cov(0, 1) / det;
      p.conic_c[i] = cov(0, 0) / det;
      p.opacity[i] = opacity;
      p.radius[i] = radius;
      const Eigen::Vector3f rgb = sh_colour(g.sh_degree, &g.sh[std::size_t(coeffs) * 3 * i], (mean - centre).normalized());
      for (int c = 0; c < 3; ++c) p.rgb[3 * i + c] = std::max(0.0f, rgb[c] + 0.5f);
      ++seen;
    }
    visible += seen;
  });
  p.visible = visible;
  return p;
}

}  // namespace drape::splat
