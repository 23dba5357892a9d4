// Motion: BVH files, skeletons, joint groups.
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "drape/error.hpp"
#include "drape/motion/bvh.hpp"
#include "drape/motion/joint_groups.hpp"
#include "convert.hpp"

namespace py = pybind11;

namespace drape {
namespace {

Motion make_motion(std::vector<std::string> names, const IntArray& parents, const DoubleArray& offsets,
                   const DoubleArray& rotations, const DoubleArray& translations, double frame_time) {
  Motion m;
  const long J = long(names.size());
  m.skeleton.joint_names = std::move(names);
  m.skeleton.parents = to_ints(parents, J, "parents");
  m.skeleton.offsets = to_vec3s(offsets, {J, 3}, "offsets");
  if (rotations.ndim() != 3 || rotations.shape(1) != J || rotations.shape(2) != 4)
    throw Error("rotations must be a (frames, " + std::to_string(J) + ", 4) array of w, x, y, z quaternions");
  m.frames = int(rotations.shape(0));
  m.rotations = to_quats(rotations);
  m.translations = to_vec3s(translations, {m.frames, J, 3}, "translations");
  m.frame_time = frame_time;
  m.validate();
  return m;
}

}  // namespace

void bind_motion(py::module_& m) {
  py::class_<Motion>(m, "Motion", "A skeleton with per-frame local joint rotations and translations.")
      .def(py::init(&make_motion), py::arg("joint_names"), py::arg("parents"), py::arg("offsets"), py::arg("rotations"),
           py::arg("translations"), py::arg("frame_time"))
      .def_property_readonly("joint_names", [](const Motion& mo) { return mo.skeleton.joint_names; })
      .def_property_readonly("parents", [](const Motion& mo) { return from_ints(mo.skeleton.parents); })
      .def_property_readonly("offsets", [](const Motion& mo) { return from_vec3s(mo.skeleton.offsets, {mo.joints(), 3}); })
      .def_property_readonly("end_sites",
                             [](const Motion& mo) {
                               py::list out;
                               for (const auto& e : mo.skeleton.end_sites)
                                 out.append(py::make_tuple(e.parent, from_vec3s({e.offset}, {3})));
                               return out;
                             })
      .def_property_readonly("frames", [](const Motion& mo) { return mo.frames; })
      .def_property_readonly("frame_time", [](const Motion& mo) { return mo.frame_time; })
      .def_property_readonly("fps", &Motion::fps)
      .def_property_readonly("rotations", [](const Motion& mo) { return from_quats(mo.rotations, mo.frames, mo.joints()); },
                             "(frames, joints, 4) local rotations, w x y z")
      .def_property_readonly("translations",
                             [](const Motion& mo) { return from_vec3s(mo.translations, {mo.frames, mo.joints(), 3}); },
                             "(frames, joints, 3) local translations, file units")
      .def("resample", &resample, py::arg("fps"), py::call_guard<py::gil_scoped_release>())
      .def("starts_with_reference_frame", &starts_with_reference_frame)
      .def("drop_leading_frames", &drop_leading_frames, py::arg("count"))
      .def("__repr__", [](const Motion& mo) {
        return "<drape.Motion " + std::to_string(mo.joints()) + " joints, " + std::to_string(mo.frames) + " frames at " +
               std::to_string(mo.fps()) + " fps>";
      });

  m.def("read_bvh", &read_bvh, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("parse_bvh", [](const std::string& text, const std::string& name) { return parse_bvh(text, name); },
        py::arg("text"), py::arg("source_name") = "<bvh>", py::call_guard<py::gil_scoped_release>());
  m.def("write_bvh", &write_bvh, py::arg("path"), py::arg("motion"), py::call_guard<py::gil_scoped_release>());
  m.def("format_bvh", &format_bvh, py::arg("motion"), py::call_guard<py::gil_scoped_release>());

  py::class_<JointGroups>(m, "JointGroups", "Which of the 14 anatomical groups each joint belongs to.")
      .def_property_readonly("group_of_joint", [](const JointGroups& g) { return from_ints(g.group_of_joint); })
      .def_property_readonly("preset", [](const JointGroups& g) { return g.preset; })
      .def("joints_in", &JointGroups::joints_in, py::arg("group"));
  m.attr("GROUP_NAMES") = [] {
    py::list names;
    for (auto n : kGroupNames) names.append(std::string(n));
    return py::tuple(names);
  }();
  m.def("group_preset_names", &group_preset_names);
  m.def("group_preset", [](const std::string& name) {
    py::dict out;
    const auto preset = group_preset(name);
    for (int g = 0; g < kGroupCount; ++g) out[py::str(std::string(kGroupNames[g]))] = preset[g];
    return out;
  }, py::arg("name"));
  m.def("resolve_joint_groups", &resolve_joint_groups, py::arg("joint_names"), py::arg("preset") = "auto");
  m.def("explicit_joint_groups", &explicit_joint_groups, py::arg("joint_names"), py::arg("mapping"));
}

}  // namespace drape
