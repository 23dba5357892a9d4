#pragma once
// The Gaussian avatar's learned part (docs/avatar-model.md): its sizes (DecoderConfig), the
// canonical Gaussian parameters per covered texel, the driving encoder and the Perceiver-IO
// decoder, as named float32 tensors. The names are those of the PyTorch reference's
// parameters (python/drape/models/gaussian_avatar.py), so export needs no renaming table.
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace drape {

struct DecoderConfig {
  int joints = 0;           // J: the encoder reads 6 J numbers (core's pose_input)
  int uv_size = 512;        // S: the UV maps are S x S
  int latent_dim = 128;     // d_z
  int driving_dim = 288;    // d_p
  int encoder_hidden = 256;
  int tokens = 4096;        // N_in
  int token_features = 128; // per-token features of the z branch
  int width = 1024;         // d
  int latent_tokens = 512;  // N_latent
  int blocks = 12;          // L
  int heads = 16;
  int mlp_ratio = 4;
  int output_size = 64;     // the output queries form an output_size^2 map
  std::vector<int> upsample_channels{256, 128, 64};
  int sh_degree = 2;

  // delta t 3, delta r 3, delta opacity 1, delta log-scale 3, SH degrees 1..D (coefficients x RGB)
  int head_channels() const { return 10 + 3 * ((sh_degree + 1) * (sh_degree + 1) - 1); }
  // Throws drape::Error naming the first size that is out of range or inconsistent.
  void validate() const;
};

// The config as the avatar file's JSON object (keys as the field names); parsing refuses
// unknown keys, missing keys and values that are not integers, then validates.
std::string decoder_config_to_json(const DecoderConfig& config);
DecoderConfig decoder_config_from_json(const std::string& text);

struct NamedTensor {
  std::vector<long> shape;
  std::vector<float> values;  // row-major
};

// One shape per tensor name the config implies (the encoder, the decoder, and the canonical
// Gaussians for `gaussians` covered texels).
std::map<std::string, std::vector<long>> expected_tensors(const DecoderConfig& config, long gaussians);

using TensorMap = std::map<std::string, NamedTensor>;

struct GaussianAvatarModel {
  DecoderConfig config;
  bool trained = false;         // false: random or initial weights, nothing learned from captures
  int template_mesh = 0;        // the rig mesh whose UV layout anchors the Gaussians
  std::vector<int> texels;      // the covered texels the canonical rows belong to, increasing
  // Never changed once made, so copies of a model (the decoder's, the Python objects') share
  // the weights instead of holding them again.
  std::shared_ptr<const TensorMap> tensors = std::make_shared<const TensorMap>();

  long gaussians() const { return long(texels.size()); }
  const NamedTensor& tensor(const std::string& name) const;  // throws naming a missing tensor
  // Every expected tensor present with its shape, no others, all finite; texels increasing and
  // inside the map. Throws drape::Error naming the first problem.
  void validate() const;
};

}  // namespace drape
