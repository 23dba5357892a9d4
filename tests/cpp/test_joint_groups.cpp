#include <gtest/gtest.h>

#include "drape/error.hpp"
#include "drape/motion/bvh.hpp"
#include "drape/motion/joint_groups.hpp"

using namespace drape;

TEST(JointGroups, SharedCmuFamiliesResolveToTheirPresets) {
  const std::vector<std::pair<std::string, std::string>> clips{
      {"cmu_01_01_jumps_turn.bvh", "cmu"}, {"cmu_131_01_walk_stop.bvh", "cmu_3dsmax"},
      {"cmu_60_10_salsa_m.bvh", "poser"},  {"cmu_93_03_charleston.bvh", "cmu"}};
  for (const auto& [clip, preset] : clips) {
    const Motion m = read_bvh(std::string(DRAPE_SHARED_DATA) + "/mocap/" + clip);
    const JointGroups g = resolve_joint_groups(m.skeleton.joint_names);
    EXPECT_EQ(g.preset, preset) << clip;
    for (int group = 0; group < kGroupCount; ++group) EXPECT_FALSE(g.joints_in(group).empty()) << clip << group;
  }
}

TEST(JointGroups, NamespacePrefixesAreIgnored) {
  std::vector<std::string> names;
  for (const auto& group : group_preset("quaternius"))
    for (const auto& n : group) names.push_back("Armature:" + n);
  EXPECT_EQ(resolve_joint_groups(names).preset, "quaternius");
}

TEST(JointGroups, AnEmptyGroupIsNamedWithTheJointsSeen) {
  std::vector<std::string> names;
  const auto preset = group_preset("cmu");
  for (int g = 0; g < kGroupCount; ++g)
    if (kGroupNames[g] != "left_wrist")
      for (const auto& n : preset[g]) names.push_back(n);
  try {
    resolve_joint_groups(names, "cmu");
    FAIL();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'left_wrist' is empty"), std::string::npos) << msg;
    EXPECT_NE(msg.find("joints seen: LeftUpLeg"), std::string::npos) << msg;
  }
  EXPECT_THROW(resolve_joint_groups(names), Error);
  EXPECT_THROW(resolve_joint_groups(names, "no_such_preset"), Error);
}

TEST(JointGroups, ExplicitMapping) {
  std::vector<std::string> names;
  std::map<std::string, std::vector<std::string>> mapping;
  for (int g = 0; g < kGroupCount; ++g) {
    names.push_back("j" + std::to_string(g));
    mapping[std::string(kGroupNames[g])] = {names.back()};
  }
  names.push_back("unused");
  const JointGroups groups = explicit_joint_groups(names, mapping);
  EXPECT_EQ(groups.group_of_joint[3], 3);
  EXPECT_EQ(groups.group_of_joint.back(), -1);

  auto missing = mapping;
  missing.erase("head");
  EXPECT_THROW(explicit_joint_groups(names, missing), Error);
  auto unknown_joint = mapping;
  unknown_joint["head"] = {"nope"};
  EXPECT_THROW(explicit_joint_groups(names, unknown_joint), Error);
  auto unknown_group = mapping;
  unknown_group["tail"] = {"j0"};
  EXPECT_THROW(explicit_joint_groups(names, unknown_group), Error);
  auto twice = mapping;
  twice["head"] = {"j13", "j0"};
  EXPECT_THROW(explicit_joint_groups(names, twice), Error);
}
