#pragma once
// The projection of one Gaussian, written once for any scalar type: a vector of floats for the
// forward pass (project_kernel.cpp, built once per instruction set, one Gaussian per lane) and
// forward-mode dual numbers (Eigen's AutoDiffScalar) for its gradients in the backward pass, so
// the two cannot disagree. Nothing here includes Eigen, and everything has internal linkage
// (the kernels instantiate it on their own vector types).
#include <cmath>

#include "sh.hpp"

namespace drape::splat {

// The camera as plain numbers (camera_constants in project.cpp).
struct CameraConstants {
  float W[3][3];    // world -> camera rotation
  float T[3];       // translation
  float centre[3];  // camera centre in the world
  float fx, fy, cx, cy, near;
  float lim_x0, lim_x1, lim_y0, lim_y1;  // clamp of x/z, y/z for the Jacobian (3DGS: 30 % past the image)
  int width, height;
};

namespace {

// Bool is what S's comparisons give: bool, or a vector's lane mask.
template <class S>
struct ProjectedOne {
  using Bool = decltype(S{} > 0.0f);
  Bool in_front{};  // false: behind the near plane or degenerate; the rest is then meaningless
  S x, y, depth, conic_a, conic_b, conic_c, opacity, cov_a, cov_b, cov_c;
  S rgb[3];
  Bool clamped[3];  // colour channel held at 0 (no gradient)
};

template <class B, class S>
S pick(const B& condition, const S& a, const S& b) {
  return condition ? a : b;
}

// sqrt for S: std::sqrt, Eigen's for dual numbers (found by ADL), or the kernel's own, which it
// declares before it includes this header.
template <class S>
S root(const S& v) {
  using std::sqrt;
  return sqrt(v);
}

// sh holds each coefficient's three channels, as floats (or as vectors of them, one per lane).
template <class S, class C>
ProjectedOne<S> project_one(const S* mean, const S* quat, const S* scale, const S& opacity, const C* sh, int degree,
                            const CameraConstants& cam, float dilation, bool antialiased) {
  ProjectedOne<S> out;
  S t[3];
  for (int r = 0; r < 3; ++r) t[r] = cam.W[r][0] * mean[0] + cam.W[r][1] * mean[1] + cam.W[r][2] * mean[2] + cam.T[r];
  // Rotation from the normalized quaternion (w, x, y, z), times the scales: M = R diag(s).
  const S n = root<S>(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  const S w = quat[0] / n, x = quat[1] / n, y = quat[2] / n, z = quat[3] / n;
  const S R[3][3] = {{1.0f - 2.0f * (y * y + z * z), 2.0f * (x * y - w * z), 2.0f * (x * z + w * y)},
                     {2.0f * (x * y + w * z), 1.0f - 2.0f * (x * x + z * z), 2.0f * (y * z - w * x)},
                     {2.0f * (x * z - w * y), 2.0f * (y * z + w * x), 1.0f - 2.0f * (x * x + y * y)}};
  // Camera-space axes: A = W R diag(s).
  S A[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      A[r][c] = (cam.W[r][0] * R[0][c] + cam.W[r][1] * R[1][c] + cam.W[r][2] * R[2][c]) * scale[c];
  const S iz = 1.0f / t[2];
  const S rx = t[0] * iz, ry = t[1] * iz;
  const S lim_x0 = constant<S>(cam.lim_x0), lim_x1 = constant<S>(cam.lim_x1);
  const S lim_y0 = constant<S>(cam.lim_y0), lim_y1 = constant<S>(cam.lim_y1);
  const S u = pick(rx < cam.lim_x0, lim_x0, pick(rx > cam.lim_x1, lim_x1, rx));
  const S v = pick(ry < cam.lim_y0, lim_y0, pick(ry > cam.lim_y1, lim_y1, ry));
  // J = [[fx/z, 0, -fx u/z], [0, fy/z, -fy v/z]] with u, v the clamped x/z, y/z.
  S JA[2][3];
  for (int c = 0; c < 3; ++c) {
    JA[0][c] = cam.fx * iz * (A[0][c] - u * A[2][c]);
    JA[1][c] = cam.fy * iz * (A[1][c] - v * A[2][c]);
  }
  S a = JA[0][0] * JA[0][0] + JA[0][1] * JA[0][1] + JA[0][2] * JA[0][2];
  S b = JA[0][0] * JA[1][0] + JA[0][1] * JA[1][1] + JA[0][2] * JA[1][2];
  S c = JA[1][0] * JA[1][0] + JA[1][1] * JA[1][1] + JA[1][2] * JA[1][2];
  const S det_raw = a * c - b * b;
  a = a + dilation;
  c = c + dilation;
  const S det = a * c - b * b;
  // Every lane is computed; those behind the near plane or degenerate (a determinant that is
  // not positive, or that overflows: its conic would be 0, its row spans NaN) are marked.
  out.in_front = (t[2] >= cam.near) & (det > 0.0f) & (det < __builtin_inff());
  out.cov_a = a;
  out.cov_b = b;
  out.cov_c = c;
  out.opacity = opacity;
  const S zero = constant<S>(0.0f);
  if (antialiased) out.opacity = opacity * root<S>(pick(det_raw > 0.0f, det_raw, zero) / det);
  out.x = cam.fx * rx + cam.cx;
  out.y = cam.fy * ry + cam.cy;
  out.depth = t[2];
  out.conic_a = c / det;
  out.conic_b = -b / det;
  out.conic_c = a / det;
  // Colour from the direction camera centre -> mean.
  S d[3];
  for (int k = 0; k < 3; ++k) d[k] = mean[k] - cam.centre[k];
  const S dn = root<S>(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  for (auto& e : d) e = e / dn;
  S basis[16];
  sh_basis(degree, d, basis);
  for (int ch = 0; ch < 3; ++ch) {
    S sum = constant<S>(0.5f);
    for (int k = 0; k < (degree + 1) * (degree + 1); ++k) sum = sum + basis[k] * sh[3 * k + ch];
    out.clamped[ch] = !(sum > 0.0f);
    out.rgb[ch] = pick(out.clamped[ch], zero, sum);
  }
  return out;
}

}  // namespace
}  // namespace drape::splat
