// Rigs: glTF rig files, rig poses <-> world-aligned motion, retargeting.
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/io/rig_file.hpp"
#include "drape/motion/retarget.hpp"
#include "drape/motion/rig.hpp"

namespace py = pybind11;

namespace drape {
namespace {

template <class T>
py::array_t<T> rows_of(const std::vector<T>& v, long cols) {
  py::array_t<T> out({py::ssize_t(v.size() / std::size_t(cols)), py::ssize_t(cols)});
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

template <class T>
std::vector<T> from_rows(const py::array_t<T, py::array::c_style | py::array::forcecast>& a, long cols,
                         const std::string& name) {
  check_shape(a, {-1, cols}, name);
  return std::vector<T>(a.data(), a.data() + a.size());
}

RigMesh make_mesh(std::string name, const FloatArray& positions, const IntArray& joints, const FloatArray& weights,
                  const py::array_t<std::uint32_t, py::array::c_style | py::array::forcecast>& triangles,
                  std::optional<FloatArray> normals, std::optional<FloatArray> uvs, std::optional<IntArray> parts) {
  RigMesh m;
  m.name = std::move(name);
  m.positions = from_rows<float>(positions, 3, "positions");
  m.joints = from_rows<int>(joints, 4, "joints");
  m.weights = from_rows<float>(weights, 4, "weights");
  m.triangles = from_rows<std::uint32_t>(triangles, 3, "triangles");
  if (normals) m.normals = from_rows<float>(*normals, 3, "normals");
  if (uvs) m.uvs = from_rows<float>(*uvs, 2, "uvs");
  m.triangle_parts = parts ? std::vector<int>(parts->data(), parts->data() + parts->size())
                           : std::vector<int>(m.triangles.size() / 3, 0);
  return m;
}

Rig make_rig(std::vector<std::string> names, const IntArray& parents, const DoubleArray& rest_rotations,
             const DoubleArray& rest_positions, std::vector<RigMesh> meshes) {
  Rig r;
  const long J = long(names.size());
  r.joint_names = std::move(names);
  r.parents = to_ints(parents, J, "parents");
  check_shape(rest_rotations, {J, 4}, "rest_rotations");
  r.rest_rotations = to_quats(rest_rotations);
  r.rest_positions = to_vec3s(rest_positions, {J, 3}, "rest_positions");
  r.meshes = std::move(meshes);
  r.validate();
  return r;
}

// (frames, joints, 4, 4) row-major transforms -> rotations (scale divided out) and positions.
Motion motion_from_matrices(const Rig& rig, const DoubleArray& matrices, double frame_time) {
  const long J = rig.joint_count();
  check_shape(matrices, {-1, J, 4, 4}, "matrices");
  const long F = long(matrices.shape(0));
  std::vector<Quat> rotations(std::size_t(F * J));
  std::vector<Vec3> positions(rotations.size());
  const double* p = matrices.data();
  {
    py::gil_scoped_release release;
    for (std::size_t i = 0; i < rotations.size(); ++i) {
      const Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> m(p + 16 * i);
      if (!m.allFinite())
        throw Error("joint poses: frame " + std::to_string(i / std::size_t(J)) + ", joint '" +
                    rig.joint_names[i % std::size_t(J)] + "' has a non-finite transform");
      try {
        rotations[i] = rotation_from_matrix(m.topLeftCorner<3, 3>());
      } catch (const Error& e) {
        throw Error("joint poses: frame " + std::to_string(i / std::size_t(J)) + ", joint '" +
                    rig.joint_names[i % std::size_t(J)] + "': " + e.what());
      }
      positions[i] = m.topRightCorner<3, 1>();
    }
    return motion_from_joint_poses(rig, rotations, positions, int(F), frame_time);
  }
}

}  // namespace

void bind_rig(py::module_& m) {
  py::class_<RigMesh>(m, "RigMesh", "A mesh skinned to a rig, at the rig's rest pose (rig space: Y up, metres).")
      .def(py::init(&make_mesh), py::arg("name"), py::arg("positions"), py::arg("joints"), py::arg("weights"),
           py::arg("triangles"), py::arg("normals") = py::none(), py::arg("uvs") = py::none(),
           py::arg("triangle_parts") = py::none())
      .def_readonly("name", &RigMesh::name)
      .def_property_readonly("positions", [](const RigMesh& r) { return rows_of(r.positions, 3); })
      .def_property_readonly("normals", [](const RigMesh& r) { return rows_of(r.normals, 3); }, "(n, 3), or (0, 3)")
      .def_property_readonly("uvs", [](const RigMesh& r) { return rows_of(r.uvs, 2); }, "(n, 2) glTF UVs, or (0, 2)")
      .def_property_readonly("joints", [](const RigMesh& r) { return rows_of(r.joints, 4); })
      .def_property_readonly("weights", [](const RigMesh& r) { return rows_of(r.weights, 4); })
      .def_property_readonly("triangles", [](const RigMesh& r) { return rows_of(r.triangles, 3); })
      .def_property_readonly("triangle_parts", [](const RigMesh& r) { return from_ints(r.triangle_parts); })
      .def_property_readonly("part_materials", [](const RigMesh& r) { return from_ints(r.part_materials); },
                             "per part (glTF primitive), its index in Rig.materials or -1; empty when none")
      .def("__repr__", [](const RigMesh& r) {
        return "<drape.RigMesh '" + r.name + "' " + std::to_string(r.vertices()) + " vertices, " +
               std::to_string(r.triangles.size() / 3) + " triangles>";
      });
  py::class_<RigTexture>(m, "RigTexture", "A texture's image as the glTF file holds it.")
      .def_readonly("name", &RigTexture::name)
      .def_readonly("mime_type", &RigTexture::mime_type)
      .def_readonly("uri", &RigTexture::uri, "for an image kept beside the file: its URI, relative to the file")
      .def_property_readonly("encoded", [](const RigTexture& t) {
        return py::bytes(reinterpret_cast<const char*>(t.encoded.data()), t.encoded.size());
      }, "the encoded image (PNG, JPEG), or empty for an image beside the file");
  py::class_<RigMaterial>(m, "RigMaterial", "The base colour, texture and surface settings of a glTF material.")
      .def_readonly("name", &RigMaterial::name)
      .def_readonly("base_color", &RigMaterial::base_color, "linear RGBA factor")
      .def_readonly("base_color_texture", &RigMaterial::base_color_texture, "index into Rig.textures, or -1")
      .def_readonly("metallic", &RigMaterial::metallic)
      .def_readonly("roughness", &RigMaterial::roughness)
      .def_readonly("alpha_mode", &RigMaterial::alpha_mode)
      .def_readonly("alpha_cutoff", &RigMaterial::alpha_cutoff)
      .def_readonly("double_sided", &RigMaterial::double_sided);
  py::class_<Rig>(m, "Rig", "Joints with a rest pose in rig space (Y up, metres) and the meshes skinned to them.")
      .def(py::init(&make_rig), py::arg("joint_names"), py::arg("parents"), py::arg("rest_rotations"),
           py::arg("rest_positions"), py::arg("meshes") = std::vector<RigMesh>())
      .def_readonly("joint_names", &Rig::joint_names)
      .def_property_readonly("parents", [](const Rig& r) { return from_ints(r.parents); })
      .def_property_readonly("rest_rotations", [](const Rig& r) { return from_quats(r.rest_rotations, r.joint_count(), 1).reshape({r.joint_count(), 4}); },
                             "(joints, 4) rig-space rotations at rest, w x y z")
      .def_property_readonly("rest_positions", [](const Rig& r) { return from_vec3s(r.rest_positions, {r.joint_count(), 3}); })
      .def_readonly("meshes", &Rig::meshes)
      .def_readonly("materials", &Rig::materials)
      .def_readonly("textures", &Rig::textures)
      .def_property_readonly("offsets", [](const Rig& r) { return from_vec3s(r.skeleton().offsets, {r.joint_count(), 3}); },
                             "(joints, 3) world-aligned offsets from each parent (a root's: its rest position)")
      .def("__repr__", [](const Rig& r) {
        return "<drape.Rig " + std::to_string(r.joint_count()) + " joints, " + std::to_string(r.meshes.size()) + " meshes>";
      });
  m.def("read_rig", &read_rig, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("read_rig_animations", [](const std::string& path, double fps) {
        std::pair<Rig, std::vector<RigAnimation>> read;
        {
          py::gil_scoped_release release;
          read = read_rig_animations(path, fps);
        }
        py::list clips;
        for (RigAnimation& a : read.second) clips.append(py::make_tuple(a.name, a.start, std::move(a.motion)));
        return py::make_tuple(std::move(read.first), clips);
      }, py::arg("path"), py::arg("fps"),
      "(rig, [(name, start seconds, Motion on the rig's skeleton)]): the file's rig and each of its glTF "
      "animations, sampled at fps from its first key to its last.");
  m.def("motion_from_joint_matrices", &motion_from_matrices, py::arg("rig"), py::arg("matrices"), py::arg("frame_time"),
        "World-aligned Motion from (frames, joints, 4, 4) rig-space joint transforms (scale is ignored).");
  m.def("bone_poses", [](const Rig& rig, const Motion& motion) {
        BonePoses b;
        {
          py::gil_scoped_release release;
          b = bone_poses_from_motion(rig, motion);
        }
        return py::make_tuple(from_quats(b.rotations, b.frames, b.joints), from_vec3s(b.translations, {b.frames, b.joints, 3}));
      }, py::arg("rig"), py::arg("motion"),
      "(rotations (frames, joints, 4), translations (frames, joints, 3)) of each joint relative to its rest, in its own rest frame.");
  m.def("match_joints", [](const Motion& source, const JointGroups& sg, const Rig& target, const JointGroups& tg) {
        return from_ints(match_joints(source.skeleton, sg, target.skeleton(), tg));
      }, py::arg("source"), py::arg("source_groups"), py::arg("target"), py::arg("target_groups"));
  m.def("match_joints", [](const Rig& source, const JointGroups& sg, const Rig& target, const JointGroups& tg) {
        return from_ints(match_joints(source.skeleton(), sg, target.skeleton(), tg));
      }, py::arg("source"), py::arg("source_groups"), py::arg("target"), py::arg("target_groups"));
  m.def("retarget", [](const Motion& source, const JointGroups& sg, const Rig& target, const JointGroups& tg,
                       const IntArray& match) {
        const std::vector<int> mv = to_ints(match, target.joint_count(), "match");
        py::gil_scoped_release release;
        return retarget(source, sg, target.skeleton(), tg, mv);
      }, py::arg("source"), py::arg("source_groups"), py::arg("target"), py::arg("target_groups"), py::arg("match"));
  m.def("retarget_plan", [](const Rig& source, const JointGroups& sg, const Rig& target, const JointGroups& tg,
                            const IntArray& match) {
        const RetargetPlan plan = retarget_plan(source.skeleton(), sg, target.skeleton(), tg,
                                                to_ints(match, target.joint_count(), "match"));
        py::dict d;
        d["match"] = from_ints(plan.source_of_target);
        d["corrections"] = from_quats(plan.corrections, target.joint_count(), 1).reshape({target.joint_count(), 4});
        d["scale"] = plan.scale;
        d["source_pelvis"] = plan.source_pelvis;
        d["target_pelvis"] = plan.target_pelvis;
        d["mover"] = plan.mover;
        return d;
      }, py::arg("source"), py::arg("source_groups"), py::arg("target"), py::arg("target_groups"), py::arg("match"),
      "How `target` follows `source` (both rigs, rig space): per target joint its source joint (match) and the "
      "rest-direction correction (w x y z, world-aligned), the pelvis scale, the two pelvis joints and the joint "
      "whose translation moves the target's pelvis. retarget() applies the same plan.");
}

}  // namespace drape
