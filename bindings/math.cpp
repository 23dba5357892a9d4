// Math: rotation helpers over numpy arrays of w, x, y, z quaternions.
#include "bindings.hpp"
#include "convert.hpp"

namespace py = pybind11;

namespace drape {

void bind_math(py::module_& m) {
  m.def("quat_from_rotvec", [](const DoubleArray& w) {
    if (w.ndim() < 1 || w.shape(w.ndim() - 1) != 3) throw Error("rotation vectors must be a (..., 3) array");
    std::vector<py::ssize_t> shape(w.shape(), w.shape() + w.ndim());
    shape.back() = 4;
    py::array_t<double> out(shape);
    double* o = out.mutable_data();
    for (py::ssize_t i = 0; i < w.size() / 3; ++i) {
      const Quat q = so3_exp(Vec3(w.data()[3 * i], w.data()[3 * i + 1], w.data()[3 * i + 2]));
      o[4 * i] = q.w(), o[4 * i + 1] = q.x(), o[4 * i + 2] = q.y(), o[4 * i + 3] = q.z();
    }
    return out;
  }, py::arg("rotvec"), "Unit quaternions (..., 4) from axis-angle vectors (..., 3).");
  m.def("rotvec_from_quat", [](const DoubleArray& q) {
    const std::vector<Quat> qs = to_quats(q);
    std::vector<py::ssize_t> shape(q.shape(), q.shape() + q.ndim());
    shape.back() = 3;
    std::vector<Vec3> out(qs.size());
    for (std::size_t i = 0; i < qs.size(); ++i) out[i] = so3_log(qs[i]);
    return from_vec3s(out, shape);
  }, py::arg("quat"), "The SO(3) log (..., 3) of quaternions (..., 4).");
  m.def("quat_multiply", [](const DoubleArray& a, const DoubleArray& b) {
    const std::vector<Quat> qa = to_quats(a), qb = to_quats(b);
    if (qa.size() != qb.size()) throw Error("quat_multiply needs arrays of the same shape");
    std::vector<Quat> r(qa.size());
    for (std::size_t i = 0; i < r.size(); ++i) r[i] = qa[i] * qb[i];
    py::array_t<double> out(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()));
    for (std::size_t i = 0; i < r.size(); ++i) {
      double* o = out.mutable_data() + 4 * i;
      o[0] = r[i].w(), o[1] = r[i].x(), o[2] = r[i].y(), o[3] = r[i].z();
    }
    return out;
  }, py::arg("a"), py::arg("b"), "Hamilton product a * b of quaternion arrays (..., 4).");
}

}  // namespace drape
