#pragma once
// The whole avatar at inference (docs/avatar-model.md): pose + z -> decoder correctives ->
// canonical UV-anchored Gaussians -> linear blend skinning -> world-space Gaussians for the
// splat renderer.
#include <vector>

#include "drape/avatar/decoder.hpp"
#include "drape/avatar/uv_anchors.hpp"
#include "drape/motion/rig.hpp"
#include "drape/render/splat.hpp"

namespace drape {

class GaussianAvatar {
 public:
  // Anchors the model's Gaussians on the rig's template mesh; throws drape::Error when the
  // mesh's UV layout does not give the model's texels (another mesh, or an edited one).
  GaussianAvatar(GaussianAvatarModel model, Rig rig);

  const Rig& rig() const { return rig_; }
  const UvAnchors& anchors() const { return anchors_; }
  const AvatarDecoder& decoder() const { return decoder_; }
  std::size_t size() const { return anchors_.count(); }

  // The Gaussians at the rest pose with the correctives of `maps` (S^2 x head_channels, the
  // decoder's output) applied in each texel's tangent frame.
  GaussianCloud canonical(const MatrixRM& maps) const;

  // One cloud per frame of `motion` (on the rig's skeleton) in [first, first + count) (count < 0:
  // to the end), z: one row per frame of the motion, d_z columns.
  std::vector<GaussianCloud> posed(const Motion& motion, const MatrixRM& z, int threads = 0, int first = 0,
                                   int count = -1) const;

 private:
  Rig rig_;
  UvAnchors anchors_;
  AvatarDecoder decoder_;
  std::vector<Quat> frame_rotations_;  // TBN_k as a rotation
};

}  // namespace drape
