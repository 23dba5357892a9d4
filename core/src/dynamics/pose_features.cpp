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

  // Grouped joints, and which of them stand at the top of the grouped hierarchy.
  std::vector<int> joints;
  std::vector<bool> top;
  for (int j = 0; j < p.joints; ++j) {
    if (groups.group_of_joint[j] < 0) continue;
    bool has_grouped_ancestor = false;
    for (int a = p.parents[j]; a >= 0; a = p.parents[a]) has_grouped_ancestor |= groups.group_of_joint[a] >= 0;
    joints.push_back(j);
    top.push_back(!has_grouped_ancestor);
  }
  const int T = p.frames, G = int(joints.size());
  const auto rot = [&](int t, int j) -> const Quat& { return p.rotations[std::size_t(t) * p.joints + j]; };
  const auto ref = [&](int j) { return p.reference.empty() ? Quat::Identity() : p.reference[j]; };
  for (std::size_t i = 0; i < std::size_t(T) * p.joints; ++i)
    if (!p.rotations[i].coeffs().allFinite() || std::abs(p.rotations[i].squaredNorm() - 1) > 1e-3)
      throw Error("pose features: rotation at frame " + std::to_string(i / p.joints) + ", joint " +
                  std::to_string(i % p.joints) + " is not a finite unit quaternion");

  // World rotation of a top joint: its local rotation composed with its (ungrouped) ancestors'.
  const auto world = [&](int t, int j, bool rest) {
    Quat q = rest ? ref(j) : rot(t, j);
    for (int a = p.parents[j]; a >= 0; a = p.parents[a]) q = (rest ? ref(a) : rot(t, a)) * q;
    return q.normalized();
  };

  Kinematics k;
  const std::size_t n = std::size_t(T) * G;
  k.xi.resize(n);
  k.omega.assign(n, Vec3::Zero());
  k.alpha.assign(n, Vec3::Zero());
  k.eta.assign(n, Vec3::Zero());
  const double inv_dt = 1.0 / p.frame_time;
  for (int i = 0; i < G; ++i) {
    const int j = joints[i];
    const Quat rest = top[i] ? remove_twist(world(0, j, true), up) : ref(j);
    Quat prev;
    for (int t = 0; t < T; ++t) {
      const Quat cur = top[i] ? world(t, j, false) : rot(t, j);
      const Quat pose = top[i] ? remove_twist(cur, up) : cur;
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
