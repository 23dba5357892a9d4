#pragma once
// UV-anchored Gaussians (docs/avatar-model.md, "UV-anchored Gaussians"): one Gaussian per texel
// of an S x S UV map whose centre lies on the template mesh's UV layout, with the surface point,
// tangent frame and skin weights it is anchored to.
#include <cstddef>
#include <vector>

#include "drape/motion/rig.hpp"

namespace drape {

struct UvAnchors {
  int size = 0;               // S: the UV maps are S x S texels
  std::vector<int> texels;    // N covered texels k = i * S + j, increasing
  std::vector<float> points;  // N x 3, the rest-pose surface point v_k (rig space)
  std::vector<float> frames;  // N x 9, TBN_k row-major 3x3 whose columns are t, b, n
  std::vector<int> joints;    // N x 4 joint indices (unused slots: joint 0 with weight 0)
  std::vector<float> weights; // N x 4, sum 1
  std::size_t count() const { return texels.size(); }
};

// Texel (i, j) is sampled at its centre ((j + 0.5) / S, (i + 0.5) / S) (glTF UVs, v down); the
// first triangle of the mesh covering it anchors it. Throws drape::Error naming the mesh when it
// has no UVs or non-finite ones, when size is outside [1, 4096], or when no texel is covered.
UvAnchors uv_anchors(const RigMesh& mesh, int size);

}  // namespace drape
