#include "drape/avatar/uv_anchors.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "drape/error.hpp"

namespace drape {
namespace {

using Vec2 = Eigen::Vector2d;

constexpr int kMaxSize = 4096;

// Twice the signed area of (a, b, p), from the edge's endpoints taken in one fixed order: two
// triangles sharing the edge get exactly opposite values, so a texel centre on it is inside at
// least one of them (the inclusive test) and no texel falls through the crack between them.
double edge(const Vec2& a, const Vec2& b, const Vec2& p) {
  const bool swap = b.x() < a.x() || (b.x() == a.x() && b.y() < a.y());
  const Vec2& s = swap ? b : a;
  const Vec2& e = swap ? a : b;
  const double v = (e.x() - s.x()) * (p.y() - s.y()) - (e.y() - s.y()) * (p.x() - s.x());
  return swap ? -v : v;
}

Vec3 any_perpendicular(const Vec3& n) {
  // The axis least aligned with n keeps the cross product far from zero.
  int axis = 0;
  n.cwiseAbs().minCoeff(&axis);
  return n.cross(Vec3::Unit(axis)).normalized();
}

struct Triangle {
  std::array<std::uint32_t, 3> v;
  std::array<Vec2, 3> uv;
};

Triangle triangle_of(const RigMesh& mesh, std::size_t t) {
  Triangle tri;
  for (int c = 0; c < 3; ++c) {
    tri.v[c] = mesh.triangles[3 * t + c];
    tri.uv[c] = Vec2(mesh.uvs[2 * tri.v[c]], mesh.uvs[2 * tri.v[c] + 1]);
  }
  return tri;
}

// Triangles whose UV area is zero (up to rounding: relative to the longest edge) anchor
// nothing: their barycentrics and dp/du are undefined.
bool degenerate(const Triangle& t) {
  const Vec2 e1 = t.uv[1] - t.uv[0], e2 = t.uv[2] - t.uv[0], e3 = t.uv[2] - t.uv[1];
  const double area2 = e1.x() * e2.y() - e1.y() * e2.x();
  const double longest = std::max({e1.squaredNorm(), e2.squaredNorm(), e3.squaredNorm()});
  return !(std::abs(area2) > 1e-12 * longest);
}

// Barycentric weights of p in t, when p lies inside or on an edge of it.
bool barycentrics(const Triangle& t, const Vec2& p, Vec3& b) {
  const Vec2 e1 = t.uv[1] - t.uv[0], e2 = t.uv[2] - t.uv[0];
  const double orientation = e1.x() * e2.y() - e1.y() * e2.x() > 0 ? 1.0 : -1.0;  // mirrored charts run clockwise
  b = Vec3(edge(t.uv[1], t.uv[2], p), edge(t.uv[2], t.uv[0], p), edge(t.uv[0], t.uv[1], p)) * orientation;
  if (b.minCoeff() < 0) return false;
  const double sum = b.sum();
  if (!(sum > 0)) return false;
  b /= sum;
  return true;
}

Vec3 vec3_of(const std::vector<float>& v, std::uint32_t i) { return Vec3(v[3 * i], v[3 * i + 1], v[3 * i + 2]); }

// The columns t, b, n at barycentrics b of triangle t.
Eigen::Matrix3d tangent_frame(const RigMesh& mesh, const Triangle& t, const Vec3& b) {
  const Vec3 p0 = vec3_of(mesh.positions, t.v[0]), e1 = vec3_of(mesh.positions, t.v[1]) - p0,
             e2 = vec3_of(mesh.positions, t.v[2]) - p0;
  const Vec2 d1 = t.uv[1] - t.uv[0], d2 = t.uv[2] - t.uv[0];
  const Vec3 dp_du = (d2.y() * e1 - d1.y() * e2) / (d1.x() * d2.y() - d1.y() * d2.x());
  Vec3 n = Vec3::Zero();
  if (!mesh.normals.empty())
    for (int c = 0; c < 3; ++c) n += b[c] * vec3_of(mesh.normals, t.v[c]);
  // No normals, or ones that cancel out (a crease folded back on itself): the geometric normal.
  // A triangle collapsed in 3-D has none either, and any frame around dp/du will do.
  if (!(n.norm() > 1e-6)) {
    n = e1.cross(e2);
    if (!(n.norm() > 1e-12 * e1.norm() * e2.norm())) n = dp_du.norm() > 0 ? any_perpendicular(dp_du) : Vec3::UnitZ();
  }
  n.normalize();
  Vec3 tangent = dp_du - n * n.dot(dp_du);
  if (!(tangent.norm() > 1e-9 * dp_du.norm()) || !tangent.allFinite()) tangent = any_perpendicular(n);
  tangent.normalize();
  Eigen::Matrix3d m;
  m << tangent, n.cross(tangent), n;
  return m;
}

// The barycentric blend of the three vertices' weights over the union of their joints; the
// four largest kept (ties: the lower joint index) and renormalized.
void blend_weights(const RigMesh& mesh, const Triangle& t, const Vec3& b, std::size_t triangle, int* joints,
                   float* weights) {
  std::array<std::pair<double, int>, 12> acc;
  int used = 0;
  for (int c = 0; c < 3; ++c)
    for (int s = 0; s < 4; ++s) {
      const int joint = mesh.joints[4 * t.v[c] + s];
      const double w = b[c] * mesh.weights[4 * t.v[c] + s];
      int i = 0;
      while (i < used && acc[i].second != joint) ++i;
      if (i == used) acc[used++] = {0.0, joint};
      acc[i].first += w;
    }
  std::sort(acc.begin(), acc.begin() + used, [](const auto& x, const auto& y) {
    return x.first != y.first ? x.first > y.first : x.second < y.second;
  });
  double total = 0;
  for (int i = 0; i < std::min(used, 4); ++i) total += acc[i].first;
  if (!(total > 0))
    throw Error("mesh '" + mesh.name + "': triangle " + std::to_string(triangle) + " has no skin weights");
  for (int i = 0; i < 4; ++i) {
    const bool kept = i < used && acc[i].first > 0;
    joints[i] = kept ? acc[i].second : 0;
    weights[i] = kept ? float(acc[i].first / total) : 0.0f;
  }
}

}  // namespace

UvAnchors uv_anchors(const RigMesh& mesh, int size) {
  const std::string what = "mesh '" + mesh.name + "'";
  if (mesh.uvs.empty()) throw Error(what + " has no UVs to anchor Gaussians to");
  if (size < 1 || size > kMaxSize)
    throw Error("UV map size " + std::to_string(size) + " is outside [1, " + std::to_string(kMaxSize) + "]");
  mesh.validate(std::numeric_limits<int>::max());  // the rig's joint count is not known here
  const std::size_t triangles = mesh.triangles.size() / 3;
  const double S = size;
  const auto centre = [&](int i, int j) { return Vec2((j + 0.5) / S, (i + 0.5) / S); };
  // Texel index range of [lo, hi] in UV, a texel wide on each side (the edge test decides).
  const auto texel_range = [&](double lo, double hi) {
    const auto clamp = [&](double x) { return int(std::clamp(x, 0.0, S - 1)); };
    return std::pair(clamp(std::floor(lo * S - 0.5)), clamp(std::ceil(hi * S - 0.5)));
  };

  // Pass 1: which triangle anchors each texel, rasterizing each over its UV bounding box.
  std::vector<int> owner(std::size_t(size) * std::size_t(size), -1);
  for (std::size_t t = 0; t < triangles; ++t) {
    const Triangle tri = triangle_of(mesh, t);
    if (degenerate(tri)) continue;
    const auto [j0, j1] = texel_range(std::min({tri.uv[0].x(), tri.uv[1].x(), tri.uv[2].x()}),
                                      std::max({tri.uv[0].x(), tri.uv[1].x(), tri.uv[2].x()}));
    const auto [i0, i1] = texel_range(std::min({tri.uv[0].y(), tri.uv[1].y(), tri.uv[2].y()}),
                                      std::max({tri.uv[0].y(), tri.uv[1].y(), tri.uv[2].y()}));
    Vec3 b;
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) {
        int& o = owner[std::size_t(i) * size + j];
        if (o < 0 && barycentrics(tri, centre(i, j), b)) o = int(t);
      }
  }

  // Pass 2: the anchors in increasing texel order (the same edge test gives the same
  // barycentrics again, without keeping them per texel).
  UvAnchors out;
  out.size = size;
  for (std::size_t k = 0; k < owner.size(); ++k)
    if (owner[k] >= 0) out.texels.push_back(int(k));
  if (out.texels.empty())
    throw Error(what + ": no texel centre of the " + std::to_string(size) + " x " + std::to_string(size) +
                " UV map lies on a triangle");
  const std::size_t n = out.count();
  out.points.resize(3 * n);
  out.frames.resize(9 * n);
  out.joints.resize(4 * n);
  out.weights.resize(4 * n);
  for (std::size_t a = 0; a < n; ++a) {
    const int k = out.texels[a];
    const std::size_t t = std::size_t(owner[std::size_t(k)]);
    const Triangle tri = triangle_of(mesh, t);
    Vec3 b;
    barycentrics(tri, centre(k / size, k % size), b);
    Vec3 p = Vec3::Zero();
    for (int c = 0; c < 3; ++c) p += b[c] * vec3_of(mesh.positions, tri.v[c]);
    const Eigen::Matrix3d frame = tangent_frame(mesh, tri, b);
    for (int c = 0; c < 3; ++c) out.points[3 * a + c] = float(p[c]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out.frames[9 * a + 3 * r + c] = float(frame(r, c));
    blend_weights(mesh, tri, b, t, &out.joints[4 * a], &out.weights[4 * a]);
  }
  return out;
}

}  // namespace drape
