#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "drape/common/isa.hpp"
#include "isa_paths.hpp"
#include "drape/error.hpp"
#include "drape/render/splat.hpp"
#include "render/blend_span.hpp"
#include "render/stages.hpp"

using namespace drape;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The oracle: every Gaussian against every pixel, in double precision, sorted by depth; the
// method's formulas written out again without tiles, radii or SIMD.
RenderImage reference(const GaussianCloud& g, const PinholeCamera& c, const RenderOptions& o) {
  struct Splat {
    double x, y, z, a, b, cc, opacity;
    Eigen::Vector3d rgb;
    std::size_t index;
  };
  std::vector<Splat> splats;
  const Eigen::Matrix3d W = c.world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d T = c.world_to_camera.topRightCorner<3, 1>();
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d mean(g.means[3 * i], g.means[3 * i + 1], g.means[3 * i + 2]);
    const Eigen::Vector3d t = W * mean + T;
    if (t.z() < c.near) continue;
    const Eigen::Quaterniond q(g.rotations[4 * i], g.rotations[4 * i + 1], g.rotations[4 * i + 2], g.rotations[4 * i + 3]);
    const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
    const Eigen::Vector3d s(g.scales[3 * i], g.scales[3 * i + 1], g.scales[3 * i + 2]);
    const Eigen::Matrix3d cov3 = R * s.cwiseAbs2().asDiagonal() * R.transpose();
    const double u = std::clamp(t.x() / t.z(), -(c.cx + 0.3 * c.width) / c.fx, (1.3 * c.width - c.cx) / c.fx) * t.z();
    const double v = std::clamp(t.y() / t.z(), -(c.cy + 0.3 * c.height) / c.fy, (1.3 * c.height - c.cy) / c.fy) * t.z();
    Eigen::Matrix<double, 2, 3> J;
    J << c.fx / t.z(), 0, -c.fx * u / (t.z() * t.z()), 0, c.fy / t.z(), -c.fy * v / (t.z() * t.z());
    Eigen::Matrix2d cov = J * W * cov3 * W.transpose() * J.transpose();
    const double raw = cov.determinant();
    cov.diagonal().array() += 0.3;
    double opacity = g.opacities[i] * (o.antialiased ? std::sqrt(std::max(0.0, raw / cov.determinant())) : 1.0);
    if (opacity < 1.0 / 255) continue;
    const Eigen::Matrix2d conic = cov.inverse();
    // Colour: degree 0 and 1 written out; higher degrees only in the random scene's cross-check.
    const Eigen::Vector3d d = (mean + W.transpose() * T).normalized();
    const int k = (g.sh_degree + 1) * (g.sh_degree + 1);
    const auto coeff = [&](int j) {
      return Eigen::Vector3d(g.sh[(i * k + j) * 3], g.sh[(i * k + j) * 3 + 1], g.sh[(i * k + j) * 3 + 2]);
    };
    Eigen::Vector3d rgb = 0.28209479177387814 * coeff(0);
    if (g.sh_degree >= 1)
      rgb += 0.4886025119029199 * (-d.y() * coeff(1) + d.z() * coeff(2) - d.x() * coeff(3));
    rgb = (rgb.array() + 0.5).max(0.0);
    splats.push_back({c.fx * t.x() / t.z() + c.cx, c.fy * t.y() / t.z() + c.cy, t.z(), conic(0, 0), conic(0, 1),
                      conic(1, 1), opacity, rgb, i});
  }
  std::stable_sort(splats.begin(), splats.end(), [](const Splat& a, const Splat& b) { return a.z < b.z; });
  RenderImage out;
  out.width = c.width;
  out.height = c.height;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      double Tr = 1, depth = 0, median = kInf;
      Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
      const double occ = o.occluder_depth.empty() ? kInf : o.occluder_depth[std::size_t(y) * c.width + x];
      for (const Splat& s : splats) {
        const double dx = x + 0.5 - s.x, dy = y + 0.5 - s.y;
        const double power = -0.5 * (s.a * dx * dx + s.cc * dy * dy) - s.b * dx * dy;
        const double alpha = std::min(0.99, s.opacity * std::exp(power));
        if (power > 0 || alpha < 1.0 / 255 || s.z > occ) continue;
        const double next = Tr * (1 - alpha);
        if (next < 1e-4) break;
        rgb += alpha * Tr * s.rgb;
        depth += alpha * Tr * s.z;
        if (Tr > 0.5 && next <= 0.5) median = s.z;
        Tr = next;
      }
      rgb += Tr * o.background.cast<double>();
      for (int ch = 0; ch < 3; ++ch) out.rgb.push_back(float(rgb[ch]));
      out.alpha.push_back(float(1 - Tr));
      out.depth.push_back(Tr < 1 ? float(depth / (1 - Tr)) : 0.0f);
      out.median_depth.push_back(float(median));
    }
  return out;
}

PinholeCamera camera(int w = 64, int h = 48) {
  PinholeCamera c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = 60;
  c.cx = w / 2.0;
  c.cy = h / 2.0;
  Eigen::Affine3d pose = Eigen::Translation3d(0.1, -0.2, 4.0) * Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 2, 0.5).normalized());
  c.world_to_camera = pose.matrix();
  return c;
}

GaussianCloud random_scene(int n, int degree, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  std::uniform_real_distribution<float> unit(0, 1);
  GaussianCloud g;
  g.sh_degree = degree;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) g.means.push_back(0.8f * normal(rng));
    for (int k = 0; k < 4; ++k) g.rotations.push_back(normal(rng));  // not unit: normalized inside
    for (int k = 0; k < 3; ++k) g.scales.push_back(0.02f + 0.15f * unit(rng));
    g.opacities.push_back(unit(rng));
    for (int k = 0; k < 3 * g.coefficients(); ++k) g.sh.push_back((k < 3 ? 1.0f : 0.3f) * normal(rng));
  }
  return g;
}

void expect_images_near(const RenderImage& a, const RenderImage& b, float tol) {
  ASSERT_EQ(a.rgb.size(), b.rgb.size());
  float worst = 0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) worst = std::max(worst, std::abs(a.rgb[i] - b.rgb[i]));
  for (std::size_t i = 0; i < a.alpha.size(); ++i) {
    worst = std::max(worst, std::abs(a.alpha[i] - b.alpha[i]));
    worst = std::max(worst, std::abs(a.depth[i] - b.depth[i]) / std::max(1.0f, b.depth[i]));
  }
  EXPECT_LT(worst, tol);
}

}  // namespace

TEST(Splat, MatchesTheEveryPixelReferenceOnRandomScenes) {
  for (int degree : {0, 1}) {
    for (bool aa : {false, true}) {
      const GaussianCloud g = random_scene(300, degree, 11 + degree);
      RenderOptions o;
      o.antialiased = aa;
      o.background = {0.1f, 0.2f, 0.3f};
      const PinholeCamera c = camera(70, 45);  // edge tiles only partly inside the image
      const RenderImage tiled = render_gaussians(g, c, o), ref = reference(g, c, o);
      expect_images_near(tiled, ref, 1e-4f);
      EXPECT_GT(tiled.visible, 200u);
      int median_same = 0, median_total = 0;
      for (std::size_t i = 0; i < ref.median_depth.size(); ++i) {
        median_total += 1;
        median_same += ref.median_depth[i] == tiled.median_depth[i] ||
                       std::abs(ref.median_depth[i] - tiled.median_depth[i]) < 1e-4f;
      }
      // A pixel whose transmittance lands within float rounding of 0.5 may pick the neighbour.
      EXPECT_GT(median_same, median_total - 3);
    }
  }
}

// Every blending path this CPU can run (forced as DRAPE_ISA would) against the every-pixel
// reference and against each other, with occluders and with the backward pass's trace.
TEST(Splat, EveryInstructionSetPathMatchesTheReferenceAndTheOthers) {
  const GaussianCloud g = random_scene(300, 1, 23);
  const PinholeCamera c = camera(70, 45);
  RenderOptions o;
  o.background = {0.1f, 0.2f, 0.3f};
  RenderOptions occluded = o;
  occluded.occluder_depth.assign(std::size_t(c.width) * c.height, std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < occluded.occluder_depth.size(); i += 3) occluded.occluder_depth[i] = 4.0f;
  const RenderImage ref = reference(g, c, o), ref_occluded = reference(g, c, occluded);
  std::vector<RenderImage> images;
  test::for_each_isa([&](Isa isa) {
    EXPECT_EQ(std::string(blend_path()), isa_name(std::min(isa, Isa::kAvx512)));  // AMX blends with AVX-512
    EXPECT_EQ(std::string(project_path()), isa_name(std::min(isa, Isa::kAvx512)));
    images.push_back(render_gaussians(g, c, o));
    expect_images_near(images.back(), ref, 1e-4f);
    expect_images_near(render_gaussians(g, c, occluded), ref_occluded, 1e-4f);
    if (images.size() > 1) expect_images_near(images.back(), images.front(), 1e-5f);
  });
  EXPECT_THROW(isa_from_name("sse9"), Error);
  if (cpu_isa() < Isa::kAmx) EXPECT_THROW(force_isa(Isa::kAmx), Error);
}

// The blending's row spans on long thin Gaussians (ill-conditioned for them), many at the edge
// of counting: a pixel a span leaves out never holds a fragment that counts, by the blend's own
// float arithmetic; and the spans do leave out most pixels of a needle's tiles.
TEST(Splat, TheRowSpansNeverLeaveOutAFragmentThatCounts) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> unit(0, 1);
  long pixels = 0, left_out = 0;
  for (int i = 0; i < 20000; ++i) {
    const float length = 20.0f + 1000.0f * unit(rng), width = 0.3f + 0.5f * unit(rng), angle = 6.3f * unit(rng);
    const Eigen::Matrix2f R = Eigen::Rotation2Df(angle).toRotationMatrix();
    const Eigen::Matrix2f cov = R * Eigen::Vector2f(length * length, width * width).asDiagonal() * R.transpose() +
                                splat::kDilation * Eigen::Matrix2f::Identity();
    const Eigen::Matrix2f conic = cov.inverse();
    splat::Packed q{};
    q.x = 1000 * unit(rng), q.y = 1000 * unit(rng);
    q.conic_a = conic(0, 0), q.conic_b = conic(0, 1), q.conic_c = conic(1, 1);
    q.opacity = i % 2 ? splat::kMinAlpha * (1.0f + 0.2f * unit(rng)) : unit(rng);
    splat::set_span_terms(q, splat::reach_of(q.opacity));
    for (int t = 0; t < 40; ++t) {  // tiles around the needle's reach
      const int x0 = int(std::floor(q.x + (2 * unit(rng) - 1) * length));
      const float y0 = std::floor(q.y + (2 * unit(rng) - 1) * length);
      for (int row = 0; row < splat::kTile; ++row) {
        const float dy = y0 + row + 0.5f - q.y;
        const splat::PixelSpan span = splat::pixel_span(q, dy, x0);
        ASSERT_GE(span.first, 0);
        ASSERT_LE(span.last, splat::kTile - 1);
        for (int k = 0; k < splat::kTile; ++k) {
          const float dx = float(x0 + k) + 0.5f - q.x;
          const float power = -0.5f * (q.conic_a * dx * dx + q.conic_c * dy * dy) - q.conic_b * dx * dy;
          const bool counts = q.opacity * std::exp(std::min(power, 0.0f)) >= splat::kMinAlpha;
          const bool in = k >= span.first && k <= span.last;
          ASSERT_TRUE(in || !counts) << "needle " << i << " tile " << t << " row " << row << " pixel " << k;
          pixels += 1;
          left_out += !in;
        }
      }
    }
  }
  EXPECT_GT(left_out, pixels * 9 / 10);
}

// A Gaussian so large that its projected covariance's determinant overflows float is culled
// (its conic would be 0 and its row spans NaN), on every path; the image stays finite.
TEST(Splat, AGaussianWhoseCovarianceOverflowsIsCulled) {
  const PinholeCamera c = camera(40, 30);
  GaussianCloud g;
  g.means = {0, 0, 3, 0.2f, 0, 3};
  g.rotations = {1, 0, 0, 0, 1, 0, 0, 0};
  g.scales = {1e9f, 1e9f, 1e9f, 0.1f, 0.1f, 0.1f};  // covariance entries finite, their products not
  g.opacities = {0.9f, 0.8f};
  g.sh.assign(6, 0.5f);
  test::for_each_isa([&](Isa) {
    const RenderImage img = render_gaussians(g, c);
    EXPECT_EQ(img.visible, 1u);
    for (float v : img.rgb) ASSERT_TRUE(std::isfinite(v));
    EXPECT_GT(*std::max_element(img.alpha.begin(), img.alpha.end()), 0.5f);  // the small one renders
  });
}

TEST(Splat, OneIsotropicGaussianHasTheAnalyticFootprint) {
  PinholeCamera c = camera(65, 65);
  c.world_to_camera = Eigen::Matrix4d::Identity();
  c.cx = c.cy = 32.5;  // the centre of pixel (32, 32)
  GaussianCloud g;
  g.means = {0, 0, 2};
  g.rotations = {1, 0, 0, 0};
  g.scales = {0.1f, 0.1f, 0.1f};
  g.opacities = {0.8f};
  const float half = 0.5f / 0.28209479177387814f;
  g.sh = {half, -half, -half};  // red 0.5 + 0.5, green and blue 0.5 - 0.5
  const RenderImage img = render_gaussians(g, c);
  const double sigma2 = std::pow(60 * 0.1 / 2, 2) + 0.3;  // pixels^2, with the dilation
  for (int dx : {0, 1, 3, 6}) {
    const std::size_t at = 32 * 65 + 32 + dx;
    EXPECT_NEAR(img.alpha[at], 0.8 * std::exp(-0.5 * dx * dx / sigma2), 1e-5) << dx;
    EXPECT_NEAR(img.rgb[3 * at], img.alpha[at], 1e-5);
    EXPECT_NEAR(img.rgb[3 * at + 1], 0.0, 1e-6);
    EXPECT_NEAR(img.depth[at], 2.0, 1e-5);
  }
  EXPECT_EQ(img.median_depth[32 * 65 + 32], 2.0f);  // 0.8 opaque: transmittance passes 0.5 here
  EXPECT_EQ(img.alpha[0], 0.0f);
  EXPECT_TRUE(std::isinf(img.median_depth[0]));
}

TEST(Splat, TheNearerGaussianCoversTheFarther) {
  PinholeCamera c = camera(32, 32);
  c.world_to_camera = Eigen::Matrix4d::Identity();
  GaussianCloud g;
  g.means = {0, 0, 2, 0, 0, 3};
  g.rotations = {1, 0, 0, 0, 1, 0, 0, 0};
  g.scales = {0.2f, 0.2f, 0.2f, 0.2f, 0.2f, 0.2f};
  g.opacities = {0.4f, 0.9f};
  const float red = 0.5f / 0.28209479177387814f;
  g.sh = {red, -red, -red, -red, -red, red};  // the first red, the second blue
  const std::size_t centre = 16 * 32 + 16;
  const RenderImage img = render_gaussians(g, c);
  const float a1 = img.alpha[centre];
  ASSERT_GT(a1, 0.4f);
  // alpha1 red, then what is left of the light, times the second's alpha, blue.
  const float alpha1 = 0.4f * std::exp(-0.5f * 2 * 0.25f / (std::pow(60 * 0.2f / 2, 2) + 0.3f));
  EXPECT_NEAR(img.rgb[3 * centre], alpha1, 1e-4);
  EXPECT_NEAR(img.rgb[3 * centre + 2], a1 - alpha1, 1e-4);
  EXPECT_EQ(img.median_depth[centre], 3.0f);  // 0.4 alone leaves more than half the light
  std::swap(g.means[2], g.means[5]);
  const RenderImage swapped = render_gaussians(g, c);
  EXPECT_GT(swapped.rgb[3 * centre + 2], 0.85f);
  EXPECT_LT(swapped.rgb[3 * centre], 0.1f);
  EXPECT_EQ(swapped.median_depth[centre], 2.0f);
}

TEST(Splat, AnOccluderHidesWhatLiesBehindIt) {
  const GaussianCloud g = random_scene(200, 1, 5);
  const PinholeCamera c = camera();
  RenderOptions o;
  o.occluder_depth.assign(std::size_t(c.width) * c.height, std::numeric_limits<float>::infinity());
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width / 2; ++x) o.occluder_depth[std::size_t(y) * c.width + x] = 4.0f;  // mid-scene
  const RenderImage img = render_gaussians(g, c, o), ref = reference(g, c, o);
  expect_images_near(img, ref, 1e-4f);
  const RenderImage open = render_gaussians(g, c);
  double hidden_left = 0, hidden_right = 0;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const std::size_t at = std::size_t(y) * c.width + x;
      (x < c.width / 2 ? hidden_left : hidden_right) += open.alpha[at] - img.alpha[at];
      if (x < c.width / 2) EXPECT_TRUE(std::isinf(img.median_depth[at]) || img.median_depth[at] <= 4.0f);
    }
  EXPECT_GT(hidden_left, 1.0);
  EXPECT_EQ(hidden_right, 0.0);
}

TEST(Splat, BadInputsGetNamedErrors) {
  const PinholeCamera c = camera();
  const auto error_of = [&](GaussianCloud g, PinholeCamera cam = camera(), RenderOptions o = {}) -> std::string {
    try {
      render_gaussians(g, cam, o);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  const GaussianCloud good = random_scene(5, 0, 1);
  auto bad = good;
  bad.means[4] = std::nanf("");
  EXPECT_NE(error_of(bad).find("Gaussian 1: its mean is not finite"), std::string::npos);
  bad = good;
  bad.scales[6] = 0;
  EXPECT_NE(error_of(bad).find("Gaussian 2: its scales"), std::string::npos);
  bad = good;
  bad.scales[6] = -1;
  EXPECT_NE(error_of(bad).find("Gaussian 2: its scales"), std::string::npos);
  bad = good;
  std::fill_n(bad.rotations.begin() + 12, 4, 0.0f);
  EXPECT_NE(error_of(bad).find("Gaussian 3: its rotation quaternion is zero"), std::string::npos);
  bad = good;
  bad.rotations[0] = std::numeric_limits<float>::infinity();
  EXPECT_NE(error_of(bad).find("Gaussian 0: its rotation is not finite"), std::string::npos);
  bad = good;
  bad.opacities[4] = 1.5f;
  EXPECT_NE(error_of(bad).find("Gaussian 4: its opacity"), std::string::npos);
  bad = good;
  bad.sh.pop_back();
  EXPECT_NE(error_of(bad).find("disagree on the count"), std::string::npos);
  PinholeCamera cam = c;
  cam.width = 0;
  EXPECT_NE(error_of(good, cam).find("image size"), std::string::npos);
  cam = c;
  cam.world_to_camera(0, 0) = 2;
  EXPECT_NE(error_of(good, cam).find("rigid transform"), std::string::npos);
  RenderOptions o;
  o.occluder_depth = {1.0f};
  EXPECT_NE(error_of(good, c, o).find("occluder depth must have"), std::string::npos);
  o = {};
  o.memory_limit = 1000;
  EXPECT_NE(error_of(good, c, o).find("more than the limit"), std::string::npos);
}

// The image's channels come from reused blocks that are not cleared: every pixel must still be
// written, empty tiles, edge tiles and pixels that stop early included.
TEST(Splat, EveryPixelIsWrittenInReusedBuffers) {
  const PinholeCamera c = camera(1021, 515);  // edge tiles on both sides; channels above the pool's threshold
  const GaussianCloud g = random_scene(300, 1, 11);
  RenderOptions o;
  o.background = {0.25f, 0.5f, 0.75f};
  const RenderImage first = render_gaussians(g, c, o);
  for (int round = 0; round < 2; ++round) {
    std::vector<const float*> poisoned;
    {  // blocks of the channels' sizes, filled with NaN and handed back for the next render
      std::vector<PooledVector<float>> poison;
      for (std::size_t size : {first.rgb.size(), first.alpha.size(), first.alpha.size(), first.alpha.size()}) {
        poison.emplace_back(size, std::nanf(""));
        poisoned.push_back(poison.back().data());
      }
    }
    const RenderImage again = render_gaussians(g, c, o);
    for (const float* channel : {again.rgb.data(), again.alpha.data(), again.depth.data(), again.median_depth.data()})
      ASSERT_NE(std::find(poisoned.begin(), poisoned.end(), channel), poisoned.end()) << "not a reused block";
    ASSERT_EQ(again.rgb.size(), first.rgb.size());
    for (std::size_t i = 0; i < again.rgb.size(); ++i) ASSERT_EQ(again.rgb[i], first.rgb[i]) << i;
    for (std::size_t i = 0; i < again.alpha.size(); ++i) {
      ASSERT_EQ(again.alpha[i], first.alpha[i]) << i;
      ASSERT_EQ(again.depth[i], first.depth[i]) << i;
      ASSERT_EQ(again.median_depth[i], first.median_depth[i]) << i;
    }
  }
}

TEST(Splat, DegenerateScenesGiveDefinedImages) {
  PinholeCamera c = camera(40, 30);
  c.world_to_camera = Eigen::Matrix4d::Identity();
  RenderOptions o;
  o.background = {0.25f, 0.5f, 0.75f};
  // Empty (z 0 here), behind the camera, straddling the near plane: the background.
  for (float z : {0.0f, -2.0f, 0.005f}) {
    GaussianCloud g;
    if (z != 0) {
      g.means = {0, 0, z};
      g.rotations = {1, 0, 0, 0};
      g.scales = {0.5f, 0.5f, 0.5f};
      g.opacities = {1.0f};
      g.sh = {1, 1, 1};
    }
    const RenderImage img = render_gaussians(g, c, o);
    EXPECT_EQ(img.visible, 0u);
    EXPECT_EQ(*std::max_element(img.alpha.begin(), img.alpha.end()), 0.0f);
    EXPECT_EQ(img.rgb[1], 0.5f);
  }
  EXPECT_EQ(render_gaussians(GaussianCloud{}, c, o).intersections, 0u);
  // The camera inside a large Gaussian: it covers the whole image, and nothing is non-finite.
  GaussianCloud inside;
  inside.means = {0, 0, 0.2f};
  inside.rotations = {0.3f, 0.1f, 0.2f, 0.9f};
  inside.scales = {3, 2, 4};
  inside.opacities = {0.7f};
  inside.sh = {0, 0, 0};
  const RenderImage img = render_gaussians(inside, c, o);
  for (float a : img.alpha) ASSERT_TRUE(a > 0.5f && a <= 0.7f + 1e-6f);
  for (float v : img.rgb) ASSERT_TRUE(std::isfinite(v));
}

namespace {

// L = sum of fixed random weights times each output channel.
struct Loss {
  std::vector<float> w_rgb, w_alpha, w_depth;
  explicit Loss(const PinholeCamera& c, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1, 1);
    const std::size_t n = std::size_t(c.width) * c.height;
    for (std::size_t i = 0; i < 3 * n; ++i) w_rgb.push_back(u(rng));
    for (std::size_t i = 0; i < n; ++i) w_alpha.push_back(u(rng));
    for (std::size_t i = 0; i < n; ++i) w_depth.push_back(0.3f * u(rng));
  }
  double operator()(const RenderImage& img) const {
    double l = 0;
    for (std::size_t i = 0; i < img.rgb.size(); ++i) l += double(w_rgb[i]) * img.rgb[i];
    for (std::size_t i = 0; i < img.alpha.size(); ++i)
      l += double(w_alpha[i]) * img.alpha[i] + double(w_depth[i]) * img.depth[i];
    return l;
  }
};

}  // namespace

TEST(SplatBackward, MatchesFiniteDifferences) {
  // The forward pass is discontinuous where a fragment's alpha crosses 1/255 (it is skipped
  // below), and where depth order swaps. So the scene keeps every 1/255 contour outside a
  // small image (wide Gaussians near the axis), depths apart, and opacities low enough that no
  // pixel stops early: there, the render is smooth and finite differences are exact.
  for (bool aa : {false, true}) {
    GaussianCloud g = random_scene(6, 2, 3);
    for (std::size_t i = 0; i < g.size(); ++i) {
      g.means[3 * i] *= 0.15f;
      g.means[3 * i + 1] *= 0.15f;
      g.means[3 * i + 2] = 0.5f * float(i) - 1.0f;
      g.opacities[i] = 0.1f + 0.5f * g.opacities[i];
      for (int k = 0; k < 3; ++k) g.scales[3 * i + k] = 0.6f + 2 * g.scales[3 * i + k];
    }
    PinholeCamera c = camera(24, 20);
    c.world_to_camera = Eigen::Matrix4d::Identity();
    c.world_to_camera(2, 3) = 4;
    RenderOptions o;
    o.antialiased = aa;
    o.background = {0.2f, 0.1f, 0.4f};
    const Loss loss(c, 9);
    const GaussianGradients grad = render_gaussians_backward(g, c, o, loss.w_rgb, loss.w_alpha, loss.w_depth);
    EXPECT_GT(grad.memory_bytes, 0u);
    int checked = 0, bad = 0;
    const auto check = [&](std::vector<float>& param, std::span<const float> analytic, const char* name, float eps) {
      for (std::size_t k = 0; k < param.size(); ++k) {
        const float keep = param[k];
        param[k] = keep + eps;
        const double up = loss(render_gaussians(g, c, o));
        param[k] = keep - eps;
        const double down = loss(render_gaussians(g, c, o));
        param[k] = keep;
        const double fd = (up - down) / (2 * eps);
        ++checked;
        if (std::abs(fd - analytic[k]) > 0.03 * std::max(std::abs(fd), 1.0)) {
          ++bad;
          ADD_FAILURE() << name << "[" << k << "]: finite difference " << fd << ", backward " << analytic[k];
        }
      }
    };
    check(g.means, grad.means, "means", 1e-3f);
    check(g.rotations, grad.rotations, "rotations", 1e-3f);
    check(g.scales, grad.scales, "scales", 1e-4f);
    check(g.opacities, grad.opacities, "opacities", 1e-3f);
    check(g.sh, grad.sh, "sh", 1e-3f);
    EXPECT_EQ(bad, 0) << "of " << checked;
  }
}

TEST(SplatBackward, ZeroImageGradientsGiveZeroAndBadOnesAreRefused) {
  const GaussianCloud g = random_scene(10, 0, 2);
  const PinholeCamera c = camera();
  const GaussianGradients none = render_gaussians_backward(g, c, {}, {}, {}, {});
  for (float v : none.means) EXPECT_EQ(v, 0.0f);
  EXPECT_THROW(render_gaussians_backward(g, c, {}, std::vector<float>(5), {}, {}), Error);
  std::vector<float> nan(std::size_t(c.width) * c.height, 0.0f);
  nan[7] = std::nanf("");
  EXPECT_THROW(render_gaussians_backward(g, c, {}, {}, nan, {}), Error);
}
