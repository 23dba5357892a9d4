#pragma once
// The paper's 14 anatomical groups, and the mapping from a skeleton's joints to them, either by
// a preset that recognises joint names or by an explicit group -> joints map.
#include <array>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace drape {

constexpr int kGroupCount = 14;
// Order fixes the layout of the pose features; pairs are (2i, 2i + 1) for i < 6, left first.
inline constexpr std::array<std::string_view, kGroupCount> kGroupNames{
    "left_upper_leg", "right_upper_leg", "left_lower_leg", "right_lower_leg", "left_foot", "right_foot",
    "left_upper_arm", "right_upper_arm", "left_lower_arm", "right_lower_arm", "left_wrist", "right_wrist",
    "core",           "head"};
constexpr int kBilateralPairs = 6;
constexpr int kCoreGroup = 12;

struct JointGroups {
  std::vector<int> group_of_joint;  // per joint: group index, or -1 when the joint is in none
  std::string preset;               // the preset used, or "explicit"

  std::vector<int> joints_in(int group) const;
};

// Names of the presets, in the order "auto" tries them.
std::vector<std::string> group_preset_names();

// The joint names each group of a preset lists (a joint matches when its name, after any
// "namespace:" prefix, equals one of them).
std::array<std::vector<std::string>, kGroupCount> group_preset(const std::string& preset);

// preset: a name from group_preset_names(), or "auto" for the first whose every group matches.
JointGroups resolve_joint_groups(const std::vector<std::string>& joint_names, const std::string& preset = "auto");

// group name -> joint names; every group must be present and non-empty, every joint must exist.
JointGroups explicit_joint_groups(const std::vector<std::string>& joint_names,
                                  const std::map<std::string, std::vector<std::string>>& mapping);

}  // namespace drape
