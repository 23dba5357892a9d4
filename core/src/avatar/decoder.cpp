#include "drape/avatar/decoder.hpp"

#include <cmath>

#include "../common/parallel.hpp"
#include "drape/error.hpp"
#include "nn.hpp"

namespace drape {
namespace {

constexpr float kLeakySlope = 0.2f;

std::span<const float> values(const GaussianAvatarModel& m, const std::string& name) { return m.tensor(name).values; }

nn::LinearView linear_of(const GaussianAvatarModel& m, const std::string& name) {
  const NamedTensor& w = m.tensor(name + ".weight");
  return {nn::ConstMap(w.values.data(), w.shape[0], w.shape[1]), values(m, name + ".bias")};
}

nn::Matrix layer(const GaussianAvatarModel& m, const std::string& name, const nn::Matrix& x, int threads) {
  return nn::linear(x, linear_of(m, name), threads);
}

nn::Matrix norm(const GaussianAvatarModel& m, const std::string& name, const nn::Matrix& x) {
  return nn::layer_norm(x, values(m, name + ".weight"), values(m, name + ".bias"));
}

nn::Matrix mlp(const GaussianAvatarModel& m, const std::string& name, const nn::Matrix& x, int threads) {
  nn::Matrix h = layer(m, name + ".0", x, threads);
  nn::gelu(h);
  return layer(m, name + ".2", h, threads);
}

// Query and output projections around multi-head attention (decoder.py's Attention).
nn::Matrix attend(const GaussianAvatarModel& m, const std::string& name, const nn::Matrix& x, const nn::Matrix& k,
                  const nn::Matrix& v, int threads) {
  const nn::Matrix q = layer(m, name + ".query", x, threads);
  return layer(m, name + ".out", nn::attention(q, k, v, m.config.heads, threads), threads);
}

nn::Matrix row_of(std::span<const float> v) { return Eigen::Map<const nn::Matrix>(v.data(), 1, long(v.size())); }

nn::Conv conv_of(const GaussianAvatarModel& m, const std::string& name) {
  const NamedTensor& w = m.tensor(name + ".weight");
  return nn::pack_conv(w.values, values(m, name + ".bias"), int(w.shape[1]), int(w.shape[0]), int(w.shape[2]));
}

}  // namespace

AvatarDecoder::AvatarDecoder(GaussianAvatarModel model) : model_(std::move(model)) {
  model_.validate();
  const DecoderConfig& c = model_.config;
  int channels = c.width;
  for (std::size_t b = 0; b < c.upsample_channels.size(); ++b) {
    const std::string name = "decoder.upsample." + std::to_string(b) + ".";
    convs_.push_back(conv_of(model_, name + "conv1"));
    convs_.push_back(conv_of(model_, name + "conv2"));
    convs_.push_back(c.upsample_channels[b] != channels ? conv_of(model_, name + "skip") : nn::Conv{});
    channels = c.upsample_channels[b];
  }
  convs_.push_back(conv_of(model_, "decoder.head"));
  // The output queries do not depend on the input: their projection is made once.
  const NamedTensor& queries = model_.tensor("decoder.output_queries");
  const nn::Matrix q = Eigen::Map<const nn::Matrix>(queries.values.data(), queries.shape[0], queries.shape[1]);
  output_queries_ = layer(model_, "decoder.output_attention.query", q, 1);
}

AvatarDecoder::~AvatarDecoder() = default;
AvatarDecoder::AvatarDecoder(AvatarDecoder&&) noexcept = default;

DecoderStages AvatarDecoder::run(std::span<const float> pose_input, std::span<const float> z, int threads,
                                 bool keep_stages) const {
  const DecoderConfig& c = model_.config;
  const GaussianAvatarModel& m = model_;
  if (pose_input.size() != std::size_t(6) * c.joints)
    throw Error("decoder: the pose input has " + std::to_string(pose_input.size()) + " values, the avatar's " +
                std::to_string(c.joints) + " joints need " + std::to_string(6 * c.joints));
  if (z.size() != std::size_t(c.latent_dim))
    throw Error("decoder: z has " + std::to_string(z.size()) + " values, the avatar's latent has " +
                std::to_string(c.latent_dim));
  for (float v : pose_input)
    if (!std::isfinite(v)) throw Error("decoder: the pose input holds NaN or infinity");
  for (float v : z)
    if (!std::isfinite(v)) throw Error("decoder: z holds NaN or infinity");
  threads = thread_count(threads);
  DecoderStages out;

  // Encoder: three linear layers, LeakyReLU between them.
  nn::Matrix p = row_of(pose_input);
  for (int l = 0; l < 3; ++l) {
    p = layer(m, "encoder.layers." + std::to_string(l), p, threads);
    if (l < 2) nn::leaky_relu({p.data(), std::size_t(p.size())}, kLeakySlope);
  }

  // Input tokens: z expanded to N_in tokens of c features, mapped to d, plus p broadcast.
  const nn::Matrix expanded = layer(m, "decoder.z_expand", norm(m, "decoder.z_norm", row_of(z)), threads);
  const nn::Matrix per_token = Eigen::Map<const nn::Matrix>(expanded.data(), c.tokens, c.token_features);
  nn::Matrix x = layer(m, "decoder.z_tokens", per_token, threads);
  x.rowwise() += layer(m, "decoder.p_token", norm(m, "decoder.p_norm", p), threads).row(0);

  // Keys and values of the input tokens, once for all blocks.
  const nn::Matrix xn = norm(m, "decoder.input_norm", x);
  const nn::Matrix k = layer(m, "decoder.input_key", xn, threads), v = layer(m, "decoder.input_value", xn, threads);
  const NamedTensor& array = m.tensor("decoder.latent_array");
  nn::Matrix h = Eigen::Map<const nn::Matrix>(array.values.data(), array.shape[0], array.shape[1]);
  for (int l = 0; l < c.blocks; ++l) {
    const std::string b = "decoder.blocks." + std::to_string(l) + ".";
    h += attend(m, b + "cross", norm(m, b + "cross_norm", h), k, v, threads);
    h += mlp(m, b + "cross_mlp", norm(m, b + "cross_mlp_norm", h), threads);
    const nn::Matrix hn = norm(m, b + "self_norm", h);
    h += attend(m, b + "self_attention.attention", hn, layer(m, b + "self_attention.key", hn, threads),
                layer(m, b + "self_attention.value", hn, threads), threads);
    h += mlp(m, b + "self_mlp", norm(m, b + "self_mlp_norm", h), threads);
  }

  // Output queries attend to the latent array; the result is an H x H map of d channels.
  const nn::Matrix hn = norm(m, "decoder.output_norm", h);
  const NamedTensor& queries = m.tensor("decoder.output_queries");
  nn::Matrix f = layer(m, "decoder.output_attention.out",
                       nn::attention(output_queries_, layer(m, "decoder.output_key", hn, threads),
                                     layer(m, "decoder.output_value", hn, threads), c.heads, threads),
                       threads);
  f += Eigen::Map<const nn::Matrix>(queries.values.data(), queries.shape[0], queries.shape[1]);
  if (keep_stages) {
    out.driving = p;
    out.tokens = x;
    out.latent = h;
    out.features = f;
  }

  int size = c.output_size;
  for (std::size_t b = 0; b < c.upsample_channels.size(); ++b) {
    const nn::Matrix u = nn::upsample2x(f, size, size, threads);
    size *= 2;
    nn::Matrix y = nn::conv(u, size, size, convs_[3 * b], threads);
    nn::leaky_relu({y.data(), std::size_t(y.size())}, kLeakySlope);
    y = nn::conv(y, size, size, convs_[3 * b + 1], threads);
    const nn::Conv& skip = convs_[3 * b + 2];
    y += skip.out ? nn::conv(u, size, size, skip, threads) : u;
    nn::leaky_relu({y.data(), std::size_t(y.size())}, kLeakySlope);
    f = std::move(y);
    if (keep_stages) out.upsampled.push_back(f);
  }
  out.maps = nn::conv(f, size, size, convs_.back(), threads);
  return out;
}

}  // namespace drape
