#pragma once
// Format code for rigs inside glTF: reading one from a parsed model, adding one to a file being
// written. Shared by rig_file.cpp (any glTF) and avatar_file.cpp (the avatar's own rig).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "drape/motion/rig.hpp"
#include "glb.hpp"

namespace drape::glb {

// The node tree, checked (children exist, one parent each, no cycle), with each node's global
// transform as the file poses it.
struct Hierarchy {
  std::vector<int> parent;  // per node
  std::vector<int> order;   // every node reachable from a root, parents first
  std::vector<Eigen::Matrix4d> global;
};
Hierarchy hierarchy(const tinygltf::Model& model, const std::string& source);

bool has_rig(const tinygltf::Model& model);
Rig read_rig(const tinygltf::Model& model, const std::string& source);
// The node of each of read_rig's joints, in its order.
std::vector<int> joint_nodes(const tinygltf::Model& model, const Hierarchy& h, const std::string& source);
// Joints become nodes (local rest transforms), one skin over all of them whose inverse bind
// matrices undo the rest pose, and one mesh per RigMesh with a primitive per part.
void add_rig(Writer& writer, const Rig& rig);

}  // namespace drape::glb
