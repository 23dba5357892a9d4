// Scene: the meshes of a Blender scene (or any) as occluders of a splat render, ray-cast by Embree.
#include <pybind11/stl.h>

#include <cstdint>
#include <limits>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/scene/occluders.hpp"

namespace py = pybind11;

namespace drape {
namespace {

using IndexArray = py::array_t<std::uint32_t, py::array::c_style | py::array::forcecast>;

OccluderScene scene_of(const py::iterable& meshes) {
  // The converted arrays stay alive until the scene has copied them.
  std::vector<std::pair<FloatArray, IndexArray>> arrays;
  for (const py::handle& mesh : meshes) {
    const auto pair = mesh.cast<std::pair<py::array, py::array>>();
    const std::string name = "occluder mesh " + std::to_string(arrays.size());
    if (pair.second.dtype().kind() != 'i' && pair.second.dtype().kind() != 'u')
      throw Error(name + ": triangles must be integer vertex indices");
    FloatArray vertices = FloatArray::ensure(pair.first);
    IndexArray triangles = IndexArray::ensure(pair.second);
    if (!vertices || !triangles) throw Error(name + ": give (vertices, triangles) as numpy arrays");
    check_shape(vertices, {-1, 3}, name + " vertices");
    check_shape(triangles, {-1, 3}, name + " triangles");
    if (pair.second.size()) {  // before the cast to 32 bits, which would wrap them into range
      const auto wide = py::array_t<std::int64_t>::ensure(pair.second);
      if (wide.attr("min")().cast<std::int64_t>() < 0) throw Error(name + ": a triangle index is negative");
      if (wide.attr("max")().cast<std::int64_t>() > std::int64_t(std::numeric_limits<std::uint32_t>::max()))
        throw Error(name + ": a triangle index is beyond 2^32");
    }
    arrays.emplace_back(std::move(vertices), std::move(triangles));
  }
  std::vector<MeshView> views;
  for (const auto& [v, t] : arrays)
    views.push_back({{v.data(), std::size_t(v.size())}, {t.data(), std::size_t(t.size())}});
  py::gil_scoped_release release;
  return OccluderScene(views);
}

}  // namespace

void bind_scene(py::module_& m) {
  py::class_<OccluderScene>(m, "OccluderScene",
                            "Triangle meshes in world space, for their depth seen from a camera "
                            "(core/include/drape/scene/occluders.hpp).")
      .def(py::init(&scene_of), py::arg("meshes"),
           "meshes: (vertices (n, 3) float, triangles (m, 3) int) pairs in world space; copied.")
      .def_property_readonly("triangles", &OccluderScene::triangles)
      .def(
          "depth",
          [](const OccluderScene& scene, const DoubleArray& K, const DoubleArray& world_to_camera, int width,
             int height, double near, double far, int threads) {
            const PinholeCamera camera = camera_of(K, world_to_camera, width, height, near);
            std::vector<float> depth;
            {
              py::gil_scoped_release release;
              depth = scene.depth(camera, far, threads);
            }
            return image_array(std::move(depth), height, width, 1);
          },
          py::arg("K"), py::arg("world_to_camera"), py::arg("width"), py::arg("height"), py::arg("near") = 0.01,
          py::arg("far") = std::numeric_limits<double>::infinity(), py::arg("threads") = 0,
          "Camera-space depth (height, width) float32 of the nearest surface through each pixel centre, +inf "
          "where none lies between near and far: what render_gaussians takes as occluder_depth.");
}

}  // namespace drape
