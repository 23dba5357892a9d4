#pragma once
// f_pose in R^96 (supplement, "Pose features"): per group four mean magnitudes of xi, omega,
// alpha, eta and two signed statistics, then per bilateral pair the left-minus-right
// differences of the omega and alpha magnitudes.
//
// Conventions (docs/ARCHITECTURE.md, "Pose features"):
// - omega, alpha, eta are finite differences over the frame time, in rad/s, rad/s^2, rad/s^3.
// - The pelvis (the shallowest joint of the core group) enters through its world rotation: xi
//   with the heading about `up` removed (so where the character faces does not matter), omega
//   from the full world rotation (so turning and spinning show). Every other grouped joint
//   enters through its rotation relative to its nearest grouped ancestor, or to the pelvis.
//   Root translation does not enter.
// - Before the first frame the motion is taken to continue at the first frame's angular
//   velocity: omega_0 = omega_1, and alpha, eta start at zero instead of spiking.
#include <Eigen/Core>
#include <vector>

#include "drape/motion/joint_groups.hpp"
#include "drape/motion/motion.hpp"

namespace drape {

constexpr int kPoseFeatureCount = 6 * kGroupCount + 2 * kBilateralPairs;  // 96

using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct PoseSequence {
  int frames = 0;
  int joints = 0;
  const Quat* rotations = nullptr;  // frames x joints local rotations, frame-major
  std::vector<int> parents;         // -1 for roots; parents precede children
  std::vector<Quat> reference;      // rest local rotation per joint; empty: identity
  double frame_time = 0;
};

FeatureMatrix pose_features(const PoseSequence& poses, const JointGroups& groups, const Vec3& up = Vec3::UnitY());
FeatureMatrix pose_features(const Motion& motion, const JointGroups& groups, const Vec3& up = Vec3::UnitY());

}  // namespace drape
