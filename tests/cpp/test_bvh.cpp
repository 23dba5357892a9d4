#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "drape/error.hpp"
#include "drape/motion/bvh.hpp"

using namespace drape;

namespace {

const char* kSmall =
    "HIERARCHY\n"
    "ROOT Hips\n{\n  OFFSET 0 1 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  JOINT Knee\n  {\n    OFFSET 0 -0.5 0\n    CHANNELS 3 Xrotation Yrotation Zrotation\n"
    "    End Site\n    {\n      OFFSET 0 -0.5 0\n    }\n  }\n"
    "  JOINT Slide\n  {\n    OFFSET 1 2 3\n    CHANNELS 4 Yposition Xposition Zposition Yrotation\n  }\n"
    "}\n"
    "MOTION\nFrames: 2\nFrame Time: 0.0333333\n"
    "1 2 3 90 0 0 90 90 0 7 8 9 0\n"
    "0 0 0 0 0 0 0 0 0 7 8 9 45\n";

Quat deg(const Vec3& axis, double d) { return Quat(Eigen::AngleAxisd(d * M_PI / 180, axis)); }

bool same_rotation(const Quat& a, const Quat& b) { return std::abs(a.dot(b)) > 1 - 1e-12; }

std::string shared(const std::string& name) { return std::string(DRAPE_SHARED_DATA) + "/mocap/" + name; }

}  // namespace

TEST(Bvh, ReadsHierarchyChannelsAndFrames) {
  const Motion m = parse_bvh(kSmall);
  ASSERT_EQ(m.joints(), 3);
  EXPECT_EQ(m.skeleton.joint_names[1], "Knee");
  EXPECT_EQ(m.skeleton.parents, (std::vector<int>{-1, 0, 0}));
  ASSERT_EQ(m.skeleton.end_sites.size(), 1u);
  EXPECT_EQ(m.skeleton.end_sites[0].parent, 1);
  EXPECT_EQ(m.frames, 2);
  EXPECT_NEAR(m.frame_time, 0.0333333, 1e-12);
  EXPECT_TRUE(m.translation(0, 0).isApprox(Vec3(1, 2, 3)));
  EXPECT_TRUE(same_rotation(m.rotation(0, 0), deg(Vec3::UnitZ(), 90)));
  // Rotations compose in the order listed: X then Y means R = Rx * Ry.
  EXPECT_TRUE(same_rotation(m.rotation(0, 1), deg(Vec3::UnitX(), 90) * deg(Vec3::UnitY(), 90)));
  EXPECT_FALSE(same_rotation(m.rotation(0, 1), deg(Vec3::UnitY(), 90) * deg(Vec3::UnitX(), 90)));
  // A joint without position channels keeps its offset; one with them takes the values.
  EXPECT_TRUE(m.translation(0, 1).isApprox(Vec3(0, -0.5, 0)));
  EXPECT_TRUE(m.translation(1, 2).isApprox(Vec3(8, 7, 9)));
  EXPECT_TRUE(same_rotation(m.rotation(1, 2), deg(Vec3::UnitY(), 45)));
}

TEST(Bvh, AcceptsCrlfAndTabs) {
  std::string text;
  for (char c : std::string(kSmall)) {
    if (c == '\n') text += "\r\n";
    else if (c == ' ') text += '\t';
    else text += c;
  }
  EXPECT_EQ(parse_bvh(text).frames, 2);
}

TEST(Bvh, FormatThenParseRoundTrips) {
  const Motion m = parse_bvh(kSmall);
  const Motion back = parse_bvh(format_bvh(m));
  ASSERT_EQ(back.joints(), m.joints());
  ASSERT_EQ(back.frames, m.frames);
  EXPECT_EQ(back.skeleton.end_sites.size(), 1u);
  for (int f = 0; f < m.frames; ++f)
    for (int j = 0; j < m.joints(); ++j) {
      EXPECT_TRUE(same_rotation(back.rotation(f, j), m.rotation(f, j))) << f << " " << j;
      if (j == 0) EXPECT_TRUE(back.translation(f, j).isApprox(m.translation(f, j), 1e-7));
    }
}

TEST(Bvh, WritesJointsInAnyIndexOrder) {
  // Index order root, a, b, a-child: the file lists root, a, a-child, b.
  Motion m;
  m.skeleton.joint_names = {"root", "a", "b", "a_child"};
  m.skeleton.parents = {-1, 0, 0, 1};
  m.skeleton.offsets = {Vec3(0, 1, 0), Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, -1, 0)};
  m.frames = 1;
  m.frame_time = 0.1;
  m.rotations = {deg(Vec3::UnitX(), 10), deg(Vec3::UnitY(), 20), deg(Vec3::UnitZ(), 30), deg(Vec3(1, 1, 0).normalized(), 40)};
  m.translations = m.skeleton.offsets;
  const Motion back = parse_bvh(format_bvh(m));
  for (int j = 0; j < 4; ++j) {
    const int k = back.skeleton.find(m.skeleton.joint_names[j]);
    ASSERT_GE(k, 0);
    EXPECT_TRUE(same_rotation(back.rotation(0, k), m.rotation(0, j))) << m.skeleton.joint_names[j];
  }
}

TEST(Bvh, ReadsEverySharedCmuClip) {
  const std::map<std::string, std::pair<int, int>> clips{
      {"cmu_01_01_jumps_turn.bvh", {2752, 31}}, {"cmu_131_01_walk_stop.bvh", {994, 31}},
      {"cmu_131_03_hop.bvh", {1102, 31}},       {"cmu_60_10_salsa_m.bvh", {1197, 43}},
      {"cmu_61_10_salsa_f.bvh", {1197, 43}},    {"cmu_93_03_charleston.bvh", {443, 31}},
      {"cmu_05_16_jete_turn.bvh", {526, 31}},   {"cmu_16_27_walk_turn.bvh", {244, 31}}};
  for (const auto& [name, expected] : clips) {
    const Motion m = read_bvh(shared(name));
    EXPECT_EQ(m.frames, expected.first) << name;
    EXPECT_EQ(m.joints(), expected.second) << name;
    EXPECT_NEAR(m.fps(), 120.0, 0.01) << name;
  }
}

TEST(Bvh, ResamplesBySlerp) {
  const Motion m = parse_bvh(kSmall);
  const Motion r = resample(m, 2.0 / m.frame_time);  // twice the rate: one frame in between
  ASSERT_EQ(r.frames, 3);
  EXPECT_TRUE(same_rotation(r.rotation(1, 2), deg(Vec3::UnitY(), 22.5)));
  EXPECT_TRUE(r.translation(1, 0).isApprox(Vec3(0.5, 1, 1.5)));
  const Motion cmu = resample(read_bvh(shared("cmu_16_27_walk_turn.bvh")), 30.0);
  EXPECT_EQ(cmu.frames, 61);  // 243 intervals at 120 fps last 2.025 s
  // 10,000 frames with the frame time a BVH file prints for 30 fps keep every frame, unchanged.
  Motion thirty = m;
  thirty.frame_time = 0.0333333;
  thirty.frames = 10000;
  thirty.rotations.assign(std::size_t(thirty.frames) * m.joints(), Quat::Identity());
  thirty.translations.assign(std::size_t(thirty.frames) * m.joints(), Vec3::Zero());
  thirty.rotations.back() = deg(Vec3::UnitX(), 10);
  const Motion same = resample(thirty, 30.0);
  ASSERT_EQ(same.frames, 10000);
  EXPECT_DOUBLE_EQ(same.frame_time, 1.0 / 30.0);
  EXPECT_TRUE(same_rotation(same.rotations.back(), deg(Vec3::UnitX(), 10)));
  EXPECT_EQ(resample(thirty, 120.0).frames, 39997);  // 9,999 intervals, four steps each
  // CMU's salsa: 1,197 frames at a printed 0.008333 s give every fourth frame at 30 fps, the last included.
  EXPECT_EQ(resample(read_bvh(shared("cmu_60_10_salsa_m.bvh")), 30.0).frames, 300);
  EXPECT_THROW(resample(m, 0.0), Error);
  EXPECT_THROW(resample(m, std::nan("")), Error);
}

TEST(Bvh, RejectsBadFilesWithAClearMessage) {
  const std::string good(kSmall);
  const auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  const std::vector<std::pair<std::string, std::string>> cases{
      {"", "file ends"},
      {"garbage", "expected 'HIERARCHY'"},
      {replace("MOTION", "MOTON"), "expected MOTION"},
      {replace("Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation"), "unknown channel 'Wrotation'"},
      {replace("CHANNELS 3", "CHANNELS 9"), "declares 9 channels"},
      {replace("JOINT Slide", "JOINT Knee"), "appears twice"},
      {replace("Frames: 2", "Frames: 0"), "at least 1"},
      {replace("Frames: 2", "Frames: -4"), "at least 1"},
      {replace("Frames: 2", "Frames: 99999999999"), "absurdly large"},
      {replace("Frames: 2", "Frames: 3"), "file ends"},
      {replace("Frames: 2", "Frames: 1000"), "too short"},
      {replace("Frame Time: 0.0333333", "Frame Time: 0"), "frame time"},
      {replace("7 8 9 45", "7 8 nan 45"), "not finite"},
      {replace("7 8 9 45", "7 8 inf 45"), "not finite"},
      {replace("7 8 9 45", "7 8 x9 45"), "expected a motion value"},
      {replace("7 8 9 45", "7 8 9 45 1"), "after the last frame"},
      {replace("7 8 9 45", "7 8 9"), "file ends"},
      {good + std::string(1, '\0'), "NUL"},
      {replace("OFFSET 0 1 0", "OFFSET 0 1"), "expected an OFFSET value"},
  };
  for (const auto& [text, needle] : cases) {
    try {
      parse_bvh(text, "clip.bvh");
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what() << " | wanted: " << needle;
      EXPECT_EQ(std::string(e.what()).rfind("clip.bvh", 0), 0u) << e.what();
    }
  }
}

TEST(Bvh, EveryTruncationIsAnErrorNotACrash) {
  const std::string good(kSmall);
  for (std::size_t n = 0; n + 1 < good.size(); ++n) {
    const std::string cut = good.substr(0, n);
    try {
      parse_bvh(cut);
      // Cutting only trailing whitespace or the end of the last number can still be valid.
      EXPECT_GE(n, good.size() - 4) << n;
    } catch (const Error&) {
    }
  }
}

TEST(Bvh, AllocationsAreBoundedByWhatTheFileCanHold) {
  // No channels at all, or a frame count that the joints would turn into gigabytes.
  std::string none = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 300000000\nFrame Time: 0.1\n";
  EXPECT_THROW(parse_bvh(none), Error);
  std::string many = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n";
  for (int i = 1; i < 200; ++i) many += "JOINT j" + std::to_string(i) + "\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\n";
  many += "}\nMOTION\nFrames: 1000000\nFrame Time: 0.1\n" + std::string(2'000'000, '0');
  try {
    parse_bvh(many);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("absurdly large"), std::string::npos) << e.what();
  }
}

TEST(Bvh, FindsTheReferenceFrameSomeConvertersPutFirst) {
  for (const char* clip : {"cmu_01_01_jumps_turn.bvh", "cmu_16_27_walk_turn.bvh", "cmu_93_03_charleston.bvh"})
    EXPECT_TRUE(starts_with_reference_frame(read_bvh(shared(clip)))) << clip;
  for (const char* clip : {"cmu_131_01_walk_stop.bvh", "cmu_60_10_salsa_m.bvh"})
    EXPECT_FALSE(starts_with_reference_frame(read_bvh(shared(clip)))) << clip;
  const Motion m = read_bvh(shared("cmu_16_27_walk_turn.bvh"));
  const Motion trimmed = drop_leading_frames(m, 1);
  EXPECT_EQ(trimmed.frames, m.frames - 1);
  EXPECT_TRUE(same_rotation(trimmed.rotation(0, 3), m.rotation(1, 3)));
  EXPECT_FALSE(starts_with_reference_frame(trimmed));
  EXPECT_THROW(drop_leading_frames(m, m.frames), Error);
}

TEST(Bvh, DeepNestingIsRefused) {
  std::string text = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 0\n";
  for (int i = 1; i < 400; ++i) text += "JOINT j" + std::to_string(i) + "\n{\nOFFSET 0 0 0\nCHANNELS 0\n";
  EXPECT_THROW(parse_bvh(text), Error);
}

TEST(Bvh, MissingFileNamesThePath) {
  try {
    read_bvh("/nonexistent/clip.bvh");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/clip.bvh: no such file"), std::string::npos);
  }
}
