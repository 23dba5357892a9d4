#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <cstring>
#include <random>

#include "drape/error.hpp"
#include "drape/io/avatar_file.hpp"
#include "drape/io/rig_file.hpp"
#include "drape/motion/bvh.hpp"
#include "drape/motion/joint_groups.hpp"
#include "drape/motion/retarget.hpp"
#include "drape/motion/rig.hpp"

using namespace drape;

namespace {

const std::string kRigs = std::string(DRAPE_SHARED_DATA) + "/rigs/";
const std::string kMocap = std::string(DRAPE_SHARED_DATA) + "/mocap/";

std::vector<unsigned char> bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

Quat random_rotation(std::mt19937& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0, scale);
  return so3_exp(Vec3(n(rng), n(rng), n(rng)));
}

// A three-joint chain whose rest rotations are not identity.
Rig chain_rig() {
  Rig r;
  r.joint_names = {"root", "mid", "tip"};
  r.parents = {-1, 0, 1};
  std::mt19937 rng(5);
  for (int j = 0; j < 3; ++j) r.rest_rotations.push_back(random_rotation(rng));
  r.rest_positions = {Vec3(0, 1, 0), Vec3(0, 1.5, 0.1), Vec3(0.2, 2, 0.1)};
  return r;
}

double angle_between(const Quat& a, const Quat& b) { return so3_log(a.conjugate() * b).norm(); }

}  // namespace

TEST(RigFile, ReadsEverySharedRigStandingInItsBindPose) {
  for (const char* name : {"cesium_man.glb", "mannequiny-0.3.0.glb", "quaternius_casual_woman.glb", "quaternius_witch.glb"}) {
    SCOPED_TRACE(name);
    const Rig rig = read_rig(kRigs + name);
    EXPECT_GE(rig.joint_count(), 19);
    ASSERT_FALSE(rig.meshes.empty());
    double low = 1e9, high = -1e9;
    for (const RigMesh& m : rig.meshes) {
      EXPECT_FALSE(m.uvs.empty());
      for (std::size_t v = 0; v < m.vertices(); ++v) {
        EXPECT_NEAR(m.weights[4 * v] + m.weights[4 * v + 1] + m.weights[4 * v + 2] + m.weights[4 * v + 3], 1.0f, 1e-5);
        low = std::min(low, double(m.positions[3 * v + 1]));
        high = std::max(high, double(m.positions[3 * v + 1]));
      }
    }
    // Standing upright on the ground, Y up, in metres (mannequiny's hierarchy holds a pose,
    // its bind pose does not).
    EXPECT_NEAR(low, 0.0, 0.05);
    EXPECT_GT(high, 1.4);
    EXPECT_LT(high, 2.2);
    EXPECT_NO_THROW(resolve_joint_groups(rig.joint_names));
  }
}

TEST(RigFile, RejectsBrokenFilesWithTheirNames) {
  std::vector<unsigned char> b = bytes_of(kRigs + "cesium_man.glb");
  std::vector<unsigned char> cut(b.begin(), b.begin() + long(b.size() / 2));
  try {
    parse_rig(cut, "cut.glb");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.glb"), std::string::npos);
  }
  EXPECT_THROW(parse_rig({'{', '}'}, "empty.gltf"), Error);
  EXPECT_THROW(read_rig(kRigs + "no-such-rig.glb"), Error);
  // A rigless glTF.
  const std::string no_skin = R"({"asset":{"version":"2.0"},"nodes":[{"name":"a"}],"scenes":[{"nodes":[0]}]})";
  EXPECT_THROW(parse_rig(std::vector<unsigned char>(no_skin.begin(), no_skin.end()), "plain.gltf"), Error);
}

// A one-triangle rig of two joints as a .gltf in `dir`, its buffer the file `buffer_uri` (which
// write_tiny_buffer makes); `primitive` and `extra` add to the primitive's and the top level's JSON.
static void write_tiny_gltf(const std::filesystem::path& path, const std::string& buffer_uri, const std::string& primitive = "",
                     const std::string& extra = "") {
  std::ofstream(path) << R"({"asset":{"version":"2.0"},"buffers":[{"uri":")" << buffer_uri << R"(","byteLength":96}],
    "nodes":[{"name":"j","children":[1]},{"name":"k"},{"name":"m","mesh":0,"skin":0}],
    "skins":[{"joints":[0,1]}],"scenes":[{"nodes":[0,2]}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0,"JOINTS_0":1,"WEIGHTS_0":2})" << primitive << R"(}]}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},
                 {"bufferView":1,"componentType":5121,"count":3,"type":"VEC4"},
                 {"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":12},
                   {"buffer":0,"byteOffset":48,"byteLength":48}])" << extra << "}";
}

static void write_tiny_buffer(const std::filesystem::path& path) {
  std::vector<unsigned char> bin(96, 0);
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), pos, sizeof pos);
  for (int v = 0; v < 3; ++v) {
    const float w[4] = {1, 0, 0, 0};
    std::memcpy(bin.data() + 48 + 16 * v, w, sizeof w);
  }
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bin.data()), long(bin.size()));
}

static std::string error_of(const std::function<void()>& call) {
  try {
    call();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(RigFile, ExternalBuffersOnlyFromTheFilesOwnFolder) {
  const auto dir = std::filesystem::temp_directory_path() / "drape-rig-test";
  std::filesystem::create_directories(dir / "inner");
  write_tiny_buffer(dir / "outside.bin");
  write_tiny_buffer(dir / "inner" / "inside.bin");
  write_tiny_gltf(dir / "inner" / "good.gltf", "inside.bin");
  write_tiny_gltf(dir / "inner" / "escape.gltf", "../outside.bin");
  const Rig good = read_rig((dir / "inner" / "good.gltf").string());
  ASSERT_EQ(good.meshes.size(), 1u);
  EXPECT_EQ(good.meshes[0].vertices(), 3u);
  EXPECT_EQ(good.joint_names, (std::vector<std::string>{"j", "k"}));
  EXPECT_NE(error_of([&] { read_rig((dir / "inner" / "escape.gltf").string()); }).find("outside the glTF's folder"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(RigFile, MaterialsComeWithTheirColoursAndTextures) {
  const Rig witch = read_rig(kRigs + "quaternius_witch.glb");
  ASSERT_EQ(witch.materials.size(), 6u);
  EXPECT_EQ(witch.materials[0].name, "Purple");
  EXPECT_LT(witch.materials[0].base_color[1], witch.materials[0].base_color[2]);  // purple: more blue than green
  for (const RigMesh& m : witch.meshes) {
    ASSERT_FALSE(m.part_materials.empty());
    for (int part : m.triangle_parts) EXPECT_GE(m.part_materials[std::size_t(part)], 0);
  }
  const Rig cesium = read_rig(kRigs + "cesium_man.glb");
  ASSERT_EQ(cesium.textures.size(), 1u);
  EXPECT_EQ(cesium.materials[0].base_color_texture, 0);
  const std::vector<unsigned char>& png = cesium.textures[0].encoded;
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(std::string(png.begin() + 1, png.begin() + 4), "PNG");  // kept as the file holds it

  // Material references from outside are checked, each failure naming what is wrong.
  const auto dir = std::filesystem::temp_directory_path() / "drape-material-test";
  std::filesystem::create_directories(dir);
  write_tiny_buffer(dir / "b.bin");
  const auto error = [&](const std::string& primitive, const std::string& extra) {
    write_tiny_gltf(dir / "m.gltf", "b.bin", primitive, extra);
    return error_of([&] { read_rig((dir / "m.gltf").string()); });
  };
  EXPECT_NE(error(R"(,"material":3)", R"(,"materials":[{"name":"a"}])").find("names material 3 of 1"), std::string::npos);
  EXPECT_NE(error(R"(,"material":0)", R"(,"materials":[{"name":"a","pbrMetallicRoughness":{"baseColorTexture":{"index":2}}}])")
                .find("material 'a' names texture 2 of 0"),
            std::string::npos);
  EXPECT_NE(error(R"(,"material":0)", R"(,"materials":[{"name":"a","pbrMetallicRoughness":{"baseColorFactor":[2,0,0,1]}}])")
                .find("base colour factor is not in [0, 1]"),
            std::string::npos);
  write_tiny_gltf(dir / "m.gltf", "b.bin", R"(,"material":0)", R"(,"materials":[{"name":"red","pbrMetallicRoughness":{"baseColorFactor":[1,0,0,1]}}])");
  const Rig red = read_rig((dir / "m.gltf").string());
  EXPECT_EQ(red.meshes[0].part_materials, std::vector<int>{0});
  EXPECT_EQ(red.materials[0].base_color[0], 1.0f);
  std::filesystem::remove_all(dir);
}

TEST(RigFile, AnAvatarKeepsItsRigExactly) {
  Avatar a;
  a.rig = read_rig(kRigs + "quaternius_witch.glb");
  const Avatar back = parse_avatar(serialize_avatar(a));
  ASSERT_TRUE(back.rig.has_value());
  EXPECT_EQ(back.rig->joint_names, a.rig->joint_names);
  EXPECT_EQ(back.rig->parents, a.rig->parents);
  for (int j = 0; j < a.rig->joint_count(); ++j) {
    EXPECT_LT(angle_between(back.rig->rest_rotations[j], a.rig->rest_rotations[j]), 1e-6);
    EXPECT_LT((back.rig->rest_positions[j] - a.rig->rest_positions[j]).norm(), 1e-6);
  }
  ASSERT_EQ(back.rig->meshes.size(), a.rig->meshes.size());
  for (std::size_t m = 0; m < a.rig->meshes.size(); ++m) {
    EXPECT_EQ(back.rig->meshes[m].triangles, a.rig->meshes[m].triangles);
    EXPECT_EQ(back.rig->meshes[m].joints, a.rig->meshes[m].joints);
    ASSERT_EQ(back.rig->meshes[m].positions.size(), a.rig->meshes[m].positions.size());
    for (std::size_t i = 0; i < a.rig->meshes[m].positions.size(); ++i)
      EXPECT_NEAR(back.rig->meshes[m].positions[i], a.rig->meshes[m].positions[i], 1e-5);
  }
}

TEST(RigPoses, BonePosesAndJointPosesAreInverses) {
  // Pose the chain the way an armature does (P_j = P_parent * rest_parent^-1 * rest_j * B_j),
  // read it back as a world-aligned motion, and turn that into bone poses again.
  const Rig rig = chain_rig();
  std::mt19937 rng(9);
  const int F = 4, J = 3;
  std::vector<Quat> basis_r, posed_r;
  std::vector<Vec3> basis_t, posed_p;
  for (int f = 0; f < F; ++f) {
    std::vector<Eigen::Affine3d> P(J);
    for (int j = 0; j < J; ++j) {
      const Quat br = random_rotation(rng, 0.5);
      const Vec3 bt = j == 0 ? Vec3(0.1 * f, 0.05, -0.2) : Vec3::Zero();
      basis_r.push_back(br);
      basis_t.push_back(bt);
      const Eigen::Affine3d rest = Eigen::Translation3d(rig.rest_positions[j]) * rig.rest_rotations[j];
      const Eigen::Affine3d local = Eigen::Translation3d(bt) * br;
      const int p = rig.parents[j];
      if (p < 0) {
        P[j] = rest * local;
      } else {
        const Eigen::Affine3d parent_rest = Eigen::Translation3d(rig.rest_positions[p]) * rig.rest_rotations[p];
        P[j] = P[p] * parent_rest.inverse() * rest * local;
      }
      posed_r.push_back(Quat(P[j].rotation()));
      posed_p.push_back(P[j].translation());
    }
  }
  const Motion m = motion_from_joint_poses(rig, posed_r, posed_p, F, 1.0 / 30);
  const BonePoses b = bone_poses_from_motion(rig, m);
  for (int i = 0; i < F * J; ++i) {
    EXPECT_LT(angle_between(b.rotations[i], basis_r[i]), 1e-9) << i;
    EXPECT_LT((b.translations[i] - basis_t[i]).norm(), 1e-9) << i;
  }
  // At rest every world-aligned rotation is identity.
  const Motion rest = motion_from_joint_poses(rig, rig.rest_rotations, rig.rest_positions, 1, 1.0 / 30);
  for (const Quat& q : rest.rotations) EXPECT_LT(angle_between(q, Quat::Identity()), 1e-9);
}

TEST(Retarget, OntoItselfChangesNothing) {
  const Motion clip = read_bvh(kMocap + "cmu_16_27_walk_turn.bvh");
  const JointGroups g = resolve_joint_groups(clip.skeleton.joint_names);
  const std::vector<int> match = match_joints(clip.skeleton, g, clip.skeleton, g);
  const Motion same = retarget(clip, g, clip.skeleton, g, match);
  for (int f = 0; f < clip.frames; f += 17)
    for (int j = 0; j < clip.joints(); ++j) {
      if (g.group_of_joint[j] < 0) continue;
      // Grouped joints whose ancestors are all grouped or the root keep their rotations.
      bool clean = true;
      for (int a = clip.skeleton.parents[j]; a > 0; a = clip.skeleton.parents[a]) clean &= g.group_of_joint[a] >= 0;
      if (clean) EXPECT_LT(angle_between(same.rotation(f, j), clip.rotation(f, j)), 1e-6) << clip.skeleton.joint_names[j];
    }
  const int hips = clip.skeleton.find("Hips");
  EXPECT_LT((same.translation(9, hips) - clip.translation(9, hips)).norm(), 1e-6);
}

TEST(Retarget, AnAPoseRigFollowsATPoseClipsBoneDirections) {
  const Motion clip = read_bvh(kMocap + "cmu_16_27_walk_turn.bvh");
  const JointGroups g = resolve_joint_groups(clip.skeleton.joint_names);
  // The same skeleton with its arms lowered by 40 degrees at rest, and twice the size.
  Skeleton a = clip.skeleton;
  for (auto& o : a.offsets) o *= 2.0;
  for (const char* side : {"Left", "Right"}) {
    const double s = side[0] == 'L' ? 1 : -1;
    const Quat down(Eigen::AngleAxisd(-s * 40 * M_PI / 180, Vec3::UnitZ()));
    for (const char* joint : {"ForeArm", "Hand"}) a.offsets[a.find(std::string(side) + joint)] = down * a.offsets[a.find(std::string(side) + joint)];
  }
  const Motion moved = retarget(clip, g, a, g, match_joints(clip.skeleton, g, a, g));
  // World direction of the left forearm bone agrees between clip and result at every frame.
  const auto world = [](const Motion& m, int f, int j) {
    Quat q = Quat::Identity();
    std::vector<int> chain;
    for (int k = j; k >= 0; k = m.skeleton.parents[k]) chain.insert(chain.begin(), k);
    for (int k : chain) q = q * m.rotation(f, k);
    return q;
  };
  const int arm = clip.skeleton.find("LeftArm"), fore = clip.skeleton.find("LeftForeArm");
  for (int f = 0; f < clip.frames; f += 31) {
    const Vec3 d_clip = (world(clip, f, arm) * clip.skeleton.offsets[fore]).normalized();
    const Vec3 d_moved = (world(moved, f, arm) * a.offsets[fore]).normalized();
    EXPECT_GT(d_clip.dot(d_moved), 1 - 1e-9) << f;
  }
  // Twice the size walks twice as far.
  const int hips = clip.skeleton.find("Hips");
  EXPECT_LT((moved.translation(40, hips) - 2.0 * clip.translation(40, hips)).norm(), 1e-6);
  // The plan the add-on's constraints are built from says the same: the scale, the lowered
  // forearm's correction (40 degrees), none for the spine, the hips as the joint that moves.
  const RetargetPlan plan = retarget_plan(clip.skeleton, g, a, g, match_joints(clip.skeleton, g, a, g));
  EXPECT_NEAR(plan.scale, 2.0, 1e-9);
  EXPECT_EQ(plan.mover, hips);
  EXPECT_EQ(plan.source_pelvis, hips);
  EXPECT_NEAR(angle_between(plan.corrections[fore], Quat::Identity()), 40 * M_PI / 180, 1e-9);
  EXPECT_LT(angle_between(plan.corrections[clip.skeleton.find("Spine")], Quat::Identity()), 1e-9);
}

TEST(Retarget, AGroupMissingOnEitherSideIsNamed) {
  const Motion clip = read_bvh(kMocap + "cmu_16_27_walk_turn.bvh");
  const JointGroups g = resolve_joint_groups(clip.skeleton.joint_names);
  JointGroups missing = g;
  for (int& group : missing.group_of_joint)
    if (group == 4) group = -1;  // left_foot
  try {
    match_joints(clip.skeleton, g, clip.skeleton, missing);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("left_foot"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("target"), std::string::npos);
  }
}
