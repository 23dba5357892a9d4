#include "drape/avatar/skinning.hpp"

#include <cmath>
#include <string>

#include "drape/error.hpp"
#include "drape/render/sh_rotation.hpp"

namespace drape {

void check_motion_on_rig(const Rig& rig, const Motion& motion, const char* what) {
  const std::string at(what);
  if (motion.joints() != rig.joint_count())
    throw Error(at + ": the motion has " + std::to_string(motion.joints()) + " joints, the rig " +
                std::to_string(rig.joint_count()) + " (the motion must be on the rig's own skeleton)");
  for (int j = 0; j < rig.joint_count(); ++j) {
    if (motion.skeleton.joint_names[j] != rig.joint_names[j])
      throw Error(at + ": motion joint " + std::to_string(j) + " is '" + motion.skeleton.joint_names[j] +
                  "', the rig's is '" + rig.joint_names[j] + "'");
    if (motion.skeleton.parents[j] != rig.parents[j])
      throw Error(at + ": joint '" + rig.joint_names[j] + "' has another parent in the motion than in the rig");
  }
}

std::vector<JointPose> posed_joints(const Rig& rig, const Motion& motion) {
  rig.validate();
  motion.validate();
  check_motion_on_rig(rig, motion, "posed joints");
  const int J = rig.joint_count();
  std::vector<JointPose> out(std::size_t(motion.frames) * J);
  for (int f = 0; f < motion.frames; ++f) {
    JointPose* pose = &out[std::size_t(f) * J];
    for (int j = 0; j < J; ++j) {  // a parent precedes its children
      const int parent = rig.parents[j];
      const Quat& local = motion.rotation(f, j);
      const Vec3& translation = motion.translation(f, j);
      if (parent < 0) {
        pose[j] = {local.normalized(), translation};
      } else {
        pose[j].rotation = (pose[parent].rotation * local).normalized();
        pose[j].position = pose[parent].position + pose[parent].rotation * translation;
      }
    }
  }
  return out;
}

void skin_gaussians(const Rig& rig, std::span<const JointPose> pose, std::span<const int> joints,
                    std::span<const float> weights, std::span<float> means, std::span<float> rotations,
                    std::span<float> sh, int sh_degree) {
  const int J = rig.joint_count();
  if (rig.rest_positions.size() != std::size_t(J)) throw Error("skin Gaussians: the rig's arrays disagree on the joint count");
  if (pose.size() != std::size_t(J))
    throw Error("skin Gaussians: the pose has " + std::to_string(pose.size()) + " joints, the rig " + std::to_string(J));
  if (means.size() % 3 != 0) throw Error("skin Gaussians: means must hold 3 values per Gaussian");
  const std::size_t n = means.size() / 3;
  if (rotations.size() != 4 * n) throw Error("skin Gaussians: rotations must hold 4 values (w, x, y, z) per Gaussian");
  if (joints.size() != 4 * n || weights.size() != 4 * n)
    throw Error("skin Gaussians: joints and weights must hold 4 values per Gaussian");
  const std::size_t sh_values = 3 * std::size_t((sh_degree + 1) * (sh_degree + 1));
  if (sh_degree < 0 || sh_degree > 3) throw Error("skin Gaussians: sh_degree must be 0..3");
  if (sh_degree > 0 && sh.size() != sh_values * n)
    throw Error("skin Gaussians: sh must hold " + std::to_string(sh_values) + " values per Gaussian");
  std::vector<Quat> G(pose.size());  // unit, whatever scale the caller's quaternions have
  for (int j = 0; j < J; ++j) {
    const double norm = pose[j].rotation.norm();
    if (!std::isfinite(norm) || norm < 1e-6 || !pose[j].position.allFinite())
      throw Error("skin Gaussians: joint '" + rig.joint_names[j] + "' has a zero or non-finite pose");
    G[j] = pose[j].rotation.normalized();
  }

  // Validate everything first, so an error leaves the Gaussians untouched.
  const auto who = [](std::size_t k) { return "skin Gaussians: Gaussian " + std::to_string(k); };
  for (std::size_t k = 0; k < n; ++k) {
    double sum = 0;
    for (int s = 0; s < 4; ++s) {
      const int j = joints[4 * k + s];
      const float w = weights[4 * k + s];
      if (j < 0 || j >= J)
        throw Error(who(k) + " has joint index " + std::to_string(j) + ", the rig has " + std::to_string(J) + " joints");
      if (!std::isfinite(w) || w < 0) throw Error(who(k) + " has a negative or non-finite weight");
      sum += w;
    }
    if (std::abs(sum - 1) > 1e-3) throw Error(who(k) + "'s weights sum to " + std::to_string(sum) + ", not 1");
    const float* m = &means[3 * k];
    const float* q = &rotations[4 * k];
    if (!std::isfinite(m[0]) || !std::isfinite(m[1]) || !std::isfinite(m[2]))
      throw Error(who(k) + " has a non-finite mean");
    const double norm = Eigen::Vector4d(q[0], q[1], q[2], q[3]).norm();
    if (!std::isfinite(norm) || norm < 1e-6) throw Error(who(k) + " has a zero or non-finite rotation");
  }

  for (std::size_t k = 0; k < n; ++k) {
    const int* jk = &joints[4 * k];
    const float* wk = &weights[4 * k];
    float* m = &means[3 * k];
    float* q = &rotations[4 * k];
    const Vec3 x(m[0], m[1], m[2]);
    int heaviest = 0;
    for (int s = 1; s < 4; ++s)
      if (wk[s] > wk[heaviest]) heaviest = s;
    const Quat& reference = G[jk[heaviest]];
    Vec3 mean = Vec3::Zero();
    Eigen::Vector4d blend = Eigen::Vector4d::Zero();
    for (int s = 0; s < 4; ++s) {
      const double w = wk[s];
      if (w == 0) continue;
      const Quat& g = G[jk[s]];
      mean += w * (g * (x - rig.rest_positions[jk[s]]) + pose[jk[s]].position);
      // q and -q are one rotation: blend them on the reference's hemisphere, or opposite
      // signs cancel out.
      blend += (g.dot(reference) < 0 ? -w : w) * g.coeffs();
    }
    const Quat joint_rotation = Quat(blend).normalized();
    const Quat posed = (joint_rotation * Quat(q[0], q[1], q[2], q[3]).normalized()).normalized();
    if (sh_degree > 0) rotate_sh(sh_degree, joint_rotation.toRotationMatrix(), &sh[sh_values * k + 3]);
    for (int c = 0; c < 3; ++c) m[c] = float(mean[c]);
    q[0] = float(posed.w());
    q[1] = float(posed.x());
    q[2] = float(posed.y());
    q[3] = float(posed.z());
  }
}

}  // namespace drape
