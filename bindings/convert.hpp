#pragma once
// numpy <-> core conversions shared by the binding files. Inputs are copied (with the GIL held)
// so compute can release it, or read in place where the call's arguments keep the arrays alive
// and nothing else writes them (the renderer's Gaussians and image gradients); outputs are fresh
// C-contiguous arrays.
#include <Eigen/Core>
#include <memory>
#include <type_traits>
#include <vector>

#include "bindings.hpp"
#include "drape/dynamics/model.hpp"
#include "drape/error.hpp"
#include "drape/math/so3.hpp"
#include "drape/render/splat.hpp"

namespace drape {

using FloatArray = pybind11::array_t<float, pybind11::array::c_style | pybind11::array::forcecast>;
using DoubleArray = pybind11::array_t<double, pybind11::array::c_style | pybind11::array::forcecast>;
using IntArray = pybind11::array_t<int, pybind11::array::c_style | pybind11::array::forcecast>;

inline void check_shape(const pybind11::array& a, const std::vector<long>& shape, const std::string& name) {
  bool ok = a.ndim() == pybind11::ssize_t(shape.size());
  for (std::size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] < 0 || a.shape(i) == shape[i];
  if (!ok) {
    std::string want;
    for (std::size_t i = 0; i < shape.size(); ++i) {
      if (i) want.append(", ");
      want.append(shape[i] < 0 ? std::string("n") : std::to_string(shape[i]));
    }
    throw Error(name + " must have shape (" + want + (shape.size() == 1 ? ",)" : ")"));
  }
}

inline std::vector<int> to_ints(const IntArray& a, long n, const std::string& name) {
  check_shape(a, {n}, name);
  return std::vector<int>(a.data(), a.data() + n);
}

inline std::vector<Vec3> to_vec3s(const DoubleArray& a, const std::vector<long>& shape, const std::string& name) {
  check_shape(a, shape, name);
  std::vector<Vec3> out(std::size_t(a.size() / 3));
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = Vec3(a.data()[3 * i], a.data()[3 * i + 1], a.data()[3 * i + 2]);
  return out;
}

// (..., 4) arrays of w, x, y, z.
inline std::vector<Quat> to_quats(const DoubleArray& a) {
  if (a.ndim() < 1 || a.shape(a.ndim() - 1) != 4) throw Error("quaternions must be (..., 4) arrays of w, x, y, z");
  std::vector<Quat> out(std::size_t(a.size() / 4));
  const double* p = a.data();
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = Quat(p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]);
  return out;
}

inline pybind11::array_t<int> from_ints(const std::vector<int>& v) {
  pybind11::array_t<int> out(pybind11::ssize_t(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

inline pybind11::array_t<double> from_vec3s(const std::vector<Vec3>& v, const std::vector<pybind11::ssize_t>& shape) {
  pybind11::array_t<double> out(shape);
  double* p = out.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int c = 0; c < 3; ++c) p[3 * i + c] = v[i][c];
  return out;
}

inline pybind11::array_t<double> from_quats(const std::vector<Quat>& v, long frames, long joints) {
  pybind11::array_t<double> out({pybind11::ssize_t(frames), pybind11::ssize_t(joints), pybind11::ssize_t(4)});
  double* p = out.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) {
    p[4 * i] = v[i].w();
    p[4 * i + 1] = v[i].x();
    p[4 * i + 2] = v[i].y();
    p[4 * i + 3] = v[i].z();
  }
  return out;
}

inline MatrixRM to_matrix(const FloatArray& a, const std::string& name) {
  if (a.ndim() != 2) throw Error(name + " must be a 2-D array");
  return Eigen::Map<const MatrixRM>(a.data(), a.shape(0), a.shape(1));
}

inline Eigen::VectorXf to_vector(const FloatArray& a, long n, const std::string& name) {
  check_shape(a, {n}, name);
  return Eigen::Map<const Eigen::VectorXf>(a.data(), a.shape(0));
}

inline pybind11::array_t<float> from_matrix(const MatrixRM& m, const std::vector<pybind11::ssize_t>& shape) {
  pybind11::array_t<float> out(shape);
  std::copy(m.data(), m.data() + m.size(), out.mutable_data());
  return out;
}

// An array over a container's floats, which it takes over instead of a copy (a rollout or a
// full-resolution render is tens of MB; a pooled vector's block goes back to the pool when numpy
// frees the array).
template <class Container>
  requires(!std::is_lvalue_reference_v<Container>)
pybind11::array_t<float> owning_array(Container&& c, const std::vector<pybind11::ssize_t>& shape) {
  auto owned = std::make_unique<Container>(std::move(c));
  const float* data = owned->data();
  const pybind11::capsule owner(owned.get(), [](void* p) { delete static_cast<Container*>(p); });
  owned.release();  // the capsule deletes it now
  return pybind11::array_t<float>(shape, data, owner);
}

inline pybind11::array_t<float> from_matrix(MatrixRM&& m, const std::vector<pybind11::ssize_t>& shape) {
  return owning_array(std::move(m), shape);
}

// A pinhole camera (drape/render/splat.hpp) from K (3 x 3, no skew) and a 4 x 4 world_to_camera.
inline PinholeCamera camera_of(const DoubleArray& K, const DoubleArray& world_to_camera, int width, int height, double near) {
  check_shape(K, {3, 3}, "K");
  check_shape(world_to_camera, {4, 4}, "world_to_camera");
  const double* k = K.data();
  if (k[1] != 0 || k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1)
    throw Error("K must be a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)");
  PinholeCamera c;
  c.fx = k[0];
  c.cx = k[2];
  c.fy = k[4];
  c.cy = k[5];
  c.world_to_camera = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(world_to_camera.data());
  c.width = width;
  c.height = height;
  c.near = near;
  return c;
}

// An image's channel: height x width, or height x width x channels.
template <class Allocator>
pybind11::array_t<float> image_array(std::vector<float, Allocator>&& v, int height, int width, int channels) {
  std::vector<pybind11::ssize_t> shape{height, width};
  if (channels > 1) shape.push_back(channels);
  return owning_array(std::move(v), shape);
}

}  // namespace drape
