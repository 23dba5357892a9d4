// Built once per instruction set, DRAPE_KERNEL_NS naming it (core/CMakeLists.txt gives each build
// its flags). Each loop runs on the build's vectors (simd.hpp) and finishes the channels left
// over one float at a time with the same arithmetic.
#include "nn_kernels.hpp"

#include "../common/simd.hpp"
#include "../dynamics/dense_activations.hpp"

namespace drape::nn::DRAPE_KERNEL_NS {
namespace {

namespace simd = drape::DRAPE_KERNEL_NS::simd;
using simd::F;
using simd::kLanes;

// Vector and scalar lanes of one loop body.
inline F load(const float* p, F) { return simd::load(p); }
inline float load(const float* p, float) { return *p; }
inline void store(float* p, F v) { simd::store(p, v); }
inline void store(float* p, float v) { *p = v; }

template <class T>
void input_tile(const float* const* d, float* const* dst, long c) {
  T e[4][4];
  for (int b = 0; b < 4; ++b) {
    const T d0 = load(d[b] + c, T{}), d1 = load(d[4 + b] + c, T{}), d2 = load(d[8 + b] + c, T{}),
            d3 = load(d[12 + b] + c, T{});
    e[0][b] = d0 - d2, e[1][b] = d1 + d2, e[2][b] = d2 - d1, e[3][b] = d1 - d3;
  }
  for (int a = 0; a < 4; ++a) {
    store(dst[4 * a + 0] + c, e[a][0] - e[a][2]);
    store(dst[4 * a + 1] + c, e[a][1] + e[a][2]);
    store(dst[4 * a + 2] + c, e[a][2] - e[a][1]);
    store(dst[4 * a + 3] + c, e[a][1] - e[a][3]);
  }
}

void input_transform(const float* const* d, float* const* dst, long n) {
  long c = 0;
  for (; c + kLanes <= n; c += kLanes) input_tile<F>(d, dst, c);
  for (; c < n; ++c) input_tile<float>(d, dst, c);
}

template <class T>
void output_tile(const float* const* s, float* const* dst, const float* bias, long o) {
  T u[2][4];
  for (int b = 0; b < 4; ++b) {
    const T s0 = load(s[b] + o, T{}), s1 = load(s[4 + b] + o, T{}), s2 = load(s[8 + b] + o, T{}),
            s3 = load(s[12 + b] + o, T{});
    u[0][b] = s0 + s1 + s2;
    u[1][b] = s1 - s2 - s3;
  }
  const T bl = load(bias + o, T{});
  for (int a = 0; a < 2; ++a) {
    if (dst[2 * a]) store(dst[2 * a] + o, u[a][0] + u[a][1] + u[a][2] + bl);
    if (dst[2 * a + 1]) store(dst[2 * a + 1] + o, u[a][1] - u[a][2] - u[a][3] + bl);
  }
}

void output_transform(const float* const* s, float* const* dst, const float* bias, long n) {
  long o = 0;
  for (; o + kLanes <= n; o += kLanes) output_tile<F>(s, dst, bias, o);
  for (; o < n; ++o) output_tile<float>(s, dst, bias, o);
}

// The tail of a loop through the vector code: its last values copied into a padded vector.
template <class Op>
void tail(float* x, long n, Op op) {
  float pad[kLanes] = {};
  for (long i = 0; i < n; ++i) pad[i] = x[i];
  simd::store(pad, op(simd::load(pad)));
  for (long i = 0; i < n; ++i) x[i] = pad[i];
}

void gelu(float* x, long n) {
  const auto op = [](F v) { return drape::DRAPE_KERNEL_NS::activation::gelu(v); };
  long i = 0;
  for (; i + kLanes <= n; i += kLanes) simd::store(x + i, op(simd::load(x + i)));
  if (i < n) tail(x + i, n - i, op);
}

void softmax(float* x, long n, float scale) {
  F top_v = simd::splat(x[0]);
  long i = 0;
  for (; i + kLanes <= n; i += kLanes) top_v = simd::max(top_v, simd::load(x + i));
  float top = x[0];
  for (int l = 0; l < kLanes; ++l) top = top_v[l] > top ? top_v[l] : top;
  for (; i < n; ++i) top = x[i] > top ? x[i] : top;
  const auto op = [&](F v) { return simd::exp((v - top) * scale); };
  F sum_v = F{};
  i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    const F e = op(simd::load(x + i));
    simd::store(x + i, e);
    sum_v += e;
  }
  if (i < n) tail(x + i, n - i, op);
  float sum = 0;
  for (int l = 0; l < kLanes; ++l) sum += sum_v[l];
  for (; i < n; ++i) sum += x[i];
  const float inv = 1.0f / sum;
  i = 0;
  for (; i + kLanes <= n; i += kLanes) simd::store(x + i, simd::load(x + i) * inv);
  for (; i < n; ++i) x[i] *= inv;
}

template <class T>
void blend_lane(const float* a, const float* b, const float* c, const float* d, const float* w, float* y, long i) {
  store(y + i, load(a + i, T{}) * w[0] + load(b + i, T{}) * w[1] + load(c + i, T{}) * w[2] + load(d + i, T{}) * w[3]);
}

void blend4(const float* a, const float* b, const float* c, const float* d, const float* w, float* y, long n) {
  long i = 0;
  for (; i + kLanes <= n; i += kLanes) blend_lane<F>(a, b, c, d, w, y, i);
  for (; i < n; ++i) blend_lane<float>(a, b, c, d, w, y, i);
}

}  // namespace

extern const Kernels kernels{&input_transform, &output_transform, &gelu, &softmax, &blend4};

}  // namespace drape::nn::DRAPE_KERNEL_NS
