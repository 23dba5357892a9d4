#include "drape/dynamics/pose_features.hpp"

#include <cmath>

#include "drape/error.hpp"

namespace drape {
namespace {

struct Kinematics {
  std::vector<Vec3> xi, omega, alpha, eta;  // frames x grouped joints
};

}  // namespace

FeatureMatrix pose_features(const PoseSequence& p, const JointGroups& groups, const Vec3& up_in) {
  if (p.frames < 1 || p.joints < 1 || !p.rotations) throw Error("pose features need at least one frame and one joint");
  if (int(p.parents.size()) != p.joints) throw Error("pose features: parents must list every joint");
  if (int(groups.group_of_joint.size()) != p.joints)
    throw Error("pose features: the joint groups were made for " + std::to_string(groups.group_of_joint.size()) +
                " joints, the poses have " + std::to_string(p.joints));
  if (!p.reference.empty() && int(p.reference.size()) != p.joints)
    throw Error("pose features: the reference pose must give one rotation per joint");
  if (!(p.frame_time > 0) || !std::isfinite(p.frame_time)) throw Error("pose features: frame time must be positive");
  if (!up_in.allFinite() || up_in.norm() < 1e-9) throw Error("pose features: up axis must be a non-zero vector");
  const Vec3 up = up_in.normalized();
  for (int j = 0; j < p.joints; ++j)
    if (p.parents[j] >= j || p.parents[j] < -1) throw Error("pose features: a parent must precede its child");

  const int T = p.frames, J = p.joints;
  for (std::size_t i = 0; i < std::size_t(T) * J; ++i)
    if (!p.rotations[i].coeffs().allFinite() || std::abs(p.rotations[i].squaredNorm() - 1) > 1e-3)
      throw Error("pose features: rotation at frame " + std::to_string(i / J) + ", joint " + std::to_string(i % J) +
                  " is not a finite unit quaternion");

  // The pelvis is the shallowest joint of the core group. Every other grouped joint enters
  // through its rotation relative to its nearest grouped ancestor (so ungrouped joints in
  // between, like CMU's hip offsets, are composed in), or relative to the pelvis when it has
  // none (legs hanging beside the pelvis off a non-deforming root).
  std::vector<int> depth(J), anchor(J, -1), joints;
  for (int j = 0; j < J; ++j) depth[j] = p.parents[j] < 0 ? 0 : depth[p.parents[j]] + 1;
  int pelvis = -1;
  for (int j = 0; j < J; ++j)
    if (groups.group_of_joint[j] == kCoreGroup && (pelvis < 0 || depth[j] < depth[pelvis])) pelvis = j;
  if (pelvis < 0) throw Error("pose features: joint group 'core' is empty");
  for (int j = 0; j < J; ++j) {
    if (groups.group_of_joint[j] < 0) continue;
    joints.push_back(j);
    if (j == pelvis) continue;
    anchor[j] = pelvis;
    for (int a = p.parents[j]; a >= 0; a = p.parents[a])
      if (groups.group_of_joint[a] >= 0) {
        anchor[j] = a;
        break;
      }
  }
  const int G = int(joints.size());

  // World rotations, frame by frame, and of the reference pose.
  const auto ref = [&](int j) { return p.reference.empty() ? Quat::Identity() : p.reference[j]; };
  std::vector<Quat> world(std::size_t(T) * J), world_ref(J);
  for (int j = 0; j < J; ++j) world_ref[j] = p.parents[j] < 0 ? ref(j) : (world_ref[p.parents[j]] * ref(j)).normalized();
  for (int t = 0; t < T; ++t) {
    Quat* w = world.data() + std::size_t(t) * J;
    const Quat* r = p.rotations + std::size_t(t) * J;
    for (int j = 0; j < J; ++j) w[j] = p.parents[j] < 0 ? r[j] : (w[p.parents[j]] * r[j]).normalized();
  }

  Kinematics k;
  const std::size_t n = std::size_t(T) * G;
  k.xi.resize(n);
  k.omega.assign(n, Vec3::Zero());
  k.alpha.assign(n, Vec3::Zero());
  k.eta.assign(n, Vec3::Zero());
  const double inv_dt = 1.0 / p.frame_time;
  for (int i = 0; i < G; ++i) {
    const int j = joints[i];
    // The pelvis keeps its world rotation; xi drops its heading about `up`.
    const auto relative = [&](const Quat* w) { return j == pelvis ? w[j] : (w[anchor[j]].conjugate() * w[j]).normalized(); };
    const Quat rest = j == pelvis ? remove_twist(world_ref[j], up) : relative(world_ref.data());
    Quat prev;
    for (int t = 0; t < T; ++t) {
      const Quat cur = relative(world.data() + std::size_t(t) * J);
      const Quat pose = j == pelvis ? remove_twist(cur, up) : cur;
      k.xi[std::size_t(t) * G + i] = so3_log(rest.conjugate() * pose);
      if (t > 0) k.omega[std::size_t(t) * G + i] = so3_log(prev.conjugate() * cur) * inv_dt;
      prev = cur;
    }
    if (T > 1) k.omega[i] = k.omega[std::size_t(G) + i];
    for (int t = 1; t < T; ++t)
      k.alpha[std::size_t(t) * G + i] = (k.omega[std::size_t(t) * G + i] - k.omega[std::size_t(t - 1) * G + i]) * inv_dt;
    for (int t = 1; t < T; ++t)
      k.eta[std::size_t(t) * G + i] = (k.alpha[std::size_t(t) * G + i] - k.alpha[std::size_t(t - 1) * G + i]) * inv_dt;
  }

  std::array<std::vector<int>, kGroupCount> members;  // indices into `joints`
  for (int i = 0; i < G; ++i) members[groups.group_of_joint[joints[i]]].push_back(i);
  for (int g = 0; g < kGroupCount; ++g)
    if (members[g].empty()) throw Error("pose features: joint group '" + std::string(kGroupNames[g]) + "' is empty");

  FeatureMatrix f(T, kPoseFeatureCount);
  for (int t = 0; t < T; ++t) {
    std::array<double, kGroupCount> mean_omega{}, mean_alpha{};
    for (int g = 0; g < kGroupCount; ++g) {
      double m_xi = 0, m_om = 0, m_al = 0, m_et = 0;
      Vec3 s_xi = Vec3::Zero(), s_om = Vec3::Zero();
      for (int i : members[g]) {
        const std::size_t at = std::size_t(t) * G + i;
        m_xi += k.xi[at].norm();
        m_om += k.omega[at].norm();
        m_al += k.alpha[at].norm();
        m_et += k.eta[at].norm();
        s_xi += k.xi[at];
        s_om += k.omega[at];
      }
      const double inv = 1.0 / double(members[g].size());
      mean_omega[g] = m_om * inv;
      mean_alpha[g] = m_al * inv;
      float* row = &f(t, 6 * g);
      row[0] = float(m_xi * inv);
      row[1] = float(m_om * inv);
      row[2] = float(m_al * inv);
      row[3] = float(m_et * inv);
      row[4] = float((s_xi * inv).norm());
      row[5] = float((s_om * inv).norm());
    }
    for (int pair = 0; pair < kBilateralPairs; ++pair) {
      f(t, 6 * kGroupCount + 2 * pair) = float(mean_omega[2 * pair] - mean_omega[2 * pair + 1]);
      f(t, 6 * kGroupCount + 2 * pair + 1) = float(mean_alpha[2 * pair] - mean_alpha[2 * pair + 1]);
    }
  }
  return f;
}

FeatureMatrix pose_features(const Motion& m, const JointGroups& groups, const Vec3& up) {
  m.validate();
  PoseSequence p;
  p.frames = m.frames;
  p.joints = m.joints();
  p.rotations = m.rotations.data();
  p.parents = m.skeleton.parents;
  p.frame_time = m.frame_time;
  return pose_features(p, groups, up);
}

}  // namespace drape
