#pragma once
// The projection of one Gaussian, written once for any scalar type: float for the forward
// pass, forward-mode dual numbers (Eigen's AutoDiffScalar) for its gradients in the backward
// pass, so the two cannot disagree.
#include <Eigen/Core>
#include <cmath>

#include "drape/render/splat.hpp"
#include "sh.hpp"

namespace drape::splat {

struct CameraConstants {
  Eigen::Matrix3f W;  // world -> camera rotation
  Eigen::Vector3f T;  // translation
  Eigen::Vector3f centre;  // camera centre in the world
  float fx, fy, cx, cy, near;
  float lim_x0, lim_x1, lim_y0, lim_y1;  // clamp of x/z, y/z for the Jacobian (3DGS: 30 % past the image)
  int width, height;
  explicit CameraConstants(const PinholeCamera& c);
};

template <class S>
struct ProjectedOne {
  bool in_front = false;  // false: behind the near plane or degenerate; the rest is unset
  S x, y, depth, conic_a, conic_b, conic_c, opacity, cov_a, cov_b, cov_c;
  S rgb[3];
  bool clamped[3];  // colour channel held at 0 (no gradient)
};

template <class S>
S pick(bool condition, const S& a, const S& b) {
  return condition ? a : b;
}

template <class S>
ProjectedOne<S> project_one(const S* mean, const S* quat, const S* scale, const S& opacity, const float* sh, int degree,
                            const CameraConstants& cam, float dilation, bool antialiased) {
  using std::sqrt;
  ProjectedOne<S> out;
  S t[3];
  for (int r = 0; r < 3; ++r) t[r] = cam.W(r, 0) * mean[0] + cam.W(r, 1) * mean[1] + cam.W(r, 2) * mean[2] + cam.T[r];
  if (!(t[2] >= S(cam.near))) return out;
  // Rotation from the normalized quaternion (w, x, y, z), times the scales: M = R diag(s).
  const S n = sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  const S w = quat[0] / n, x = quat[1] / n, y = quat[2] / n, z = quat[3] / n;
  const S R[3][3] = {{1.0f - 2.0f * (y * y + z * z), 2.0f * (x * y - w * z), 2.0f * (x * z + w * y)},
                     {2.0f * (x * y + w * z), 1.0f - 2.0f * (x * x + z * z), 2.0f * (y * z - w * x)},
                     {2.0f * (x * z - w * y), 2.0f * (y * z + w * x), 1.0f - 2.0f * (x * x + y * y)}};
  // Camera-space axes: A = W R diag(s).
  S A[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      A[r][c] = (cam.W(r, 0) * R[0][c] + cam.W(r, 1) * R[1][c] + cam.W(r, 2) * R[2][c]) * scale[c];
  const S iz = S(1.0f) / t[2];
  const S rx = t[0] * iz, ry = t[1] * iz;
  const S u = pick(rx < S(cam.lim_x0), S(cam.lim_x0), pick(rx > S(cam.lim_x1), S(cam.lim_x1), rx));
  const S v = pick(ry < S(cam.lim_y0), S(cam.lim_y0), pick(ry > S(cam.lim_y1), S(cam.lim_y1), ry));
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
  a += dilation;
  c += dilation;
  const S det = a * c - b * b;
  if (!(det > S(0.0f))) return out;
  out.in_front = true;
  out.cov_a = a;
  out.cov_b = b;
  out.cov_c = c;
  out.opacity = opacity;
  if (antialiased) out.opacity = opacity * sqrt(pick(det_raw > S(0.0f), det_raw, S(0.0f)) / det);
  out.x = cam.fx * rx + cam.cx;
  out.y = cam.fy * ry + cam.cy;
  out.depth = t[2];
  out.conic_a = c / det;
  out.conic_b = -b / det;
  out.conic_c = a / det;
  // Colour from the direction camera centre -> mean.
  S d[3];
  for (int k = 0; k < 3; ++k) d[k] = mean[k] - S(cam.centre[k]);
  const S dn = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  for (auto& e : d) e = e / dn;
  S basis[16];
  sh_basis(degree, d, basis);
  for (int ch = 0; ch < 3; ++ch) {
    S sum = S(0.5f);
    for (int k = 0; k < (degree + 1) * (degree + 1); ++k) sum += basis[k] * sh[3 * k + ch];
    out.clamped[ch] = !(sum > S(0.0f));
    out.rgb[ch] = pick(out.clamped[ch], S(0.0f), sum);
  }
  return out;
}

}  // namespace drape::splat
