#include "drape/avatar/model.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

#include "drape/error.hpp"

namespace drape {
namespace {

void add_linear(std::map<std::string, std::vector<long>>& t, const std::string& name, long in, long out) {
  t[name + ".weight"] = {out, in};
  t[name + ".bias"] = {out};
}

void add_norm(std::map<std::string, std::vector<long>>& t, const std::string& name, long width) {
  t[name + ".weight"] = {width};
  t[name + ".bias"] = {width};
}

void add_conv(std::map<std::string, std::vector<long>>& t, const std::string& name, long in, long out, long k) {
  t[name + ".weight"] = {out, in, k, k};
  t[name + ".bias"] = {out};
}

}  // namespace

void DecoderConfig::validate() const {
  const auto positive = [](const char* name, long v, long hi) {
    if (v < 1 || v > hi)
      throw Error(std::string("decoder config: ") + name + " = " + std::to_string(v) + " is outside [1, " +
                  std::to_string(hi) + "]");
  };
  positive("joints", joints, 4096);
  positive("uv_size", uv_size, 4096);
  positive("latent_dim", latent_dim, 65536);
  positive("driving_dim", driving_dim, 65536);
  positive("encoder_hidden", encoder_hidden, 65536);
  positive("tokens", tokens, 65536);
  positive("token_features", token_features, 65536);
  positive("width", width, 16384);
  positive("latent_tokens", latent_tokens, 65536);
  positive("blocks", blocks, 256);
  positive("heads", heads, 1024);
  positive("mlp_ratio", mlp_ratio, 64);
  positive("output_size", output_size, 4096);
  if (width % heads) throw Error("decoder config: width " + std::to_string(width) + " is not a multiple of heads " +
                                 std::to_string(heads));
  if (upsample_channels.empty() || upsample_channels.size() > 12)
    throw Error("decoder config: upsample_channels must list 1 to 12 blocks");
  for (int c : upsample_channels) positive("upsample_channels[]", c, 65536);
  if (long(output_size) << upsample_channels.size() != uv_size)
    throw Error("decoder config: output_size " + std::to_string(output_size) + " doubled by " +
                std::to_string(upsample_channels.size()) + " upsampling blocks is not uv_size " + std::to_string(uv_size));
  if (sh_degree < 0 || sh_degree > 3) throw Error("decoder config: sh_degree must be 0..3");
  // The z expansion is the one layer whose size multiplies two settings; keep it addressable.
  if (double(latent_dim) * tokens * token_features > 2e9)
    throw Error("decoder config: latent_dim x tokens x token_features is absurdly large");
}

std::map<std::string, std::vector<long>> expected_tensors(const DecoderConfig& c, long gaussians) {
  std::map<std::string, std::vector<long>> t;
  const long d = c.width, r = long(c.mlp_ratio) * d;
  add_linear(t, "encoder.layers.0", 6L * c.joints, c.encoder_hidden);
  add_linear(t, "encoder.layers.1", c.encoder_hidden, c.encoder_hidden);
  add_linear(t, "encoder.layers.2", c.encoder_hidden, c.driving_dim);
  add_norm(t, "decoder.z_norm", c.latent_dim);
  add_linear(t, "decoder.z_expand", c.latent_dim, long(c.tokens) * c.token_features);
  add_linear(t, "decoder.z_tokens", c.token_features, d);
  add_norm(t, "decoder.p_norm", c.driving_dim);
  add_linear(t, "decoder.p_token", c.driving_dim, d);
  add_norm(t, "decoder.input_norm", d);
  add_linear(t, "decoder.input_key", d, d);
  add_linear(t, "decoder.input_value", d, d);
  t["decoder.latent_array"] = {c.latent_tokens, d};
  for (int l = 0; l < c.blocks; ++l) {
    const std::string b = "decoder.blocks." + std::to_string(l) + ".";
    add_norm(t, b + "cross_norm", d);
    add_linear(t, b + "cross.query", d, d);
    add_linear(t, b + "cross.out", d, d);
    add_norm(t, b + "cross_mlp_norm", d);
    add_linear(t, b + "cross_mlp.0", d, r);
    add_linear(t, b + "cross_mlp.2", r, d);
    add_norm(t, b + "self_norm", d);
    add_linear(t, b + "self_attention.key", d, d);
    add_linear(t, b + "self_attention.value", d, d);
    add_linear(t, b + "self_attention.attention.query", d, d);
    add_linear(t, b + "self_attention.attention.out", d, d);
    add_norm(t, b + "self_mlp_norm", d);
    add_linear(t, b + "self_mlp.0", d, r);
    add_linear(t, b + "self_mlp.2", r, d);
  }
  add_norm(t, "decoder.output_norm", d);
  add_linear(t, "decoder.output_key", d, d);
  add_linear(t, "decoder.output_value", d, d);
  t["decoder.output_queries"] = {long(c.output_size) * c.output_size, d};
  add_linear(t, "decoder.output_attention.query", d, d);
  add_linear(t, "decoder.output_attention.out", d, d);
  long channels = d;
  for (std::size_t b = 0; b < c.upsample_channels.size(); ++b) {
    const std::string name = "decoder.upsample." + std::to_string(b) + ".";
    const long out = c.upsample_channels[b];
    add_conv(t, name + "conv1", channels, out, 3);
    add_conv(t, name + "conv2", out, out, 3);
    if (out != channels) add_conv(t, name + "skip", channels, out, 1);
    channels = out;
  }
  add_conv(t, "decoder.head", channels, c.head_channels(), 1);
  t["offsets"] = {gaussians, 3};
  t["rotations"] = {gaussians, 4};
  t["log_scales"] = {gaussians, 3};
  t["opacity_logits"] = {gaussians};
  t["colours"] = {gaussians, 3};
  return t;
}

namespace {

// Each field with its name, for both directions of the JSON conversion.
template <class Config, class Fn>
void for_each_size(Config& c, Fn&& fn) {
  fn("joints", c.joints);
  fn("uv_size", c.uv_size);
  fn("latent_dim", c.latent_dim);
  fn("driving_dim", c.driving_dim);
  fn("encoder_hidden", c.encoder_hidden);
  fn("tokens", c.tokens);
  fn("token_features", c.token_features);
  fn("width", c.width);
  fn("latent_tokens", c.latent_tokens);
  fn("blocks", c.blocks);
  fn("heads", c.heads);
  fn("mlp_ratio", c.mlp_ratio);
  fn("output_size", c.output_size);
  fn("sh_degree", c.sh_degree);
}

}  // namespace

std::string decoder_config_to_json(const DecoderConfig& config) {
  nlohmann::json j = nlohmann::json::object();
  for_each_size(config, [&](const char* name, int v) { j[name] = v; });
  j["upsample_channels"] = config.upsample_channels;
  return j.dump();
}

DecoderConfig decoder_config_from_json(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_object()) throw Error("decoder config: not a JSON object");
  DecoderConfig c;
  std::size_t known = 1;  // upsample_channels
  const auto integer = [&](const nlohmann::json& v, const std::string& name) {
    if (!v.is_number_integer() || v.get<long>() < -(1L << 30) || v.get<long>() > (1L << 30))
      throw Error("decoder config: " + name + " must be an integer");
    return int(v.get<long>());
  };
  for_each_size(c, [&](const char* name, int& field) {
    if (!j.contains(name)) throw Error(std::string("decoder config: '") + name + "' is missing");
    field = integer(j[name], name);
    ++known;
  });
  if (!j.contains("upsample_channels") || !j["upsample_channels"].is_array())
    throw Error("decoder config: 'upsample_channels' must be a list of channel counts");
  c.upsample_channels.clear();
  for (const auto& v : j["upsample_channels"]) c.upsample_channels.push_back(integer(v, "upsample_channels[]"));
  if (j.size() != known) {
    const nlohmann::json keys = nlohmann::json::parse(decoder_config_to_json(c));
    for (const auto& [key, value] : j.items())
      if (!keys.contains(key)) throw Error("decoder config: unknown key '" + key + "'");
  }
  c.validate();
  return c;
}

const NamedTensor& GaussianAvatarModel::tensor(const std::string& name) const {
  if (!tensors) throw Error("avatar: the model holds no tensors (moved from)");
  const auto it = tensors->find(name);
  if (it == tensors->end()) throw Error("avatar: tensor '" + name + "' is missing");
  return it->second;
}

void GaussianAvatarModel::validate() const {
  if (!tensors) throw Error("avatar: the model holds no tensors (moved from)");
  config.validate();
  if (template_mesh < 0) throw Error("avatar: template_mesh must be a mesh index");
  if (texels.empty()) throw Error("avatar: no Gaussians (no covered texel)");
  const long texel_count = long(config.uv_size) * config.uv_size;
  for (std::size_t i = 0; i < texels.size(); ++i)
    if (texels[i] < 0 || texels[i] >= texel_count || (i && texels[i] <= texels[i - 1]))
      throw Error("avatar: texel list entry " + std::to_string(i) + " is outside the " + std::to_string(config.uv_size) +
                  "^2 map or out of order");
  const auto expected = expected_tensors(config, gaussians());
  for (const auto& [name, shape] : expected) {
    const NamedTensor& t = tensor(name);
    if (t.shape != shape) {
      std::string want, got;
      for (long s : shape) want += (want.empty() ? "" : ", ") + std::to_string(s);
      for (long s : t.shape) got += (got.empty() ? "" : ", ") + std::to_string(s);
      throw Error("avatar: tensor '" + name + "' has shape [" + got + "], the decoder config needs [" + want + "]");
    }
    long count = 1;
    for (long s : shape) count *= s;
    if (long(t.values.size()) != count) throw Error("avatar: tensor '" + name + "' holds the wrong number of values");
    for (float v : t.values)
      if (!std::isfinite(v)) throw Error("avatar: tensor '" + name + "' holds NaN or infinity");
  }
  for (const auto& [name, t] : *tensors)
    if (!expected.count(name)) throw Error("avatar: tensor '" + name + "' is not part of this decoder config");
}

}  // namespace drape
