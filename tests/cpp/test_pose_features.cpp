#include <gtest/gtest.h>

#include "drape/dynamics/pose_features.hpp"
#include "drape/error.hpp"
#include "drape/motion/bvh.hpp"

using namespace drape;

namespace {

// A skeleton with Drape's preset names: one joint per limb group, three in core, two in head.
struct Rig {
  std::vector<std::string> names{"hips", "spine", "chest", "neck", "head"};
  std::vector<int> parents{-1, 0, 1, 2, 3};
  Rig() {
    for (const char* side : {"L", "R"}) {
      const std::string s(side);
      add("shoulder." + s, "chest"), add("upper_arm." + s, "shoulder." + s), add("lower_arm." + s, "upper_arm." + s);
      add("hand." + s, "lower_arm." + s), add("upper_leg." + s, "hips"), add("lower_leg." + s, "upper_leg." + s);
      add("foot." + s, "lower_leg." + s), add("toe." + s, "foot." + s);
    }
  }
  void add(const std::string& name, const std::string& parent) {
    parents.push_back(int(std::find(names.begin(), names.end(), parent) - names.begin()));
    names.push_back(name);
  }
  int j(const std::string& n) const { return int(std::find(names.begin(), names.end(), n) - names.begin()); }
  JointGroups groups() const { return resolve_joint_groups(names, "drape"); }
};

struct Clip {
  int frames;
  std::vector<Quat> rot;
  Clip(int frames, int joints) : frames(frames), rot(std::size_t(frames) * joints, Quat::Identity()) {}
};

FeatureMatrix features(const Rig& rig, const Clip& c, double dt = 1.0 / 30) {
  PoseSequence p;
  p.frames = c.frames;
  p.joints = int(rig.names.size());
  p.rotations = c.rot.data();
  p.parents = rig.parents;
  p.frame_time = dt;
  return pose_features(p, rig.groups());
}

Quat about(const Vec3& axis, double angle) { return Quat(Eigen::AngleAxisd(angle, axis.normalized())); }

constexpr int kLeftLowerLeg = 2, kRightLowerLeg = 3, kCore = 12;
int at(int group, int stat) { return 6 * group + stat; }

}  // namespace

TEST(PoseFeatures, HasNinetySixColumns) {
  const Rig rig;
  EXPECT_EQ(features(rig, Clip(5, int(rig.names.size()))).cols(), 96);
  EXPECT_EQ(kPoseFeatureCount, 96);
}

TEST(PoseFeatures, ConstantRateGivesConstantOmegaAndNoAccelerationOrJerk) {
  const Rig rig;
  const int J = int(rig.names.size()), T = 40;
  const double rate = 2.5, dt = 1.0 / 30;  // rad/s
  Clip c(T, J);
  for (int t = 0; t < T; ++t) c.rot[std::size_t(t) * J + rig.j("lower_leg.L")] = about(Vec3(1, 0.2, 0), rate * t * dt);
  const FeatureMatrix f = features(rig, c, dt);
  for (int t = 0; t < T; ++t) {  // every frame, the first ones included
    EXPECT_NEAR(f(t, at(kLeftLowerLeg, 1)), rate, 1e-4) << t;
    EXPECT_NEAR(f(t, at(kLeftLowerLeg, 5)), rate, 1e-4) << t;
    EXPECT_NEAR(f(t, at(kLeftLowerLeg, 2)), 0.0, 1e-3) << t;
    EXPECT_NEAR(f(t, at(kLeftLowerLeg, 3)), 0.0, 1e-1) << t;  // jerk: third difference, float noise / dt^3
    EXPECT_NEAR(f(t, at(kLeftLowerLeg, 0)), std::min(rate * t * dt, 2 * M_PI - rate * t * dt), 1e-5);
  }
  EXPECT_NEAR(f(5, 84 + 2 * 1), rate, 1e-4);  // lower-leg pair: |omega_L| - |omega_R|
  EXPECT_NEAR(f(5, at(kRightLowerLeg, 1)), 0.0, 1e-7);
}

TEST(PoseFeatures, MirroredMotionHasZeroSymmetryFeatures) {
  const Rig rig;
  const int J = int(rig.names.size()), T = 30;
  Clip c(T, J);
  const std::vector<std::string> limbs{"upper_arm", "lower_arm", "hand", "upper_leg", "lower_leg", "foot", "toe"};
  for (int t = 0; t < T; ++t)
    for (std::size_t l = 0; l < limbs.size(); ++l) {
      const double k = 1.0 + 0.37 * double(l);  // a different motion for every limb
      const Vec3 w(std::sin(0.3 * k * t) * 0.8, 0.2 * std::cos(0.7 * t + k), 0.4 * std::sin(0.11 * k * t * t));
      // Mirroring across the sagittal plane (x -> -x) maps a rotation vector (x, y, z) to (x, -y, -z).
      c.rot[std::size_t(t) * J + rig.j(limbs[l] + ".L")] = so3_exp(w);
      c.rot[std::size_t(t) * J + rig.j(limbs[l] + ".R")] = so3_exp(Vec3(w.x(), -w.y(), -w.z()));
    }
  const FeatureMatrix f = features(rig, c);
  EXPECT_GT(f.leftCols(84).cwiseAbs().maxCoeff(), 1.0f);
  EXPECT_LT(f.rightCols(12).cwiseAbs().maxCoeff(), 1e-3f);
  // The same motion on one side only does show.
  for (int t = 0; t < T; ++t) c.rot[std::size_t(t) * J + rig.j("lower_arm.R")] = Quat::Identity();
  EXPECT_GT(features(rig, c).col(84 + 2 * 4).cwiseAbs().maxCoeff(), 0.1f);
}

TEST(PoseFeatures, LegsBesideThePelvisCountRelativeToIt) {
  // Quaternius-style: the legs hang off a non-deforming root beside the pelvis instead of under it.
  const Rig a;
  Rig b;
  b.names.insert(b.names.begin(), "root");
  for (int& parent : b.parents) parent += 1;
  b.parents.insert(b.parents.begin(), -1);
  for (const char* leg : {"upper_leg.L", "upper_leg.R"}) b.parents[b.j(leg)] = 0;
  const int Ja = int(a.names.size()), Jb = int(b.names.size()), T = 40;
  Clip ca(T, Ja), cb(T, Jb);
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < Ja; ++j) {
      const Quat q = so3_exp(Vec3(0.4 * std::sin(0.2 * t + j), 0.3 * std::cos(0.1 * t * j), 0.2 * std::sin(0.05 * t)));
      ca.rot[std::size_t(t) * Ja + j] = q;
      cb.rot[std::size_t(t) * Jb + b.j(a.names[j])] = q;
    }
  for (int t = 0; t < T; ++t)
    for (const char* leg : {"upper_leg.L", "upper_leg.R"})  // same world rotation as under the pelvis
      cb.rot[std::size_t(t) * Jb + b.j(leg)] = ca.rot[std::size_t(t) * Ja] * ca.rot[std::size_t(t) * Ja + a.j(leg)];
  EXPECT_LT((features(a, ca) - features(b, cb)).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(PoseFeatures, PlaceAndFacingDoNotMatterButTurningDoes) {
  const Rig rig;
  const int J = int(rig.names.size()), T = 50;
  Clip base(T, J), turned(T, J), spinning(T, J);
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < J; ++j) {
      const Quat q = so3_exp(Vec3(0.3 * std::sin(0.2 * t + j), 0.2 * std::cos(0.3 * t), 0.1 * j * std::sin(0.05 * t)));
      base.rot[std::size_t(t) * J + j] = q;
      turned.rot[std::size_t(t) * J + j] = j == 0 ? about(Vec3::UnitY(), 2.2) * q : q;
      spinning.rot[std::size_t(t) * J + j] = j == 0 ? about(Vec3::UnitY(), 0.2 * t) * q : q;
    }
  const FeatureMatrix a = features(rig, base), b = features(rig, turned), s = features(rig, spinning);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 2e-4f);
  // Spinning leaves the heading-free pose (xi) alone but shows in the pelvis's angular velocity.
  for (int t = 0; t < T; ++t) EXPECT_NEAR(a(t, at(kCore, 0)), s(t, at(kCore, 0)), 1e-5) << t;
  EXPECT_GT((s.col(at(kCore, 1)) - a.col(at(kCore, 1))).cwiseAbs().maxCoeff(), 1.0f);
}

TEST(PoseFeatures, TurningAndMovingARealClipChangesNothing) {
  const Motion m = read_bvh(std::string(DRAPE_SHARED_DATA) + "/mocap/cmu_16_27_walk_turn.bvh");
  const JointGroups g = resolve_joint_groups(m.skeleton.joint_names);
  Motion moved = m;
  const Quat turn(Eigen::AngleAxisd(1.3, Vec3::UnitY()));
  for (int f = 0; f < m.frames; ++f) {
    const std::size_t root = std::size_t(f) * m.joints();
    moved.rotations[root] = turn * m.rotations[root];
    moved.translations[root] = turn * m.translations[root] + Vec3(500, -3, 270);
  }
  const FeatureMatrix a = pose_features(m, g), b = pose_features(moved, g);
  for (int c = 0; c < kPoseFeatureCount; ++c)  // each column against its own scale
    EXPECT_LE((a.col(c) - b.col(c)).cwiseAbs().maxCoeff(), 1e-5f * std::max(1.0f, a.col(c).cwiseAbs().maxCoeff())) << c;
  // Tilting the whole clip is not a change of facing: it shows.
  Motion tilted = m;
  for (int f = 0; f < m.frames; ++f)
    tilted.rotations[std::size_t(f) * m.joints()] = Quat(Eigen::AngleAxisd(0.5, Vec3::UnitX())) * m.rotations[std::size_t(f) * m.joints()];
  EXPECT_GT((pose_features(tilted, g).col(6 * 12) - a.col(6 * 12)).cwiseAbs().maxCoeff(), 0.1f);
}

TEST(PoseFeatures, SingleFrameIsAtRest) {
  const Rig rig;
  const FeatureMatrix f = features(rig, Clip(1, int(rig.names.size())));
  EXPECT_EQ(f.cwiseAbs().maxCoeff(), 0.0f);
}

TEST(PoseFeatures, RejectsBadInput) {
  const Rig rig;
  const int J = int(rig.names.size());
  Clip c(3, J);
  c.rot[4] = Quat(2, 0, 0, 0);
  EXPECT_THROW(features(rig, c), Error);
  c.rot[4] = Quat(std::nan(""), 0, 0, 0);
  EXPECT_THROW(features(rig, c), Error);
  EXPECT_THROW(features(rig, Clip(3, J), 0.0), Error);
  JointGroups g = rig.groups();
  g.group_of_joint.pop_back();
  PoseSequence p;
  Clip ok(3, J);
  p.frames = 3, p.joints = J, p.rotations = ok.rot.data(), p.parents = rig.parents, p.frame_time = 0.1;
  EXPECT_THROW(pose_features(p, g), Error);
}
