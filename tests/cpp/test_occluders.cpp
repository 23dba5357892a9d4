#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "drape/error.hpp"
#include "drape/scene/occluders.hpp"

using namespace drape;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Mesh {
  std::vector<float> vertices;
  std::vector<std::uint32_t> triangles;
  MeshView view() const { return {vertices, triangles}; }
};

// A square of side 2 * half in the plane z = z0 (world), centred on (cx, cy).
Mesh square(float cx, float cy, float z0, float half) {
  return {{cx - half, cy - half, z0, cx + half, cy - half, z0, cx + half, cy + half, z0, cx - half, cy + half, z0},
          {0, 1, 2, 0, 2, 3}};
}

PinholeCamera camera(const Eigen::Matrix4d& world_to_camera = Eigen::Matrix4d::Identity()) {
  PinholeCamera c;
  c.fx = 60;
  c.fy = 50;
  c.cx = 33;
  c.cy = 29;
  c.width = 64;
  c.height = 56;
  c.world_to_camera = world_to_camera;
  return c;
}

}  // namespace

// A tilted plane seen by a turned, moved camera: each pixel's depth is the camera-space z where
// its ray meets the plane, written out in double precision.
TEST(Occluders, DepthOfAPlaneIsItsCameraSpaceZ) {
  const Eigen::Vector3d normal = Eigen::Vector3d(0.2, -0.3, 1).normalized();
  const double offset = 4.0;  // plane: normal . x = offset
  // Two huge triangles spanning the plane.
  const Eigen::Vector3d u = normal.unitOrthogonal(), v = normal.cross(u);
  Mesh plane;
  for (auto [a, b] : {std::pair{-50., -50.}, {50., -50.}, {50., 50.}, {-50., 50.}}) {
    const Eigen::Vector3d p = offset * normal + a * u + b * v;
    plane.vertices.insert(plane.vertices.end(), {float(p.x()), float(p.y()), float(p.z())});
  }
  plane.triangles = {0, 1, 2, 0, 2, 3};
  Eigen::Affine3d pose = Eigen::Translation3d(0.3, -0.2, 0.5) * Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 2, 0.5).normalized());
  const PinholeCamera c = camera(pose.matrix());
  const OccluderScene scene({plane.view()});
  EXPECT_EQ(scene.triangles(), 2u);
  const std::vector<float> depth = scene.depth(c, kInf, 2);
  const Eigen::Matrix3d to_world = c.world_to_camera.topLeftCorner<3, 3>().transpose();
  const Eigen::Vector3d origin = -to_world * c.world_to_camera.topRightCorner<3, 1>();
  for (int row = 0; row < c.height; row += 5)
    for (int col = 0; col < c.width; col += 7) {
      const Eigen::Vector3d d = to_world * Eigen::Vector3d((col + 0.5 - c.cx) / c.fx, (row + 0.5 - c.cy) / c.fy, 1);
      const double t = (offset - normal.dot(origin)) / normal.dot(d);  // camera z, since d's camera z is 1
      EXPECT_NEAR(depth[std::size_t(row) * c.width + col], t, 1e-4 * t) << row << ", " << col;
    }
}

TEST(Occluders, MissesAreInfiniteAndTheNearestSurfaceWins) {
  // Square A (z = 5) covers the middle; square B (z = 3) a corner of it.
  const Mesh a = square(0, 0, 5, 1), b = square(0.5f, 0.5f, 3, 0.4f);
  const PinholeCamera c = camera();
  const std::vector<float> depth = OccluderScene({a.view(), b.view()}).depth(c, kInf);
  const auto at = [&](double x, double y, double z) {  // the pixel a world point projects into
    return depth[std::size_t(c.fy * y / z + c.cy) * c.width + std::size_t(c.fx * x / z + c.cx)];
  };
  EXPECT_FLOAT_EQ(at(-0.5, -0.5, 5), 5.0f);
  EXPECT_NEAR(at(0.5, 0.5, 3), 3.0f, 1e-5);
  EXPECT_TRUE(std::isinf(depth[0]));  // the top-left corner sees nothing
}

TEST(Occluders, NearAndFarClipLikeBlendersClipping) {
  const Mesh front = square(0, 0, 0.5f, 5), back = square(0, 0, 6, 50);
  const OccluderScene scene({front.view(), back.view()});
  PinholeCamera c = camera();
  const std::size_t centre = std::size_t(c.cy) * c.width + std::size_t(c.cx);
  EXPECT_NEAR(scene.depth(c, kInf)[centre], 0.5f, 1e-6);
  c.near = 1.0;  // the front square lies nearer than the clip start: rays pass it
  EXPECT_NEAR(scene.depth(c, kInf)[centre], 6.0f, 1e-5);
  EXPECT_TRUE(std::isinf(scene.depth(c, 5.0)[centre]));  // and the back one beyond the clip end
  EXPECT_THROW(scene.depth(c, 0.5), Error);              // far before near
}

TEST(Occluders, NoMeshesSeeNothing) {
  const OccluderScene scene({});
  for (float d : scene.depth(camera(), kInf)) EXPECT_TRUE(std::isinf(d));
  const Mesh empty;
  EXPECT_EQ(OccluderScene({empty.view()}).triangles(), 0u);
}

TEST(Occluders, BadMeshesAndCamerasAreNamed) {
  Mesh bad = square(0, 0, 5, 1);
  bad.triangles[4] = 9;
  const Mesh good = square(0, 0, 5, 1);
  try {
    OccluderScene({good.view(), bad.view()});
    FAIL() << "an index out of range was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("occluder mesh 1"), std::string::npos) << e.what();
  }
  Mesh nan = square(0, 0, 5, 1);
  nan.vertices[2] = std::nanf("");
  EXPECT_THROW(OccluderScene({nan.view()}), Error);
  Mesh ragged = square(0, 0, 5, 1);
  ragged.vertices.pop_back();
  EXPECT_THROW(OccluderScene({ragged.view()}), Error);
  PinholeCamera c = camera();
  c.width = 0;
  EXPECT_THROW(OccluderScene({good.view()}).depth(c, kInf), Error);
  c = camera();
  c.world_to_camera(0, 0) = 2;  // not rigid
  EXPECT_THROW(OccluderScene({good.view()}).depth(c, kInf), Error);
}

// The depth feeds the renderer: a Gaussian behind a square is hidden where the square is, one
// in front of it is not.
TEST(Occluders, HideGaussiansBehindThemInARender) {
  const Mesh wall = square(0, 0, 4, 0.5f);
  const PinholeCamera c = camera();
  RenderOptions options;
  options.occluder_depth = OccluderScene({wall.view()}).depth(c, kInf);
  for (const float z : {6.0f, 2.0f}) {
    GaussianCloud g;
    g.means = {0, 0, z};
    g.rotations = {1, 0, 0, 0};
    g.scales = {0.05f * z, 0.05f * z, 0.05f * z};
    g.opacities = {0.9f};
    g.sh = {1, 1, 1};
    const RenderImage image = render_gaussians(g, c, options);
    const float centre = image.alpha[std::size_t(c.cy) * c.width + std::size_t(c.cx)];
    if (z > 4)
      EXPECT_EQ(centre, 0.0f);
    else
      EXPECT_GT(centre, 0.8f);
  }
}
