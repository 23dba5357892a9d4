#pragma once
// A rig: joints with a rest pose in rig space (glTF axes: Y up, metres), and meshes skinned to
// them. Also the conversions between a rig's posed joints and the world-aligned Motion that
// pose features read, and the bone-local poses an armature (Blender's) is keyed with.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "drape/motion/motion.hpp"

namespace drape {

struct RigMesh {
  std::string name;
  std::vector<float> positions;          // vertices x 3, the rest pose in rig space
  std::vector<float> normals;            // vertices x 3, or empty
  std::vector<float> uvs;                // vertices x 2 (glTF: v grows downwards), or empty
  std::vector<int> joints;               // vertices x 4, indices into the rig's joints
  std::vector<float> weights;            // vertices x 4, rows sum to 1
  std::vector<std::uint32_t> triangles;  // triangles x 3
  std::vector<int> triangle_parts;       // per triangle, the glTF primitive it came from
  std::vector<int> part_materials;       // per part, its index in Rig::materials or -1 (empty: none)

  std::size_t vertices() const { return positions.size() / 3; }
  void validate(int joint_count) const;  // throws drape::Error naming the mesh
};

// A glTF texture's image as the file holds it: encoded bytes (PNG, JPEG; decoded by whoever
// shows it), or a URI relative to the glTF file for an image kept beside it.
struct RigTexture {
  std::string name, mime_type, uri;
  std::vector<unsigned char> encoded;
};

// The parts of a glTF metallic-roughness material a viewer needs to show a character's colours.
struct RigMaterial {
  std::string name;
  std::array<float, 4> base_color{1, 1, 1, 1};  // linear RGBA factor
  int base_color_texture = -1;                  // index into Rig::textures, multiplied by the factor
  float metallic = 1, roughness = 1;
  std::string alpha_mode = "OPAQUE";  // OPAQUE, MASK or BLEND
  float alpha_cutoff = 0.5f;
  bool double_sided = false;
};

struct Rig {
  std::vector<std::string> joint_names;  // unique, non-empty
  std::vector<int> parents;              // -1 for a root; a parent precedes its children
  std::vector<Quat> rest_rotations;      // rig-space rotation of each joint at rest
  std::vector<Vec3> rest_positions;      // rig-space position of each joint at rest
  std::vector<RigMesh> meshes;
  std::vector<RigMaterial> materials;
  std::vector<RigTexture> textures;

  int joint_count() const { return static_cast<int>(joint_names.size()); }
  void validate() const;
  // The rest pose as a world-aligned skeleton: identity rotations, offsets between rest
  // positions (a root's offset is its rest position).
  Skeleton skeleton() const;
};

// World-aligned motion from posed joints: rotations[f * J + j] is joint j's rig-space rotation
// at frame f (its rest rotation when unposed), positions likewise. Local rotation of a joint =
// G_parent^-1 G_joint with G = posed * rest^-1, so at rest every local rotation is identity.
Motion motion_from_joint_poses(const Rig& rig, const std::vector<Quat>& rotations, const std::vector<Vec3>& positions,
                               int frames, double frame_time);

// The inverse, in the bone-local form an armature stores: per frame and joint the rotation and
// translation relative to the joint's rest, in the joint's own rest frame
// (rest_j^-1 * local_j * rest_j, and rest_j^-1 * (translation_j - offset_j)). A joint's
// quaternions keep one sign from frame to frame.
struct BonePoses {
  int frames = 0, joints = 0;
  std::vector<Quat> rotations;     // frames x joints
  std::vector<Vec3> translations;  // frames x joints
};
BonePoses bone_poses_from_motion(const Rig& rig, const Motion& motion);

}  // namespace drape
