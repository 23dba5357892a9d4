#include "drape/io/avatar_file.hpp"

#include <tiny_gltf.h>

#include <cmath>


#include "drape/error.hpp"
#include "drape/io/file.hpp"
#include "drape/motion/joint_groups.hpp"
#include "glb.hpp"
#include "rig_format.hpp"

namespace drape {
namespace {

using nlohmann::json;

constexpr std::size_t kMaxFileBytes = std::size_t(4) << 30;

std::string tensor_name(int net, std::size_t layer, const char* part) {
  return std::string("dynamics.") + kForceNetNames[net] + "." + std::to_string(layer) + "." + part;
}

const json& member(const json& obj, const char* key, const std::string& where, const std::string& source) {
  if (!obj.is_object() || !obj.contains(key)) throw Error(source + ": " + where + " has no '" + key + "'");
  return obj[key];
}

long integer(const json& obj, const char* key, const std::string& where, const std::string& source, long lo, long hi) {
  const json& v = member(obj, key, where, source);
  if (!v.is_number_integer() || v.get<long>() < lo || v.get<long>() > hi)
    throw Error(source + ": " + where + "." + key + " must be an integer in [" + std::to_string(lo) + ", " +
                std::to_string(hi) + "]");
  return v.get<long>();
}

std::string text(const json& obj, const char* key) {
  return obj.is_object() && obj.contains(key) && obj[key].is_string() ? obj[key].get<std::string>() : std::string();
}

Eigen::VectorXf vector_of(const glb::Tensor& t, long n, const std::string& name, const std::string& source) {
  if (t.shape.size() != 1 || t.shape[0] != n)
    throw Error(source + ": tensor '" + name + "' must have shape [" + std::to_string(n) + "]");
  return Eigen::Map<const Eigen::VectorXf>(t.values.data(), n);
}

MatrixRM matrix_of(const glb::Tensor& t, const std::string& name, const std::string& source) {
  if (t.shape.size() != 2) throw Error(source + ": tensor '" + name + "' must be 2-D");
  return Eigen::Map<const MatrixRM>(t.values.data(), t.shape[0], t.shape[1]);
}

DynamicsModel read_dynamics(const tinygltf::Model& model, const json& ext, const std::string& source) {
  const json& d = ext["dynamics"];
  const json& tensors = member(ext, "tensors", "DRAPE_avatar", source);
  DynamicsModel m;
  m.latent_dim = int(integer(d, "latent_dim", "dynamics", source, 1, 65536));
  m.pose_dim = int(integer(d, "pose_dim", "dynamics", source, 1, 65536));
  const json& rate = member(d, "frame_rate", "dynamics", source);
  if (!rate.is_number()) throw Error(source + ": dynamics.frame_rate must be a number");
  m.frame_rate = rate.get<double>();
  const json& clip = member(d, "feature_clip", "dynamics", source);
  if (!clip.is_number()) throw Error(source + ": dynamics.feature_clip must be a number");
  m.feature_clip = clip.get<float>();
  // Optional, for files written before they existed: the paper's update, no state clamp.
  if (d.contains("state_clip")) {
    if (!d["state_clip"].is_number()) throw Error(source + ": dynamics.state_clip must be a number");
    m.state_clip = d["state_clip"].get<float>();
  }
  if (d.contains("latent_radius")) {
    if (!d["latent_radius"].is_number()) throw Error(source + ": dynamics.latent_radius must be a number");
    m.latent_radius = d["latent_radius"].get<float>();
  }
  if (d.contains("integrator")) {
    if (!d["integrator"].is_string()) throw Error(source + ": dynamics.integrator must be a string");
    try {
      m.integrator = integrator_from_name(d["integrator"].get<std::string>());
    } catch (const Error& e) {
      throw Error(source + ": dynamics." + e.what());
    }
  }
  const json& activation = member(d, "hidden_activation", "dynamics", source);
  if (!activation.is_string() || activation.get<std::string>() != "gelu")
    throw Error(source + ": dynamics.hidden_activation " + activation.dump() + " is not supported (Drape's networks use \"gelu\")");
  const json& groups = member(d, "groups", "dynamics", source);
  if (!groups.is_array() || groups.size() != kGroupNames.size())
    throw Error(source + ": dynamics.groups must list the 14 joint groups");
  for (std::size_t g = 0; g < kGroupNames.size(); ++g)
    if (!groups[g].is_string() || groups[g].get<std::string>() != kGroupNames[g])
      throw Error(source + ": dynamics.groups[" + std::to_string(g) + "] should be '" + std::string(kGroupNames[g]) +
                  "'; this file uses a feature layout Drape does not know");
  if (d.contains("joint_groups")) {
    const json& jg = d["joint_groups"];
    if (!jg.is_object()) throw Error(source + ": dynamics.joint_groups must map group names to joint names");
    for (const auto& [group, joints] : jg.items()) {
      if (!joints.is_array()) throw Error(source + ": dynamics.joint_groups." + group + " must be a list of joint names");
      m.joint_groups[group];  // an empty list stays visible to validate()
      for (const auto& name : joints) {
        if (!name.is_string()) throw Error(source + ": dynamics.joint_groups." + group + " holds a non-string");
        m.joint_groups[group].push_back(name.get<std::string>());
      }
    }
  }
  const auto tensor = [&](const std::string& name) { return glb::read_tensor(model, tensors, name, source); };
  m.feature_mean = vector_of(tensor("dynamics.feature_mean"), m.pose_dim, "dynamics.feature_mean", source);
  m.feature_std = vector_of(tensor("dynamics.feature_std"), m.pose_dim, "dynamics.feature_std", source);
  m.z_ref = vector_of(tensor("dynamics.z_ref"), m.latent_dim, "dynamics.z_ref", source);
  if (tensors.contains("dynamics.latent_bank")) m.latent_bank = matrix_of(tensor("dynamics.latent_bank"), "dynamics.latent_bank", source);
  if (tensors.contains("dynamics.pose_force_range"))
    m.pose_force_range = vector_of(tensor("dynamics.pose_force_range"), m.latent_dim, "dynamics.pose_force_range", source);
  const json& layers = member(d, "layers", "dynamics", source);
  for (int n = 0; n < 4; ++n) {
    ForceNet& net = m.nets[n];
    net.positive = n != kPoseForce;
    const long count = integer(layers, kForceNetNames[n], "dynamics.layers", source, 1, 64);
    for (long l = 0; l < count; ++l) {
      Dense dense;
      const std::string w = tensor_name(n, std::size_t(l), "weight"), b = tensor_name(n, std::size_t(l), "bias");
      dense.weight = matrix_of(tensor(w), w, source);
      const glb::Tensor bias = tensor(b);
      dense.bias = vector_of(bias, dense.weight.rows(), b, source);
      net.layers.push_back(std::move(dense));
    }
  }
  try {
    m.validate();
  } catch (const Error& e) {
    throw Error(source + ": " + e.what());
  }
  return m;
}

LatentSpace read_latents(const tinygltf::Model& model, const json& ext, const std::string& source) {
  const json& l = ext["latents"];
  const json& tensors = member(ext, "tensors", "DRAPE_avatar", source);
  LatentSpace s;
  s.extractor = text(l, "extractor");
  if (s.extractor.empty()) throw Error(source + ": latents.extractor must name the feature extractor");
  const json& eps = member(l, "epsilon", "latents", source);
  if (!eps.is_number()) throw Error(source + ": latents.epsilon must be a number");
  s.epsilon = eps.get<float>();
  if (l.contains("settings")) {
    if (!l["settings"].is_object()) throw Error(source + ": latents.settings must be an object of numbers");
    for (const auto& [key, value] : l["settings"].items()) {
      if (!value.is_number()) throw Error(source + ": latents.settings." + key + " must be a number");
      s.settings[key] = value.get<double>();
    }
  }
  const auto tensor = [&](const std::string& name) { return glb::read_tensor(model, tensors, name, source); };
  s.projection = matrix_of(tensor("latents.projection"), "latents.projection", source);
  s.feature_mean = vector_of(tensor("latents.feature_mean"), s.projection.cols(), "latents.feature_mean", source);
  s.latent_mean = vector_of(tensor("latents.mean"), s.projection.rows(), "latents.mean", source);
  s.latent_std = vector_of(tensor("latents.std"), s.projection.rows(), "latents.std", source);
  try {
    s.validate();
  } catch (const Error& e) {
    throw Error(source + ": " + e.what());
  }
  return s;
}

GaussianAvatarModel read_gaussian_avatar(const tinygltf::Model& model, const json& ext, const std::string& source) {
  const json& g = ext["avatar"];
  const json& tensors = member(ext, "tensors", "DRAPE_avatar", source);
  GaussianAvatarModel m;
  try {
    m.config = decoder_config_from_json(member(g, "decoder", "avatar", source).dump());
  } catch (const Error& e) {
    throw Error(source + ": avatar." + e.what());
  }
  m.template_mesh = int(integer(g, "template_mesh", "avatar", source, 0, 1 << 20));
  const json& trained = member(g, "trained", "avatar", source);
  if (!trained.is_boolean()) throw Error(source + ": avatar.trained must be true or false");
  m.trained = trained.get<bool>();
  const glb::Tensor texels = glb::read_tensor(model, tensors, "avatar.texels", source);
  if (texels.shape.size() != 1) throw Error(source + ": tensor 'avatar.texels' must be 1-D");
  for (float t : texels.values) {
    if (t != std::floor(t) || t < 0 || t >= float(1 << 24))
      throw Error(source + ": tensor 'avatar.texels' must hold texel indices");
    m.texels.push_back(int(t));
  }
  // Every tensor under "avatar." but the texel list belongs to the model; validate() names any
  // that is missing, misshapen or unexpected.
  TensorMap read;
  for (const auto& [name, entry] : tensors.items()) {
    if (name.rfind("avatar.", 0) != 0 || name == "avatar.texels") continue;
    glb::Tensor t = glb::read_tensor(model, tensors, name, source);
    read[name.substr(7)] = NamedTensor{std::move(t.shape), std::move(t.values)};
  }
  m.tensors = std::make_shared<const TensorMap>(std::move(read));
  try {
    m.validate();
  } catch (const Error& e) {
    throw Error(source + ": " + e.what());
  }
  return m;
}

void check_gaussian_avatar(const Avatar& a, const std::string& source) {
  const GaussianAvatarModel& m = *a.gaussian_avatar;
  if (!a.rig) throw Error(source + ": the Gaussian avatar needs the rig its template mesh belongs to");
  if (m.template_mesh >= int(a.rig->meshes.size()))
    throw Error(source + ": avatar.template_mesh " + std::to_string(m.template_mesh) + " is not one of the rig's " +
                std::to_string(a.rig->meshes.size()) + " meshes");
  if (m.config.joints != a.rig->joint_count())
    throw Error(source + ": the decoder reads " + std::to_string(m.config.joints) + " joints, the rig has " +
                std::to_string(a.rig->joint_count()));
  if (a.dynamics && a.dynamics->latent_dim != m.config.latent_dim)
    throw Error(source + ": the decoder reads a latent of " + std::to_string(m.config.latent_dim) +
                " dimensions, the dynamics model rolls out " + std::to_string(a.dynamics->latent_dim));
}

}  // namespace

Avatar parse_avatar(const std::vector<unsigned char>& bytes, const std::string& source) {
  tinygltf::Model model;
  const json ext = glb::parse(bytes, source, model);
  const long version = integer(ext, "format_version", "DRAPE_avatar", source, 0, 1L << 30);
  if (version != kAvatarFormatVersion)
    throw Error(source + ": avatar format version " + std::to_string(version) + " is not supported (this Drape reads " +
                std::to_string(kAvatarFormatVersion) + ")");
  Avatar a;
  const json& p = member(ext, "provenance", "DRAPE_avatar", source);
  if (!p.is_object() || !p.contains("trained") || !p["trained"].is_boolean())
    throw Error(source + ": provenance must say whether the model is trained");
  a.provenance.trained = p["trained"].get<bool>();
  a.provenance.trained_on = text(p, "trained_on");
  a.provenance.command = text(p, "command");
  a.provenance.created = text(p, "created");
  a.provenance.drape_version = text(p, "drape_version");
  a.provenance.note = text(p, "note");
  if (glb::has_rig(model)) a.rig = glb::read_rig(model, source);
  if (ext.contains("latents")) a.latents = read_latents(model, ext, source);
  if (ext.contains("dynamics")) a.dynamics = read_dynamics(model, ext, source);
  if (ext.contains("avatar")) {
    a.gaussian_avatar = read_gaussian_avatar(model, ext, source);
    check_gaussian_avatar(a, source);
  }
  if (a.latents && a.dynamics && a.latents->latent_dim() != a.dynamics->latent_dim)
    throw Error(source + ": the latent space has " + std::to_string(a.latents->latent_dim()) +
                " dimensions, the dynamics model " + std::to_string(a.dynamics->latent_dim));
  return a;
}

Avatar read_avatar(const std::string& path) {
  const std::string bytes = read_file(path, kMaxFileBytes, "4 GiB; not an avatar file");
  return parse_avatar(std::vector<unsigned char>(bytes.begin(), bytes.end()), path);
}

std::vector<unsigned char> serialize_avatar(const Avatar& a) {
  glb::Writer w;
  json ext = {{"format_version", kAvatarFormatVersion},
              {"provenance",
               {{"trained", a.provenance.trained},
                {"trained_on", a.provenance.trained_on},
                {"command", a.provenance.command},
                {"created", a.provenance.created},
                {"drape_version", a.provenance.drape_version},
                {"note", a.provenance.note}}}};
  if (a.dynamics) {
    const DynamicsModel& m = *a.dynamics;
    m.validate();
    json layers = json::object();
    for (int n = 0; n < 4; ++n) layers[kForceNetNames[n]] = m.nets[n].layers.size();
    ext["dynamics"] = {{"latent_dim", m.latent_dim},
                       {"pose_dim", m.pose_dim},
                       {"frame_rate", m.frame_rate},
                       {"feature_clip", m.feature_clip},
                       {"integrator", kIntegratorNames[int(m.integrator)]},
                       {"groups", std::vector<std::string>(kGroupNames.begin(), kGroupNames.end())},
                       {"hidden_activation", "gelu"},
                       {"layers", layers}};
    if (!m.joint_groups.empty()) ext["dynamics"]["joint_groups"] = m.joint_groups;
    if (std::isfinite(m.state_clip)) ext["dynamics"]["state_clip"] = m.state_clip;
    if (std::isfinite(m.latent_radius)) ext["dynamics"]["latent_radius"] = m.latent_radius;
    w.add_tensor("dynamics.feature_mean", {m.pose_dim}, m.feature_mean.data());
    w.add_tensor("dynamics.feature_std", {m.pose_dim}, m.feature_std.data());
    w.add_tensor("dynamics.z_ref", {m.latent_dim}, m.z_ref.data());
    if (m.latent_bank.rows() > 0)
      w.add_tensor("dynamics.latent_bank", {long(m.latent_bank.rows()), long(m.latent_bank.cols())}, m.latent_bank.data());
    if (m.pose_force_range.size() > 0)
      w.add_tensor("dynamics.pose_force_range", {m.latent_dim}, m.pose_force_range.data());
    for (int n = 0; n < 4; ++n)
      for (std::size_t l = 0; l < m.nets[n].layers.size(); ++l) {
        const Dense& d = m.nets[n].layers[l];
        w.add_tensor(tensor_name(n, l, "weight"), {long(d.weight.rows()), long(d.weight.cols())}, d.weight.data());
        w.add_tensor(tensor_name(n, l, "bias"), {long(d.bias.size())}, d.bias.data());
      }
  }
  if (a.latents) {
    const LatentSpace& l = *a.latents;
    l.validate();
    if (a.dynamics && l.latent_dim() != a.dynamics->latent_dim)
      throw Error("the latent space and the dynamics model disagree on the latent dimension");
    ext["latents"] = {{"extractor", l.extractor}, {"epsilon", l.epsilon}};
    // tinygltf writes an empty object as null, which the reader refuses: no settings, no key.
    if (!l.settings.empty()) ext["latents"]["settings"] = l.settings;
    w.add_tensor("latents.projection", {long(l.projection.rows()), long(l.projection.cols())}, l.projection.data());
    w.add_tensor("latents.feature_mean", {long(l.feature_mean.size())}, l.feature_mean.data());
    w.add_tensor("latents.mean", {long(l.latent_mean.size())}, l.latent_mean.data());
    w.add_tensor("latents.std", {long(l.latent_std.size())}, l.latent_std.data());
  }
  if (a.gaussian_avatar) {
    const GaussianAvatarModel& g = *a.gaussian_avatar;
    g.validate();
    check_gaussian_avatar(a, "the avatar");
    ext["avatar"] = {{"decoder", json::parse(decoder_config_to_json(g.config))}, {"template_mesh", g.template_mesh},
                     {"trained", g.trained}};
    const std::vector<float> texels(g.texels.begin(), g.texels.end());
    w.add_tensor("avatar.texels", {long(texels.size())}, texels.data());
    for (const auto& [name, t] : *g.tensors) w.add_tensor("avatar." + name, t.shape, t.values.data());
  }
  if (a.rig) glb::add_rig(w, *a.rig);
  return w.finish(std::move(ext), std::string("Drape ") + DRAPE_VERSION);
}

void write_avatar(const std::string& path, const Avatar& avatar) {
  const std::vector<unsigned char> bytes = serialize_avatar(avatar);
  write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace drape
