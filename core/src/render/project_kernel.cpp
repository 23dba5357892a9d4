// Built once per instruction set, DRAPE_KERNEL_NS naming it (CMakeLists.txt gives each build its
// flags): project_one on the build's vectors, one Gaussian per lane, with each Gaussian's
// checks and its opacity-aware extent; and its backward pass, project_one on dual numbers over
// those vectors.
#include "../common/simd.hpp"
#include "blend_kernel.hpp"  // kMinAlpha, kProjectedGrads
#include "project_kernel.hpp"

#ifndef DRAPE_KERNEL_NS
#error "project_kernel.cpp is built once per instruction set, with DRAPE_KERNEL_NS set"
#endif

namespace drape::splat {
namespace {

template <>
DRAPE_KERNEL_NS::simd::F root(const DRAPE_KERNEL_NS::simd::F& v) {
  return DRAPE_KERNEL_NS::simd::sqrt(v);
}

}  // namespace
}  // namespace drape::splat

namespace drape::splat::DRAPE_KERNEL_NS {
namespace {

namespace simd = drape::DRAPE_KERNEL_NS::simd;
using simd::F;
using simd::I;

// Forward-mode dual numbers on the build's vectors, one Gaussian per lane: a value and its
// partial derivatives with respect to the mean (3), rotation (4), scale (3) and opacity.
constexpr int kPartials = 11;
struct Dual {
  F v{};
  F d[kPartials]{};
  Dual() = default;
  explicit Dual(float c) : v(simd::splat(c)) {}
  Dual(F value, int seed) : v(value) { d[seed] = simd::splat(1.0f); }
};
inline Dual make(F v) {
  Dual r;
  r.v = v;
  return r;
}
inline Dual operator+(const Dual& a, const Dual& b) {
  Dual r = make(a.v + b.v);
  for (int k = 0; k < kPartials; ++k) r.d[k] = a.d[k] + b.d[k];
  return r;
}
inline Dual operator-(const Dual& a, const Dual& b) {
  Dual r = make(a.v - b.v);
  for (int k = 0; k < kPartials; ++k) r.d[k] = a.d[k] - b.d[k];
  return r;
}
inline Dual operator-(const Dual& a) {
  Dual r = make(-a.v);
  for (int k = 0; k < kPartials; ++k) r.d[k] = -a.d[k];
  return r;
}
inline Dual operator*(const Dual& a, const Dual& b) {
  Dual r = make(a.v * b.v);
  for (int k = 0; k < kPartials; ++k) r.d[k] = a.d[k] * b.v + b.d[k] * a.v;
  return r;
}
inline Dual operator/(const Dual& a, const Dual& b) {
  const F inv = 1.0f / b.v;
  Dual r = make(a.v / b.v);  // the value as the forward pass divides it
  for (int k = 0; k < kPartials; ++k) r.d[k] = (a.d[k] - r.v * b.d[k]) * inv;
  return r;
}
inline Dual operator*(const Dual& a, F b) {
  Dual r = make(a.v * b);
  for (int k = 0; k < kPartials; ++k) r.d[k] = a.d[k] * b;
  return r;
}
inline Dual operator*(const Dual& a, float b) { return a * simd::splat(b); }
inline Dual operator*(float a, const Dual& b) { return b * simd::splat(a); }
inline Dual operator+(const Dual& a, float b) {
  Dual r = a;
  r.v = a.v + b;
  return r;
}
inline Dual operator-(const Dual& a, float b) { return a + -b; }
inline Dual operator-(float a, const Dual& b) { return -b + a; }
inline Dual operator/(float a, const Dual& b) { return Dual(a) / b; }
inline I operator<(const Dual& a, float b) { return a.v < b; }
inline I operator>(const Dual& a, float b) { return a.v > b; }
inline I operator>=(const Dual& a, float b) { return a.v >= b; }
inline Dual pick(I condition, const Dual& a, const Dual& b) {
  Dual r = make(simd::select(condition, a.v, b.v));
  for (int k = 0; k < kPartials; ++k) r.d[k] = simd::select(condition, a.d[k], b.d[k]);
  return r;
}

}  // namespace
}  // namespace drape::splat::DRAPE_KERNEL_NS

namespace drape::splat {
namespace {

template <>
DRAPE_KERNEL_NS::Dual root(const DRAPE_KERNEL_NS::Dual& a) {
  DRAPE_KERNEL_NS::Dual r = DRAPE_KERNEL_NS::make(DRAPE_KERNEL_NS::simd::sqrt(a.v));
  const DRAPE_KERNEL_NS::simd::F half_inv = 0.5f / r.v;
  for (int k = 0; k < DRAPE_KERNEL_NS::kPartials; ++k) r.d[k] = a.d[k] * half_inv;
  return r;
}

}  // namespace
}  // namespace drape::splat

namespace drape::splat::DRAPE_KERNEL_NS {
namespace {

using simd::kLanes;

constexpr int kMaxCoefficients = 16;

// Lane k's Gaussian is Gaussian i[k]: the values of `count` consecutive floats each, transposed.
inline void gather(const float* values, int count, const std::size_t* i, F* out) {
  alignas(64) float lanes[kLanes];
  for (int c = 0; c < count; ++c) {
    for (int k = 0; k < kLanes; ++k) lanes[k] = values[std::size_t(count) * i[k] + c];
    out[c] = simd::load(lanes);
  }
}

inline I finite(F v) { return (v - v) == 0.0f; }  // NaN and infinities give NaN

// The smallest integer at least v, for v in [0, 2^23] (NaN gives garbage: its lane is culled).
inline I ceil_int(F v) {
  const I t = __builtin_convertvector(v, I);
  return t - (__builtin_convertvector(t, F) < v);  // the comparison's true is -1
}

long project_range(const ProjectArgs& a, std::size_t begin, std::size_t end) {
  const CameraConstants& cam = *a.camera;
  const int coefficients = (a.sh_degree + 1) * (a.sh_degree + 1);
  // Bounded by the image's diagonal: a camera inside a Gaussian covers the image, no more.
  const float limit = simd::sqrt(simd::splat(float(cam.width) * float(cam.width) + float(cam.height) * float(cam.height)))[0];
  long visible_count = 0;
  for (std::size_t base = begin; base < end; base += kLanes) {
    std::size_t i[kLanes];
    for (int k = 0; k < kLanes; ++k) i[k] = base + k < end ? base + k : end - 1;  // the tail repeats the last
    F mean[3], quat[4], scale[3], opacity, sh[3 * kMaxCoefficients];
    gather(a.means, 3, i, mean);
    gather(a.rotations, 4, i, quat);
    gather(a.scales, 3, i, scale);
    gather(a.opacities, 1, i, &opacity);
    gather(a.sh, 3 * coefficients, i, sh);
    // The checks: finite values, positive scales, a nonzero quaternion, opacity in [0, 1].
    I ok = (opacity >= 0.0f) & (opacity <= 1.0f);
    for (int c = 0; c < 3; ++c) ok &= finite(mean[c]) & finite(scale[c]) & (scale[c] > 0.0f);
    F q2{}, sh_sum{};
    for (const F& q : quat) q2 += q * q, ok &= finite(q);
    // Half check_gaussian's bound: the two sum q2 with and without fused multiply-adds, and a
    // chunk the kernel refuses must hold one that check_gaussian names.
    ok &= q2 > 0.5e-12f;
    for (int c = 0; c < 3 * coefficients; ++c) sh_sum += sh[c] * 0.0f;  // NaN where one is not finite
    ok &= sh_sum == 0.0f;
    if (simd::mask_bits(ok) != (1u << kLanes) - 1) return -1;
    const ProjectedOne<F> p = project_one(mean, quat, scale, opacity, sh, a.sh_degree, cam, a.dilation, a.antialiased);
    // The box around the ellipse opacity * exp(-d^T conic d / 2) >= 1/255: half-widths
    // sqrt(2 ln(255 opacity) cov_xx), sqrt(2 ln(255 opacity) cov_yy).
    const F c2 = 2.0f * simd::log(simd::max(p.opacity / kMinAlpha, simd::splat(1.0f)));
    const I ex = ceil_int(simd::min(simd::sqrt(c2 * p.cov_a), simd::splat(limit)));
    const I ey = ceil_int(simd::min(simd::sqrt(c2 * p.cov_c), simd::splat(limit)));
    const F exf = __builtin_convertvector(ex, F), eyf = __builtin_convertvector(ey, F);
    const I visible = p.in_front & (p.opacity >= kMinAlpha) & (ex > 0) & (ey > 0) & (p.x + exf >= 0.0f) &
                      (p.x - exf <= float(cam.width)) & (p.y + eyf >= 0.0f) & (p.y - eyf <= float(cam.height));
    const auto kept = [&](F v) { return F(I(v) & visible); };  // culled lanes hold 0
    alignas(64) float x[kLanes], y[kLanes], depth[kLanes], ca[kLanes], cb[kLanes], cc[kLanes], o[kLanes];
    alignas(64) float rgb[3][kLanes];
    alignas(64) std::int32_t exs[kLanes], eys[kLanes];
    simd::store(x, kept(p.x)), simd::store(y, kept(p.y)), simd::store(depth, kept(p.depth));
    simd::store(ca, kept(p.conic_a)), simd::store(cb, kept(p.conic_b)), simd::store(cc, kept(p.conic_c));
    simd::store(o, kept(p.opacity));
    for (int c = 0; c < 3; ++c) simd::store(rgb[c], kept(p.rgb[c]));
    simd::store_i32(exs, ex & visible), simd::store_i32(eys, ey & visible);
    const int lanes = end - base < std::size_t(kLanes) ? int(end - base) : kLanes;
    for (int k = 0; k < lanes; ++k) {
      const std::size_t at = base + k;
      a.x[at] = x[k], a.y[at] = y[k], a.depth[at] = depth[k];
      a.conic_a[at] = ca[k], a.conic_b[at] = cb[k], a.conic_c[at] = cc[k], a.opacity[at] = o[k];
      for (int c = 0; c < 3; ++c) a.rgb[3 * at + c] = rgb[c][k];
      a.extent_x[at] = exs[k], a.extent_y[at] = eys[k];
      visible_count += exs[k] > 0;
    }
  }
  return visible_count;
}

void project_backward_range(const ProjectBackwardArgs& a, std::size_t begin, std::size_t end) {
  const CameraConstants& cam = *a.camera;
  const int coefficients = (a.sh_degree + 1) * (a.sh_degree + 1);
  for (std::size_t base = begin; base < end; base += kLanes) {
    std::size_t i[kLanes];
    for (int k = 0; k < kLanes; ++k) i[k] = base + k < end ? base + k : end - 1;
    F mean_v[3], quat_v[4], scale_v[3], opacity_v, sh[3 * kMaxCoefficients], g[kProjectedGrads];
    gather(a.means, 3, i, mean_v);
    gather(a.rotations, 4, i, quat_v);
    gather(a.scales, 3, i, scale_v);
    gather(a.opacities, 1, i, &opacity_v);
    gather(a.sh, 3 * coefficients, i, sh);
    gather(a.projected_grads, kProjectedGrads, i, g);
    Dual mean[3], quat[4], scale[3];
    for (int k = 0; k < 3; ++k) mean[k] = Dual(mean_v[k], k), scale[k] = Dual(scale_v[k], 7 + k);
    for (int k = 0; k < 4; ++k) quat[k] = Dual(quat_v[k], 3 + k);
    const Dual opacity(opacity_v, 10);
    const ProjectedOne<Dual> p = project_one(mean, quat, scale, opacity, sh, a.sh_degree, cam, a.dilation,
                                             a.antialiased);
    // blend_kernel.hpp's order: x, y, conic a, b, c, opacity, r, g, b, depth.
    F total[kPartials];
    F colour[3];  // dL/d rgb where the channel is not clamped
    for (int c = 0; c < 3; ++c) colour[c] = F(I(g[6 + c]) & ~p.clamped[c]);
    for (int k = 0; k < kPartials; ++k)
      total[k] = g[0] * p.x.d[k] + g[1] * p.y.d[k] + g[2] * p.conic_a.d[k] + g[3] * p.conic_b.d[k] +
                 g[4] * p.conic_c.d[k] + g[5] * p.opacity.d[k] + g[9] * p.depth.d[k] + colour[0] * p.rgb[0].d[k] +
                 colour[1] * p.rgb[1].d[k] + colour[2] * p.rgb[2].d[k];
    // The colour is linear in the coefficients: d rgb_c / d sh_kc = basis_k (unless clamped).
    F dir[3], basis[kMaxCoefficients];
    for (int k = 0; k < 3; ++k) dir[k] = mean_v[k] - cam.centre[k];
    const F norm = simd::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (F& e : dir) e = e / norm;
    sh_basis(a.sh_degree, dir, basis);
    alignas(64) float lanes[kPartials][kLanes], sh_lanes[3 * kMaxCoefficients][kLanes];
    for (int k = 0; k < kPartials; ++k) simd::store(lanes[k], total[k]);
    for (int k = 0; k < coefficients; ++k)
      for (int c = 0; c < 3; ++c) simd::store(sh_lanes[3 * k + c], colour[c] * basis[k]);
    const int count = end - base < std::size_t(kLanes) ? int(end - base) : kLanes;
    for (int lane = 0; lane < count; ++lane) {
      const std::size_t at = base + lane;
      const bool culled = a.extent_x[at] == 0;  // it reached no pixel
      for (int k = 0; k < 3; ++k) a.d_means[3 * at + k] = culled ? 0.0f : lanes[k][lane];
      for (int k = 0; k < 4; ++k) a.d_rotations[4 * at + k] = culled ? 0.0f : lanes[3 + k][lane];
      for (int k = 0; k < 3; ++k) a.d_scales[3 * at + k] = culled ? 0.0f : lanes[7 + k][lane];
      a.d_opacities[at] = culled ? 0.0f : lanes[10][lane];
      for (int k = 0; k < 3 * coefficients; ++k)
        a.d_sh[std::size_t(3 * coefficients) * at + k] = culled ? 0.0f : sh_lanes[k][lane];
    }
  }
}

}  // namespace

extern const ProjectKernels project = {project_range, project_backward_range};

}  // namespace drape::splat::DRAPE_KERNEL_NS
