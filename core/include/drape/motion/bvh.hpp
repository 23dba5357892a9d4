#pragma once
// BVH motion files: hierarchy, End Sites, any channel order, per-frame local rotations and
// translations. Rotation channels compose in the order listed (Zrotation Xrotation Yrotation
// means R = Rz * Rx * Ry). A joint with position channels takes them as its local translation;
// one without keeps its offset.
#include <string>
#include <string_view>

#include "drape/motion/motion.hpp"

namespace drape {

Motion read_bvh(const std::string& path);
// `source_name` names the text in error messages.
Motion parse_bvh(std::string_view text, const std::string& source_name = "<bvh>");

// Writes root position channels and ZXY rotation channels for every joint.
std::string format_bvh(const Motion& motion);
void write_bvh(const std::string& path, const Motion& motion);

}  // namespace drape
