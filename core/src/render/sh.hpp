#pragma once
// Real spherical harmonics up to degree 3 in 3DGS's basis, order and signs.
// Internal linkage on purpose (an unnamed namespace): the per-instruction-set projection
// kernels instantiate these on their own vector types, and no copy may stand in for another.
namespace drape::splat {
namespace {

// c as an S: a dual number is made from it; a float, or a kernel's vector of floats (which no
// float converts to), is c - 0.
template <class S>
S constant(float c) {
  if constexpr (__is_class(S))
    return S(c);
  else
    return c - S{};
}

// The basis at unit direction d: `out` gets (degree + 1)^2 values (any scalar type).
template <class S>
void sh_basis(int degree, const S* d, S* out) {
  const S &x = d[0], &y = d[1], &z = d[2];
  out[0] = constant<S>(0.28209479177387814f);
  if (degree < 1) return;
  constexpr float c1 = 0.4886025119029199f;
  out[1] = -c1 * y;
  out[2] = c1 * z;
  out[3] = -c1 * x;
  if (degree < 2) return;
  const S xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
  out[4] = 1.0925484305920792f * xy;
  out[5] = -1.0925484305920792f * yz;
  out[6] = 0.31539156525252005f * (2.0f * zz - xx - yy);
  out[7] = -1.0925484305920792f * xz;
  out[8] = 0.5462742152960396f * (xx - yy);
  if (degree < 3) return;
  out[9] = -0.5900435899266435f * y * (3.0f * xx - yy);
  out[10] = 2.890611442640554f * xy * z;
  out[11] = -0.4570457994644658f * y * (4.0f * zz - xx - yy);
  out[12] = 0.3731763325901154f * z * (2.0f * zz - 3.0f * xx - 3.0f * yy);
  out[13] = -0.4570457994644658f * x * (4.0f * zz - xx - yy);
  out[14] = 1.445305721320277f * z * (xx - yy);
  out[15] = -0.5900435899266435f * x * (xx - 3.0f * yy);
}

}  // namespace
}  // namespace drape::splat
