#pragma once
// Inference of the driving encoder and the Perceiver-IO decoder (docs/avatar-model.md): the
// pose input and z of one frame -> the UV corrective maps. Equal to the PyTorch reference
// (python/drape/models/decoder.py) within float rounding; each stage can be kept for tests.
#include <span>
#include <vector>

#include "drape/avatar/model.hpp"
#include "drape/dynamics/model.hpp"

namespace drape {

namespace nn {
struct Conv;
}

// One frame's intermediate results, row-major (tokens or pixels x features).
struct DecoderStages {
  MatrixRM driving;                 // 1 x d_p: the encoder's p
  MatrixRM tokens;                  // N_in x d: X
  MatrixRM latent;                  // N_latent x d: H^(L)
  MatrixRM features;                // N_out x d: the output cross-attention, an H x H map
  std::vector<MatrixRM> upsampled;  // per upsampling block, its output map
  MatrixRM maps;                    // S^2 x head_channels: the correctives, texel k in row k
};

class AvatarDecoder {
 public:
  explicit AvatarDecoder(GaussianAvatarModel model);  // validates; packs the convolutions once
  ~AvatarDecoder();
  AvatarDecoder(AvatarDecoder&&) noexcept;
  const GaussianAvatarModel& model() const { return model_; }

  // pose_input: 6 J values (pose_input.hpp); z: d_z values. threads 0: all hardware threads.
  // Throws drape::Error for wrong sizes or non-finite input.
  DecoderStages run(std::span<const float> pose_input, std::span<const float> z, int threads = 0,
                    bool keep_stages = false) const;

 private:
  GaussianAvatarModel model_;
  std::vector<nn::Conv> convs_;  // per upsampling block conv1, conv2, skip (or none); then the head
  MatrixRM output_queries_;      // Q_out W'_Q + b: the same for every input
};

// The instruction-set path the decoder's elementwise loops take in this process (its matrix
// products run on OpenBLAS, which picks its own kernels).
const char* decoder_loops_path();

}  // namespace drape
