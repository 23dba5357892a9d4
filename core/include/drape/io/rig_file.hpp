#pragma once
// Rigs from glTF files (.glb, or .gltf with its buffers beside it): the joints of every skin,
// their rest pose from the node hierarchy, and the meshes skinned to them, posed at rest.
#include <string>
#include <utility>
#include <vector>

#include "drape/motion/rig.hpp"

namespace drape {

// A glTF animation of a rig's joints as world-aligned motion on Rig::skeleton() (the joint
// poses through motion_from_joint_poses): LINEAR (slerp for rotations), STEP and CUBICSPLINE
// keys, sampled at a frame rate from the animation's first key (`start`, seconds) to its last.
struct RigAnimation {
  std::string name;
  double start = 0;
  Motion motion;
};

// Throws drape::Error naming the file and what is wrong; never reads out of bounds.
Rig read_rig(const std::string& path);
// The rig of the file and every one of its animations, sampled at `fps`.
std::pair<Rig, std::vector<RigAnimation>> read_rig_animations(const std::string& path, double fps);
// `base_dir`: where a .gltf's external buffers may be read from (empty: none).
Rig parse_rig(const std::vector<unsigned char>& bytes, const std::string& source, const std::string& base_dir = "");

}  // namespace drape
