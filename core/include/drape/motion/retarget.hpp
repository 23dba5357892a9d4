#pragma once
// Moving a motion from one skeleton onto another (both world-aligned, as BVH and
// Rig::skeleton() give them). Joints correspond through the 14 anatomical groups.
#include <vector>

#include "drape/motion/joint_groups.hpp"
#include "drape/motion/motion.hpp"

namespace drape {

// For each target joint, the source joint it follows, or -1. Within a group the joints are
// taken in chain order (by depth) and spread evenly over the source's chain, so a three-joint
// spine follows the first, middle and last of a four-joint one.
std::vector<int> match_joints(const Skeleton& source, const JointGroups& source_groups, const Skeleton& target,
                              const JointGroups& target_groups);

// How a target skeleton follows a source one, fixed by the two rest poses. Each matched target
// joint j takes its source joint's world rotation (relative to rest) times corrections[j], the
// rotation between the two bones' rest directions, so an A-pose rig follows a T-pose clip.
// Unmatched joints keep their parent's rotation. The target's pelvis (shallowest core joint)
// goes to the source pelvis's position times `scale`, the ratio of the pelvis heights above the
// lowest joint at rest (which also converts units), by a translation of `mover`, the root of
// the pelvis's tree. The Blender add-on builds bone constraints from the same plan.
struct RetargetPlan {
  std::vector<int> source_of_target;  // per target joint: its source joint, or -1
  std::vector<Quat> corrections;      // per target joint
  double scale = 1.0;
  int source_pelvis = 0, target_pelvis = 0, mover = 0;
};

RetargetPlan retarget_plan(const Skeleton& source, const JointGroups& source_groups, const Skeleton& target,
                           const JointGroups& target_groups, const std::vector<int>& source_of_target);

// The source motion on the target skeleton, as the plan says.
Motion retarget(const Motion& source, const Skeleton& target, const RetargetPlan& plan);

Motion retarget(const Motion& source, const JointGroups& source_groups, const Skeleton& target,
                const JointGroups& target_groups, const std::vector<int>& source_of_target);

}  // namespace drape
