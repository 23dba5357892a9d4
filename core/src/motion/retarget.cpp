#include "drape/motion/retarget.hpp"

#include <algorithm>
#include <cmath>

#include "drape/error.hpp"

namespace drape {
namespace {

std::vector<int> depths(const Skeleton& s) {
  std::vector<int> d(std::size_t(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) d[j] = s.parents[j] < 0 ? 0 : d[s.parents[j]] + 1;
  return d;
}

// Grouped joints of one group in chain order (shallowest first; ties by index).
std::vector<int> chain(const Skeleton& s, const JointGroups& g, int group) {
  std::vector<int> joints = g.joints_in(group);
  const std::vector<int> d = depths(s);
  std::stable_sort(joints.begin(), joints.end(), [&](int a, int b) { return d[a] < d[b]; });
  return joints;
}

std::vector<Vec3> rest_positions(const Skeleton& s) {
  std::vector<Vec3> p(std::size_t(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) p[j] = s.parents[j] < 0 ? s.offsets[j] : Vec3(p[s.parents[j]] + s.offsets[j]);
  return p;
}

int pelvis_of(const Skeleton& s, const JointGroups& g) {
  const std::vector<int> c = chain(s, g, kCoreGroup);
  if (c.empty()) throw Error("retarget: joint group 'core' is empty");
  return c.front();
}

// Height of the pelvis above the lowest joint at rest, along +Y.
double pelvis_height(const Skeleton& s, const JointGroups& g) {
  const std::vector<Vec3> p = rest_positions(s);
  double low = p[0].y();
  for (const Vec3& x : p) low = std::min(low, x.y());
  return p[std::size_t(pelvis_of(s, g))].y() - low;
}

bool is_descendant(const Skeleton& s, int joint, int ancestor) {
  for (int a = s.parents[joint]; a >= 0; a = s.parents[a])
    if (a == ancestor) return true;
  return false;
}

}  // namespace

std::vector<int> match_joints(const Skeleton& source, const JointGroups& source_groups, const Skeleton& target,
                              const JointGroups& target_groups) {
  if (int(source_groups.group_of_joint.size()) != source.joint_count() ||
      int(target_groups.group_of_joint.size()) != target.joint_count())
    throw Error("retarget: joint groups were made for another skeleton");
  std::vector<int> match(std::size_t(target.joint_count()), -1);
  for (int g = 0; g < kGroupCount; ++g) {
    const std::vector<int> s = chain(source, source_groups, g), t = chain(target, target_groups, g);
    if (s.empty() || t.empty())
      throw Error("retarget: joint group '" + std::string(kGroupNames[g]) + "' is empty on the " +
                  (s.empty() ? "source" : "target") + " skeleton");
    for (std::size_t k = 0; k < t.size(); ++k) {
      const std::size_t pick = t.size() == 1 ? 0 : (k * (s.size() - 1) + (t.size() - 1) / 2) / (t.size() - 1);
      match[std::size_t(t[k])] = s[pick];
    }
  }
  return match;
}

RetargetPlan retarget_plan(const Skeleton& source, const JointGroups& source_groups, const Skeleton& target,
                           const JointGroups& target_groups, const std::vector<int>& source_of_target) {
  const int J = target.joint_count(), S = source.joint_count();
  if (int(target.parents.size()) != J || int(target.offsets.size()) != J)
    throw Error("retarget: the target skeleton's arrays disagree on the joint count");
  for (int j = 0; j < J; ++j)
    if (target.parents[j] < -1 || target.parents[j] >= j)
      throw Error("retarget: target joint '" + target.joint_names[j] + "' has a parent that does not precede it");
  if (int(source_groups.group_of_joint.size()) != S || int(target_groups.group_of_joint.size()) != J)
    throw Error("retarget: joint groups were made for another skeleton");
  if (int(source_of_target.size()) != J) throw Error("retarget: the joint match must list every target joint");
  for (int m : source_of_target)
    if (m < -1 || m >= S) throw Error("retarget: the joint match names a source joint that does not exist");
  const std::vector<Vec3> src_rest = rest_positions(source), tgt_rest = rest_positions(target);

  RetargetPlan plan;
  plan.source_of_target = source_of_target;
  // Rest-direction corrections: a bone points at its nearest matched descendant, preferring one
  // in its own group, then one in the core or head groups (so a chest points up its neck, not
  // along an arm). Joints with none inherit their parent's correction.
  plan.corrections.assign(std::size_t(J), Quat::Identity());
  for (int j = 0; j < J; ++j) {
    if (target.parents[j] >= 0) plan.corrections[j] = plan.corrections[target.parents[j]];
    if (source_of_target[j] < 0) continue;
    int best = -1, best_rank = 3;
    for (int d = j + 1; d < J; ++d) {
      if (source_of_target[d] < 0 || source_of_target[d] == source_of_target[j] || !is_descendant(target, d, j)) continue;
      const int gd = target_groups.group_of_joint[d], gj = target_groups.group_of_joint[j];
      const int rank = gd == gj ? 0 : (gd == kCoreGroup || gd == kCoreGroup + 1) ? 1 : 2;
      if (rank < best_rank) best = d, best_rank = rank;
    }
    if (best < 0) continue;
    const Vec3 t_dir = tgt_rest[best] - tgt_rest[j];
    const Vec3 s_dir = src_rest[source_of_target[best]] - src_rest[source_of_target[j]];
    if (t_dir.norm() > 1e-9 && s_dir.norm() > 1e-9) plan.corrections[j] = Quat::FromTwoVectors(t_dir, s_dir);
  }

  plan.source_pelvis = pelvis_of(source, source_groups);
  plan.target_pelvis = pelvis_of(target, target_groups);
  const double src_height = pelvis_height(source, source_groups);
  plan.scale = src_height > 1e-9 ? pelvis_height(target, target_groups) / src_height : 1.0;
  plan.mover = plan.target_pelvis;
  while (target.parents[plan.mover] >= 0) plan.mover = target.parents[plan.mover];
  return plan;
}

Motion retarget(const Motion& source, const Skeleton& target, const RetargetPlan& plan) {
  source.validate();
  const int J = target.joint_count(), S = source.joints();
  if (int(plan.source_of_target.size()) != J || int(plan.corrections.size()) != J)
    throw Error("retarget: the plan was made for another target skeleton");
  for (int m : plan.source_of_target)
    if (m >= S) throw Error("retarget: the plan was made for another source skeleton");
  Motion out;
  out.skeleton = target;
  out.frames = source.frames;
  out.frame_time = source.frame_time;
  out.rotations.resize(std::size_t(source.frames) * J);
  out.translations.resize(out.rotations.size());
  std::vector<Quat> src_global(static_cast<std::size_t>(S)), global(static_cast<std::size_t>(J));
  std::vector<Vec3> src_pos(static_cast<std::size_t>(S)), pos(static_cast<std::size_t>(J));
  for (int f = 0; f < source.frames; ++f) {
    for (int j = 0; j < S; ++j) {
      const int p = source.skeleton.parents[j];
      src_global[j] = p < 0 ? source.rotation(f, j) : src_global[p] * source.rotation(f, j);
      src_pos[j] = p < 0 ? source.translation(f, j) : Vec3(src_pos[p] + src_global[p] * source.translation(f, j));
    }
    const std::size_t row = std::size_t(f) * J;
    for (int j = 0; j < J; ++j) {
      const int p = target.parents[j], m = plan.source_of_target[j];
      global[j] = m >= 0 ? (src_global[m] * plan.corrections[j]).normalized() : p < 0 ? Quat::Identity() : global[p];
      out.rotations[row + j] = p < 0 ? global[j] : (global[p].conjugate() * global[j]).normalized();
      out.translations[row + j] = target.offsets[j];
      pos[j] = p < 0 ? target.offsets[j] : Vec3(pos[p] + global[p] * target.offsets[j]);
    }
    // The pelvis goes where the source's does by moving the root of its tree, so joints that
    // hang from that root beside the pelvis (Quaternius's legs) come along.
    out.translations[row + plan.mover] += plan.scale * src_pos[plan.source_pelvis] - pos[plan.target_pelvis];
  }
  out.validate();
  return out;
}

Motion retarget(const Motion& source, const JointGroups& source_groups, const Skeleton& target,
                const JointGroups& target_groups, const std::vector<int>& source_of_target) {
  return retarget(source, target, retarget_plan(source.skeleton, source_groups, target, target_groups, source_of_target));
}

}  // namespace drape
