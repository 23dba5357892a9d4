#include "drape/dynamics/dense_kernel.hpp"

#include <bit>
#include <cassert>
#include <cmath>

#include "dense_panels.hpp"
#ifdef DRAPE_X86_KERNELS
#include "dense_amx.hpp"
#endif
#include "drape/common/isa.hpp"
#include "drape/error.hpp"

namespace drape {

namespace dense {
namespace kernel_portable { extern const Kernels kernels; }
#ifdef DRAPE_X86_KERNELS
namespace kernel_avx2 { extern const Kernels kernels; }
namespace kernel_avx512 { extern const Kernels kernels; }
#endif
}  // namespace dense

namespace {

using dense::kPairWidth;

// The panel kernels for `isa`, or for the best path below it that this build has.
const dense::Kernels& kernels_for(Isa isa, Isa* built = nullptr) {
  return table_for<dense::Kernels>(isa, dense::kernel_portable::kernels, DRAPE_WIDER_KERNELS(dense::, kernels), built);
}

// Worker threads ask too: a bad DRAPE_ISA reads as the portable path here.
Isa isa_in_use() { return active_isa_or_portable(); }

bool amx_in_use() {
#ifdef DRAPE_X86_KERNELS
  return isa_in_use() == Isa::kAmx;
#else
  return false;
#endif
}

}  // namespace

PackedDense::PackedDense(const MatrixRM& weight, Eigen::Index col0, Eigen::Index cols, const Eigen::VectorXf& bias)
    : in_(int(cols)), out_(int(weight.rows())), padded_((int(weight.rows()) + 15) / 16 * 16), k_tiles_((int(cols) + 31) / 32) {
  const std::size_t panel_size = std::size_t(16) * k_tiles_ * kPairWidth;
  hi_.assign(panel_size * (padded_ / 16), 0);
  AlignedVector<std::uint16_t> lo(hi_.size(), 0);
  bool exact = true;
  for (int o = 0; o < out_; ++o)
    for (int i = 0; i < in_; ++i) {
      const float w = weight(o, col0 + i);
      const std::size_t at = std::size_t(o / 16) * panel_size + std::size_t(i / 2) * kPairWidth + (o % 16) * 2 + i % 2;
      hi_[at] = to_bf16(w);
      // The largest finite weights would round up to infinity: truncated instead.
      if (std::isinf(from_bf16(hi_[at]))) hi_[at] = std::uint16_t(std::bit_cast<std::uint32_t>(w) >> 16);
      lo[at] = to_bf16(w - from_bf16(hi_[at]));
      exact = exact && from_bf16(hi_[at]) == w;
    }
  if (!exact) lo_ = std::move(lo);
  bias_.assign(padded_, 0.0f);
  for (int o = 0; o < bias.size(); ++o) bias_[o] = bias[o];
}

void DenseInput::size(int rows, int in) {
  rows_ = rows, in_ = in, k_pad_ = (in + 31) / 32 * 32;
  split_ = rows >= PackedDense::kUniformRows && amx_in_use();
  if (!split_) return;
  hi_.resize(std::size_t((rows + 15) / 16 * 16) * k_pad_);
  lo_.resize(hi_.size());
}

void DenseInput::prepare(const float* x, int ldx, int rows, int in) {
  size(rows, in);
  holds_ = false, x_ = x, ldx_ = ldx;
#ifdef DRAPE_X86_KERNELS
  if (split_) amx::split(x, ldx, rows, in, k_pad_ / 32, hi_.data(), lo_.data());
#endif
}

void DenseInput::hold(int rows, int in) {
  size(rows, in);
  holds_ = true, x_ = nullptr;
  if (split_) return;
  ldx_ = (in + 15) / 16 * 16;
  held_.assign(std::size_t(rows) * ldx_, 0.0f);
}

std::string dense_layers_path() {
  Isa built;
  kernels_for(isa_in_use(), &built);
  const std::string vector = isa_name(built);
  return amx_in_use() ? "amx (" + std::to_string(PackedDense::kUniformRows) + " rows or more), else " + vector : vector;
}

void amx_release() {
#ifdef DRAPE_X86_KERNELS
  if (amx_in_use()) amx::release();
#endif
}

void activate(Activation act, float* data, std::size_t n) {
  if (n % 16) throw Error("activate works on whole blocks of 16 values");
  kernels_for(isa_in_use()).activate(act, data, n);
}

void PackedDense::apply(const float* x, int ldx, int rows, float* y, int ldy) const {
  thread_local DenseInput input;
  input.prepare(x, ldx, rows, in_);
  apply(input, bias_.data(), 0, Activation::kNone, y, ldy);
  if (input.split_) amx_release();
}

void PackedDense::apply(const DenseInput& x, const float* start, int ld_start, Activation act, DenseInput& next) const {
  assert(x.in_ == in_ && next.rows_ == x.rows_ && next.in_ == out_ && next.split_ == x.split_ && &x != &next);
  if (!x.split_) {
    apply(x, start, ld_start, act, next.held_.data(), next.ldx_);
    return;
  }
#ifdef DRAPE_X86_KERNELS
  amx::Output out;
  out.act = act;
  out.hi = next.hi_.data(), out.lo = next.lo_.data(), out.k_pad = next.k_pad_;
  amx::apply(hi_.data(), lo_.empty() ? nullptr : lo_.data(), k_tiles_, x.hi_.data(), x.lo_.data(), x.rows_,
             padded_ / 16, start, ld_start, out);
#endif
}

void PackedDense::apply(const DenseInput& x, const float* start, int ld_start, Activation act, float* y,
                        int ldy) const {
  assert(x.in_ == in_);
  const std::uint16_t* lo = lo_.empty() ? nullptr : lo_.data();
#ifdef DRAPE_X86_KERNELS
  if (x.split_) {
    amx::Output out;
    out.act = act;
    out.y = y, out.ldy = ldy;
    amx::apply(hi_.data(), lo, k_tiles_, x.hi_.data(), x.lo_.data(), x.rows_, padded_ / 16, start, ld_start, out);
    return;
  }
#endif
  const dense::PanelCall call{x.rows_data(), x.ldx_, x.rows_, in_, hi_.data(), lo, std::size_t(16) * k_tiles_ * kPairWidth,
                              padded_ / 16, start, ld_start, y, ldy, act};
  kernels_for(isa_in_use()).apply(call);
}

}  // namespace drape
