#pragma once
// Dense layers for small batches, the rollout's hot loop. The weights are packed once as bf16
// values in AMX's tile layout: panels of 16 output columns, each a run of input pairs
// [in/2][16 columns][2], one cache line per pair. A weight that is a bf16 value (Drape's
// trainer rounds its networks to them) is stored once and used exactly; any other weight also
// keeps a low part, w ~ hi + lo to about 16 significant bits. The kernel widens the weights to
// fp32 and multiplies in fp32, built once per instruction set and chosen at run time
// (drape/common/isa.hpp); batches of 8 rows or more use AMX tiles where the machine has them.
#include <Eigen/Core>
#include <bit>
#include <cstddef>
#include <new>
#include <cstdint>
#include <string>
#include <vector>

#include "drape/dynamics/activation.hpp"
#include "drape/dynamics/model.hpp"

namespace drape {

// Memory on 64-byte boundaries, so that a 64-byte line of weights or of a tile is one cache line
// rather than two: malloc's 16-byte alignment made every vector and tile load of the kernel
// straddle lines. Whatever the build's target (Eigen's allocator aligns only as far as that).
template <class T>
struct CacheLineAllocator {
  using value_type = T;
  CacheLineAllocator() = default;
  template <class O>
  CacheLineAllocator(const CacheLineAllocator<O>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
  friend bool operator==(const CacheLineAllocator&, const CacheLineAllocator&) { return true; }
};
template <class T>
using AlignedVector = std::vector<T, CacheLineAllocator<T>>;

// bf16 nearest to x (round to nearest even, as the hardware's conversions), and back.
inline std::uint16_t to_bf16(float x) {
  std::uint32_t u = std::bit_cast<std::uint32_t>(x);
  u += 0x7FFF + ((u >> 16) & 1);
  return std::uint16_t(u >> 16);
}
inline float from_bf16(std::uint16_t h) { return std::bit_cast<float>(std::uint32_t(h) << 16); }

class PackedDense;

// A layer's input rows in the form the kernel reads them, for any number of layers that read
// the same rows (the state feeds every network's first layer). With AMX (kUniformRows rows or
// more) they are held as bf16 high and low parts, otherwise as fp32. prepare() takes rows from
// elsewhere (fp32 rows are then read in place, so they must outlive the calls); hold() makes
// room for a layer to write its outputs into, already in the form the next layer reads.
class DenseInput {
 public:
  void prepare(const float* x, int ldx, int rows, int in);
  void hold(int rows, int in);

 private:
  friend class PackedDense;
  void size(int rows, int in);
  // The fp32 rows: held ones, or those given to prepare() (a copy of a DenseInput reads its own).
  const float* rows_data() const { return holds_ ? held_.data() : x_; }
  const float* x_ = nullptr;
  int ldx_ = 0, rows_ = 0, in_ = 0;
  int k_pad_ = 0;  // inputs padded to whole AMX tiles of 32
  bool split_ = false, holds_ = false;
  AlignedVector<std::uint16_t> hi_, lo_;  // split: [rows padded to 16][k_pad_]
  AlignedVector<float> held_;             // not split, from hold(): [rows][inputs padded to 16]
};

class PackedDense {
 public:
  // Calls of at least this many rows all take one path (AMX tiles where the machine has them;
  // below it a tile is mostly empty and AVX-512 is faster). Each row is computed on its own
  // either way, so on one instruction-set path a row's numbers depend only on which side of
  // this its call falls.
  static constexpr int kUniformRows = 8;

  PackedDense() = default;
  // Packs columns [col0, col0 + cols) of `weight` (out x in); bias may be empty (zero).
  PackedDense(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols, const Eigen::VectorXf& bias);

  int in() const { return in_; }
  int out() const { return out_; }
  int padded_out() const { return padded_; }
  // True when every weight is a bf16 value, so the layer streams 2 bytes per weight.
  bool exact_bf16() const { return lo_.empty(); }
  std::size_t weight_bytes() const { return sizeof(std::uint16_t) * (hi_.size() + lo_.size()); }
  const float* bias() const { return bias_.data(); }  // padded_out values

  // y (rows x padded_out, row stride ldy) = bias + x (rows x in, row stride ldx) * W^T.
  void apply(const float* x, int ldx, int rows, float* y, int ldy) const;

  // act(start + x W^T), for x with this layer's input count and start rows (rows x padded_out,
  // row stride ld_start; 0 starts every row from the same one, such as bias()): into fp32 rows y
  // (row stride ldy), or into `next`, held for the next layer (x's rows, this layer's out()).
  // The kernels read the start values where they lie: copying them into the output first cost
  // a fifth of an AMX layer, its vector stores stalling the tile loads that read them back.
  // Leaves the AMX tiles configured for the next call (amx_release() hands them back).
  void apply(const DenseInput& x, const float* start, int ld_start, Activation act, float* y, int ldy) const;
  void apply(const DenseInput& x, const float* start, int ld_start, Activation act, DenseInput& next) const;

 private:
  int in_ = 0, out_ = 0, padded_ = 0;
  int k_tiles_ = 0;                 // input pairs padded to whole AMX tiles of 16 pairs
  AlignedVector<std::uint16_t> hi_;  // [padded_ / 16][16 * k_tiles_][16][2]
  AlignedVector<std::uint16_t> lo_;  // the same layout; empty when every weight is a bf16 value
  AlignedVector<float> bias_;        // padded
};

// Done with the kernel on this thread: frees its AMX tile state, if any.
void amx_release();

// The path the dense layers take here ("amx (8 rows or more), else avx512", "avx2", ...): the
// process's instruction-set path, or the best one below it that the kernel has.
std::string dense_layers_path();

// The kernel's activation on the process's path, in place over n floats (whole blocks of 16).
void activate(Activation act, float* data, std::size_t n);

}  // namespace drape
