#include "animation_format.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <tiny_gltf.h>

#include "drape/error.hpp"
#include "drape/math/so3.hpp"
#include "rig_format.hpp"

namespace drape::glb {
namespace {

[[noreturn]] void fail(const std::string& source, const std::string& msg) { throw Error(source + ": " + msg); }

// A node's local transform in parts, as animation channels replace them.
struct Trs {
  Vec3 t = Vec3::Zero(), s = Vec3::Ones();
  Quat r = Quat::Identity();
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();
  bool has_matrix = false;

  Eigen::Matrix4d local() const {
    if (has_matrix) return matrix;
    Eigen::Affine3d a = Eigen::Affine3d::Identity();
    a.translate(t).rotate(r).scale(s);
    return a.matrix();
  }
};

Trs node_trs(const tinygltf::Node& n) {
  Trs x;
  if (n.matrix.size() == 16) {
    x.has_matrix = true;
    for (int i = 0; i < 16; ++i) x.matrix(i % 4, i / 4) = n.matrix[std::size_t(i)];
  }
  if (n.translation.size() == 3) x.t = Vec3(n.translation[0], n.translation[1], n.translation[2]);
  if (n.scale.size() == 3) x.s = Vec3(n.scale[0], n.scale[1], n.scale[2]);
  if (n.rotation.size() == 4) x.r = Quat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized();
  return x;
}

enum class Path { kTranslation, kRotation, kScale };
enum class Interpolation { kLinear, kStep, kCubicSpline };

struct Channel {
  int node = -1;
  Path path = Path::kTranslation;
  Interpolation interpolation = Interpolation::kLinear;
  std::vector<float> times;   // keys, increasing
  std::vector<float> values;  // keys x width (x 3 for cubic splines: in-tangent, value, out-tangent)
  int width = 3;

  // The value at time t: held before the first key and after the last.
  Eigen::VectorXd at(double t) const {
    const int n = int(times.size());
    const int stride = interpolation == Interpolation::kCubicSpline ? 3 * width : width;
    const int offset = interpolation == Interpolation::kCubicSpline ? width : 0;  // the value, not a tangent
    const auto value = [&](int k) {
      return Eigen::Map<const Eigen::VectorXf>(values.data() + std::size_t(k) * stride + offset, width).cast<double>().eval();
    };
    if (t <= times[0] || n == 1) return value(0);
    if (t >= times[std::size_t(n - 1)]) return value(n - 1);
    // The key at or before t (t rounded to float may reach the last key: kept off it).
    const int k = std::min(int(std::upper_bound(times.begin(), times.end(), float(t)) - times.begin()) - 1, n - 2);
    const double t0 = times[std::size_t(k)], t1 = times[std::size_t(k + 1)], dt = t1 - t0;
    const double u = dt > 0 ? std::clamp((t - t0) / dt, 0.0, 1.0) : 0.0;
    if (interpolation == Interpolation::kStep) return value(k);
    if (interpolation == Interpolation::kCubicSpline) {  // glTF's Hermite spline, tangents scaled by dt
      const auto part = [&](int key, int which) {
        return Eigen::Map<const Eigen::VectorXf>(values.data() + std::size_t(key) * stride + which * width, width)
            .cast<double>()
            .eval();
      };
      const double u2 = u * u, u3 = u2 * u;
      Eigen::VectorXd out = (2 * u3 - 3 * u2 + 1) * part(k, 1) + (u3 - 2 * u2 + u) * dt * part(k, 2) +
                            (-2 * u3 + 3 * u2) * part(k + 1, 1) + (u3 - u2) * dt * part(k + 1, 0);
      if (path == Path::kRotation) out.normalize();
      return out;
    }
    if (path == Path::kRotation) {
      const Eigen::VectorXd a = value(k), b = value(k + 1);
      const Quat qa(a[3], a[0], a[1], a[2]), qb(b[3], b[0], b[1], b[2]);
      const Quat q = qa.normalized().slerp(u, qb.normalized());
      return Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
    }
    return (1 - u) * value(k) + u * value(k + 1);
  }
};

Channel read_channel(const tinygltf::Model& model, const tinygltf::Animation& anim, const tinygltf::AnimationChannel& c,
                     const std::string& source, const std::string& what) {
  Channel out;
  out.node = c.target_node;
  if (c.target_node < 0 || std::size_t(c.target_node) >= model.nodes.size()) fail(source, what + " targets no node");
  if (c.sampler < 0 || std::size_t(c.sampler) >= anim.samplers.size()) fail(source, what + " names no sampler");
  const tinygltf::AnimationSampler& sampler = anim.samplers[std::size_t(c.sampler)];
  if (c.target_path == "translation") {
    out.path = Path::kTranslation;
  } else if (c.target_path == "rotation") {
    out.path = Path::kRotation;
    out.width = 4;
  } else {
    out.path = Path::kScale;
  }
  if (sampler.interpolation == "STEP") {
    out.interpolation = Interpolation::kStep;
  } else if (sampler.interpolation == "CUBICSPLINE") {
    out.interpolation = Interpolation::kCubicSpline;
  } else if (!sampler.interpolation.empty() && sampler.interpolation != "LINEAR") {
    fail(source, what + ": unknown interpolation '" + sampler.interpolation + "'");
  }
  out.times = read_floats(model, sampler.input, 1, source, what + " key times");
  out.values = read_floats(model, sampler.output, out.width, source, what + " values");
  if (out.times.empty()) fail(source, what + " has no keys");
  for (std::size_t k = 0; k < out.times.size(); ++k)
    if (!std::isfinite(out.times[k]) || out.times[k] < 0 || (k > 0 && !(out.times[k] > out.times[k - 1])))
      fail(source, what + ": key times must be finite, non-negative and increasing");
  const std::size_t per_key = out.interpolation == Interpolation::kCubicSpline ? 3 : 1;
  if (out.values.size() != out.times.size() * per_key * std::size_t(out.width))
    fail(source, what + " has " + std::to_string(out.values.size() / std::size_t(out.width)) + " values for " +
                     std::to_string(out.times.size()) + " keys");
  for (float v : out.values)
    if (!std::isfinite(v)) fail(source, what + " holds a non-finite value");
  if (out.path == Path::kRotation)  // the keyed rotations (a spline's tangents may well be zero)
    for (std::size_t k = (per_key == 3 ? 4 : 0); k < out.values.size(); k += 4 * per_key)
      if (Eigen::Map<const Eigen::Vector4f>(out.values.data() + k).norm() < 1e-6)
        fail(source, what + " holds a zero rotation");
  return out;
}

}  // namespace

std::vector<RigAnimation> read_animations(const tinygltf::Model& model, const Rig& rig, const std::string& source,
                                          double fps) {
  if (!(fps > 0 && fps <= 1000)) fail(source, "animations are sampled at 0-1000 frames per second");
  const Hierarchy h = hierarchy(model, source);
  const std::vector<int> joints = joint_nodes(model, h, source);
  if (int(joints.size()) != rig.joint_count()) fail(source, "the rig's joints and the file's skins disagree");
  const int N = int(model.nodes.size());
  std::vector<Trs> rest_trs;
  for (const auto& node : model.nodes) rest_trs.push_back(node_trs(node));

  // Frames x joints of all animations together: an hour at 30 fps of a 150-joint rig.
  constexpr double kMaxSamples = double(std::size_t(1) << 24);
  double samples = 0;
  std::vector<RigAnimation> out;
  for (std::size_t a = 0; a < model.animations.size(); ++a) {
    const tinygltf::Animation& anim = model.animations[a];
    const std::string name = anim.name.empty() ? "animation_" + std::to_string(a) : anim.name;
    std::vector<Channel> channels;
    for (std::size_t c = 0; c < anim.channels.size(); ++c) {
      const auto& ch = anim.channels[c];
      // Morph weights and extensions' targets (KHR_animation_pointer) are not a joint's pose.
      if (ch.target_path != "translation" && ch.target_path != "rotation" && ch.target_path != "scale") continue;
      const std::string what = "animation '" + name + "' channel " + std::to_string(c);
      channels.push_back(read_channel(model, anim, ch, source, what));
      if (rest_trs[std::size_t(channels.back().node)].has_matrix)
        fail(source, what + " animates a node given by a matrix (glTF allows only TRS nodes to be animated)");
    }
    if (channels.empty()) continue;
    double start = channels[0].times.front(), end = channels[0].times.back();
    for (const Channel& c : channels) start = std::min<double>(start, c.times.front()), end = std::max<double>(end, c.times.back());
    // Every frame of the clip's span; a span a hair short of a whole frame keeps its last one.
    // Counted in double first: key times are any finite floats.
    const double span_frames = std::floor((end - start) * fps + 1e-4) + 1;
    samples += span_frames * double(joints.size());
    if (samples > kMaxSamples)
      fail(source, "animation '" + name + "' is too long to sample (" + std::to_string(end - start) + " s at " +
                       std::to_string(fps) + " fps)");
    const long frames = long(span_frames);
    std::vector<Quat> rotations;
    std::vector<Vec3> positions;
    rotations.reserve(std::size_t(frames) * joints.size());
    positions.reserve(std::size_t(frames) * joints.size());
    std::vector<Eigen::Matrix4d> global(static_cast<std::size_t>(N), Eigen::Matrix4d::Identity());
    std::vector<Trs> trs;
    for (long f = 0; f < frames; ++f) {
      const double t = start + double(f) / fps;
      trs = rest_trs;  // the nodes' own poses, then the channels' values over them
      for (const Channel& c : channels) {
        const Eigen::VectorXd v = c.at(t);
        Trs& x = trs[std::size_t(c.node)];
        if (c.path == Path::kTranslation) x.t = v;
        if (c.path == Path::kScale) x.s = v;
        if (c.path == Path::kRotation) x.r = Quat(v[3], v[0], v[1], v[2]).normalized();
      }
      for (int n : h.order) {
        const int p = h.parent[std::size_t(n)];
        const Eigen::Matrix4d local = trs[std::size_t(n)].local();
        global[std::size_t(n)] = p < 0 ? local : Eigen::Matrix4d(global[std::size_t(p)] * local);
      }
      for (int n : joints) {
        const Eigen::Matrix4d& g = global[std::size_t(n)];
        if (!g.allFinite()) fail(source, "animation '" + name + "' poses node '" + model.nodes[std::size_t(n)].name + "' at infinity");
        try {
          rotations.push_back(rotation_from_matrix(g.topLeftCorner<3, 3>()));
        } catch (const Error& e) {
          fail(source, "animation '" + name + "' at " + std::to_string(t) + " s, joint '" + model.nodes[std::size_t(n)].name +
                           "': " + e.what());
        }
        positions.push_back(g.topRightCorner<3, 1>());
      }
    }
    out.push_back({name, start, motion_from_joint_poses(rig, rotations, positions, int(frames), 1.0 / fps)});
  }
  return out;
}

}  // namespace drape::glb
