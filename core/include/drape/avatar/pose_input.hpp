#pragma once
// The avatar encoder's input (docs/avatar-model.md, "Encoder"): per joint the continuous 6-D
// form of its world-aligned local rotation, zero at rest.
#include <vector>

#include "drape/motion/rig.hpp"

namespace drape {

// frames x (6 * joints) float, row-major: x[6j : 6j + 6] = [R[:,0] - e_x; R[:,1] - e_y] of
// joint j's local rotation, a root's with its twist about +Y (its heading) removed. Root
// translation does not enter. The motion must be on the rig's skeleton (check_motion_on_rig).
std::vector<float> pose_input(const Rig& rig, const Motion& motion);

}  // namespace drape
