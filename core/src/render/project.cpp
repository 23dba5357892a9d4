// Stage 1: each Gaussian's projection (project_one.hpp), its opacity-aware extent and culling.
#include <atomic>
#include <cmath>
#include <string>

#include "drape/error.hpp"
#include "project_one.hpp"
#include "stages.hpp"

namespace drape::splat {
namespace {

void check_gaussian(const GaussianView& g, std::size_t i) {
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(g.means[3 * i + k])) throw Error("Gaussian " + std::to_string(i) + ": its mean is not finite");
    const float s = g.scales[3 * i + k];
    if (!(s > 0) || !std::isfinite(s)) throw Error("Gaussian " + std::to_string(i) + ": its scales must be finite and positive");
  }
  float q2 = 0;
  for (int k = 0; k < 4; ++k) {
    const float q = g.rotations[4 * i + k];
    if (!std::isfinite(q)) throw Error("Gaussian " + std::to_string(i) + ": its rotation is not finite");
    q2 += q * q;
  }
  if (!(q2 > 1e-12f)) throw Error("Gaussian " + std::to_string(i) + ": its rotation quaternion is zero");
  const float o = g.opacities[i];
  if (!(o >= 0 && o <= 1)) throw Error("Gaussian " + std::to_string(i) + ": its opacity must lie in [0, 1]");
  const std::size_t k = std::size_t(g.coefficients()) * 3;
  for (std::size_t j = 0; j < k; ++j)
    if (!std::isfinite(g.sh[k * i + j])) throw Error("Gaussian " + std::to_string(i) + ": its SH coefficients are not finite");
}

}  // namespace

CameraConstants::CameraConstants(const PinholeCamera& c)
    : W(c.world_to_camera.topLeftCorner<3, 3>().cast<float>()),
      T(c.world_to_camera.topRightCorner<3, 1>().cast<float>()),
      centre(-(W.transpose() * T)),
      fx(float(c.fx)), fy(float(c.fy)), cx(float(c.cx)), cy(float(c.cy)), near(float(c.near)),
      lim_x0(-(cx + 0.3f * c.width) / fx), lim_x1((c.width - cx + 0.3f * c.width) / fx),
      lim_y0(-(cy + 0.3f * c.height) / fy), lim_y1((c.height - cy + 0.3f * c.height) / fy),
      width(c.width), height(c.height) {}

// The box around the ellipse opacity * exp(-d^T conic d / 2) >= 1/255: half-widths
// sqrt(2 ln(255 opacity) cov_xx), sqrt(2 ln(255 opacity) cov_yy). {0, 0}: culled.
std::pair<int, int> extent_of(const ProjectedOne<float>& p, int width, int height) {
  if (!p.in_front || p.opacity < kMinAlpha) return {0, 0};
  const float c2 = 2.0f * std::log(p.opacity / kMinAlpha);
  // Bounded by the image's diagonal: a camera inside a Gaussian covers the image, no more.
  const float limit = std::hypot(float(width), float(height));
  const int ex = int(std::ceil(std::min(std::sqrt(c2 * p.cov_a), limit)));
  const int ey = int(std::ceil(std::min(std::sqrt(c2 * p.cov_c), limit)));
  if (ex <= 0 || ey <= 0 || p.x + ex < 0 || p.x - ex > width || p.y + ey < 0 || p.y - ey > height) return {0, 0};
  return {ex, ey};
}

Projected project(const GaussianView& g, const PinholeCamera& camera, bool antialiased, int threads) {
  const std::size_t n = g.size();
  const CameraConstants cam(camera);
  Projected p;
  for (auto* v : {&p.x, &p.y, &p.depth, &p.conic_a, &p.conic_b, &p.conic_c, &p.opacity}) v->assign(n, 0.0f);
  p.rgb.assign(3 * n, 0.0f);
  p.extent_x.assign(n, 0);
  p.extent_y.assign(n, 0);
  const std::size_t coeffs = std::size_t(g.coefficients());
  constexpr std::size_t kChunk = 4096;
  std::atomic<std::size_t> visible{0};
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<std::string> errors(chunks);  // the first bad Gaussian of each chunk
  parallel_for(chunks, threads, [&](std::size_t chunk, int) {
    std::size_t seen = 0;
    for (std::size_t i = chunk * kChunk; i < std::min(n, (chunk + 1) * kChunk); ++i) {
      try {
        check_gaussian(g, i);
      } catch (const Error& e) {
        errors[chunk] = e.what();
        return;
      }
      const ProjectedOne<float> one = project_one(&g.means[3 * i], &g.rotations[4 * i], &g.scales[3 * i],
                                                  g.opacities[i], &g.sh[coeffs * 3 * i], g.sh_degree, cam,
                                                  kDilation, antialiased);
      const auto [ex, ey] = extent_of(one, cam.width, cam.height);
      if (ex == 0) continue;
      p.x[i] = one.x;
      p.y[i] = one.y;
      p.depth[i] = one.depth;
      p.conic_a[i] = one.conic_a;
      p.conic_b[i] = one.conic_b;
      p.conic_c[i] = one.conic_c;
      p.opacity[i] = one.opacity;
      for (int c = 0; c < 3; ++c) p.rgb[3 * i + c] = one.rgb[c];
      p.extent_x[i] = ex;
      p.extent_y[i] = ey;
      ++seen;
    }
    visible += seen;
  });
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
  p.visible = visible;
  return p;
}

}  // namespace drape::splat
