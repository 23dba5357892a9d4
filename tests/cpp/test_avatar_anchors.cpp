#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "drape/avatar/pose_input.hpp"
#include "drape/avatar/skinning.hpp"
#include "drape/avatar/uv_anchors.hpp"
#include "drape/error.hpp"

using namespace drape;

namespace {

using Vec2 = Eigen::Vector2d;

Quat about(const Vec3& axis, double angle) { return Quat(Eigen::AngleAxisd(angle, axis.normalized())); }

Quat random_rotation(std::mt19937& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0, scale);
  return so3_exp(Vec3(n(rng), n(rng), n(rng)));
}

double angle_between(const Quat& a, const Quat& b) { return so3_log(a.conjugate() * b).norm(); }

// Builds a RigMesh vertex by vertex; every vertex gets one joint unless told otherwise.
struct MeshBuilder {
  RigMesh m;
  explicit MeshBuilder(std::string name = "test") { m.name = std::move(name); }
  std::uint32_t vertex(const Vec3& p, const Vec2& uv, std::array<int, 4> joints = {0, 0, 0, 0},
                       std::array<float, 4> weights = {1, 0, 0, 0}) {
    for (int c = 0; c < 3; ++c) m.positions.push_back(float(p[c]));
    m.uvs.push_back(float(uv.x()));
    m.uvs.push_back(float(uv.y()));
    m.joints.insert(m.joints.end(), joints.begin(), joints.end());
    m.weights.insert(m.weights.end(), weights.begin(), weights.end());
    return std::uint32_t(m.vertices() - 1);
  }
  void triangle(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    m.triangles.insert(m.triangles.end(), {a, b, c});
    m.triangle_parts.push_back(0);
  }
};

Vec3 vertex_of(const RigMesh& m, std::uint32_t v) { return Vec3(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]); }
Vec3 point_of(const UvAnchors& a, std::size_t k) { return Vec3(a.points[3 * k], a.points[3 * k + 1], a.points[3 * k + 2]); }
Eigen::Matrix3d frame_of(const UvAnchors& a, std::size_t k) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = a.frames[9 * k + 3 * r + c];
  return m;
}
Vec2 centre_of(const UvAnchors& a, std::size_t k) {
  const int i = a.texels[k] / a.size, j = a.texels[k] % a.size;
  return Vec2((j + 0.5) / a.size, (i + 0.5) / a.size);
}
std::map<int, double> weights_of(const UvAnchors& a, std::size_t k) {
  std::map<int, double> w;
  for (int s = 0; s < 4; ++s)
    if (a.weights[4 * k + s] > 0) w[a.joints[4 * k + s]] += a.weights[4 * k + s];
  return w;
}

// Distance from p to triangle (a, b, c) (Ericson, Real-Time Collision Detection, 5.1.5).
double distance_to_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double den = 1 / (va + vb + vc);
  return (p - (a + ab * (vb * den) + ac * (vc * den))).norm();
}

// A latitude-longitude sphere (v = 0 at the north pole, the seam's vertices doubled), outward
// winding, skinned from joint 0 at the south pole to joint 1 at the north.
RigMesh uv_sphere(bool normals, int rings = 8, int segments = 16, double radius = 0.3, Vec3 centre = Vec3(0, 1, 0)) {
  MeshBuilder b("sphere");
  for (int r = 0; r <= rings; ++r)
    for (int s = 0; s <= segments; ++s) {
      const double theta = M_PI * r / rings, phi = 2 * M_PI * s / segments;
      const Vec3 d(std::sin(theta) * std::sin(phi), std::cos(theta), std::sin(theta) * std::cos(phi));
      const float up = float(0.5 * (d.y() + 1));
      b.vertex(centre + radius * d, Vec2(double(s) / segments, double(r) / rings), {0, 1, 0, 0}, {1 - up, up, 0, 0});
      if (normals)
        for (int c = 0; c < 3; ++c) b.m.normals.push_back(float(d[c]));
    }
  const auto at = [&](int r, int s) { return std::uint32_t(r * (segments + 1) + s); };
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      // At the poles one of the quad's two triangles collapses to a point-edge; leave it out.
      if (r > 0) b.triangle(at(r, s), at(r + 1, s), at(r, s + 1));
      if (r < rings - 1) b.triangle(at(r, s + 1), at(r + 1, s), at(r + 1, s + 1));
    }
  return b.m;
}

// A flat rectangle p(u, v) = o + u A + v B over the whole UV square, two triangles.
struct Quad {
  Vec3 o{0.2, 1.0, 0.3}, A, B;
  RigMesh mesh;
  Quad() {
    const Quat tilt = about(Vec3(1, 2, 0.5), 0.7);
    A = tilt * Vec3(0.6, 0, 0);
    B = tilt * Vec3(0, -0.4, 0);
    MeshBuilder b("quad");
    std::uint32_t v[4];
    for (int k = 0; k < 4; ++k) {
      const Vec2 uv(k % 2, k / 2);
      v[k] = b.vertex(o + uv.x() * A + uv.y() * B, uv, {3, 1, 0, 0}, {0.25f, 0.75f, 0, 0});
    }
    b.triangle(v[0], v[1], v[3]);
    b.triangle(v[0], v[3], v[2]);
    mesh = b.m;
  }
};

void expect_rotation_frame(const UvAnchors& a) {
  for (std::size_t k = 0; k < a.count(); ++k) {
    const Eigen::Matrix3d f = frame_of(a, k);
    ASSERT_LT((f.transpose() * f - Eigen::Matrix3d::Identity()).norm(), 1e-5) << k;
    ASSERT_NEAR(f.determinant(), 1.0, 1e-5) << k;
  }
}

// A chain of three joints (rest rotations random: world-aligned poses do not depend on them).
Rig chain_rig() {
  Rig r;
  r.joint_names = {"root", "mid", "tip"};
  r.parents = {-1, 0, 1};
  std::mt19937 rng(5);
  for (int j = 0; j < 3; ++j) r.rest_rotations.push_back(random_rotation(rng));
  r.rest_positions = {Vec3(0, 1, 0), Vec3(0, 1.5, 0.1), Vec3(0.2, 2, 0.1)};
  return r;
}

Motion rest_motion(const Rig& rig, int frames = 1) {
  Motion m;
  m.skeleton = rig.skeleton();
  m.frames = frames;
  m.frame_time = 1.0 / 30;
  for (int f = 0; f < frames; ++f)
    for (int j = 0; j < rig.joint_count(); ++j) {
      m.rotations.push_back(Quat::Identity());
      m.translations.push_back(m.skeleton.offsets[j]);
    }
  return m;
}

Motion random_motion(const Rig& rig, int frames, unsigned seed) {
  Motion m = rest_motion(rig, frames);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 0.3);
  for (int f = 0; f < frames; ++f)
    for (int j = 0; j < rig.joint_count(); ++j) {
      m.rotations[std::size_t(f) * rig.joint_count() + j] = random_rotation(rng, 0.8);
      if (rig.parents[j] < 0) m.translations[std::size_t(f) * rig.joint_count() + j] += Vec3(n(rng), n(rng), n(rng));
    }
  return m;
}

struct Gaussians {
  std::vector<int> joints;
  std::vector<float> weights, means, rotations;
  void add(const Vec3& x, const Quat& q, std::array<int, 4> j, std::array<float, 4> w) {
    joints.insert(joints.end(), j.begin(), j.end());
    weights.insert(weights.end(), w.begin(), w.end());
    for (int c = 0; c < 3; ++c) means.push_back(float(x[c]));
    rotations.insert(rotations.end(), {float(q.w()), float(q.x()), float(q.y()), float(q.z())});
  }
  void skin(const Rig& rig, std::span<const JointPose> pose) { skin_gaussians(rig, pose, joints, weights, means, rotations); }
  Vec3 mean(std::size_t k) const { return Vec3(means[3 * k], means[3 * k + 1], means[3 * k + 2]); }
  Quat rotation(std::size_t k) const { return Quat(rotations[4 * k], rotations[4 * k + 1], rotations[4 * k + 2], rotations[4 * k + 3]); }
};

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

// ---- UV anchors

TEST(UvAnchors, AFlatQuadGetsItsBilinearPointsAndFrameAtEveryTexel) {
  const Quad q;
  for (int S : {1, 7, 16, 33}) {
    SCOPED_TRACE(S);
    const UvAnchors a = uv_anchors(q.mesh, S);
    ASSERT_EQ(a.count(), std::size_t(S) * S);  // the whole square: no texel lost on the diagonal
    EXPECT_EQ(a.size, S);
    const Vec3 n = q.A.cross(q.B).normalized(), t = q.A.normalized();
    for (std::size_t k = 0; k < a.count(); ++k) {
      EXPECT_EQ(a.texels[k], int(k));
      const Vec2 uv = centre_of(a, k);
      EXPECT_LT((point_of(a, k) - (q.o + uv.x() * q.A + uv.y() * q.B)).norm(), 1e-6) << k;
      const Eigen::Matrix3d f = frame_of(a, k);
      EXPECT_LT((f.col(0) - t).norm(), 1e-6);
      EXPECT_LT((f.col(2) - n).norm(), 1e-6);
      EXPECT_LT((f.col(1) - n.cross(t)).norm(), 1e-6);
    }
    expect_rotation_frame(a);
  }
}

TEST(UvAnchors, InterpolatedNormalsGiveTheFrameItsNormal) {
  Quad q;
  const Vec3 tilted = (q.A.cross(q.B).normalized() + 0.5 * q.A.normalized()).normalized();
  for (std::size_t v = 0; v < q.mesh.vertices(); ++v)
    for (int c = 0; c < 3; ++c) q.mesh.normals.push_back(float(tilted[c] * (v + 1)));  // length does not matter
  const UvAnchors a = uv_anchors(q.mesh, 8);
  const Vec3 t = (q.A - tilted * tilted.dot(q.A)).normalized();  // dp/du, Gram-Schmidt against n
  for (std::size_t k = 0; k < a.count(); ++k) {
    const Eigen::Matrix3d f = frame_of(a, k);
    EXPECT_LT((f.col(2) - tilted).norm(), 1e-6);
    EXPECT_LT((f.col(0) - t).norm(), 1e-6);
  }
  expect_rotation_frame(a);
}

TEST(UvAnchors, SphereAnchorsLieOnTheSurfaceWithRightHandedFrames) {
  for (bool normals : {true, false}) {
    SCOPED_TRACE(normals ? "vertex normals" : "geometric normals");
    const RigMesh m = uv_sphere(normals);
    const UvAnchors a = uv_anchors(m, 32);
    EXPECT_GT(a.count(), 32u * 32u * 3 / 4);
    expect_rotation_frame(a);
    const Vec3 centre(0, 1, 0);
    for (std::size_t k = 0; k < a.count(); ++k) {
      const Vec3 p = point_of(a, k);
      double nearest = 1e9;
      for (std::size_t t = 0; t < m.triangles.size(); t += 3)
        nearest = std::min(nearest, distance_to_triangle(p, vertex_of(m, m.triangles[t]), vertex_of(m, m.triangles[t + 1]),
                                                         vertex_of(m, m.triangles[t + 2])));
      ASSERT_LT(nearest, 1e-6) << k;
      // n points outwards (vertex normals are radial, the winding is counter-clockwise outside).
      const Eigen::Matrix3d f = frame_of(a, k);
      ASSERT_GT(f.col(2).dot((p - centre).normalized()), normals ? 0.999 : 0.9) << k;
      // dp/du is the triangle's edge along its parallel (16 segments), and t that made
      // orthogonal to n.
      const double phi = 2 * M_PI * (std::floor(centre_of(a, k).x() * 16) + 0.5) / 16;
      const Vec3 along(std::cos(phi), 0, -std::sin(phi)), n = f.col(2);
      ASSERT_LT((f.col(0) - (along - n * n.dot(along)).normalized()).norm(), 1e-5) << k;
      if (k > 0) {
        ASSERT_GT(a.texels[k], a.texels[k - 1]);
      }
      double sum = 0;
      for (int s = 0; s < 4; ++s) sum += a.weights[4 * k + s];
      ASSERT_NEAR(sum, 1.0, 1e-6);
      // The blend of the two joints follows the height on the sphere.
      const auto w = weights_of(a, k);
      const double up = w.count(1) ? w.at(1) : 0.0;
      ASSERT_NEAR(up, 0.5 * ((p.y() - centre.y()) / 0.3 + 1), 0.05) << k;
    }
  }
}

TEST(UvAnchors, OnlyTexelsInsideAChartGetAGaussian) {
  // A half-square chart: centres with u + v <= 1, i + j <= S - 1 (power-of-two S: exact).
  MeshBuilder b;
  b.triangle(b.vertex(Vec3(0, 0, 0), Vec2(0, 0)), b.vertex(Vec3(1, 0, 0), Vec2(1, 0)), b.vertex(Vec3(0, 1, 0), Vec2(0, 1)));
  for (int S : {2, 16, 64}) {
    const UvAnchors a = uv_anchors(b.m, S);
    EXPECT_EQ(a.count(), std::size_t(S) * (S + 1) / 2) << S;
    for (int k : a.texels) EXPECT_LE(k / S + k % S, S - 1) << S;
  }
  // A chart in one corner of the map: nothing outside its bounding box.
  MeshBuilder c;
  c.triangle(c.vertex(Vec3(0, 0, 0), Vec2(0.5, 0.5)), c.vertex(Vec3(1, 0, 0), Vec2(1, 0.5)), c.vertex(Vec3(0, 1, 0), Vec2(0.5, 1)));
  const UvAnchors a = uv_anchors(c.m, 16);
  EXPECT_EQ(a.count(), 36u);  // i, j in [8, 16), (i - 8) + (j - 8) <= 7
  for (int k : a.texels) EXPECT_TRUE(k / 16 >= 8 && k % 16 >= 8);
}

TEST(UvAnchors, SharedEdgesLoseNoTexelWhateverTheCoordinates) {
  // The UV square cut into triangles around jittered interior points: every texel centre lies
  // in some triangle, including those on (or within rounding of) the shared edges.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  const int n = 6;
  MeshBuilder b;
  std::vector<std::uint32_t> grid;
  for (int r = 0; r <= n; ++r)
    for (int c = 0; c <= n; ++c) {
      const bool inner_r = r > 0 && r < n, inner_c = c > 0 && c < n;
      const Vec2 uv((c + (inner_c ? jitter(rng) : 0.0)) / n, (r + (inner_r ? jitter(rng) : 0.0)) / n);
      grid.push_back(b.vertex(Vec3(uv.x(), uv.y(), 0), uv));
    }
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const auto at = [&](int rr, int cc) { return grid[std::size_t(rr * (n + 1) + cc)]; };
      b.triangle(at(r, c), at(r, c + 1), at(r + 1, c + 1));
      b.triangle(at(r, c), at(r + 1, c + 1), at(r + 1, c));
    }
  for (int S : {5, 12, 37, 100, 129}) EXPECT_EQ(uv_anchors(b.m, S).count(), std::size_t(S) * S) << S;
  // A regular grid of sixths (not exact in binary): at sizes that are multiples of 6, rows of
  // texel centres lie on the diagonals in exact arithmetic, within rounding in floating point.
  MeshBuilder g;
  for (int r = 0; r <= n; ++r)
    for (int c = 0; c <= n; ++c) g.vertex(Vec3(c, r, 0), Vec2(double(c) / n, double(r) / n));
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const auto at = [&](int rr, int cc) { return std::uint32_t(rr * (n + 1) + cc); };
      if ((r + c) % 2) {
        g.triangle(at(r, c), at(r, c + 1), at(r + 1, c + 1));
        g.triangle(at(r, c), at(r + 1, c + 1), at(r + 1, c));
      } else {
        g.triangle(at(r, c + 1), at(r + 1, c), at(r, c));
        g.triangle(at(r, c + 1), at(r + 1, c + 1), at(r + 1, c));
      }
    }
  for (int S = 6; S <= 120; S += 6) EXPECT_EQ(uv_anchors(g.m, S).count(), std::size_t(S) * S) << S;
}

TEST(UvAnchors, TheFirstCoveringTriangleAnchorsAndZeroAreaOnesAnchorNothing) {
  MeshBuilder b;
  // First, a triangle with collinear UVs lying over the chart; then the chart twice, at z = 0
  // and at z = 1.
  b.triangle(b.vertex(Vec3(0, 0, 5), Vec2(0, 0)), b.vertex(Vec3(1, 0, 5), Vec2(0.5, 0.5)), b.vertex(Vec3(0, 1, 5), Vec2(1, 1)));
  for (double z : {0.0, 1.0})
    b.triangle(b.vertex(Vec3(0, 0, z), Vec2(0, 0)), b.vertex(Vec3(1, 0, z), Vec2(1, 0)), b.vertex(Vec3(0, 1, z), Vec2(0, 1)));
  const UvAnchors a = uv_anchors(b.m, 8);
  EXPECT_EQ(a.count(), 36u);
  for (std::size_t k = 0; k < a.count(); ++k) EXPECT_EQ(a.points[3 * k + 2], 0.0f) << k;
}

TEST(UvAnchors, WeightsAreTheTopFourOfTheBlendRenormalized) {
  // Where all three vertices share their weights, every anchor has them.
  const Quad q;
  const UvAnchors a = uv_anchors(q.mesh, 8);
  for (std::size_t k = 0; k < a.count(); ++k) {
    EXPECT_EQ(weights_of(a, k), (std::map<int, double>{{1, 0.75}, {3, 0.25}}));
    EXPECT_EQ(a.joints[4 * k + 2], 0);  // unused slots: joint 0, weight 0
    EXPECT_EQ(a.weights[4 * k + 3], 0.0f);
  }
  // Five joints over the three vertices; texel (0, 0) of 4 x 4, centre (1/8, 1/8), has
  // barycentrics (3/4, 1/8, 1/8): joint 1 3/4, joint 4 0.075, joints 2 and 3 1/16, joint 5 0.05.
  MeshBuilder b;
  b.triangle(b.vertex(Vec3(0, 0, 0), Vec2(0, 0), {1, 0, 0, 0}, {1, 0, 0, 0}),
             b.vertex(Vec3(1, 0, 0), Vec2(1, 0), {2, 3, 0, 0}, {0.5f, 0.5f, 0, 0}),
             b.vertex(Vec3(0, 1, 0), Vec2(0, 1), {5, 4, 0, 0}, {0.4f, 0.6f, 0, 0}));
  const UvAnchors five = uv_anchors(b.m, 4);
  ASSERT_EQ(five.texels[0], 0);
  EXPECT_EQ(std::vector<int>(five.joints.begin(), five.joints.begin() + 4), (std::vector<int>{1, 4, 2, 3}));
  const double kept = 0.75 + 0.075 + 0.0625 + 0.0625;
  const double want[4] = {0.75 / kept, 0.075 / kept, 0.0625 / kept, 0.0625 / kept};
  for (int s = 0; s < 4; ++s) EXPECT_NEAR(five.weights[s], want[s], 1e-6) << s;
}

TEST(UvAnchors, RefusesMeshesAndSizesItCannotAnchor) {
  const Quad q;
  RigMesh no_uvs = q.mesh;
  no_uvs.uvs.clear();
  EXPECT_NE(error_of([&] { uv_anchors(no_uvs, 16); }).find("mesh 'quad' has no UVs"), std::string::npos);
  for (int size : {0, -3, 4097, 1 << 20})
    EXPECT_NE(error_of([&] { uv_anchors(q.mesh, size); }).find("size " + std::to_string(size)), std::string::npos);
  RigMesh nan_uv = q.mesh;
  nan_uv.uvs[3] = std::nanf("");
  EXPECT_NE(error_of([&] { uv_anchors(nan_uv, 16); }).find("'quad' has a non-finite UV"), std::string::npos);
  // A chart between the texel centres.
  MeshBuilder b;
  b.triangle(b.vertex(Vec3(0, 0, 0), Vec2(0.01, 0.01)), b.vertex(Vec3(1, 0, 0), Vec2(0.1, 0.01)),
             b.vertex(Vec3(0, 1, 0), Vec2(0.01, 0.1)));
  EXPECT_NE(error_of([&] { uv_anchors(b.m, 4); }).find("no texel"), std::string::npos);
  // At 64 x 64, centres (k + 0.5) / 64 with i, j >= 1 and i + j <= 6 (u + v <= 0.11).
  EXPECT_EQ(uv_anchors(b.m, 64).count(), 15u);
  RigMesh bad_index = q.mesh;
  bad_index.triangles[4] = 99;
  EXPECT_THROW(uv_anchors(bad_index, 4), Error);
}

// ---- Posing

TEST(Skinning, PosedJointsOfATwoJointChainMatchHandComputedValues) {
  Rig rig;
  rig.joint_names = {"root", "child"};
  rig.parents = {-1, 0};
  rig.rest_rotations = {Quat::Identity(), Quat::Identity()};
  rig.rest_positions = {Vec3(0, 1, 0), Vec3(0, 1.5, 0)};
  Motion m = rest_motion(rig, 2);
  m.rotations[2] = about(Vec3::UnitZ(), M_PI / 2);
  m.translations[2] = Vec3(1, 1, 0);
  m.rotations[3] = about(Vec3::UnitX(), M_PI / 2);
  const std::vector<JointPose> p = posed_joints(rig, m);
  ASSERT_EQ(p.size(), 4u);
  // Frame 0 is the rest pose.
  EXPECT_LT(angle_between(p[0].rotation, Quat::Identity()), 1e-12);
  EXPECT_LT((p[1].position - Vec3(0, 1.5, 0)).norm(), 1e-12);
  // Frame 1: G_0 = Rz(90), P_0 = (1, 1, 0); G_1 = Rz(90) Rx(90), P_1 = P_0 + Rz(90) (0, 0.5, 0).
  EXPECT_LT((p[2].rotation * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-12);
  EXPECT_LT((p[2].position - Vec3(1, 1, 0)).norm(), 1e-12);
  EXPECT_LT((p[3].position - Vec3(0.5, 1, 0)).norm(), 1e-12);
  EXPECT_LT((p[3].rotation * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-12);   // Rx keeps x, Rz takes it to y
  EXPECT_LT((p[3].rotation * Vec3::UnitY() - Vec3::UnitZ()).norm(), 1e-12);   // Rx takes y to z, Rz keeps z
  EXPECT_LT((p[3].rotation * Vec3::UnitZ() - Vec3::UnitX()).norm(), 1e-12);   // Rx takes z to -y, Rz -y to x
}

TEST(Skinning, TheRestPoseChangesNothing) {
  const Rig rig = chain_rig();
  const std::vector<JointPose> pose = posed_joints(rig, rest_motion(rig));
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  Gaussians g;
  for (int k = 0; k < 20; ++k) {
    const float a = u(rng), b = (1 - a) * u(rng);
    g.add(Vec3(u(rng), 1 + u(rng), u(rng)), random_rotation(rng), {0, 1, 2, 0}, {a, b, 1 - a - b, 0});
  }
  const Gaussians before = g;
  g.skin(rig, pose);
  for (std::size_t k = 0; k < 20; ++k) {
    EXPECT_LT((g.mean(k) - before.mean(k)).norm(), 1e-6) << k;
    EXPECT_LT(angle_between(g.rotation(k), before.rotation(k)), 1e-6) << k;
  }
}

TEST(Skinning, ARigidPartFollowsItsJoint) {
  const Rig rig = chain_rig();
  const Motion m = random_motion(rig, 3, 11);
  const std::vector<JointPose> all = posed_joints(rig, m);
  std::mt19937 rng(2);
  for (int f = 0; f < 3; ++f) {
    const std::span<const JointPose> pose(&all[std::size_t(f) * 3], 3);
    for (int j = 0; j < 3; ++j) {
      Gaussians g;
      const Vec3 x(0.1 * j, 1.2, -0.3);
      const Quat R = random_rotation(rng);
      g.add(x, R, {j, 0, 0, 0}, {1, 0, 0, 0});
      g.skin(rig, pose);
      EXPECT_LT((g.mean(0) - (pose[j].rotation * (x - rig.rest_positions[j]) + pose[j].position)).norm(), 1e-5);
      EXPECT_LT(angle_between(g.rotation(0), pose[j].rotation * R), 1e-5);
      EXPECT_GT(angle_between(pose[j].rotation, Quat::Identity()), 0.1);  // the joint does move
    }
  }
}

TEST(Skinning, RotationsBlendOnOneHemisphere) {
  const Rig rig = chain_rig();
  std::vector<JointPose> pose = posed_joints(rig, rest_motion(rig));
  pose[1].rotation = about(Vec3::UnitY(), 0.6);
  pose[2].rotation = about(Vec3::UnitY(), 0.2);
  pose[2].rotation.coeffs() *= -1;  // the same rotation, other sign
  Gaussians g;
  g.add(Vec3(0, 1, 0), Quat::Identity(), {1, 2, 0, 0}, {0.5f, 0.5f, 0, 0});
  g.add(Vec3(0, 1, 0), Quat::Identity(), {2, 1, 0, 0}, {0.75f, 0.25f, 0, 0});
  g.skin(rig, pose);
  // Halfway between two rotations about one axis: the mean angle.
  EXPECT_LT(angle_between(g.rotation(0), about(Vec3::UnitY(), 0.4)), 1e-6);
  EXPECT_LT(angle_between(g.rotation(1), about(Vec3::UnitY(), 0.3)), 1e-2);  // nlerp, not slerp
  EXPECT_GT(angle_between(g.rotation(1), about(Vec3::UnitY(), 0.4)), 0.05);
}

TEST(Skinning, AnchorsBlendLikeTheSkinnedVerticesOfTheirTriangle) {
  // Separate triangles in a 3 x 2 grid of charts, each with its own weights on all three
  // vertices: LBS is then affine on the triangle, so a skinned anchor is the same barycentric
  // blend of the skinned vertices.
  const Rig rig = chain_rig();
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  MeshBuilder b;
  std::vector<std::array<Vec2, 3>> charts;
  for (int cell = 0; cell < 6; ++cell) {
    const Vec2 lo(cell % 3 / 3.0, cell / 3 / 2.0);
    const std::array<Vec2, 3> uv{lo + Vec2(0.02, 0.03), lo + Vec2(0.3, 0.05), lo + Vec2(0.1, 0.45)};
    const float w0 = float(0.2 + 0.5 * u(rng)), w1 = float((1 - w0) * u(rng));
    const std::array<int, 4> joints{cell % 3, (cell + 1) % 3, (cell + 2) % 3, 0};
    std::uint32_t v[3];
    for (int c = 0; c < 3; ++c)
      v[c] = b.vertex(Vec3(u(rng), 1 + u(rng), u(rng)), uv[c], joints, {w0, w1, 1 - w0 - w1, 0});
    b.triangle(v[0], v[1], v[2]);
    charts.push_back(uv);
  }
  const UvAnchors a = uv_anchors(b.m, 48);
  ASSERT_GT(a.count(), 200u);
  const std::vector<JointPose> pose = posed_joints(rig, random_motion(rig, 1, 8));
  Gaussians anchors, vertices;
  for (std::size_t k = 0; k < a.count(); ++k)
    anchors.add(point_of(a, k), Quat::Identity(), {a.joints[4 * k], a.joints[4 * k + 1], a.joints[4 * k + 2], a.joints[4 * k + 3]},
                {a.weights[4 * k], a.weights[4 * k + 1], a.weights[4 * k + 2], a.weights[4 * k + 3]});
  for (std::size_t v = 0; v < b.m.vertices(); ++v)
    vertices.add(vertex_of(b.m, std::uint32_t(v)), Quat::Identity(),
                 {b.m.joints[4 * v], b.m.joints[4 * v + 1], b.m.joints[4 * v + 2], b.m.joints[4 * v + 3]},
                 {b.m.weights[4 * v], b.m.weights[4 * v + 1], b.m.weights[4 * v + 2], b.m.weights[4 * v + 3]});
  anchors.skin(rig, pose);
  vertices.skin(rig, pose);
  for (std::size_t k = 0; k < a.count(); ++k) {
    const Vec2 p = centre_of(a, k);
    const int cell = int(p.x() * 3) + 3 * int(p.y() * 2);
    const auto& uv = charts[std::size_t(cell)];
    Eigen::Matrix2d m;
    m << uv[1] - uv[0], uv[2] - uv[0];
    const Vec2 b12 = m.inverse() * (p - uv[0]);
    const Vec3 want = (1 - b12.sum()) * vertices.mean(3 * std::size_t(cell)) + b12.x() * vertices.mean(3 * std::size_t(cell) + 1) +
                      b12.y() * vertices.mean(3 * std::size_t(cell) + 2);
    ASSERT_LT((anchors.mean(k) - want).norm(), 2e-5) << k;
  }
}

TEST(Skinning, RefusesBadPosesIndicesAndSizes) {
  const Rig rig = chain_rig();
  const std::vector<JointPose> pose = posed_joints(rig, rest_motion(rig));
  Gaussians g;
  g.add(Vec3(0, 1, 0), Quat::Identity(), {0, 1, 0, 0}, {0.5f, 0.5f, 0, 0});
  g.add(Vec3(0, 1, 0), Quat::Identity(), {0, 7, 0, 0}, {0.5f, 0.5f, 0, 0});
  const Gaussians bad_index = g;
  EXPECT_NE(error_of([&] { Gaussians h = bad_index; h.skin(rig, pose); }).find("Gaussian 1 has joint index 7"), std::string::npos);
  Gaussians good = g;
  good.joints[5] = 2;
  EXPECT_NO_THROW(good.skin(rig, pose));
  Gaussians neg = good;
  neg.joints[0] = -1;
  EXPECT_NE(error_of([&] { neg.skin(rig, pose); }).find("Gaussian 0 has joint index -1"), std::string::npos);
  Gaussians sum = good;
  sum.weights[4] = 0.9f;
  EXPECT_NE(error_of([&] { sum.skin(rig, pose); }).find("Gaussian 1's weights sum"), std::string::npos);
  Gaussians short_means = good;
  short_means.means.pop_back();
  EXPECT_NE(error_of([&] { short_means.skin(rig, pose); }).find("means"), std::string::npos);
  Gaussians short_rot = good;
  short_rot.rotations.pop_back();
  EXPECT_NE(error_of([&] { short_rot.skin(rig, pose); }).find("rotations"), std::string::npos);
  Gaussians short_w = good;
  short_w.weights.resize(4);
  EXPECT_NE(error_of([&] { short_w.skin(rig, pose); }).find("weights"), std::string::npos);
  Gaussians zero_rot = good;
  std::fill(zero_rot.rotations.begin() + 4, zero_rot.rotations.end(), 0.0f);
  EXPECT_NE(error_of([&] { zero_rot.skin(rig, pose); }).find("Gaussian 1 has a zero"), std::string::npos);
  EXPECT_NE(error_of([&] { good.skin(rig, std::span(pose).first(2)); }).find("the pose has 2 joints, the rig 3"),
            std::string::npos);
  // A refused call leaves the Gaussians as they were.
  Gaussians partly = g;
  EXPECT_THROW(partly.skin(rig, pose), Error);
  EXPECT_EQ(partly.means, g.means);
}

TEST(Skinning, TheMotionMustBeOnTheRigsSkeleton) {
  const Rig rig = chain_rig();
  Motion renamed = rest_motion(rig);
  renamed.skeleton.joint_names[1] = "elbow";
  EXPECT_NE(error_of([&] { posed_joints(rig, renamed); }).find("motion joint 1 is 'elbow', the rig's is 'mid'"),
            std::string::npos);
  Motion reparented = rest_motion(rig);
  reparented.skeleton.parents[2] = 0;
  EXPECT_NE(error_of([&] { posed_joints(rig, reparented); }).find("'tip' has another parent"), std::string::npos);
  Rig shorter = rig;
  shorter.joint_names.pop_back();
  shorter.parents.pop_back();
  shorter.rest_rotations.pop_back();
  shorter.rest_positions.pop_back();
  EXPECT_NE(error_of([&] { posed_joints(shorter, rest_motion(rig)); }).find("the motion has 3 joints, the rig 2"),
            std::string::npos);
}

// ---- Encoder input

TEST(PoseInput, IsZeroAtRest) {
  const Rig rig = chain_rig();
  const std::vector<float> x = pose_input(rig, rest_motion(rig, 4));
  ASSERT_EQ(x.size(), 4u * 6 * 3);
  for (float v : x) EXPECT_EQ(v, 0.0f);
}

TEST(PoseInput, HeadingAndPositionOfTheRootChangeNothing) {
  const Rig rig = chain_rig();
  const Motion m = random_motion(rig, 5, 21);
  Motion turned = m;
  for (int f = 0; f < m.frames; ++f) {
    turned.rotations[std::size_t(f) * 3] = about(Vec3::UnitY(), 0.7 + f) * m.rotation(f, 0);
    turned.translations[std::size_t(f) * 3] += Vec3(3, 0.2, -1);
  }
  const std::vector<float> a = pose_input(rig, m), b = pose_input(rig, turned);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-6) << i;
  // ... but tilting the root does.
  Motion tilted = m;
  tilted.rotations[0] = about(Vec3::UnitX(), 0.3) * m.rotation(0, 0);
  const std::vector<float> c = pose_input(rig, tilted);
  double change = 0;
  for (int i = 0; i < 6; ++i) change += std::abs(c[i] - a[i]);
  EXPECT_GT(change, 0.1);
}

TEST(PoseInput, IsTheSixDFormOfEachJointsLocalRotation) {
  const Rig rig = chain_rig();
  Motion m = rest_motion(rig, 2);
  const Quat bend = about(Vec3(1, 0.3, 0), 0.4);
  m.rotations[3 + 1] = bend;  // frame 1, joint "mid"
  const std::vector<float> x = pose_input(rig, m);
  const Eigen::Matrix3d r = bend.toRotationMatrix();
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(x[18 + 6 + c], r(c, 0) - (c == 0), 1e-6);
    EXPECT_NEAR(x[18 + 6 + 3 + c], r(c, 1) - (c == 1), 1e-6);
  }
  for (int i = 0; i < 36; ++i)
    if (i < 24 || i >= 30) {
      EXPECT_EQ(x[i], 0.0f) << i;  // the other joints, and frame 0
    }
  Motion renamed = m;
  renamed.skeleton.joint_names[2] = "end";
  EXPECT_NE(error_of([&] { pose_input(rig, renamed); }).find("pose input: motion joint 2 is 'end'"), std::string::npos);
}
