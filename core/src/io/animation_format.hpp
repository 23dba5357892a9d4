#pragma once
// Format code for glTF animations of a rig's joints: sampled into world-aligned motion on the
// rig's skeleton. Used by rig_file.cpp.
#include <string>
#include <vector>

#include "drape/io/rig_file.hpp"
#include "glb.hpp"

namespace drape::glb {

// Every animation that moves a node (morph weights aside), sampled at `fps` from its first key
// to its last; nodes without channels keep their own pose. `rig` is read_rig's of the model.
std::vector<RigAnimation> read_animations(const tinygltf::Model& model, const Rig& rig, const std::string& source,
                                          double fps);

}  // namespace drape::glb
