#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <filesystem>
#include <fstream>
#include <random>

#include "../../core/src/io/glb.hpp"
#include "drape/error.hpp"
#include "drape/io/avatar_file.hpp"
#include "drape/motion/joint_groups.hpp"

using namespace drape;

namespace {

DynamicsModel model(int d_z = 8, int width = 16, int bank = 3) {
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0, 0.2f);
  const auto fill = [&](auto& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  };
  DynamicsModel m;
  m.latent_dim = d_z;
  m.frame_rate = 25;
  m.feature_mean = Eigen::VectorXf::Zero(96);
  fill(m.feature_mean);
  m.feature_std = Eigen::VectorXf::Constant(96, 0.5f);
  m.z_ref = Eigen::VectorXf(d_z);
  fill(m.z_ref);
  m.latent_bank = MatrixRM(bank, d_z);
  fill(m.latent_bank);
  for (int k = 0; k < 4; ++k) {
    m.nets[k].positive = k != kPoseForce;
    for (auto [o, i] : std::vector<std::pair<int, int>>{{width, m.input_dim()}, {width, width}, {d_z, width}}) {
      Dense d{MatrixRM(o, i), Eigen::VectorXf(o)};
      fill(d.weight);
      fill(d.bias);
      m.nets[k].layers.push_back(d);
    }
  }
  return m;
}

Avatar avatar() {
  Avatar a;
  a.provenance.trained = true;
  a.provenance.trained_on = "unit test";
  a.provenance.command = "test";
  a.dynamics = model();
  return a;
}

std::string error_of(const std::vector<unsigned char>& bytes) {
  try {
    parse_avatar(bytes, "test.glb");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// A file with a hand-made DRAPE_avatar extension, for the reader's checks past the checksum.
std::vector<unsigned char> crafted(nlohmann::json ext, int tensor_len = 96) {
  glb::Writer w;
  std::vector<float> values(std::size_t(tensor_len), 1.0f);
  w.add_tensor("dynamics.feature_mean", {tensor_len}, values.data());
  return w.finish(std::move(ext), "test");
}

// Re-encodes a valid file after `edit` changed its JSON (and maybe its binary chunk), with a
// correct checksum, so the reader's checks behind the checksum are reached.
std::vector<unsigned char> resealed(const std::vector<unsigned char>& file,
                                    const std::function<void(nlohmann::json&, std::vector<unsigned char>&)>& edit) {
  std::uint32_t json_len, bin_len;
  std::memcpy(&json_len, file.data() + 12, 4);
  std::memcpy(&bin_len, file.data() + 20 + json_len, 4);
  nlohmann::json root = nlohmann::json::parse(file.begin() + 20, file.begin() + 20 + json_len);
  std::vector<unsigned char> bin(file.begin() + 28 + json_len, file.begin() + 28 + json_len + bin_len);
  edit(root, bin);
  const std::string placeholder = "fnv1a64:0000000000000000";
  root["extensions"]["DRAPE_avatar"]["checksum"] = placeholder;
  std::string json = root.dump();
  while (json.size() % 4) json += ' ';
  std::vector<unsigned char> out(12);
  const auto put = [&](std::uint32_t v) {
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    out.insert(out.end(), p, p + 4);
  };
  put(std::uint32_t(json.size()));
  put(0x4E4F534A);
  out.insert(out.end(), json.begin(), json.end());
  if (!bin.empty()) {
    put(std::uint32_t(bin.size()));
    put(0x004E4942);
    out.insert(out.end(), bin.begin(), bin.end());
  }
  const std::uint32_t header[3] = {0x46546C67, 2, std::uint32_t(out.size())};
  std::memcpy(out.data(), header, 12);
  const std::string sum = glb::checksum(out.data(), out.size());
  const std::string text(out.begin(), out.end());
  const std::size_t at = text.find(placeholder);
  std::copy(sum.begin(), sum.end(), out.begin() + long(at));
  return out;
}

}  // namespace

TEST(AvatarFile, ResealingAnUnchangedFileKeepsItValid) {
  const auto bytes = serialize_avatar(avatar());
  EXPECT_EQ(error_of(resealed(bytes, [](nlohmann::json&, std::vector<unsigned char>&) {})), "");
}

TEST(AvatarFile, RejectsBadTensorsBehindAValidChecksum) {
  const auto bytes = serialize_avatar(avatar());
  using Edit = std::function<void(nlohmann::json&, std::vector<unsigned char>&)>;
  const auto z_ref = [](nlohmann::json& j) -> nlohmann::json& {
    return j["accessors"][j["extensions"]["DRAPE_avatar"]["tensors"]["dynamics.z_ref"]["accessor"].get<int>()];
  };
  const std::vector<std::pair<Edit, std::string>> cases{
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["tensors"]["dynamics.z_ref"]["accessor"] = 9999; },
       "accessor 9999, which does not exist"},
      {[&](auto& j, auto&) { z_ref(j)["componentType"] = 5123; }, "float32 SCALAR"},
      {[&](auto& j, auto&) { z_ref(j)["count"] = 7; }, "holds 7 values"},
      {[&](auto& j, auto&) { z_ref(j)["byteOffset"] = 1 << 20; }, "past the end"},
      {[&](auto& j, auto&) { j["bufferViews"][z_ref(j)["bufferView"].template get<int>()]["byteOffset"] = 1 << 30; },
       "past the end"},
      {[&](auto& j, auto&) { j["bufferViews"][z_ref(j)["bufferView"].template get<int>()]["byteStride"] = 8; },
       "tightly packed"},
      {[&](auto& j, auto& bin) {
         const auto& view = j["bufferViews"][z_ref(j)["bufferView"].template get<int>()];
         const float nan = std::nanf("");
         std::memcpy(bin.data() + view["byteOffset"].template get<std::size_t>(), &nan, 4);
       },
       "'dynamics.z_ref' holds a non-finite value"},
      {[](auto& j, auto&) { j["extensionsRequired"] = {"KHR_draco_mesh_compression"}; }, "requires glTF extension"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["hidden_activation"] = "relu"; }, "not supported"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["integrator"] = "rk4"; },
       "integrator 'rk4' is not one Drape knows"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["integrator"] = 1; }, "integrator must be a string"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["state_clip"] = -1; }, "state clip must be positive"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["state_clip"] = "big"; }, "state_clip must be a number"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["latent_radius"] = -2; }, "latent radius must be positive"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["latent_radius"] = "far"; },
       "latent_radius must be a number"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["joint_groups"] = {{"head", nlohmann::json::array()}}; },
       "all 14 groups"},
      {[](auto& j, auto&) { j["extensionsRequired"] = {{"a", 1}}; }, "extensionsRequired must be an array"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["latent_dim"] = 9; }, "dynamics.z_ref"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["dynamics"]["layers"]["mass"] = 2; }, "network 'mass'"},
      {[](auto& j, auto&) { j["extensions"]["DRAPE_avatar"]["tensors"]["dynamics.z_ref"]["shape"] = {2, 4}; },
       "shape [8]"},
      {[](auto& j, auto& bin) {
         j["buffers"][0]["uri"] = "data:application/octet-stream;base64,AAAA";
         j["buffers"][0]["byteLength"] = 3;
         bin.clear();
       },
       "buffer"},
  };
  for (const auto& [edit, needle] : cases) {
    const std::string err = error_of(resealed(bytes, edit));
    EXPECT_NE(err.find(needle), std::string::npos) << "got: '" << err << "' wanted: " << needle;
  }
}

TEST(AvatarFile, RoundTripsEveryTensorAndTheProvenance) {
  Avatar a = avatar();
  a.dynamics->integrator = Integrator::kImplicitSpringDamper;
  a.dynamics->state_clip = 6.5f;
  a.dynamics->pose_force_range = Eigen::VectorXf::LinSpaced(a.dynamics->latent_dim, 0.5f, 2.0f);
  a.dynamics->latent_radius = 7.25f;
  const auto path = std::filesystem::temp_directory_path() / "drape_roundtrip.glb";
  write_avatar(path.string(), a);
  const Avatar b = read_avatar(path.string());
  EXPECT_TRUE(b.provenance.trained);
  EXPECT_EQ(b.provenance.trained_on, "unit test");
  ASSERT_TRUE(b.dynamics);
  EXPECT_EQ(b.dynamics->frame_rate, 25);
  EXPECT_EQ(b.dynamics->integrator, Integrator::kImplicitSpringDamper);
  EXPECT_EQ(b.dynamics->state_clip, 6.5f);
  EXPECT_EQ(b.dynamics->pose_force_range, a.dynamics->pose_force_range);
  EXPECT_EQ(b.dynamics->latent_radius, 7.25f);
  EXPECT_EQ(b.dynamics->z_ref, a.dynamics->z_ref);
  EXPECT_EQ(b.dynamics->latent_bank, a.dynamics->latent_bank);
  for (int k = 0; k < 4; ++k)
    for (std::size_t l = 0; l < 3; ++l) {
      EXPECT_EQ(b.dynamics->nets[k].layers[l].weight, a.dynamics->nets[k].layers[l].weight);
      EXPECT_EQ(b.dynamics->nets[k].layers[l].bias, a.dynamics->nets[k].layers[l].bias);
    }
  std::filesystem::remove(path);
}

TEST(AvatarFile, IsAGltfBinary) {
  const auto bytes = serialize_avatar(avatar());
  ASSERT_GT(bytes.size(), 20u);
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 4), "glTF");
  std::uint32_t json_len;
  std::memcpy(&json_len, bytes.data() + 12, 4);
  const auto json = nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + json_len);
  EXPECT_EQ(json["asset"]["version"], "2.0");
  EXPECT_EQ(json["extensionsUsed"][0], "DRAPE_avatar");
}

TEST(AvatarFile, EveryTruncationIsRejected) {
  const auto bytes = serialize_avatar(avatar());
  for (std::size_t n = 0; n < bytes.size(); n += std::max<std::size_t>(1, bytes.size() / 997)) {
    const std::vector<unsigned char> cut(bytes.begin(), bytes.begin() + long(n));
    EXPECT_NE(error_of(cut), "") << n;
  }
}

TEST(AvatarFile, EveryFlippedByteIsRejected) {
  const auto bytes = serialize_avatar(avatar());
  std::mt19937 rng(11);
  for (std::size_t i = 0; i < bytes.size(); i += std::max<std::size_t>(1, bytes.size() / 1500)) {
    std::vector<unsigned char> bad = bytes;
    bad[i] ^= static_cast<unsigned char>(1u << (rng() % 8));
    EXPECT_NE(error_of(bad), "") << "byte " << i;
  }
}

TEST(AvatarFile, RejectsWhatIsNotAnAvatar) {
  EXPECT_NE(error_of({}).find("not a glTF binary"), std::string::npos);
  const std::string text = "{\"asset\": {\"version\": \"2.0\"}}";
  EXPECT_NE(error_of(std::vector<unsigned char>(text.begin(), text.end())).find("not a glTF binary"), std::string::npos);
  EXPECT_NE(error_of(crafted(nlohmann::json::object())).find("format_version"), std::string::npos);
  EXPECT_NE(error_of(crafted({{"format_version", 99}, {"provenance", {{"trained", false}}}})).find("version 99"),
            std::string::npos);
  EXPECT_NE(error_of(crafted({{"format_version", 1}})).find("provenance"), std::string::npos);
}

TEST(AvatarFile, RejectsMismatchedTensors) {
  nlohmann::json dyn = {{"latent_dim", 8}, {"pose_dim", 96}, {"frame_rate", 30}, {"feature_clip", 5},
                        {"hidden_activation", "gelu"}, {"layers", {}}};
  std::vector<std::string> groups(kGroupNames.begin(), kGroupNames.end());
  dyn["groups"] = groups;
  const nlohmann::json base = {{"format_version", 1}, {"provenance", {{"trained", false}}}, {"dynamics", dyn}};
  // feature_mean has 95 values where 96 are needed.
  const std::string short_tensor = error_of(crafted(base, 95));
  EXPECT_NE(short_tensor.find("dynamics.feature_mean"), std::string::npos) << short_tensor;
  // feature_std is not there at all.
  const std::string missing = error_of(crafted(base));
  EXPECT_NE(missing.find("'dynamics.feature_std' is missing"), std::string::npos) << missing;
  nlohmann::json reordered = base;
  std::swap(reordered["dynamics"]["groups"][0], reordered["dynamics"]["groups"][1]);
  EXPECT_NE(error_of(crafted(reordered)).find("feature layout"), std::string::npos);
}

TEST(AvatarFile, HostileJsonNestingIsRefused) {
  auto bytes = serialize_avatar(avatar());
  // Replace the start of the JSON chunk's content with deep nesting of the same length.
  const std::size_t len = std::min<std::size_t>(200, bytes.size() - 20);
  for (std::size_t i = 0; i < len; ++i) bytes[20 + i] = '[';
  EXPECT_NE(error_of(bytes).find("nests deeper"), std::string::npos);
}

TEST(AvatarFile, WritingInvalidModelsLeavesTheOldFile) {
  const auto path = (std::filesystem::temp_directory_path() / "drape_keep.glb").string();
  write_avatar(path, avatar());
  const auto before = std::filesystem::file_size(path);
  Avatar bad = avatar();
  bad.dynamics->z_ref[0] = std::nanf("");
  EXPECT_THROW(write_avatar(path, bad), Error);
  EXPECT_EQ(std::filesystem::file_size(path), before);
  EXPECT_TRUE(read_avatar(path).dynamics);
  std::filesystem::remove(path);
}

TEST(AvatarFile, MissingFileNamesThePath) {
  try {
    read_avatar("/nonexistent/a.glb");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/a.glb"), std::string::npos);
  }
}

TEST(AvatarFile, KeepsTheLatentSpaceAndChecksItAgainstTheDynamics) {
  Avatar a;
  a.dynamics = model(8);
  LatentSpace s;
  s.extractor = "masked_crop";
  s.settings = {{"crop", 32.0}, {"window_m", 1.4}};
  s.projection = MatrixRM::Random(8, 20);
  s.feature_mean = Eigen::VectorXf::Random(20);
  s.latent_mean = Eigen::VectorXf::Random(8);
  s.latent_std = Eigen::VectorXf::Random(8).cwiseAbs();
  a.latents = s;
  const Avatar back = parse_avatar(serialize_avatar(a));
  ASSERT_TRUE(back.latents.has_value());
  EXPECT_EQ(back.latents->extractor, "masked_crop");
  EXPECT_EQ(back.latents->settings, s.settings);
  EXPECT_EQ(back.latents->projection, s.projection);
  EXPECT_EQ(back.latents->latent_std, s.latent_std);
  Avatar unset = a;  // an extractor without settings (garment_shape has none)
  unset.latents->extractor = "garment_shape";
  unset.latents->settings.clear();
  EXPECT_TRUE(parse_avatar(serialize_avatar(unset)).latents->settings.empty());
  Avatar wrong = a;
  wrong.latents->projection = MatrixRM::Random(7, 20);
  wrong.latents->latent_mean = Eigen::VectorXf::Zero(7);
  wrong.latents->latent_std = Eigen::VectorXf::Ones(7);
  EXPECT_THROW(serialize_avatar(wrong), Error);
  Avatar nan = a;
  nan.latents->projection(2, 3) = std::nanf("");
  EXPECT_THROW(serialize_avatar(nan), Error);
}

namespace {

float bf16_rounded(float v) {
  std::uint32_t bits;
  std::memcpy(&bits, &v, 4);
  bits &= 0xffff0000u;
  std::memcpy(&v, &bits, 4);
  return v;
}

}  // namespace

TEST(AvatarFile, Bfloat16ValuedTensorsAreStoredAtHalfTheSizeAndReadExactly) {
  Avatar full = avatar(), rounded = avatar();
  for (auto& net : rounded.dynamics->nets)
    for (auto& layer : net.layers)
      for (Eigen::Index i = 0; i < layer.weight.size(); ++i) layer.weight.data()[i] = bf16_rounded(layer.weight.data()[i]);
  const auto a = serialize_avatar(full), b = serialize_avatar(rounded);
  std::size_t weights = 0;
  for (const auto& net : rounded.dynamics->nets)
    for (const auto& layer : net.layers) weights += std::size_t(layer.weight.size());
  EXPECT_LE(b.size() + 2 * weights, a.size() + 40 * 12);  // 2 bytes a weight saved, less 12 table entries
  const Avatar back = parse_avatar(b, "b.glb");
  for (int n = 0; n < 4; ++n)
    for (std::size_t l = 0; l < back.dynamics->nets[n].layers.size(); ++l)
      EXPECT_EQ(back.dynamics->nets[n].layers[l].weight, rounded.dynamics->nets[n].layers[l].weight);
  const std::string text(b.begin(), b.end());
  EXPECT_NE(text.find("\"encoding\":\"bfloat16\""), std::string::npos);

  const auto weight0 = [](nlohmann::json& j) -> nlohmann::json& {
    return j["extensions"]["DRAPE_avatar"]["tensors"]["dynamics.mass.0.weight"];
  };
  EXPECT_NE(error_of(resealed(b, [&](auto& j, auto&) { weight0(j)["encoding"] = "float8"; })).find("unknown 'encoding'"),
            std::string::npos);
  EXPECT_NE(error_of(resealed(b, [&](auto& j, auto&) { weight0(j).erase("encoding"); })).find("float32 SCALAR"),
            std::string::npos);
  EXPECT_NE(error_of(resealed(b, [&](auto& j, auto& bin) {
              const int acc = weight0(j)["accessor"].template get<int>();
              const auto& view = j["bufferViews"][j["accessors"][acc]["bufferView"].template get<int>()];
              const std::uint16_t inf = 0x7f80;  // bfloat16 infinity
              std::memcpy(bin.data() + view["byteOffset"].template get<std::size_t>(), &inf, 2);
            })).find("non-finite"),
            std::string::npos);
}

namespace {

// A two-joint rig with one UV-mapped quad, and a tiny Gaussian avatar anchored on it.
Avatar gaussian_avatar_file() {
  Avatar a = avatar();
  Rig rig;
  rig.joint_names = {"hips", "spine"};
  rig.parents = {-1, 0};
  rig.rest_rotations = {Quat::Identity(), Quat::Identity()};
  rig.rest_positions = {Vec3(0, 1, 0), Vec3(0, 1.3, 0)};
  RigMesh quad;
  quad.name = "body";
  quad.positions = {-0.2f, 0.8f, 0, 0.2f, 0.8f, 0, 0.2f, 1.4f, 0, -0.2f, 1.4f, 0};
  quad.uvs = {0.05f, 0.95f, 0.95f, 0.95f, 0.95f, 0.05f, 0.05f, 0.05f};
  quad.joints = std::vector<int>(16, 0);
  quad.weights = {1, 0, 0, 0, 1, 0, 0, 0, 0.5f, 0.5f, 0, 0, 0.5f, 0.5f, 0, 0};
  for (int v : {2, 3}) quad.joints[std::size_t(4 * v + 1)] = 1;
  quad.triangles = {0, 1, 2, 0, 2, 3};
  quad.triangle_parts = {0, 0};
  rig.meshes.push_back(quad);
  a.rig = rig;
  GaussianAvatarModel g;
  g.config.joints = 2;
  g.config.uv_size = 8;
  g.config.latent_dim = a.dynamics->latent_dim;
  g.config.driving_dim = 6;
  g.config.encoder_hidden = 4;
  g.config.tokens = 3;
  g.config.token_features = 2;
  g.config.width = 4;
  g.config.latent_tokens = 2;
  g.config.blocks = 1;
  g.config.heads = 2;
  g.config.mlp_ratio = 1;
  g.config.output_size = 4;
  g.config.upsample_channels = {3};
  g.config.sh_degree = 1;
  for (int t = 0; t < 64; ++t) g.texels.push_back(t);  // the quad covers the whole map
  std::mt19937 rng(9);
  std::normal_distribution<float> n(0, 0.1f);
  TensorMap tensors;
  for (const auto& [name, shape] : expected_tensors(g.config, g.gaussians())) {
    NamedTensor t{shape, {}};
    long count = 1;
    for (long s : shape) count *= s;
    for (long i = 0; i < count; ++i) t.values.push_back(n(rng));
    tensors[name] = t;
  }
  g.tensors = std::make_shared<const TensorMap>(std::move(tensors));
  a.gaussian_avatar = g;
  return a;
}

}  // namespace

TEST(AvatarFile, KeepsTheGaussianAvatar) {
  const Avatar a = gaussian_avatar_file();
  const Avatar back = parse_avatar(serialize_avatar(a), "g.glb");
  ASSERT_TRUE(back.gaussian_avatar.has_value());
  EXPECT_EQ(back.gaussian_avatar->texels, a.gaussian_avatar->texels);
  EXPECT_EQ(back.gaussian_avatar->config.upsample_channels, std::vector<int>{3});
  EXPECT_FALSE(back.gaussian_avatar->trained);
  for (const auto& [name, t] : *a.gaussian_avatar->tensors) EXPECT_EQ(back.gaussian_avatar->tensor(name).values, t.values) << name;
  EXPECT_FALSE(parse_avatar(serialize_avatar(avatar()), "old.glb").gaussian_avatar.has_value());  // older files load
}

TEST(AvatarFile, RejectsBadGaussianAvatars) {
  const auto bytes = serialize_avatar(gaussian_avatar_file());
  using Edit = std::function<void(nlohmann::json&, std::vector<unsigned char>&)>;
  const auto ext = [](nlohmann::json& j) -> nlohmann::json& { return j["extensions"]["DRAPE_avatar"]; };
  const std::vector<std::pair<Edit, std::string>> cases{
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"].erase("width"); }, "'width' is missing"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["colour"] = 3; }, "unknown key 'colour'"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["heads"] = 3; }, "not a multiple of heads"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["blocks"] = "many"; }, "blocks must be an integer"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["uv_size"] = 16; }, "is not uv_size 16"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["tokens"] = 4; }, "decoder.z_expand.bias' has shape"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["joints"] = 3; }, "has shape"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["template_mesh"] = 4; }, "not one of the rig's 1 meshes"},
      {[&](auto& j, auto&) { ext(j)["avatar"].erase("trained"); }, "avatar has no 'trained'"},
      {[&](auto& j, auto&) { ext(j)["tensors"].erase("avatar.decoder.head.bias"); }, "avatar: tensor 'decoder.head.bias' is missing"},
      {[&](auto& j, auto&) { ext(j)["tensors"]["avatar.stray"] = ext(j)["tensors"]["avatar.colours"]; },
       "'stray' is not part of this decoder config"},
      {[&](auto& j, auto&) { ext(j)["tensors"]["avatar.offsets"]["shape"] = {32, 6}; }, "'offsets' has shape [32, 6]"},
      {[&](auto& j, auto&) { ext(j)["tensors"]["avatar.texels"] = ext(j)["tensors"]["avatar.opacity_logits"]; },
       "must hold texel indices"},
      {[&](auto& j, auto&) { ext(j)["avatar"]["decoder"]["latent_dim"] = 5; }, "has shape"},
  };
  for (const auto& [edit, message] : cases) {
    const std::string error = error_of(resealed(bytes, edit));
    EXPECT_NE(error.find(message), std::string::npos) << "expected '" << message << "', got: " << error;
  }
}

TEST(AvatarFile, RefusesToWriteAGaussianAvatarThatDisagreesWithItsRig) {
  Avatar a = gaussian_avatar_file();
  a.gaussian_avatar->config.joints = 2;
  a.rig->meshes.clear();
  EXPECT_THROW(serialize_avatar(a), Error);
  Avatar b = gaussian_avatar_file();
  b.rig.reset();
  EXPECT_THROW(serialize_avatar(b), Error);
}
