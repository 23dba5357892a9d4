#include "drape/motion/rig.hpp"

#include <cmath>
#include <set>

#include "drape/error.hpp"

namespace drape {

void RigMesh::validate(int joint_count) const {
  const std::size_t n = vertices();
  const std::string what = "mesh '" + name + "'";
  if (positions.size() != 3 * n || n == 0) throw Error(what + " has no vertices");
  if (!normals.empty() && normals.size() != 3 * n) throw Error(what + ": one normal per vertex is needed");
  if (!uvs.empty() && uvs.size() != 2 * n) throw Error(what + ": one UV per vertex is needed");
  if (joints.size() != 4 * n || weights.size() != 4 * n) throw Error(what + ": four joints and weights per vertex are needed");
  if (triangles.size() % 3 != 0) throw Error(what + ": triangle indices must come in threes");
  if (triangle_parts.size() != triangles.size() / 3) throw Error(what + ": one part index per triangle is needed");
  for (float v : positions)
    if (!std::isfinite(v)) throw Error(what + " has a non-finite vertex position");
  for (float v : normals)
    if (!std::isfinite(v)) throw Error(what + " has a non-finite normal");
  for (float v : uvs)
    if (!std::isfinite(v)) throw Error(what + " has a non-finite UV");
  for (std::size_t i = 0; i < joints.size(); ++i)
    if (joints[i] < 0 || joints[i] >= joint_count || !std::isfinite(weights[i]) || weights[i] < 0)
      throw Error(what + ": vertex " + std::to_string(i / 4) + " has an invalid joint index or weight");
  for (std::uint32_t t : triangles)
    if (t >= n) throw Error(what + ": a triangle refers to vertex " + std::to_string(t) + " of " + std::to_string(n));
  if (!part_materials.empty())
    for (int part : triangle_parts)
      if (part < 0 || std::size_t(part) >= part_materials.size())
        throw Error(what + ": a triangle's part " + std::to_string(part) + " has no material entry");
}

void Rig::validate() const {
  const std::size_t J = joint_names.size();
  if (J == 0) throw Error("rig has no joints");
  if (parents.size() != J || rest_rotations.size() != J || rest_positions.size() != J)
    throw Error("rig arrays disagree on the joint count");
  std::set<std::string> seen;
  for (std::size_t j = 0; j < J; ++j) {
    if (joint_names[j].empty()) throw Error("rig joint " + std::to_string(j) + " has no name");
    if (!seen.insert(joint_names[j]).second) throw Error("rig joint name '" + joint_names[j] + "' is used twice");
    if (parents[j] < -1 || parents[j] >= int(j))
      throw Error("rig joint '" + joint_names[j] + "' has a parent that does not precede it");
    if (!rest_rotations[j].coeffs().allFinite() || std::abs(rest_rotations[j].squaredNorm() - 1) > 1e-3 ||
        !rest_positions[j].allFinite())
      throw Error("rig joint '" + joint_names[j] + "' has a non-finite or non-unit rest transform");
  }
  for (const RigMesh& m : meshes) {
    m.validate(int(J));
    for (int k : m.part_materials)
      if (k < -1 || k >= int(materials.size()))
        throw Error("mesh '" + m.name + "' names material " + std::to_string(k) + " of " + std::to_string(materials.size()));
  }
  for (const RigMaterial& mat : materials) {
    const std::string what = "material '" + mat.name + "'";
    if (mat.base_color_texture < -1 || mat.base_color_texture >= int(textures.size()))
      throw Error(what + " names texture " + std::to_string(mat.base_color_texture) + " of " + std::to_string(textures.size()));
    for (float v : mat.base_color)
      if (!(v >= 0 && v <= 1)) throw Error(what + ": its base colour factor is not in [0, 1]");
    if (!(mat.metallic >= 0 && mat.metallic <= 1 && mat.roughness >= 0 && mat.roughness <= 1 && mat.alpha_cutoff >= 0))
      throw Error(what + ": metallic and roughness must be in [0, 1] and the alpha cutoff at least 0");
    if (mat.alpha_mode != "OPAQUE" && mat.alpha_mode != "MASK" && mat.alpha_mode != "BLEND")
      throw Error(what + ": alpha mode '" + mat.alpha_mode + "' is none of OPAQUE, MASK, BLEND");
  }
}

Skeleton Rig::skeleton() const {
  Skeleton s;
  s.joint_names = joint_names;
  s.parents = parents;
  for (int j = 0; j < joint_count(); ++j)
    s.offsets.push_back(parents[j] < 0 ? rest_positions[j] : Vec3(rest_positions[j] - rest_positions[parents[j]]));
  return s;
}

Motion motion_from_joint_poses(const Rig& rig, const std::vector<Quat>& rotations, const std::vector<Vec3>& positions,
                               int frames, double frame_time) {
  rig.validate();
  const int J = rig.joint_count();
  if (frames < 1) throw Error("joint poses: no frames");
  if (rotations.size() != std::size_t(frames) * J || positions.size() != rotations.size())
    throw Error("joint poses: need frames x " + std::to_string(J) + " rotations and positions");
  Motion m;
  m.skeleton = rig.skeleton();
  m.frames = frames;
  m.frame_time = frame_time;
  m.rotations.resize(rotations.size());
  m.translations.resize(rotations.size());
  std::vector<Quat> global(J);
  for (int f = 0; f < frames; ++f) {
    const std::size_t row = std::size_t(f) * J;
    for (int j = 0; j < J; ++j) {
      const Quat& q = rotations[row + j];
      const Vec3& p = positions[row + j];
      if (!q.coeffs().allFinite() || q.norm() < 1e-6 || !p.allFinite())
        throw Error("joint poses: frame " + std::to_string(f) + ", joint '" + rig.joint_names[j] +
                    "' has a non-finite or zero rotation");
      global[j] = (q.normalized() * rig.rest_rotations[j].conjugate()).normalized();
      const int parent = rig.parents[j];
      if (parent < 0) {
        m.rotations[row + j] = global[j];
        m.translations[row + j] = p;
      } else {
        m.rotations[row + j] = (global[parent].conjugate() * global[j]).normalized();
        m.translations[row + j] = global[parent].conjugate() * (p - positions[row + parent]);
      }
    }
  }
  m.validate();
  return m;
}

BonePoses bone_poses_from_motion(const Rig& rig, const Motion& motion) {
  rig.validate();
  motion.validate();
  const int J = rig.joint_count();
  if (motion.joints() != J) throw Error("bone poses: the motion has " + std::to_string(motion.joints()) +
                                        " joints, the rig " + std::to_string(J));
  const Skeleton rest = rig.skeleton();
  BonePoses out;
  out.frames = motion.frames;
  out.joints = J;
  out.rotations.resize(motion.rotations.size());
  out.translations.resize(motion.rotations.size());
  for (int f = 0; f < motion.frames; ++f)
    for (int j = 0; j < J; ++j) {
      const Quat& r = rig.rest_rotations[j];
      const std::size_t i = std::size_t(f) * J + j;
      out.rotations[i] = (r.conjugate() * motion.rotations[i] * r).normalized();
      // Keep each joint's quaternions on one hemisphere, so keys interpolate the short way.
      if (f > 0 && out.rotations[i].dot(out.rotations[i - std::size_t(J)]) < 0) out.rotations[i].coeffs() *= -1;
      out.translations[i] = r.conjugate() * (motion.translations[i] - rest.offsets[j]);
    }
  return out;
}

}  // namespace drape
