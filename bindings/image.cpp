// drape._image: rendered images to files through OpenImageIO. A module of its own, imported only
// when an image is written, so that `import drape` does not pay for loading OpenImageIO's
// libraries. Errors are drape._core's DrapeError.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>

#include "convert.hpp"
#include "drape/error.hpp"
#include "drape/io/image.hpp"

namespace py = pybind11;

namespace drape {
namespace {

void write_layers(const std::string& path, const FloatArray& rgb, const std::optional<FloatArray>& alpha,
                  const std::optional<FloatArray>& depth, const std::optional<FloatArray>& median_depth) {
  if (rgb.ndim() != 3 || rgb.shape(2) != 3) throw Error("rgb must have shape (height, width, 3)");
  RenderImage img;
  img.height = int(rgb.shape(0));
  img.width = int(rgb.shape(1));
  img.rgb.assign(rgb.data(), rgb.data() + rgb.size());
  const auto layer = [&](const std::optional<FloatArray>& a, const char* name) {
    if (!a) return PooledVector<float>();
    check_shape(*a, {img.height, img.width}, name);
    return PooledVector<float>(a->data(), a->data() + a->size());
  };
  img.alpha = layer(alpha, "alpha");
  img.depth = layer(depth, "depth");
  img.median_depth = layer(median_depth, "median_depth");
  if ((depth.has_value() != median_depth.has_value()) || (depth && !alpha))
    throw Error("give the depth layers together, with alpha");
  const ImageLayers layers = depth ? ImageLayers::kAll : alpha ? ImageLayers::kColourAlpha : ImageLayers::kColour;
  py::gil_scoped_release release;
  write_image(path, img, layers);
}

}  // namespace
}  // namespace drape

PYBIND11_MODULE(_image, m) {
  m.doc() = "Image files of Drape's renders (OpenImageIO). Use drape.write_image rather than this module.";
  // The same exception class as drape._core's, so callers catch one DrapeError.
  // _core of the same package: drape._core, or inside the Blender add-on drape_blender.drape._core.
  // A handle that is never released: a static py::object would be destroyed after Python is.
  const std::string name = py::str(m.attr("__name__"));
  const std::string core = name.substr(0, name.rfind('.') + 1) + "_core";
  static const py::handle error = py::object(py::module_::import(core.c_str()).attr("DrapeError")).release();
  // Local to this module: a global translator would catch _core's drape::Error (NonFiniteError
  // included) before _core's own translators do.
  py::register_local_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const drape::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  m.def("write_image", &drape::write_layers, py::arg("path"), py::arg("rgb"), py::arg("alpha") = py::none(),
        py::arg("depth") = py::none(), py::arg("median_depth") = py::none(),
        "Writes a rendered image through OpenImageIO: .png (RGB or RGBA, 8-bit) or .exr (float, with depth layers).");
}
