#pragma once
// Posing an avatar (docs/avatar-model.md, "Posing"): forward kinematics of a world-aligned
// Motion on the rig's skeleton, and linear blend skinning of Gaussians anchored in its rest pose.
#include <span>
#include <vector>

#include "drape/motion/rig.hpp"

namespace drape {

struct JointPose {
  Quat rotation;  // world-aligned global rotation G_j (identity at rest)
  Vec3 position;  // P_j (the joint's rest position at rest)
};

// Throws drape::Error unless the motion's skeleton is the rig's: the same joints, named alike,
// in the same order, with the same parents. `what` starts the message.
void check_motion_on_rig(const Rig& rig, const Motion& motion, const char* what);

// Per frame, every rig joint's pose: G_j = G_parent local_j, P_j = P_parent + G_parent
// translation_j (a root: its local rotation and translation). frames x joints, frame-major.
std::vector<JointPose> posed_joints(const Rig& rig, const Motion& motion);

// In place, for one frame's pose (rig.joint_count() entries): canonical means (N x 3) and
// rotations (N x 4, w x y z) -> posed. A mean becomes sum_j w_j (G_j (x - rest_j) + P_j); a
// rotation the normalized blend of the joints' quaternions (each on the hemisphere of the
// heaviest joint's) times its own. joints and weights are N x 4, each row summing to 1. With
// sh_degree > 0, `sh` (N x (sh_degree + 1)^2 x 3) turns with that blend of the joints'
// rotations (sh_rotation.hpp), so view-dependent colour stays fixed to the body.
void skin_gaussians(const Rig& rig, std::span<const JointPose> pose, std::span<const int> joints,
                    std::span<const float> weights, std::span<float> means, std::span<float> rotations,
                    std::span<float> sh = {}, int sh_degree = 0);

}  // namespace drape
