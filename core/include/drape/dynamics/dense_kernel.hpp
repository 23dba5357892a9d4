#pragma once
// Dense layers for small batches, the rollout's hot loop. Weights are packed once into panels
// of 16 output columns, each (in x 16) and contiguous, so a tile of up to 4 batch rows x 64
// columns streams its weights linearly and keeps 16 accumulators in registers (AVX-512 when
// built for it; the same code on plain 16-float arrays otherwise).
#include <memory>
#include <vector>

#include "drape/dynamics/model.hpp"

namespace drape {

namespace amx {
struct PackedWeights;
}

class PackedDense {
 public:
  PackedDense() = default;
  // Packs columns [col0, col0 + cols) of `weight` (out x in); bias may be empty (zero).
  PackedDense(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols, const Eigen::VectorXf& bias);

  int in() const { return in_; }
  int out() const { return out_; }
  int padded_out() const { return padded_; }

  // y (rows x padded_out, row stride ldy) = bias + x (rows x in, row stride ldx) * W^T.
  // With accumulate, y is added to instead of starting from the bias.
  void apply(const float* x, int ldx, int rows, float* y, int ldy, bool accumulate = false) const;

 private:
  int in_ = 0, out_ = 0, padded_ = 0;
  std::vector<float> panels_;  // blocks of in x 64 columns, row by row
  std::vector<float> bias_;    // padded
  // The same weights for AMX tiles, when this machine has them; batches of 8 rows or more use them.
  std::shared_ptr<const amx::PackedWeights> amx_;
};

}  // namespace drape
