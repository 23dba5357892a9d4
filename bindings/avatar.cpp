// Avatar: UV-anchored Gaussians, posing them, the encoder's pose input; numpy in and out.
#include <cmath>
#include <span>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/avatar/pose_input.hpp"
#include "drape/avatar/skinning.hpp"
#include "drape/avatar/uv_anchors.hpp"
#include "drape/render/sh_rotation.hpp"

namespace py = pybind11;

namespace drape {
namespace {

template <class T>
py::array_t<T> array_of(const std::vector<T>& v, const std::vector<py::ssize_t>& shape) {
  py::array_t<T> out(shape);
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

py::tuple skin(const Rig& rig, const DoubleArray& rotations, const DoubleArray& positions, const IntArray& joints,
               const FloatArray& weights, const FloatArray& means, const FloatArray& gaussian_rotations) {
  const long J = rig.joint_count();
  check_shape(rotations, {J, 4}, "rotations");
  check_shape(positions, {J, 3}, "positions");
  check_shape(means, {-1, 3}, "means");
  const long n = long(means.shape(0));
  check_shape(gaussian_rotations, {n, 4}, "gaussian_rotations");
  check_shape(joints, {n, 4}, "joints");
  check_shape(weights, {n, 4}, "weights");
  const std::vector<Quat> q = to_quats(rotations);
  const std::vector<Vec3> p = to_vec3s(positions, {J, 3}, "positions");
  std::vector<JointPose> pose(q.size());
  for (std::size_t j = 0; j < pose.size(); ++j) pose[j] = {q[j], p[j]};
  py::array_t<float> out_means({py::ssize_t(n), py::ssize_t(3)}), out_rotations({py::ssize_t(n), py::ssize_t(4)});
  std::copy(means.data(), means.data() + means.size(), out_means.mutable_data());
  std::copy(gaussian_rotations.data(), gaussian_rotations.data() + gaussian_rotations.size(),
            out_rotations.mutable_data());
  // Views of numpy's memory, alive for the call, read with the GIL released (as render.cpp).
  const std::span<const int> jv(joints.data(), std::size_t(joints.size()));
  const std::span<const float> wv(weights.data(), std::size_t(weights.size()));
  const std::span<float> mv(out_means.mutable_data(), std::size_t(out_means.size()));
  const std::span<float> rv(out_rotations.mutable_data(), std::size_t(out_rotations.size()));
  {
    py::gil_scoped_release release;
    skin_gaussians(rig, pose, jv, wv, mv, rv);
  }
  return py::make_tuple(out_means, out_rotations);
}

}  // namespace

void bind_avatar(py::module_& m) {
  py::class_<UvAnchors>(m, "UvAnchors", "Gaussians anchored at the covered texels of an S x S UV map of a mesh.")
      .def_readonly("size", &UvAnchors::size, "S: the UV maps are S x S texels")
      .def_property_readonly("texels", [](const UvAnchors& a) { return array_of(a.texels, {py::ssize_t(a.count())}); },
                             "(n,) covered texels k = i * S + j (row i from the top), increasing")
      .def_property_readonly("points", [](const UvAnchors& a) { return array_of(a.points, {py::ssize_t(a.count()), 3}); },
                             "(n, 3) rest-pose surface points, rig space")
      .def_property_readonly("frames", [](const UvAnchors& a) { return array_of(a.frames, {py::ssize_t(a.count()), 3, 3}); },
                             "(n, 3, 3) tangent frames whose columns are t, b, n (orthonormal, det +1)")
      .def_property_readonly("joints", [](const UvAnchors& a) { return array_of(a.joints, {py::ssize_t(a.count()), 4}); },
                             "(n, 4) joint indices; unused slots hold joint 0 with weight 0")
      .def_property_readonly("weights", [](const UvAnchors& a) { return array_of(a.weights, {py::ssize_t(a.count()), 4}); },
                             "(n, 4) skin weights, rows summing to 1")
      .def("__len__", &UvAnchors::count)
      .def("__repr__", [](const UvAnchors& a) {
        return "<drape.UvAnchors " + std::to_string(a.count()) + " of " + std::to_string(a.size) + " x " +
               std::to_string(a.size) + " texels>";
      });
  m.def("uv_anchors", &uv_anchors, py::arg("mesh"), py::arg("size"), py::call_guard<py::gil_scoped_release>(),
        "One Gaussian anchor per texel of the size x size UV map whose centre lies on the mesh's UV layout.");
  m.def("posed_joints", [](const Rig& rig, const Motion& motion) {
        std::vector<JointPose> pose;
        {
          py::gil_scoped_release release;
          pose = posed_joints(rig, motion);
        }
        std::vector<Quat> q(pose.size());
        std::vector<Vec3> p(pose.size());
        for (std::size_t i = 0; i < pose.size(); ++i) q[i] = pose[i].rotation, p[i] = pose[i].position;
        return py::make_tuple(from_quats(q, motion.frames, rig.joint_count()),
                              from_vec3s(p, {motion.frames, rig.joint_count(), 3}));
      }, py::arg("rig"), py::arg("motion"),
      "(rotations (frames, joints, 4) w x y z, positions (frames, joints, 3)): every rig joint's world-aligned "
      "global rotation and position, from a motion on the rig's skeleton.");
  m.def("skin_gaussians", &skin, py::arg("rig"), py::arg("rotations"), py::arg("positions"), py::arg("joints"),
        py::arg("weights"), py::arg("means"), py::arg("gaussian_rotations"),
        "(means (n, 3), rotations (n, 4) w x y z), float32: rest-pose Gaussians posed by one frame's joint poses "
        "(rotations (joints, 4), positions (joints, 3), as posed_joints gives per frame).");
  m.def("sh_rotations", [](int degree, const DoubleArray& rotations) {
        if (degree < 0 || degree > 3) throw Error("sh_rotations: degree must be 0..3, got " + std::to_string(degree));
        const std::vector<Quat> q = to_quats(rotations);
        const py::ssize_t size = (degree + 1) * (degree + 1) - 1;
        py::array_t<float> out({py::ssize_t(q.size()), size, size});
        float* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          for (std::size_t i = 0; i < q.size(); ++i) {
            const double norm = q[i].norm();
            if (!std::isfinite(norm) || norm < 1e-6) throw Error("sh_rotations: rotation " + std::to_string(i) + " is zero or not finite");
            const Eigen::MatrixXd d = sh_rotation(degree, q[i].normalized().toRotationMatrix());
            Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(o + i * size * size, size, size) =
                d.cast<float>();
          }
        }
        return out;
      }, py::arg("degree"), py::arg("rotations"),
      "(n, K - 1, K - 1) float32, K = (degree + 1)^2: per rotation (n, 4) w x y z, the block-diagonal matrix that "
      "turns SH coefficients of degrees 1.. with it (docs/avatar-model.md, \"Posing\").");
  m.def("pose_input", [](const Rig& rig, const Motion& motion) {
        std::vector<float> x;
        {
          py::gil_scoped_release release;
          x = pose_input(rig, motion);
        }
        return array_of(x, {motion.frames, 6 * py::ssize_t(rig.joint_count())});
      }, py::arg("rig"), py::arg("motion"),
      "(frames, 6 * joints) float32: the avatar encoder's input, per joint the 6-D form of its local rotation "
      "minus the identity's (a root's heading removed).");
}

}  // namespace drape
